//! How a loop is paced and how a node waits: the two choices every node shell and the
//! launcher's scenarios share.

use serde::{Deserialize, Serialize};

/// How ticks are paced.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize, clap::ValueEnum,
)]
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
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum WaitMode {
    /// Busy-poll the subscriber: a core is spent, the lowest latency (the default: on a
    /// small machine a blocking wake-up costs about half a period).
    #[default]
    Spin,
    /// Block on the iceoryx2 event that follows each message, then drain the subscriber.
    Event,
}

impl WaitMode {
    /// `spin` or `event`, as files and command lines spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            WaitMode::Spin => "spin",
            WaitMode::Event => "event",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    #[test]
    fn names_are_the_same_in_files_and_on_command_lines() {
        for c in [ClockMode::Realtime, ClockMode::Lockstep] {
            assert_eq!(
                serde_json::to_string(&c).unwrap(),
                format!("\"{}\"", c.as_str())
            );
            assert_eq!(ClockMode::from_str(c.as_str(), false).unwrap(), c);
        }
        for w in [WaitMode::Spin, WaitMode::Event] {
            assert_eq!(
                serde_json::to_string(&w).unwrap(),
                format!("\"{}\"", w.as_str())
            );
            assert_eq!(WaitMode::from_str(w.as_str(), false).unwrap(), w);
        }
    }
}
