//! The decimated view's ports: the monitor's [`ViewPublisher`] on the `view` topic, and
//! a reader's [`Tap`] of it ([`open_view_reader`]), here or on another machine at the far
//! end of iceoryx2's link tunnel.
//!
//! The `view` service has the contract's quality of service (safe overflow, no history)
//! with [`VIEW_BUFFER`] frames of subscriber buffer and two publishers: the monitor, and
//! the relay publisher that a link tunnel opens on every service it bridges. A reader
//! that falls behind loses its oldest frames and sees the gap in
//! [`ViewFrame::frame_seq`]; the monitor never waits for it.
//!
//! A tunnel creates the service on the far machine with that machine's iceoryx2 defaults,
//! whose subscriber buffer is 2 frames: a far reader asking for more is refused unless
//! that machine's config raises `defaults.publish-subscribe.subscriber-max-buffer-size`
//! (the repository's `launch/desk/iceoryx2.toml`), or unless the reader opens the service
//! before the tunnel does.

use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::service::port_factory::PortFactory as _;
use wire::{Instance, Topic, ViewFrame, WireError};

use crate::error::TransportError;
use crate::recorder::Tap;
use crate::services::{open_pubsub, port_error, Ipc, PubSub};

pub use wire::names::VIEW_BUFFER;

/// The monitor's publisher of [`ViewFrame`]s on one instance.
pub struct ViewPublisher {
    instance: Instance,
    // Field order is drop order: the port before its service.
    publisher: Publisher<Ipc, ViewFrame, ()>,
    svc: PubSub<ViewFrame>,
}

impl ViewPublisher {
    /// Opens (or creates) the `view` service of `instance` and its publisher.
    pub fn open(node: &Node<Ipc>, instance: &Instance) -> Result<Self, WireError> {
        let svc = open_pubsub::<ViewFrame>(node, instance)?;
        let publisher = svc
            .publisher_builder()
            .create()
            .map_err(|e| port_error(instance, Topic::View, "publisher", e))?;
        Ok(Self {
            instance: instance.clone(),
            publisher,
            svc,
        })
    }

    /// Publishes `frame` to every reader connected now (a copy into shared memory; safe
    /// overflow: it never waits for a reader).
    pub fn publish(&self, frame: &ViewFrame) -> Result<(), TransportError> {
        self.publisher
            .send_copy(*frame)
            .map(|_| ())
            .map_err(|e| TransportError::new("send", &self.instance, Topic::View, e))
    }

    /// Subscribers of the service now (readers, a tunnel's relay).
    pub fn subscribers(&self) -> usize {
        self.svc.dynamic_config().number_of_subscribers()
    }
}

/// A reader of the `view` topic of `instance`, [`VIEW_BUFFER`] frames deep.
pub fn open_view_reader(
    node: &Node<Ipc>,
    instance: &Instance,
) -> Result<Tap<ViewFrame>, WireError> {
    Tap::open(node, instance, VIEW_BUFFER)
}
