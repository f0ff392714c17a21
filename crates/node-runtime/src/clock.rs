//! The one clock of the machine: `CLOCK_MONOTONIC`, in nanoseconds.
//!
//! Every process reads the same monotonic clock, so a stamp taken by the plant and one
//! taken by the servo can be subtracted. Reading it goes through the vDSO: no system
//! call.

/// Now, in monotonic nanoseconds.
#[inline]
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: ts is a valid timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until the monotonic clock reads `deadline_ns` (absolute, so a late wake-up
/// does not push later deadlines); returns whether it slept.
///
/// When the deadline is not ahead it returns at once **without** calling
/// `clock_nanosleep`: on the VMs this project runs on, `clock_nanosleep` with a target
/// already past still costs about 25 µs (a whole 40 kHz period, up to 334 µs seen), so
/// the check lives here, in the one sleep every loop uses, and no caller can forget it.
/// The sleep is as precise as the timer slack allows ([`crate::rt`] sets it to 1 ns).
#[inline]
pub fn sleep_until_ns(deadline_ns: u64) -> bool {
    if monotonic_ns() >= deadline_ns {
        return false;
    }
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: ts is valid; a null remainder is allowed with TIMER_ABSTIME.
        let r = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                core::ptr::null_mut(),
            )
        };
        if r != libc::EINTR {
            return true;
        }
    }
}

/// Spins until the monotonic clock reads `deadline_ns`; returns the time read then.
#[inline]
pub fn spin_until_ns(deadline_ns: u64) -> u64 {
    loop {
        let now = monotonic_ns();
        if now >= deadline_ns {
            return now;
        }
        core::hint::spin_loop();
    }
}

/// A random non-zero 64-bit id (a plant's run id, a bridge's session id): std's
/// per-process random hasher keys (drawn from the OS once), mixed with the monotonic
/// clock so two ids drawn in one process differ too. Not for cryptography.
pub fn random_id() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(monotonic_ns());
    h.finish().max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_moves_forward_and_sleeps_do_not_return_early() {
        let a = monotonic_ns();
        assert!(sleep_until_ns(a + 2_000_000));
        let b = monotonic_ns();
        assert!(b >= a + 2_000_000, "woke {} ns early", a + 2_000_000 - b);
        let c = spin_until_ns(b + 50_000);
        assert!(c >= b + 50_000);
    }

    #[test]
    fn a_deadline_already_past_is_not_slept_on() {
        let now = monotonic_ns();
        assert!(!sleep_until_ns(now.saturating_sub(1_000)));
        assert!(!sleep_until_ns(0));
    }
}
