//! Services: names per instance, quality of service, and the version check.
//!
//! Every setup (a plant, a servo, a monitor) runs under an [`Instance`] name, and each of
//! its services is named `hdd-servo/{instance}/{topic}`, so two setups on one machine
//! never see each other. All parties open their services through this module, so they
//! agree on the quality of service that iceoryx2 checks on open:
//!
//! | topic | publisher | subscribers | overflow |
//! |-------|-----------|-------------|----------|
//! | `sample` ([`PositionSample`](wire::PositionSample)) | plant (1) | servo, monitor | safe (oldest dropped) |
//! | `command` ([`Command`](wire::Command)) | servo (1) | plant, monitor | safe |
//! | `telemetry` ([`ServoTelemetry`](wire::ServoTelemetry)) | servo (1) | monitor | safe |
//! | `truth` ([`PlantTruth`](wire::PlantTruth)) | plant (1) | monitor | safe |
//! | `reference` ([`SeekRequest`](wire::SeekRequest)) | launcher, CLI, tests (up to 8) | servo, monitor | safe |
//! | `view` ([`ViewFrame`](wire::ViewFrame)) | monitor, a link tunnel's relay (up to 2) | readers here or across a tunnel | safe |
//!
//! Safe overflow everywhere: a slow reader loses its oldest messages (and sees a gap in
//! `seq`) but never stalls a writer; the loop never waits for the monitor. The `sample`
//! and `command` topics also have an event service of the same name, which a node
//! that does not busy-poll waits on.
//!
//! A node built from a different contract version opens a service whose type name differs
//! (`…/v3/…` against `…/v4/…`); iceoryx2 refuses it as incompatible, and
//! [`open_pubsub`] turns that into [`WireError::ContractMismatch`], which names both
//! versions.

use core::time::Duration;

use iceoryx2::node::Node;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};

use wire::names::{
    EVENT_MAX_LISTENERS, EVENT_MAX_NOTIFIERS, HISTORY_SIZE, MAX_NODES, MAX_SUBSCRIBERS,
    SAFE_OVERFLOW, SUBSCRIBER_MAX_BORROWED_SAMPLES,
};
use wire::{Instance, Message, Topic, WireError, CONTRACT_VERSION};

/// The iceoryx2 service flavour of every node: inter-process, shared memory.
pub type Ipc = ipc::Service;
/// A publish-subscribe service of message `T`.
pub type PubSub<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>;
/// An event service (wake-ups for nodes that do not busy-poll).
pub type Event = iceoryx2::service::port_factory::event::PortFactory<Ipc>;

pub use wire::names::{
    contract_version_of, INSTANCE_MAX_LEN, LOOP_BUFFER, RECORDER_BUFFER, REFERENCE_BUFFER,
};

/// Creates the iceoryx2 node of a process: `{role}.{instance}`. iceoryx2's own signal
/// handling is off: each binary handles SIGINT/SIGTERM itself (ctrlc) and stops its
/// loop at a sample boundary. Dead nodes left by crashed processes are cleaned here.
/// The role has no `.`, so that [`crate::guard`] reads the instance back from the name.
pub fn create_node(role: &str, instance: &Instance) -> Result<Node<Ipc>, WireError> {
    let name = wire::names::node_name(role, instance);
    let err = |reason: String| WireError::Node {
        node: name.clone(),
        reason,
    };
    if role.is_empty() || role.contains('.') {
        return Err(err("a node's role is not empty and has no `.`".into()));
    }
    quiet_iceoryx2_log();
    let node_name: NodeName = name
        .as_str()
        .try_into()
        .map_err(|e| err(format!("{e:?}")))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| err(format!("{e:?}")))?;
    let _ = node.try_cleanup_dead_nodes();
    Ok(node)
}

/// iceoryx2 warns on stderr that it found no config file and uses its defaults, which is
/// what every process of ours wants; errors still print. `IOX2_LOG_LEVEL` overrides.
/// Called before anything reads iceoryx2's global config.
pub fn quiet_iceoryx2_log() {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
}

fn service_name(name: &str) -> Result<ServiceName, WireError> {
    name.try_into().map_err(|e| WireError::Service {
        service: name.to_string(),
        reason: format!("{e:?}"),
    })
}

/// Opens (or creates) the publish-subscribe service of message `T` for `instance`, with
/// the contract's quality of service. A service of another contract version is refused
/// with [`WireError::ContractMismatch`].
pub fn open_pubsub<T: Message>(
    node: &Node<Ipc>,
    instance: &Instance,
) -> Result<PubSub<T>, WireError> {
    let name = instance.service_name(T::TOPIC);
    let sname = service_name(&name)?;
    let topic = T::TOPIC;
    // Two processes opening at once can race; iceoryx2 reports that as transient.
    let mut tries = 0;
    loop {
        let r = node
            .service_builder(&sname)
            .publish_subscribe::<T>()
            .enable_safe_overflow(SAFE_OVERFLOW)
            .history_size(HISTORY_SIZE)
            .subscriber_max_buffer_size(topic.max_buffer())
            .subscriber_max_borrowed_samples(SUBSCRIBER_MAX_BORROWED_SAMPLES)
            .max_publishers(topic.max_publishers())
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .open_or_create();
        match r {
            Ok(s) => return Ok(s),
            Err(PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                PublishSubscribeOpenError::IncompatibleTypes,
            )) => return Err(mismatch::<T>(&name, &sname, node)),
            Err(
                e @ (PublishSubscribeOpenOrCreateError::SystemInFlux
                | PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                    PublishSubscribeOpenError::DoesNotExist
                    | PublishSubscribeOpenError::InternalFailure,
                )
                | PublishSubscribeOpenOrCreateError::PublishSubscribeCreateError(
                    PublishSubscribeCreateError::AlreadyExists
                    | PublishSubscribeCreateError::IsBeingCreatedByAnotherInstance,
                )),
            ) if tries < 100 => {
                tries += 1;
                let _ = e;
                std::thread::sleep(Duration::from_millis(10));
            }
            Err(e) => {
                return Err(WireError::Service {
                    service: name,
                    reason: format!("{e:?}"),
                })
            }
        }
    }
}

/// The payload type name the publish-subscribe service `sname` was created with, from
/// iceoryx2's service details (nothing is opened or created); `None` while it does not
/// exist or its details do not read.
fn created_type_name(sname: &ServiceName, config: &iceoryx2::config::Config) -> Option<String> {
    Ipc::details(sname, config, MessagingPattern::PublishSubscribe)
        .ok()
        .flatten()
        .map(|d| {
            d.static_details
                .publish_subscribe()
                .message_type_details()
                .payload
                .type_name()
                .to_string()
        })
}

fn mismatch_with<T: Message>(name: &str, their_type: String) -> WireError {
    let our_type = T::TYPE_NAME.to_string();
    let theirs = match contract_version_of(&their_type) {
        Some(v) => format!("v{v}"),
        None => "an unversioned contract".to_string(),
    };
    WireError::ContractMismatch {
        service: name.to_string(),
        ours: contract_version_of(&our_type).unwrap_or(CONTRACT_VERSION),
        theirs,
        our_type,
        their_type,
    }
}

fn mismatch<T: Message>(name: &str, sname: &ServiceName, node: &Node<Ipc>) -> WireError {
    let their_type =
        created_type_name(sname, node.config()).unwrap_or_else(|| "an unreadable type".to_string());
    mismatch_with::<T>(name, their_type)
}

/// Whether the publish-subscribe service of `T` exists on `instance`, looked up in
/// iceoryx2's service details without opening it (nothing is created, so a peer that
/// comes later still creates it): `Ok(false)` while it does not exist, `Ok(true)` when it
/// does with `T`'s type name, and [`WireError::ContractMismatch`], naming both versions,
/// when it was created with another (a launcher's check of a servo it started, before
/// anything else of the loop opens the service).
pub fn service_speaks<T: Message>(instance: &Instance) -> Result<bool, WireError> {
    quiet_iceoryx2_log();
    let name = instance.service_name(T::TOPIC);
    let sname = service_name(&name)?;
    match created_type_name(&sname, iceoryx2::config::Config::global_config()) {
        None => Ok(false),
        Some(t) if t == T::TYPE_NAME => Ok(true),
        Some(t) => Err(mismatch_with::<T>(&name, t)),
    }
}

/// Opens (or creates) the event service that goes with `topic` (same name): the
/// publisher notifies after each send, a node that does not busy-poll waits on it.
pub fn open_event(node: &Node<Ipc>, instance: &Instance, topic: Topic) -> Result<Event, WireError> {
    let name = instance.service_name(topic);
    let sname = service_name(&name)?;
    let mut tries = 0;
    loop {
        let r = node
            .service_builder(&sname)
            .event()
            .max_notifiers(EVENT_MAX_NOTIFIERS)
            .max_listeners(EVENT_MAX_LISTENERS)
            .max_nodes(MAX_NODES)
            .open_or_create();
        match r {
            Ok(s) => return Ok(s),
            Err(
                EventOpenOrCreateError::SystemInFlux
                | EventOpenOrCreateError::EventOpenError(
                    EventOpenError::DoesNotExist | EventOpenError::InternalFailure,
                ),
            ) if tries < 100 => {
                tries += 1;
                std::thread::sleep(Duration::from_millis(10));
            }
            Err(e) => {
                return Err(WireError::Service {
                    service: format!("{name} (event)"),
                    reason: format!("{e:?}"),
                })
            }
        }
    }
}

/// A port-creation failure as a [`WireError`].
pub fn port_error(
    instance: &Instance,
    topic: Topic,
    port: &'static str,
    e: impl core::fmt::Debug,
) -> WireError {
    WireError::Port {
        service: instance.service_name(topic),
        port,
        reason: format!("{e:?}"),
    }
}

/// Whether any iceoryx2 service of `instance` still exists (a test checks that a run
/// left nothing behind).
pub fn instance_services_exist(instance: &Instance) -> bool {
    let prefix = instance.service_prefix();
    let mut found = false;
    let _ = Ipc::list(iceoryx2::config::Config::global_config(), |s| {
        if s.static_details.name().as_str().starts_with(&prefix) {
            found = true;
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    });
    found
}
