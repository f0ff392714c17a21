//! The instance guard: who holds an instance, and the stale resources its dead nodes left.
//!
//! Every process of a setup names its iceoryx2 node `{role}.{instance}`
//! ([`crate::services::create_node`]; a role has no `.`), so iceoryx2's node list says
//! which processes hold an instance: a node whose process is alive holds it, a node
//! whose process died (kill -9, a crash) left stale resources behind that anyone may
//! remove. Nothing here touches a live node or another instance.
//!
//! - [`claim_instance`]: a launcher's check before it starts anything: refused with
//!   [`WireError::InstanceBusy`] while a node of a loop role of the instance is alive
//!   (the roles the caller names: [`LOOP_NODE_ROLES`], the plant and the servo, and the
//!   launcher's own); otherwise the dead nodes of the instance are cleaned and listed.
//!   Observers (a monitor, a test's probe, a seek CLI) only read or send requests and
//!   never make an instance busy.
//! - [`claim_role`]: a node's check at start-up: refused while another live node of the
//!   same role (a second plant, a second servo) holds the instance; a dead one never
//!   blocks (a killed servo restarted by hand takes over a running plant).
//! - [`alive_nodes`], [`clean_dead_nodes`]: the two halves, for callers that need them
//!   apart (a launcher checks what is left after its run).
//! - [`service_holders`]: who holds the services of an instance, by the services' own
//!   node lists: a reader of another process that names its node as it likes (the
//!   official Python binding's default node has no name) still shows, with its pid and
//!   executable ([`Holder`]). A launcher tells such a live observer, whose resources are
//!   its own, from a leak.
//!
//! Dead nodes are found both ways: by name (`{role}.{instance}`), and attached to a
//! service of the instance whatever their name (an observer that was killed), so that
//! [`clean_dead_nodes`] leaves nothing of a dead process on the instance's services.

use iceoryx2::node::{NodeDetails, NodeState, NodeView};
use iceoryx2::prelude::*;

use wire::{Instance, NodeEntry, WireError};

use crate::services::Ipc;

/// The instance part of a node name `{role}.{instance}`, with its role.
fn split(name: &str) -> Option<(&str, &str)> {
    name.split_once('.')
}

fn entry(view: &impl NodeView, instance: &Instance) -> Option<NodeEntry> {
    let details = view.details().as_ref()?;
    let name = details.name().as_str();
    let (role, inst) = split(name)?;
    (inst == instance.as_str()).then(|| NodeEntry {
        role: role.to_string(),
        name: name.to_string(),
        pid: details.process_id().value(),
    })
}

fn list_failed(instance: &Instance, e: impl core::fmt::Debug) -> WireError {
    WireError::Node {
        node: format!("(the node list of instance `{instance}`)"),
        reason: format!("{e:?}"),
    }
}

/// The live nodes of `instance` (every process that holds it), in iceoryx2's order.
pub fn alive_nodes(instance: &Instance) -> Result<Vec<NodeEntry>, WireError> {
    crate::services::quiet_iceoryx2_log();
    let mut alive = Vec::new();
    Node::<Ipc>::list(iceoryx2::config::Config::global_config(), |state| {
        if let NodeState::Alive(view) = &state {
            alive.extend(entry(view, instance));
        }
        CallbackProgression::Continue
    })
    .map_err(|e| list_failed(instance, e))?;
    Ok(alive)
}

/// What [`clean_dead_nodes`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Cleaned {
    /// Dead nodes of the instance whose stale resources were removed.
    pub removed: Vec<NodeEntry>,
    /// Dead nodes of the instance whose resources could not be removed, with iceoryx2's
    /// reason.
    pub failed: Vec<(NodeEntry, String)>,
}

impl Cleaned {
    /// Whether there was nothing to clean.
    pub fn is_empty(&self) -> bool {
        self.removed.is_empty() && self.failed.is_empty()
    }

    /// One line for stderr, or `None` when nothing was found: "instance `x`: removed the
    /// stale resources of 2 dead nodes (plant.x, pid 12; servo.x, pid 13) left by a run
    /// that was killed".
    pub fn message(&self, instance: &Instance) -> Option<String> {
        if self.is_empty() {
            return None;
        }
        let mut s = String::new();
        if !self.removed.is_empty() {
            let n = self.removed.len();
            s += &format!(
                "instance `{instance}`: removed the stale resources of {n} dead node{} ({}) left by a process that was killed",
                if n == 1 { "" } else { "s" },
                wire::names::list_nodes(&self.removed)
            );
        }
        for (e, why) in &self.failed {
            if !s.is_empty() {
                s += "; ";
            }
            s += &format!(
                "instance `{instance}`: cannot remove the stale resources of dead node {e}: {why}"
            );
        }
        Some(s)
    }
}

/// Removes the stale resources of every dead node of `instance` (iceoryx2's
/// `DeadNodeView::blocking_remove_stale_resources`), and only of that instance: the dead
/// nodes named for it, then the dead nodes still attached to one of its services
/// whatever their name (a foreign observer that was killed; listed as
/// `{name} of {executable}`).
pub fn clean_dead_nodes(instance: &Instance) -> Result<Cleaned, WireError> {
    crate::services::quiet_iceoryx2_log();
    let mut cleaned = Cleaned::default();
    let mut remove = |view: iceoryx2::node::DeadNodeView<Ipc>, e: NodeEntry| match view
        .blocking_remove_stale_resources(core::time::Duration::from_secs(1))
    {
        Ok(()) => cleaned.removed.push(e),
        Err(why) => cleaned.failed.push((e, format!("{why:?}"))),
    };
    Node::<Ipc>::list(iceoryx2::config::Config::global_config(), |state| {
        if let NodeState::Dead(view) = state {
            if let Some(e) = entry(&view, instance) {
                remove(view, e);
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| list_failed(instance, e))?;
    let mut dead = Vec::new();
    for_each_service_node(instance, |_, state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
    })?;
    let mut seen = std::collections::BTreeSet::new();
    for view in dead {
        if seen.insert(view.id().to_string()) {
            let e = foreign_entry(view.details().as_ref());
            remove(view, e);
        }
    }
    Ok(cleaned)
}

/// The entry of a node found on a service, whatever its name: `{name} of {executable}`
/// (`unnamed node of …` for a node without a name), its role the part before a `.`.
fn foreign_entry(details: Option<&NodeDetails>) -> NodeEntry {
    let (name, exe, pid) = details.map_or(("", "?".to_string(), -1), |d| {
        (
            d.name().as_str(),
            d.executable().to_string(),
            d.process_id().value(),
        )
    });
    let shown = if name.is_empty() {
        "unnamed node"
    } else {
        name
    };
    NodeEntry {
        role: split(name).map_or(name, |(r, _)| r).to_string(),
        name: format!("{shown} of {exe}"),
        pid,
    }
}

/// Calls `f(service name, node state)` for every node attached to every service of
/// `instance` (`hdd-servo/{instance}/…`, publish-subscribe and event alike).
fn for_each_service_node(
    instance: &Instance,
    mut f: impl FnMut(&str, NodeState<Ipc>),
) -> Result<(), WireError> {
    let prefix = instance.service_prefix();
    Ipc::list(iceoryx2::config::Config::global_config(), |service| {
        let name = service.static_details.name().as_str();
        if name.starts_with(&prefix) {
            let pattern = match service.static_details.messaging_pattern() {
                iceoryx2::service::static_config::messaging_pattern::MessagingPattern::Event(_) => {
                    " (event)"
                }
                _ => "",
            };
            let name = format!("{name}{pattern}");
            for state in service.dynamic_details.into_iter().flat_map(|d| d.nodes) {
                f(&name, state);
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| WireError::Service {
        service: format!("{prefix}*"),
        reason: format!("cannot list the services: {e:?}"),
    })
}

/// A live node of another process that holds services of an instance: a reader that
/// joined the run (a Python subscriber, `iox2 service hz`, a monitor started by hand),
/// whose resources are its own.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Holder {
    /// The node's name (empty: the node has none, as the Python binding's default).
    pub node: String,
    /// Its process.
    pub pid: i32,
    /// Its process's executable, as iceoryx2 records it (`python3`, `iox2`, …).
    pub executable: String,
    /// The services of the instance it is attached to, as named in iceoryx2
    /// (`hdd-servo/{instance}/sample`; an event service with ` (event)`).
    pub services: Vec<String>,
}

impl core::fmt::Display for Holder {
    /// `node `py` (pid 12, python3) on hdd-servo/x/sample`, or `an unnamed node (pid 12,
    /// python3) on …`.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.node.is_empty() {
            write!(f, "an unnamed node")?;
        } else {
            write!(f, "node `{}`", self.node)?;
        }
        write!(
            f,
            " (pid {}, {}) on {}",
            self.pid,
            self.executable,
            self.services.join(", ")
        )
    }
}

/// Who holds the services of an instance ([`service_holders`]).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ServiceHolders {
    /// The live nodes of other processes than this one, attached to its services.
    pub alive: Vec<Holder>,
    /// Its services that no live node of another process holds (a leak, once its dead
    /// nodes were cleaned and this process's nodes dropped).
    pub unheld: Vec<String>,
}

/// Who holds the services of `instance` now, by each service's own node list: the live
/// nodes of other processes (named or not) with the services they hold, and the
/// services that no live node of another process holds.
pub fn service_holders(instance: &Instance) -> Result<ServiceHolders, WireError> {
    crate::services::quiet_iceoryx2_log();
    let me = std::process::id() as i32;
    let mut held: Vec<(String, bool)> = Vec::new();
    let mut alive: Vec<(String, Holder)> = Vec::new();
    for_each_service_node(instance, |service, state| {
        let i = match held.iter().position(|(s, _)| s == service) {
            Some(i) => i,
            None => {
                held.push((service.to_string(), false));
                held.len() - 1
            }
        };
        let NodeState::Alive(view) = state else {
            return;
        };
        let Some(d) = view.details().as_ref() else {
            return;
        };
        if d.process_id().value() == me {
            return;
        }
        held[i].1 = true;
        let id = view.id().to_string();
        match alive.iter_mut().find(|(k, _)| *k == id) {
            Some((_, h)) => h.services.push(service.to_string()),
            None => alive.push((
                id,
                Holder {
                    node: d.name().as_str().to_string(),
                    pid: d.process_id().value(),
                    executable: d.executable().to_string(),
                    services: vec![service.to_string()],
                },
            )),
        }
    })?;
    Ok(ServiceHolders {
        alive: alive.into_iter().map(|(_, h)| h).collect(),
        unheld: held
            .into_iter()
            .filter(|(_, h)| !h)
            .map(|(s, _)| s)
            .collect(),
    })
}

/// The node roles of plant-node and of a servo, as [`crate::services::create_node`]
/// names their nodes (`wire`'s: a servo of another language names its node the same).
pub use wire::names::{PLANT_ROLE, SERVO_ROLE};
/// The loop's own node roles: the processes of a loop that this crate knows of. A
/// launcher adds its own role when it claims an instance ([`claim_instance`]).
pub const LOOP_NODE_ROLES: [&str; 2] = [PLANT_ROLE, SERVO_ROLE];

/// A launcher's claim on `instance` before it starts anything: refused while a node of
/// one of `loop_roles` (its own role and [`LOOP_NODE_ROLES`]) of the instance is alive
/// (nothing is touched then); otherwise the instance's dead nodes are cleaned and
/// returned.
pub fn claim_instance(instance: &Instance, loop_roles: &[&str]) -> Result<Cleaned, WireError> {
    claim(instance, |e| loop_roles.contains(&e.role.as_str()))
}

/// A node's claim on its `role` of `instance` at start-up: refused while another live
/// node of the same role holds the instance (a process never blocks itself); the dead
/// nodes of the instance are cleaned and returned, so a dead plant or servo never blocks
/// its successor.
pub fn claim_role(role: &str, instance: &Instance) -> Result<Cleaned, WireError> {
    let me = std::process::id() as i32;
    claim(instance, |e| e.role == role && e.pid != me)
}

/// Refuses `instance` while a live node for which `holds` is true is in it; otherwise
/// cleans its dead nodes.
fn claim(instance: &Instance, holds: impl Fn(&NodeEntry) -> bool) -> Result<Cleaned, WireError> {
    let holders: Vec<NodeEntry> = alive_nodes(instance)?
        .into_iter()
        .filter(|e| holds(e))
        .collect();
    if !holders.is_empty() {
        return Err(WireError::InstanceBusy {
            instance: instance.to_string(),
            holders,
        });
    }
    clean_dead_nodes(instance)
}

/// The live nodes of `instance` that belong to other processes than this one, of any
/// role (what a launcher finds still holding its instance's resources after its run).
pub fn others_alive(instance: &Instance) -> Result<Vec<NodeEntry>, WireError> {
    let me = std::process::id() as i32;
    Ok(alive_nodes(instance)?
        .into_iter()
        .filter(|e| e.pid != me)
        .collect())
}

/// The live nodes of `loop_roles` of `instance` of other processes than this one (a
/// launcher's re-check after it created its own node: two launchers that claimed the
/// instance at the same moment both see each other and both stop).
pub fn other_loops(instance: &Instance, loop_roles: &[&str]) -> Result<Vec<NodeEntry>, WireError> {
    Ok(others_alive(instance)?
        .into_iter()
        .filter(|e| loop_roles.contains(&e.role.as_str()))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_names_split_at_the_role() {
        assert_eq!(split("plant.a.b"), Some(("plant", "a.b")));
        assert_eq!(split("plant"), None);
    }

    #[test]
    fn the_holders_of_a_service_are_found_by_its_node_list_whatever_their_name() {
        let inst = Instance::new(&format!("holders-{}", std::process::id())).unwrap();
        assert_eq!(service_holders(&inst).unwrap(), ServiceHolders::default());
        // An unnamed node (as the Python binding's default) on the sample service: not
        // in the instance's node names, but on its service. This process's own nodes
        // never count as holders: with no other process, the service is unheld.
        let node = NodeBuilder::new().create::<Ipc>().unwrap();
        assert!(alive_nodes(&inst).unwrap().is_empty());
        let _sample = crate::services::open_pubsub::<wire::PositionSample>(&node, &inst).unwrap();
        let h = service_holders(&inst).unwrap();
        assert!(h.alive.is_empty(), "{h:?}");
        assert_eq!(h.unheld, vec![format!("hdd-servo/{inst}/sample")]);
        let named = Holder {
            node: "py".into(),
            pid: 12,
            executable: "python3".into(),
            services: vec![
                "hdd-servo/x/sample".into(),
                "hdd-servo/x/sample (event)".into(),
            ],
        };
        assert_eq!(
            named.to_string(),
            "node `py` (pid 12, python3) on hdd-servo/x/sample, hdd-servo/x/sample (event)"
        );
        let unnamed = Holder {
            node: String::new(),
            ..named
        };
        assert!(unnamed
            .to_string()
            .starts_with("an unnamed node (pid 12, python3) on "));
        assert_eq!(foreign_entry(None).name, "unnamed node of ?");
    }

    #[test]
    fn a_process_holds_its_instance_while_its_node_lives() {
        let inst = Instance::new(&format!("guard-{}", std::process::id())).unwrap();
        let roles = LOOP_NODE_ROLES;
        assert!(claim_instance(&inst, &roles).unwrap().is_empty());
        let node = crate::services::create_node(SERVO_ROLE, &inst).unwrap();
        let held = alive_nodes(&inst).unwrap();
        assert_eq!(held.len(), 1);
        assert_eq!(held[0].name, format!("servo.{inst}"));
        assert_eq!(held[0].pid, std::process::id() as i32);
        let e = claim_instance(&inst, &roles).unwrap_err().to_string();
        assert!(e.contains(&format!("servo.{inst}")), "{e}");
        assert!(e.contains(&format!("pid {}", std::process::id())), "{e}");
        // This process never blocks itself, and another role is not refused.
        assert!(claim_role(SERVO_ROLE, &inst).is_ok());
        assert!(claim_role(PLANT_ROLE, &inst).is_ok());
        assert!(others_alive(&inst).unwrap().is_empty());
        // An observer (a monitor, a probe) never makes an instance busy.
        drop(node);
        let probe = crate::services::create_node("probe", &inst).unwrap();
        assert_eq!(alive_nodes(&inst).unwrap().len(), 1);
        assert!(claim_instance(&inst, &roles).is_ok());
        drop(probe);
        let node = crate::services::create_node(SERVO_ROLE, &inst).unwrap();
        // Another instance whose name ends the same is not this one.
        let other = Instance::new(&format!("x.guard-{}", std::process::id())).unwrap();
        assert!(alive_nodes(&other).unwrap().is_empty());
        drop(node);
        assert!(alive_nodes(&inst).unwrap().is_empty());
    }
}
