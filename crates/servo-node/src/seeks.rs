//! The pending-seek queue: seek requests waiting for the sample they take effect at.
//!
//! Fixed capacity, allocated (and its memory touched) before the loop; a push or a pop
//! never allocates. Requests leave in order of `at_seq`, and in order of arrival among
//! equal `at_seq`.

/// Why a seek request was not queued.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SeekRefused {
    /// The target is NaN or infinite.
    NotFinite,
    /// The queue holds its capacity already.
    Full,
}

#[derive(Debug, Clone, Copy, Default)]
struct Pending {
    at_seq: u64,
    yr_um: f64,
}

/// Pending seeks, stored so that the next one due is the last element: `at_seq` is
/// non-increasing from the front, and among equal `at_seq` the latest arrival is nearest
/// the front.
#[derive(Debug)]
pub struct SeekQueue {
    entries: Vec<Pending>,
}

impl SeekQueue {
    /// A queue for `capacity` requests, its memory touched now.
    pub fn with_capacity(capacity: usize) -> Self {
        let mut entries = Vec::with_capacity(capacity);
        entries.resize(capacity, Pending::default());
        entries.clear();
        Self { entries }
    }

    /// Queues a seek to `yr_um` that takes effect at the first sample with seq ≥
    /// `at_seq`, or says why not (nothing changes then).
    pub fn push(&mut self, at_seq: u64, yr_um: f64) -> Result<(), SeekRefused> {
        if !yr_um.is_finite() {
            return Err(SeekRefused::NotFinite);
        }
        if self.entries.len() == self.entries.capacity() {
            return Err(SeekRefused::Full);
        }
        // In front of every entry with at_seq <= ours: those due earlier, and those due
        // at the same sample that arrived first, lie nearer the end and leave before it.
        let at = self.entries.partition_point(|e| e.at_seq > at_seq);
        self.entries.insert(at, Pending { at_seq, yr_um });
        Ok(())
    }

    /// The next seek due at sample `seq` (its `at_seq` ≤ `seq`), removed from the queue.
    #[inline]
    pub fn pop_due(&mut self, seq: u64) -> Option<f64> {
        match self.entries.last() {
            Some(e) if e.at_seq <= seq => self.entries.pop().map(|e| e.yr_um),
            _ => None,
        }
    }

    /// Requests waiting.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no request waits.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeks_leave_by_at_seq_then_by_arrival() {
        let mut q = SeekQueue::with_capacity(8);
        q.push(10, 1.0).unwrap();
        q.push(5, 2.0).unwrap();
        q.push(10, 3.0).unwrap();
        q.push(0, 4.0).unwrap();
        q.push(5, 5.0).unwrap();
        assert_eq!(q.pop_due(0), Some(4.0));
        assert_eq!(q.pop_due(0), None);
        assert_eq!(q.pop_due(7), Some(2.0));
        assert_eq!(q.pop_due(7), Some(5.0));
        assert_eq!(q.pop_due(7), None);
        assert_eq!(q.len(), 2);
        assert_eq!(q.pop_due(100), Some(1.0));
        assert_eq!(q.pop_due(100), Some(3.0));
        assert!(q.is_empty());
    }

    #[test]
    fn a_full_queue_and_a_non_finite_target_are_refused_without_effect() {
        let mut q = SeekQueue::with_capacity(2);
        assert_eq!(q.push(0, f64::NAN), Err(SeekRefused::NotFinite));
        assert_eq!(q.push(0, f64::NEG_INFINITY), Err(SeekRefused::NotFinite));
        assert!(q.is_empty());
        q.push(3, 1.0).unwrap();
        q.push(3, 2.0).unwrap();
        assert_eq!(q.push(0, 9.0), Err(SeekRefused::Full));
        assert_eq!(q.len(), 2);
        assert_eq!(q.pop_due(3), Some(1.0));
        // Room again.
        q.push(0, 9.0).unwrap();
        assert_eq!(q.pop_due(3), Some(9.0));
        assert_eq!(q.pop_due(3), Some(2.0));
    }

    #[test]
    fn pushing_and_popping_never_grows_the_storage() {
        let mut q = SeekQueue::with_capacity(256);
        let cap = q.entries.capacity();
        let ptr = q.entries.as_ptr();
        for i in 0..256u64 {
            q.push(i % 7, i as f64).unwrap();
        }
        assert_eq!(q.push(1, 0.0), Err(SeekRefused::Full));
        while q.pop_due(u64::MAX).is_some() {}
        assert_eq!(q.entries.capacity(), cap);
        assert_eq!(q.entries.as_ptr(), ptr);
    }
}
