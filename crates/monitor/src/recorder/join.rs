//! The join of the plant's truth and the servo's telemetry into trace rows, in seq order,
//! between drains.

use wire::{PlantTruth, ServoTelemetry};

use super::{Recorder, JOIN_CAPACITY, JOIN_WAIT};
use crate::trace::TraceRow;

impl Recorder {
    #[inline]
    pub(super) fn push_pending_truth(&mut self, t: PlantTruth) {
        if self.pending_truth.len() == JOIN_CAPACITY {
            let old = self.pending_truth.pop_front().expect("the queue is full");
            let mut row = TraceRow::empty(old.seq);
            row.set_truth(&old);
            self.push_row(row);
        }
        self.pending_truth.push_back(t);
    }

    #[inline]
    pub(super) fn push_pending_telemetry(&mut self, m: ServoTelemetry) {
        if self.pending_telemetry.len() == JOIN_CAPACITY {
            let old = self
                .pending_telemetry
                .pop_front()
                .expect("the queue is full");
            let mut row = TraceRow::empty(old.seq);
            row.set_telemetry(&old);
            self.push_row(row);
        }
        self.pending_telemetry.push_back(m);
    }

    /// Joins the two queues in seq order. A message waits for its other side while that
    /// side's queue is empty, up to [`JOIN_WAIT`] messages (or not at all with `flush`).
    pub(super) fn join(&mut self, flush: bool) {
        loop {
            let t_seq = self.pending_truth.front().map(|t| t.seq);
            let m_seq = self.pending_telemetry.front().map(|m| m.seq);
            let mut row;
            match (t_seq, m_seq) {
                (Some(a), Some(b)) if a == b => {
                    let t = self.pending_truth.pop_front().expect("front exists");
                    let m = self.pending_telemetry.pop_front().expect("front exists");
                    row = TraceRow::empty(a);
                    row.set_truth(&t);
                    row.set_telemetry(&m);
                }
                // Each side arrives in seq order: the other side of the lower seq is not
                // coming any more.
                (Some(a), Some(b)) if a < b => {
                    let t = self.pending_truth.pop_front().expect("front exists");
                    row = TraceRow::empty(a);
                    row.set_truth(&t);
                }
                (Some(_), Some(b)) => {
                    let m = self.pending_telemetry.pop_front().expect("front exists");
                    row = TraceRow::empty(b);
                    row.set_telemetry(&m);
                }
                (Some(a), None) if flush || self.pending_truth.len() > JOIN_WAIT => {
                    let t = self.pending_truth.pop_front().expect("front exists");
                    row = TraceRow::empty(a);
                    row.set_truth(&t);
                }
                (None, Some(b)) if flush || self.pending_telemetry.len() > JOIN_WAIT => {
                    let m = self.pending_telemetry.pop_front().expect("front exists");
                    row = TraceRow::empty(b);
                    row.set_telemetry(&m);
                }
                _ => break,
            }
            self.push_row(row);
        }
    }

    /// Appends a row, or merges it into the row of the same seq written earlier (the
    /// other side came late), keeping the trace sorted by seq.
    fn push_row(&mut self, row: TraceRow) {
        match self.rows.last() {
            Some(last) if row.seq <= last.seq => {
                self.counts.late_joins += 1;
                match self.rows.binary_search_by_key(&row.seq, |r| r.seq) {
                    Ok(i) => {
                        let r = &mut self.rows[i];
                        if row.has_truth == 1 && r.has_truth == 0 {
                            r.t_s = row.t_s;
                            r.y_meas_um = row.y_meas_um;
                            r.y_um = row.y_um;
                            r.yv_um = row.yv_um;
                            r.yp_um = row.yp_um;
                            r.d_um = row.d_um;
                            r.u_vcm_applied_v = row.u_vcm_applied_v;
                            r.u_pzt_applied_v = row.u_pzt_applied_v;
                            r.miss = row.miss;
                            r.has_truth = 1;
                        }
                        if row.has_telemetry == 1 && r.has_telemetry == 0 {
                            r.yr_um = row.yr_um;
                            r.u_vcm_v = row.u_vcm_v;
                            r.u_pzt_v = row.u_pzt_v;
                            r.gamma = row.gamma;
                            r.mode = row.mode;
                            r.has_telemetry = 1;
                        }
                    }
                    Err(i) => self.rows.insert(i, row),
                }
            }
            _ => self.rows.push(row),
        }
    }
}
