//! The leaky error counter of LinuxCNC's `hm2_eth`: every error adds an increment (2),
//! every clean cycle takes one away (1, never below 0), and once the level reaches the
//! limit (10) the counter latches `tripped` until [`LeakyCounter::reset`].
//!
//! With +2/−1 a lone error is forgiven after two clean cycles, while errors on more
//! than a third of the cycles climb without bound and trip: a link that loses one
//! datagram in a while keeps running, a link that is failing stops.

use serde::{Deserialize, Serialize};

/// The counter's parameters, as written in a configuration file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeakyConfig {
    /// Added per error. Default 2 (hm2_eth). At least 1.
    #[serde(default = "LeakyConfig::default_error_increment")]
    pub error_increment: u32,
    /// Taken away per clean cycle, never below 0. Default 1 (hm2_eth). At least 1.
    #[serde(default = "LeakyConfig::default_clean_decrement")]
    pub clean_decrement: u32,
    /// The level at which the counter trips. Default 10 (hm2_eth). More than
    /// `error_increment`, so that one error alone never trips it.
    #[serde(default = "LeakyConfig::default_limit")]
    pub limit: u32,
}

impl LeakyConfig {
    fn default_error_increment() -> u32 {
        2
    }
    fn default_clean_decrement() -> u32 {
        1
    }
    fn default_limit() -> u32 {
        10
    }

    /// Checks the ranges documented on each field.
    pub fn validate(&self) -> Result<(), LeakyConfigError> {
        if self.error_increment == 0 {
            return Err(LeakyConfigError::ErrorIncrementZero);
        }
        if self.clean_decrement == 0 {
            return Err(LeakyConfigError::CleanDecrementZero);
        }
        if self.limit <= self.error_increment {
            return Err(LeakyConfigError::LimitTooLow {
                limit: self.limit,
                error_increment: self.error_increment,
            });
        }
        Ok(())
    }
}

impl Default for LeakyConfig {
    fn default() -> Self {
        LeakyConfig {
            error_increment: Self::default_error_increment(),
            clean_decrement: Self::default_clean_decrement(),
            limit: Self::default_limit(),
        }
    }
}

/// Why a [`LeakyConfig`] was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LeakyConfigError {
    /// `error_increment` is 0: errors would never count.
    #[error("error_increment = 0: errors would never count; allowed: 1 or more")]
    ErrorIncrementZero,
    /// `clean_decrement` is 0: the counter would never leak.
    #[error("clean_decrement = 0: the counter would never leak; allowed: 1 or more")]
    CleanDecrementZero,
    /// `limit` is not above `error_increment`: one error alone would trip it.
    #[error(
        "limit = {limit}: one error (error_increment = {error_increment}) would trip it; \
         allowed: more than {error_increment}"
    )]
    LimitTooLow {
        /// The limit asked for.
        limit: u32,
        /// The increment it must exceed.
        error_increment: u32,
    },
}

/// The counter (see the [module documentation](self)). No allocation, no clock: the
/// caller says per cycle whether it was clean.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LeakyCounter {
    config: LeakyConfig,
    level: u32,
    tripped: bool,
}

impl LeakyCounter {
    /// A counter at level 0, not tripped.
    pub fn new(config: LeakyConfig) -> Result<LeakyCounter, LeakyConfigError> {
        config.validate()?;
        Ok(LeakyCounter {
            config,
            level: 0,
            tripped: false,
        })
    }

    /// One cycle with an error: the level rises by `error_increment`. Returns `true` on
    /// the error that trips the counter (the level reaches `limit` for the first time
    /// since the last reset), `false` otherwise (also when it was already tripped).
    pub fn error(&mut self) -> bool {
        self.level = self.level.saturating_add(self.config.error_increment);
        if !self.tripped && self.level >= self.config.limit {
            self.tripped = true;
            return true;
        }
        false
    }

    /// One clean cycle: the level falls by `clean_decrement`, not below 0. A tripped
    /// counter stays tripped.
    pub fn clean(&mut self) {
        self.level = self.level.saturating_sub(self.config.clean_decrement);
    }

    /// One cycle: [`LeakyCounter::clean`] if `clean`, else [`LeakyCounter::error`];
    /// returns whether this cycle tripped it.
    pub fn record(&mut self, clean: bool) -> bool {
        if clean {
            self.clean();
            false
        } else {
            self.error()
        }
    }

    /// The level now.
    pub fn level(&self) -> u32 {
        self.level
    }

    /// Whether it has tripped since the last reset.
    pub fn is_tripped(&self) -> bool {
        self.tripped
    }

    /// Level 0, not tripped.
    pub fn reset(&mut self) {
        self.level = 0;
        self.tripped = false;
    }

    /// Its parameters.
    pub fn config(&self) -> LeakyConfig {
        self.config
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hm2() -> LeakyCounter {
        LeakyCounter::new(LeakyConfig::default()).unwrap()
    }

    /// The 1-based cycle at which `pattern` (true = clean), repeated, trips the counter.
    fn trip_cycle(counter: &mut LeakyCounter, pattern: &[bool], cycles: usize) -> Option<usize> {
        (1..=cycles).find(|i| counter.record(pattern[(i - 1) % pattern.len()]))
    }

    #[test]
    fn the_defaults_are_hm2_eths() {
        assert_eq!(
            LeakyConfig::default(),
            LeakyConfig {
                error_increment: 2,
                clean_decrement: 1,
                limit: 10
            }
        );
        let c: LeakyConfig = toml::from_str("").unwrap();
        assert_eq!(c, LeakyConfig::default());
        assert!(toml::from_str::<LeakyConfig>("limt = 3").is_err());
    }

    #[test]
    fn five_errors_in_a_row_trip_at_the_fifth() {
        let mut c = hm2();
        for i in 1..=4 {
            assert!(!c.error(), "error {i}");
            assert_eq!(c.level(), 2 * i);
            assert!(!c.is_tripped());
        }
        assert!(c.error(), "the 5th error reaches 10");
        assert_eq!(c.level(), 10);
        assert!(c.is_tripped());
        // Latched: more errors do not trip it again, clean cycles do not untrip it.
        assert!(!c.error());
        for _ in 0..100 {
            c.clean();
        }
        assert_eq!(c.level(), 0);
        assert!(c.is_tripped());
        c.reset();
        assert!(!c.is_tripped());
        assert_eq!(c.level(), 0);
    }

    #[test]
    fn alternating_error_and_clean_climbs_one_per_pair_and_trips_at_cycle_17() {
        // After pair i (error, clean) the level is i; the error of pair 9 (cycle 17)
        // takes it from 8 to 10.
        let mut c = hm2();
        assert_eq!(trip_cycle(&mut c, &[false, true], 100), Some(17));
        assert_eq!(c.level(), 10);
        // Starting with the clean cycle shifts it by one.
        let mut c = hm2();
        assert_eq!(trip_cycle(&mut c, &[true, false], 100), Some(18));
    }

    #[test]
    fn one_error_in_three_cycles_never_trips_and_two_in_three_do() {
        // +2 −1 −1 returns to 0 every three cycles.
        let mut c = hm2();
        assert_eq!(trip_cycle(&mut c, &[false, true, true], 30_000), None);
        assert_eq!(c.level(), 0);
        // +2 +2 −1: +3 per three cycles; after 2 triples 6, then 8 (cycle 7), 10 at cycle 8.
        let mut c = hm2();
        assert_eq!(trip_cycle(&mut c, &[false, false, true], 100), Some(8));
    }

    #[test]
    fn clean_cycles_never_take_the_level_below_zero() {
        let mut c = hm2();
        c.clean();
        assert_eq!(c.level(), 0);
        c.error();
        c.clean();
        c.clean();
        c.clean();
        assert_eq!(c.level(), 0);
        assert!(!c.error());
        assert_eq!(c.level(), 2);
    }

    #[test]
    fn other_parameters_trip_where_the_arithmetic_says() {
        // +3/−2, limit 7: errors in a row reach 3, 6, 9: the third trips.
        let config = LeakyConfig {
            error_increment: 3,
            clean_decrement: 2,
            limit: 7,
        };
        let mut c = LeakyCounter::new(config).unwrap();
        assert_eq!(trip_cycle(&mut c, &[false], 10), Some(3));
        assert_eq!(c.config(), config);
    }

    #[test]
    fn bad_parameters_are_refused_naming_the_field_and_the_range() {
        let bad = |error_increment, clean_decrement, limit| {
            LeakyCounter::new(LeakyConfig {
                error_increment,
                clean_decrement,
                limit,
            })
            .unwrap_err()
        };
        assert_eq!(bad(0, 1, 10), LeakyConfigError::ErrorIncrementZero);
        assert!(bad(0, 1, 10).to_string().starts_with("error_increment = 0"));
        assert_eq!(bad(2, 0, 10), LeakyConfigError::CleanDecrementZero);
        assert!(bad(2, 0, 10).to_string().starts_with("clean_decrement = 0"));
        let e = bad(2, 1, 2);
        assert_eq!(
            e,
            LeakyConfigError::LimitTooLow {
                limit: 2,
                error_increment: 2
            }
        );
        assert_eq!(
            e.to_string(),
            "limit = 2: one error (error_increment = 2) would trip it; allowed: more than 2"
        );
        assert!(LeakyCounter::new(LeakyConfig {
            error_increment: 2,
            clean_decrement: 1,
            limit: 3
        })
        .is_ok());
    }
}
