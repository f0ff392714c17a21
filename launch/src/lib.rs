//! `launch`: runs the servo controller against the emulated drive.
//!
//! - [`scenario`]: scenario files (drive, controller, clock, transport, seek schedule,
//!   track-following stretches, real-time knobs, CPU placement).
//! - [`servo`]: the scenario's `[servo]` table, a servo of the user's own (any program
//!   that speaks `crates/wire/CONTRACT.md`) in servo-node's place.
//! - [`run`]: runs a scenario, in process or as separate node processes over iceoryx2,
//!   supervising the children (Ctrl-C forwarded, first failure stops all, nothing left in
//!   shared memory).
//! - [`report`]: settling times, PES and timing of a run, from its traces, by the monitor
//!   library's analysis ([`monitor::report::analyze_traces`]).
//! - [`procs`]: the one child-process type and the one `/proc` scanner, of the
//!   supervisor, the fault suite and the end-to-end tests.
//! - [`bench`]: the loop against raw iceoryx2 and the machine's timer floor.
//! - [`doctor`]: `launch doctor`, what this host can do for a 40 kHz loop, and the quick
//!   doctor before a real-time run ([`host_doctor`] is the library).
//! - [`law`]: which control law the servo runs (the paper's, or a law of your own
//!   through [`cli::main_with_law`]), for every runner above.
//! - [`cli`]: the `launch` command line, which is also every node process of a run,
//!   and the command line of the offline lab (crate `lab`: `launch paper`, `launch
//!   sweep`, `launch delay`; in-process runs by [`lab::inproc::run_schedule`]).
#![deny(missing_docs)]

pub mod bench;
pub mod bridge;
pub mod cli;
pub mod doctor;
pub mod faults;
pub mod law;
pub mod procs;
pub mod report;
pub mod run;
pub mod safety;
pub mod scenario;
pub mod servo;
