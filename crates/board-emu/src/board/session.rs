//! The board's sessions: `Hello` and its refusals, `Arm`, `Disarm` and `Reset`, and the
//! latches a `Reset` clears (an `impl` of [`Board`] beside the ticks').

use std::net::SocketAddr;

use super::*;

impl Board {
    pub(super) fn on_hello(&mut self, h: Hello, from: SocketAddr, minor: u8, out: &mut Outbox) {
        let Fixed { ts_ns, td_ns, .. } = self.fixed;
        let refusal = if h.ts_ns != ts_ns {
            Some((RejectReason::TsUnsupported, h.ts_ns.into(), ts_ns.into()))
        } else if h.td_ns != td_ns {
            Some((RejectReason::TdUnsupported, h.td_ns.into(), td_ns.into()))
        } else if u32::from(h.delay_periods) > MAX_DELAY_PERIODS {
            Some((
                RejectReason::DelayUnsupported,
                h.delay_periods.into(),
                MAX_DELAY_PERIODS.into(),
            ))
        } else {
            // The drive's pipeline is fixed once it ticked: a later session keeps its D.
            match &self.task {
                Some(t) if t.delay_periods() != u32::from(h.delay_periods) => Some((
                    RejectReason::DelayUnsupported,
                    h.delay_periods.into(),
                    t.delay_periods().into(),
                )),
                _ => None,
            }
        };
        if let Some((reason, asked, supported)) = refusal {
            self.reject(
                from,
                h.session_id,
                reason,
                received_id(minor),
                (asked, supported),
                out,
            );
            return;
        }
        let session = Session {
            peer: from,
            session_id: h.session_id,
            delay_periods: h.delay_periods.into(),
        };
        if !self.armed() {
            self.link = Link::Acked(session);
        }
        self.counts.hello_acks += 1;
        out.push(
            Message::HelloAck(HelloAck {
                board_id: self.fixed.board_id,
                session_id: h.session_id,
                ts_ns,
                td_ns,
                delay_periods: h.delay_periods,
                software: SOFTWARE,
            }),
            from,
        );
    }

    pub(super) fn unknown_session(
        &mut self,
        from: SocketAddr,
        session_id: u64,
        minor: u8,
        out: &mut Outbox,
    ) {
        let ours = self.session().map_or(0, |s| s.session_id);
        self.reject(
            from,
            session_id,
            RejectReason::UnknownSession,
            received_id(minor),
            (session_id, ours),
            out,
        );
    }

    pub(super) fn reject(
        &mut self,
        from: SocketAddr,
        session_id: u64,
        reason: RejectReason,
        received: ProtocolId,
        (asked, supported): (u64, u64),
        out: &mut Outbox,
    ) {
        self.counts.rejects += 1;
        if self.records.refusals.len() < REFUSAL_LOG_CAPACITY {
            self.records.refusals.push(Refusal {
                from,
                session_id,
                reason_code: reason as u16,
                asked,
                supported,
            });
        } else {
            self.counts.refusals_dropped += 1;
        }
        out.push(
            Message::Reject(Reject {
                session_id,
                reason_code: reason as u16,
                sender: ProtocolId::OURS,
                received,
            }),
            from,
        );
    }

    pub(super) fn arm(&mut self, s: Session) {
        if self.task.is_none() {
            let Some(drive) = self.drive.take() else {
                return;
            };
            // D was checked against MAX_DELAY_PERIODS when the Hello was accepted.
            let Ok(mut task) =
                PlantTask::new(drive, self.fixed.virtual_clock).with_delay_periods(s.delay_periods)
            else {
                return;
            };
            task.set_disturbances_from(self.fixed.disturbances_from_sample);
            self.task = Some(task);
        }
        self.filter.arm(s.peer, s.session_id);
        self.link = Link::Armed(s);
        self.records.first_session.get_or_insert(s.session_id);
        self.counts.arms += 1;
        self.link_watchdog.arm();
        self.stopped = None;
        let c = self.plant_counts();
        let p = self.filter.counts();
        self.base = Base {
            missed: c.missed,
            errors: self.errors_total(),
            accepted: p.accepted,
            refused: p.refused() + self.counts.unexpected_kind,
            late: c.late + self.counts.stale,
            unexpected: c.unexpected,
            dropped: dropped(&c),
            out_of_order: self.counts.out_of_order,
        };
    }

    /// Disarm or Reset: at the end of the tick in progress, or now between ticks.
    pub(super) fn stop(&mut self, why: Stopped) {
        match &mut self.phase {
            Phase::InTick { stop } => *stop = Some(why),
            Phase::Between => self.apply_stop(why),
        }
    }

    pub(super) fn apply_stop(&mut self, why: Stopped) {
        if let Link::Armed(s) = self.link {
            self.link = Link::Acked(s);
        }
        self.filter.disarm();
        if why == Stopped::Reset {
            self.clear_latches();
        }
        self.stopped = Some(why);
    }

    /// `Reset`: the faults clear, and after one the drive leaves its safe state with
    /// the first command applied after the next Arm (a latched retract needs the reset
    /// flag for that); the link watchdog counts again.
    pub(super) fn clear_latches(&mut self) {
        self.latches.reset();
        self.link_watchdog.restart();
    }
}
