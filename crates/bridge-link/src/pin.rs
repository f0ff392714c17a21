//! Session and peer pinning: once armed with a peer address and a session id, every
//! received datagram is classified (accepted, foreign peer, foreign session,
//! undecodable) and counted, as PROTOCOL.md's "Sessions" asks of both sides.
//!
//! The peer is checked first: a datagram from another address is foreign whatever it
//! holds, and is not even decoded. From the pinned peer, a frame that names a session
//! ([`session_of`]: `Hello`, `HelloAck`, `Reject`, `Arm`, `Disarm`, `Reset`) must name the
//! pinned one; `Sample`, `Command`, `Fault` and `Stats` carry no session, so for them the
//! address is the pin. Unarmed, every decodable datagram is accepted.

use std::net::SocketAddr;

use dsa_protocol::{decode, DecodeError, Frame, Message, MAX_FRAME_LEN};

use crate::endpoint::decode_received;

/// What a [`PinFilter`] is armed with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Pin {
    /// The only address datagrams are accepted from.
    pub peer: SocketAddr,
    /// The only session a frame that names one may name.
    pub session_id: u64,
}

/// The class of one received datagram.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// From the pinned peer (or unarmed), decodable, and of the pinned session if it
    /// names one.
    Accepted(Frame),
    /// From another address than the pinned peer (not decoded).
    ForeignPeer {
        /// The sender's address.
        from: SocketAddr,
    },
    /// From the pinned peer, but naming another session.
    ForeignSession {
        /// The session id the frame carried.
        found: u64,
        /// The pinned session id.
        expected: u64,
    },
    /// Refused by [`dsa_protocol::decode`].
    Undecodable(DecodeError),
}

/// How many datagrams fell into each class since the filter was made (arming and
/// disarming keep them; [`PinFilter::reset_counts`] clears them).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PinCounts {
    /// [`Verdict::Accepted`].
    pub accepted: u64,
    /// [`Verdict::ForeignPeer`].
    pub foreign_peer: u64,
    /// [`Verdict::ForeignSession`].
    pub foreign_session: u64,
    /// [`Verdict::Undecodable`].
    pub undecodable: u64,
}

impl PinCounts {
    /// Every datagram classified.
    pub fn total(&self) -> u64 {
        self.accepted + self.foreign_peer + self.foreign_session + self.undecodable
    }

    /// Every datagram refused (what `Stats.bad` and `Sample.error_count` count).
    pub fn refused(&self) -> u64 {
        self.foreign_peer + self.foreign_session + self.undecodable
    }
}

/// The session id a message names, or `None` for kinds that carry none. A `Reject`'s 0
/// ("the refused frame carried none") counts as none.
pub fn session_of(message: &Message) -> Option<u64> {
    match message {
        Message::Hello(m) => Some(m.session_id),
        Message::HelloAck(m) => Some(m.session_id),
        Message::Reject(m) => (m.session_id != 0).then_some(m.session_id),
        Message::Arm(m) => Some(m.session_id),
        Message::Disarm(m) => Some(m.session_id),
        Message::Reset(m) => Some(m.session_id),
        Message::Sample(_) | Message::Command(_) | Message::Fault(_) | Message::Stats(_) => None,
    }
}

/// Classifies and counts received datagrams against an optional [`Pin`]. No allocation.
#[derive(Debug, Clone, Default)]
pub struct PinFilter {
    pin: Option<Pin>,
    counts: PinCounts,
}

impl PinFilter {
    /// An unarmed filter: every decodable datagram is accepted.
    pub fn new() -> PinFilter {
        PinFilter::default()
    }

    /// Pins `peer` and `session_id` (replacing any earlier pin).
    pub fn arm(&mut self, peer: SocketAddr, session_id: u64) {
        self.pin = Some(Pin { peer, session_id });
    }

    /// Removes the pin.
    pub fn disarm(&mut self) {
        self.pin = None;
    }

    /// The pin, if armed.
    pub fn pin(&self) -> Option<Pin> {
        self.pin
    }

    /// The counts so far.
    pub fn counts(&self) -> PinCounts {
        self.counts
    }

    /// Sets every count to 0.
    pub fn reset_counts(&mut self) {
        self.counts = PinCounts::default();
    }

    /// Classifies what [`crate::Endpoint::recv`] returned (`len` as it reported it, which
    /// may exceed the buffer: [`decode_received`]).
    pub fn classify_received(
        &mut self,
        buf: &[u8; MAX_FRAME_LEN],
        len: usize,
        from: SocketAddr,
    ) -> Verdict {
        self.classify_with(from, || decode_received(buf, len))
    }

    /// Classifies one whole datagram.
    pub fn classify(&mut self, datagram: &[u8], from: SocketAddr) -> Verdict {
        self.classify_with(from, || decode(datagram))
    }

    fn classify_with(
        &mut self,
        from: SocketAddr,
        decode: impl FnOnce() -> Result<Frame, DecodeError>,
    ) -> Verdict {
        let verdict = self.judge(from, decode);
        let c = &mut self.counts;
        match verdict {
            Verdict::Accepted(_) => c.accepted += 1,
            Verdict::ForeignPeer { .. } => c.foreign_peer += 1,
            Verdict::ForeignSession { .. } => c.foreign_session += 1,
            Verdict::Undecodable(_) => c.undecodable += 1,
        }
        verdict
    }

    fn judge(
        &self,
        from: SocketAddr,
        decode: impl FnOnce() -> Result<Frame, DecodeError>,
    ) -> Verdict {
        if let Some(pin) = self.pin {
            if from != pin.peer {
                return Verdict::ForeignPeer { from };
            }
        }
        let frame = match decode() {
            Ok(frame) => frame,
            Err(e) => return Verdict::Undecodable(e),
        };
        if let (Some(pin), Some(found)) = (self.pin, session_of(&frame.message)) {
            if found != pin.session_id {
                return Verdict::ForeignSession {
                    found,
                    expected: pin.session_id,
                };
            }
        }
        Verdict::Accepted(frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dsa_protocol::{encode, Arm, Fault, Hello, Reject, Sample, SoftwareVersion};

    fn bytes(message: Message) -> Vec<u8> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        encode(&Frame::new(message), &mut buf).unwrap().to_vec()
    }

    fn sample(tick: u32) -> Message {
        Message::Sample(Sample {
            tick,
            latch_time_ns: 0,
            y_meas_um: 0.0,
            status: 0,
            last_tick_applied: 0,
            miss_count: 0,
            error_count: 0,
        })
    }

    fn hello(session_id: u64) -> Message {
        Message::Hello(Hello {
            session_id,
            ts_ns: 25_000,
            td_ns: 10_000,
            delay_periods: 3,
            software: SoftwareVersion::default(),
        })
    }

    const PEER: &str = "127.0.0.1:4000";
    const OTHER: &str = "127.0.0.1:4001";

    #[test]
    fn unarmed_accepts_anything_decodable_from_anyone() {
        let mut f = PinFilter::new();
        let other: SocketAddr = OTHER.parse().unwrap();
        assert!(matches!(
            f.classify(&bytes(hello(1)), other),
            Verdict::Accepted(_)
        ));
        assert!(matches!(
            f.classify(&bytes(sample(3)), PEER.parse().unwrap()),
            Verdict::Accepted(_)
        ));
        assert!(matches!(
            f.classify(b"garbage!garbage!", other),
            Verdict::Undecodable(DecodeError::BadMagic { .. })
        ));
        assert_eq!(
            f.counts(),
            PinCounts {
                accepted: 2,
                undecodable: 1,
                ..PinCounts::default()
            }
        );
    }

    #[test]
    fn armed_it_checks_the_peer_first_then_the_session_of_frames_that_name_one() {
        let mut f = PinFilter::new();
        let peer: SocketAddr = PEER.parse().unwrap();
        let other: SocketAddr = OTHER.parse().unwrap();
        f.arm(peer, 7);
        assert_eq!(
            f.pin(),
            Some(Pin {
                peer,
                session_id: 7
            })
        );
        // Another address: foreign, even when the bytes are garbage.
        assert_eq!(
            f.classify(&bytes(sample(1)), other),
            Verdict::ForeignPeer { from: other }
        );
        assert_eq!(
            f.classify(b"xx", other),
            Verdict::ForeignPeer { from: other }
        );
        // The peer, another session: foreign session, for every kind that names one.
        for m in [hello(8), Message::Arm(Arm { session_id: 8 })] {
            assert_eq!(
                f.classify(&bytes(m), peer),
                Verdict::ForeignSession {
                    found: 8,
                    expected: 7
                }
            );
        }
        // The peer, the session, or kinds without one: accepted.
        assert!(matches!(
            f.classify(&bytes(hello(7)), peer),
            Verdict::Accepted(_)
        ));
        assert!(matches!(
            f.classify(&bytes(sample(2)), peer),
            Verdict::Accepted(_)
        ));
        let fault = Message::Fault(Fault { code: 1, tick: 2 });
        assert!(matches!(
            f.classify(&bytes(fault), peer),
            Verdict::Accepted(_)
        ));
        // A Reject naming no session (0) is pinned by the address alone.
        let reject = Message::Reject(Reject {
            session_id: 0,
            reason_code: 1,
            sender: dsa_protocol::ProtocolId::OURS,
            received: dsa_protocol::ProtocolId::OURS,
        });
        assert!(matches!(
            f.classify(&bytes(reject), peer),
            Verdict::Accepted(_)
        ));
        // The peer, undecodable.
        assert!(matches!(
            f.classify(&bytes(sample(3))[..20], peer),
            Verdict::Undecodable(DecodeError::BodyLength { .. })
        ));
        assert_eq!(
            f.counts(),
            PinCounts {
                accepted: 4,
                foreign_peer: 2,
                foreign_session: 2,
                undecodable: 1
            }
        );
        assert_eq!(f.counts().total(), 9);
        assert_eq!(f.counts().refused(), 5);
        f.disarm();
        assert!(matches!(
            f.classify(&bytes(hello(8)), other),
            Verdict::Accepted(_)
        ));
    }

    #[test]
    fn the_kinds_that_name_a_session_are_exactly_the_session_frames() {
        assert_eq!(session_of(&hello(5)), Some(5));
        assert_eq!(session_of(&Message::Arm(Arm { session_id: 6 })), Some(6));
        assert_eq!(session_of(&sample(1)), None);
        assert_eq!(
            session_of(&Message::Fault(Fault { code: 1, tick: 1 })),
            None
        );
    }
}
