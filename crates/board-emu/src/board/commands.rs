//! A host's `Command` on an armed board: mapped from its board tick to the task's seq,
//! refused when it is for a tick not sampled yet or while the outputs are forced,
//! offered to the task (which keeps it for the tick it acts at, or counts it late or
//! unexpected), and, when it answers a latched tick, the NTP-style round trip and clock
//! offset.

use super::*;

impl Board {
    pub(super) fn on_command(&mut self, c: &Command, now_ns: u64, out: &mut Outbox) {
        if c.flags & FLAG_SAFE_STATE_REQUEST != 0 {
            self.counts.host_requests += 1;
            self.force_safe(FAULT_HOST_REQUEST, out);
            return;
        }
        let in_tick = self.in_tick();
        let Some(task) = self.task.as_mut() else {
            return;
        };
        let k = task.tick();
        let seq = k as i64
            + i64::from(tick_delta(
                c.for_tick,
                self.fixed.first_tick.wrapping_add(k as u32),
            ));
        if seq < 0 {
            self.counts.stale += 1;
            return;
        }
        let seq = seq as u64;
        if !in_tick && seq >= k {
            // Between two ticks k is the tick to come: not sampled yet.
            task.count_unexpected();
            return;
        }
        // Only a command for a tick already sampled proves anything about the older ones
        // (one for a tick to come is the task's `unexpected`).
        if seq <= k {
            match self.answers.newest_seen {
                Some(n) if seq < n => self.counts.out_of_order += 1,
                _ => self.answers.newest_seen = Some(seq),
            }
        }
        let outputs = self.latches.outputs();
        if outputs == Outputs::Forced {
            self.counts.withheld += 1;
            return;
        }
        let command = wire::Command {
            seq,
            u_vcm_v: c.u_vcm_v,
            u_pzt_v: c.u_pzt_v,
            received_ns: c.host_rx_ns,
            sent_ns: c.host_tx_ns,
            skipped_total: 0,
            flags: if outputs == Outputs::Releasing {
                CMD_RESET
            } else {
                0
            },
            reserved: 0,
        };
        if !task.offer(&command, now_ns) {
            return;
        }
        // NTP-style: t1 the latch of the sample it answers, t2/t3 the host's, t4 now.
        let answers = k as i64
            + i64::from(tick_delta(
                c.answers_tick,
                self.fixed.first_tick.wrapping_add(k as u32),
            ));
        self.round_trip
            .answered(answers, c.host_rx_ns, c.host_tx_ns, now_ns);
    }
}
