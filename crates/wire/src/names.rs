//! Names and limits of the contract that need no transport: topics, instance names,
//! buffer depths, the contract version in a type name, and [`WireError`].
//!
//! The iceoryx2 side that opens services with these names is the `loop-ipc` crate.

/// Subscriber buffer of the loop itself (servo on `sample`, plant on `command`): deep
/// enough that a servo that fell behind can skip to the newest sample.
pub const LOOP_BUFFER: usize = 16;
/// Subscriber buffer of a recorder (the monitor): it drains in batches; 4096 samples is
/// about 100 ms at 40 kHz.
pub const RECORDER_BUFFER: usize = 4096;
/// Most seek requests a subscriber holds before the oldest is dropped.
pub const REFERENCE_BUFFER: usize = 256;
/// Deepest subscriber buffer of the `view` topic, in frames: 2.56 s of the monitor's
/// default view (one frame of 40 samples every 400 ticks, 100 a second), for a reader
/// across a tunnel that polls seldom.
pub const VIEW_BUFFER: usize = 256;

/// What travels on a service.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    /// Position samples, plant → servo.
    Sample,
    /// Commands, servo → plant.
    Command,
    /// Servo telemetry, servo → monitor.
    Telemetry,
    /// Plant truth, plant → monitor.
    Truth,
    /// Seek requests, anyone → servo.
    Reference,
    /// The decimated view, monitor → readers on this or another machine.
    View,
}

impl Topic {
    /// The last part of the service name.
    pub fn as_str(self) -> &'static str {
        match self {
            Topic::Sample => "sample",
            Topic::Command => "command",
            Topic::Telemetry => "telemetry",
            Topic::Truth => "truth",
            Topic::Reference => "reference",
            Topic::View => "view",
        }
    }

    /// Most publishers a service of this topic takes (one for the loop's topics: the
    /// second plant or servo of an instance is refused).
    pub fn max_publishers(self) -> usize {
        match self {
            Topic::Reference => 8,
            // The monitor, and a link tunnel's relay (it opens a publisher on every
            // service it bridges).
            Topic::View => 2,
            _ => 1,
        }
    }

    /// The deepest subscriber buffer a service of this topic allows.
    pub fn max_buffer(self) -> usize {
        match self {
            Topic::Reference => REFERENCE_BUFFER,
            Topic::View => VIEW_BUFFER,
            _ => RECORDER_BUFFER,
        }
    }
}

/// Subscribers per service: the loop's reader, a monitor, and two more (a test, a CLI).
pub const MAX_SUBSCRIBERS: usize = 4;
/// Nodes per service.
pub const MAX_NODES: usize = 16;
/// Samples a subscriber of any service may hold at once (borrowed, not yet released).
pub const SUBSCRIBER_MAX_BORROWED_SAMPLES: usize = 2;
/// Every publish-subscribe service overflows safely: a full subscriber buffer drops its
/// oldest sample, and a publisher never waits for a reader.
pub const SAFE_OVERFLOW: bool = true;
/// Samples a late subscriber gets of what was published before it: none (a servo never
/// answers a sample published before it was there).
pub const HISTORY_SIZE: usize = 0;
/// Notifiers of the event service beside `sample` and `command` (the publisher's node,
/// and three more).
pub const EVENT_MAX_NOTIFIERS: usize = 4;
/// Listeners of an event service: as many as a service has subscribers.
pub const EVENT_MAX_LISTENERS: usize = MAX_SUBSCRIBERS;

/// The node role of the plant (plant-node): its iceoryx2 node is `plant.{instance}`.
/// bridge-node, on the plant's side of the services, names its node `bridge`.
pub const PLANT_ROLE: &str = "plant";
/// The node role of a servo, of any language: its iceoryx2 node is `servo.{instance}`,
/// which is how the instance guard knows the loop's servo.
pub const SERVO_ROLE: &str = "servo";

/// The iceoryx2 node name of `role` on `instance`: `{role}.{instance}` (a role has no
/// `.`, so the instance is read back from the name).
pub fn node_name(role: &str, instance: &Instance) -> String {
    format!("{role}.{instance}")
}

/// The first part of every service name: `hdd-servo/{instance}/{topic}`.
pub const SERVICE_PREFIX: &str = "hdd-servo";

/// The name of one setup. 1 to 64 characters of `A–Z a–z 0–9 . _ -`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Instance(String);

/// The longest instance name.
pub const INSTANCE_MAX_LEN: usize = 64;

impl Instance {
    /// Checks and takes an instance name.
    pub fn new(name: &str) -> Result<Self, WireError> {
        let ok_char = |c: char| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-');
        if name.is_empty() || name.len() > INSTANCE_MAX_LEN || !name.chars().all(ok_char) {
            return Err(WireError::BadInstance {
                name: name.to_string(),
            });
        }
        Ok(Self(name.to_string()))
    }

    /// The instance name.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The full service name of `topic` for this instance:
    /// `{SERVICE_PREFIX}/{instance}/{topic}`.
    pub fn service_name(&self, topic: Topic) -> String {
        format!("{}{}", self.service_prefix(), topic.as_str())
    }

    /// What every service name of this instance starts with, `hdd-servo/{instance}/`
    /// (to find its services among all of iceoryx2's).
    pub fn service_prefix(&self) -> String {
        format!("{SERVICE_PREFIX}/{}/", self.0)
    }
}

impl core::fmt::Display for Instance {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

impl core::str::FromStr for Instance {
    type Err = WireError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Instance::new(s)
    }
}

/// What failed when a node set up its side of the contract.
#[derive(Debug, thiserror::Error)]
pub enum WireError {
    /// The instance name is not allowed.
    #[error(
        "instance name `{name}` is not allowed: use 1 to {INSTANCE_MAX_LEN} characters of A-Z a-z 0-9 . _ -"
    )]
    BadInstance {
        /// The name given.
        name: String,
    },
    /// The service exists with messages of another contract version.
    #[error(
        "contract mismatch on `{service}`: this node speaks contract v{ours} ({our_type}), \
         the service was created by a node speaking {theirs} ({their_type}); \
         build every node from the same `wire` crate"
    )]
    ContractMismatch {
        /// The service.
        service: String,
        /// This node's contract version.
        ours: u32,
        /// The other side's contract version, as found in its type name ("v3", or
        /// "an unversioned contract").
        theirs: String,
        /// This node's type name.
        our_type: String,
        /// The type name the service was created with.
        their_type: String,
    },
    /// iceoryx2 refused to create or open a service.
    #[error("cannot open service `{service}`: {reason}")]
    Service {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// iceoryx2 refused to create a port (publisher, subscriber, notifier, listener).
    #[error("cannot create the {port} of `{service}`: {reason}")]
    Port {
        /// The service.
        service: String,
        /// Which port.
        port: &'static str,
        /// iceoryx2's reason.
        reason: String,
    },
    /// Live processes hold the instance (a running loop, or a second plant or servo):
    /// nothing of theirs was touched.
    #[error(
        "instance `{instance}` is in use by {}: stop that run first, or use another instance",
        list_nodes(.holders)
    )]
    InstanceBusy {
        /// The instance.
        instance: String,
        /// Its live nodes.
        holders: Vec<NodeEntry>,
    },
    /// iceoryx2 refused to create the node.
    #[error("cannot create the iceoryx2 node `{node}`: {reason}")]
    Node {
        /// The node name.
        node: String,
        /// iceoryx2's reason.
        reason: String,
    },
}

/// One iceoryx2 node of an instance, as its node list says: `{role}.{instance}` and the
/// process that created it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeEntry {
    /// The role part of the name (`plant`, `servo`, `monitor`, `launch`, …).
    pub role: String,
    /// The node's whole name.
    pub name: String,
    /// The process id of its process.
    pub pid: i32,
}

impl core::fmt::Display for NodeEntry {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{} (pid {})", self.name, self.pid)
    }
}

/// `a (pid 1), b (pid 2)`.
pub fn list_nodes(nodes: &[NodeEntry]) -> String {
    nodes
        .iter()
        .map(|n| n.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The contract version encoded in a type name (`…/v7/…` → 7).
pub fn contract_version_of(type_name: &str) -> Option<u32> {
    type_name
        .split('/')
        .find_map(|part| part.strip_prefix('v').and_then(|n| n.parse().ok()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instance_names_are_checked() {
        assert!(Instance::new("default").is_ok());
        assert!(Instance::new("bench-1.a_b").is_ok());
        for bad in ["", "a/b", "a b", "ü", &"x".repeat(65)] {
            let e = Instance::new(bad).unwrap_err().to_string();
            assert!(e.contains("A-Z a-z 0-9"), "{e}");
        }
    }

    #[test]
    fn service_names_carry_the_instance() {
        let a = Instance::new("a").unwrap();
        let b = Instance::new("b").unwrap();
        assert_eq!(a.service_name(Topic::Sample), "hdd-servo/a/sample");
        assert_eq!(a.service_prefix(), "hdd-servo/a/");
        assert_ne!(a.service_name(Topic::Sample), b.service_name(Topic::Sample));
    }

    #[test]
    fn versions_are_read_from_type_names() {
        assert_eq!(
            contract_version_of("hdd-dual-stage/wire/v12/Command"),
            Some(12)
        );
        assert_eq!(contract_version_of("Command"), None);
    }
}
