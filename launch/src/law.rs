//! Which control law this executable's servo runs: servo-node's built-in law by default
//! (the controller file's `mode` picks the paper's controller or the decoupled law), or a
//! law of the user's own when a crate of theirs calls [`crate::cli::main_with_law`].
//!
//! The node processes of a run are this same executable (`launch servo-node …`), and an
//! in-process run calls the same tasks, so the one choice reaches every runner the
//! launcher has: `launch run` in process, in lockstep and in real time over iceoryx2,
//! `launch faults`, `launch bench` and a `[bridge]` run. It is made once, before the
//! command line is parsed, and never changes ([`std::sync::OnceLock`]).
//!
//! The offline lab takes the same law ([`ServoLaw::lab`]): `launch sweep` runs every case
//! with it (the rows named by the law's label; a law of your own ignores `mode`), and
//! `launch paper` adds its Table I row and track following after the paper's tables.
//! `launch delay`, `launch sweep tune` and `launch sweep goals` study the paper's
//! controller itself and stay with the built-in laws.

use std::ffi::OsString;
use std::process::ExitCode;
use std::sync::OnceLock;

use lab::inproc::ClosedLoopError;
use plant_node::DriveConfig;
use servo_node::law::{BuildLaw, BuiltinLaw};
use servo_node::ControllerConfig;
use wire::{PlantTruth, SeekRequest, ServoTelemetry};

/// An in-process run: drive, controller file, seed, the first sample with disturbances,
/// samples, the seek schedule → the plant's truth and the servo's telemetry.
pub type RunSchedule = fn(
    &DriveConfig,
    &ControllerConfig,
    u64,
    u64,
    u64,
    &[SeekRequest],
) -> Result<(Vec<PlantTruth>, Vec<ServoTelemetry>), ClosedLoopError>;

/// The servo's law, as every runner of the launcher needs it.
#[derive(Clone, Copy)]
pub struct ServoLaw {
    /// The law's name in messages.
    pub name: &'static str,
    /// `launch servo-node …`: the servo node's command line around the law.
    pub node_main: fn(Vec<OsString>) -> ExitCode,
    /// `launch run --transport inproc`: the in-process run with the law.
    pub run_schedule: RunSchedule,
    /// Whether the law accepts the controller file (the launcher asks before it starts
    /// anything): `Err` with the law's message naming the field.
    pub check: fn(&ControllerConfig) -> Result<(), String>,
    /// How reports name the law of a controller file ([`BuildLaw::label`]).
    pub label: fn(&ControllerConfig) -> String,
    /// `launch sweep` and `launch paper`: the seek protocol and track following with the
    /// law ([`lab::law::LabLaw::of`]).
    pub lab: lab::law::LabLaw,
}

impl ServoLaw {
    /// The law `L`, built from the controller file by [`BuildLaw::build`].
    pub fn of<L: BuildLaw>() -> Self {
        Self {
            name: L::NAME,
            node_main: |args| servo_node::cli::main_with("servo-node", args, L::build),
            run_schedule: |drive, cfg, seed, from, samples, seeks| {
                let law = L::build(cfg)?;
                lab::inproc::run_schedule_with(drive, law, cfg, seed, from, samples, seeks)
            },
            check: |cfg| L::build(cfg).map(drop).map_err(|e| e.to_string()),
            label: L::label,
            lab: lab::law::LabLaw::of::<L>(),
        }
    }
}

impl std::fmt::Debug for ServoLaw {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ServoLaw")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

static LAW: OnceLock<ServoLaw> = OnceLock::new();

/// Chooses this executable's law, once; a second call (another law) is refused with the
/// law already in force.
pub fn set(law: ServoLaw) -> Result<(), ServoLaw> {
    LAW.set(law).map_err(|_| *servo_law())
}

/// This executable's law: the one [`set`] chose, else servo-node's built-in law
/// ([`BuiltinLaw`]: the paper's controller or the decoupled law, by the file's mode).
pub fn servo_law() -> &'static ServoLaw {
    LAW.get_or_init(ServoLaw::of::<BuiltinLaw>)
}
