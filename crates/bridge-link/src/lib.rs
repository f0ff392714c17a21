//! `bridge-link`: the UDP layer of the DSP bridge, used by both ends: the bridge-node
//! (host side) and the board emulator (board side). It moves [`dsa_protocol`] frames,
//! one per datagram; it knows nothing of the control law or of iceoryx2.
//!
//! - [`endpoint`]: a non-blocking UDP socket, loopback unless the configuration allows
//!   every interface; receives into the caller's `[u8; MAX_FRAME_LEN]`, allocates nothing
//!   per datagram; a `poll`-based wait for callers that may sleep.
//! - [`pin`]: session and peer pinning: each received datagram accepted, from a foreign
//!   peer, of a foreign session, or undecodable, and counted.
//! - [`leaky`]: LinuxCNC hm2_eth's leaky error counter (+2 per error, −1 per clean cycle,
//!   tripped at 10 until reset).
//! - [`linktest`]: the round-trip measurement a bridge runs before it arms, and the delay
//!   D the link needs ([`required_delay_periods`], [`DelayBudget::fits`]).
//! - [`shim`]: a seeded fault proxy for tests and CI (the `dsa-shim` binary): drop,
//!   delay, duplicate, reorder, corrupt, blackout and wrong-version `Hello`, on the
//!   board's clock, with exact counts and a log.
//!
//! A host pins its board and refuses what else arrives:
//!
//! ```
//! use std::time::Duration;
//! use bridge_link::{Endpoint, EndpointConfig, PinFilter, Verdict};
//! use dsa_protocol::{Arm, Frame, Message, MAX_FRAME_LEN};
//!
//! let host = Endpoint::bind(&EndpointConfig::default())?; // 127.0.0.1, any free port
//! let board = Endpoint::bind(&EndpointConfig::default())?;
//! let stranger = Endpoint::bind(&EndpointConfig::default())?;
//! let mut filter = PinFilter::new();
//! filter.arm(board.local_addr(), 0x5EED);
//!
//! let mut out = [0u8; MAX_FRAME_LEN];
//! let arm = Frame::new(Message::Arm(Arm { session_id: 0x5EED }));
//! stranger.send_frame(&arm, &mut out, host.local_addr())?;
//! board.send_frame(&arm, &mut out, host.local_addr())?;
//!
//! let mut buf = [0u8; MAX_FRAME_LEN];
//! let mut accepted = 0;
//! while filter.counts().total() < 2 {
//!     host.wait_readable(Duration::from_secs(5))?; // sleeps in poll(2), no spinning
//!     while let Some((len, from)) = host.recv(&mut buf)? {
//!         if let Verdict::Accepted(frame) = filter.classify_received(&buf, len, from) {
//!             assert_eq!(frame, arm);
//!             accepted += 1;
//!         }
//!     }
//! }
//! assert_eq!(accepted, 1);
//! assert_eq!(filter.counts().foreign_peer, 1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod endpoint;
pub mod leaky;
pub mod linktest;
pub mod pin;
pub mod shim;

pub use endpoint::{
    decode_received, wait_any_readable, wait_readable, Endpoint, EndpointConfig, EndpointError,
};
pub use leaky::{LeakyConfig, LeakyConfigError, LeakyCounter};
pub use linktest::{
    required_delay_periods, run_link_test, DelayBudget, DelayVerdict, LinkTestConfig,
    LinkTestError, LinkTestResult,
};
pub use pin::{session_of, Pin, PinCounts, PinFilter, Verdict};
pub use shim::{Shim, ShimConfig, ShimHandle, ShimReport};
