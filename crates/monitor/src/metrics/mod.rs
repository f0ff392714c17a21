//! The metrics a servo run is judged by, computed from recorded signals only.
//!
//! - [`seek_metrics`], [`settling_time_abs_s`]: settling time (the paper's ±5 %
//!   definition, §III), overshoot, rise time and PZT stroke of one seek.
//! - [`pes_stats`]: mean, σ, 3σ and peak of a position error signal (§III-B, Fig. 7).
//! - [`welch_psd`]: its power spectral density, scipy-compatible (Fig. 8).
//! - [`rro_nrro_split`]: repeatable and non-repeatable parts of a PES.
//!
//! Every function checks its inputs and returns a [`MetricsError`] naming the bad
//! argument. None of them is meant for the 25 µs loop: they run on whole records and
//! allocate their results.

mod check;
mod error;
mod moments;
mod pes;
mod psd;
mod runout;
mod seek;

pub use error::MetricsError;
pub use pes::{pes_stats, PesStats};
pub use psd::{welch_psd, Psd};
pub use runout::{rro_nrro_split, RunoutSplit};
pub use seek::{seek_metrics, settling_time_abs_s, try_settling_time_abs_s, SeekMetrics};
