//! How a loop is paced and how a node waits: the two choices every node shell and the
//! launcher's scenarios share.

use serde::{Deserialize, Serialize};

/// How ticks are paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum ClockMode {
    /// On the wall clock at 1/Ts; a command not there by t_k + Td is a deadline miss.
    #[default]
    Realtime,
    /// Every command awaited; simulated time only, no miss possible.
    Lockstep,
}

impl ClockMode {
    /// `realtime` or `lockstep`, as files and command lines spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            ClockMode::Realtime => "realtime",
            ClockMode::Lockstep => "lockstep",
        }
    }
}

/// How a node waits for its peer's next message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum WaitMode {
    /// Busy-poll the subscriber: a core is spent, the lowest latency (the default: on a
    /// small machine a blocking wake-up costs about half a period).
    #[default]
    Spin,
    /// Block on the iceoryx2 event that follows each message, then drain the subscriber.
    Event,
    /// Poll as `spin` does, but give the CPU up (`sched_yield(2)`) between polls: two
    /// nodes that wait in turn for each other share one core, each handing it to the
    /// other at once instead of for a scheduler slice.
    Yield,
}

impl WaitMode {
    /// `spin`, `event` or `yield`, as files and command lines spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            WaitMode::Spin => "spin",
            WaitMode::Event => "event",
            WaitMode::Yield => "yield",
        }
    }

    /// Between two polls that found nothing: `yield` gives the CPU up (`sched_yield(2)`,
    /// one system call, no allocation); `spin` and `event` (whose blocking waits are
    /// the callers' own) spin once.
    #[inline]
    pub fn pause(self) {
        match self {
            WaitMode::Yield => std::thread::yield_now(),
            WaitMode::Spin | WaitMode::Event => core::hint::spin_loop(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // The command lines' spelling (clap's `ValueEnum`, the `clap` feature) is checked
    // against `as_str` in node-shell's tests.
    #[test]
    fn names_are_the_same_in_files_and_in_as_str() {
        for c in [ClockMode::Realtime, ClockMode::Lockstep] {
            assert_eq!(
                serde_json::to_string(&c).unwrap(),
                format!("\"{}\"", c.as_str())
            );
        }
        for w in [WaitMode::Spin, WaitMode::Event, WaitMode::Yield] {
            assert_eq!(
                serde_json::to_string(&w).unwrap(),
                format!("\"{}\"", w.as_str())
            );
        }
    }
}
