//! Tick arithmetic: ticks are u32 and wrap (after 2^32 · 25 µs ≈ 29.8 h at 40 kHz), so
//! they are compared by their wrapping difference, as TCP compares sequence numbers.

/// `a − b` in ticks, wrapping: positive when `a` is after `b`, correct while the two are
/// less than 2^31 ticks apart (≈ 14.9 h at 40 kHz). Exactly 2^31 apart gives `i32::MIN`:
/// `a` counts as before `b`.
pub const fn tick_delta(a: u32, b: u32) -> i32 {
    a.wrapping_sub(b) as i32
}

/// Whether tick `a` is strictly after tick `b` ([`tick_delta`]`(a, b) > 0`).
pub const fn tick_after(a: u32, b: u32) -> bool {
    tick_delta(a, b) > 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deltas_across_the_wrap_are_small_and_signed() {
        assert_eq!(tick_delta(0, u32::MAX), 1);
        assert_eq!(tick_delta(u32::MAX, 0), -1);
        assert_eq!(tick_delta(5, u32::MAX - 2), 8);
        assert_eq!(tick_delta(u32::MAX - 2, 5), -8);
        assert_eq!(tick_delta(1000, 990), 10);
        assert_eq!(tick_delta(7, 7), 0);
    }

    #[test]
    fn after_holds_across_the_wrap_and_not_for_equal_ticks() {
        assert!(tick_after(0, u32::MAX));
        assert!(!tick_after(u32::MAX, 0));
        assert!(tick_after(3, u32::MAX - 3));
        assert!(!tick_after(42, 42));
        assert!(tick_after(1, 0));
    }

    #[test]
    fn half_the_range_is_the_edge() {
        // 2^31 − 1 ahead is after; 2^31 apart is "before" from both sides' view of `a`.
        assert_eq!(tick_delta(0x7FFF_FFFF, 0), i32::MAX);
        assert!(tick_after(0x7FFF_FFFF, 0));
        assert_eq!(tick_delta(0x8000_0000, 0), i32::MIN);
        assert!(!tick_after(0x8000_0000, 0));
        assert_eq!(tick_delta(0x8000_0005, 5), i32::MIN);
    }
}
