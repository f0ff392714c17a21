//! A control law as the offline lab runs it: the seek protocol ([`crate::seek`]) and the
//! paper's track following ([`crate::paper`]) with one law, as plain function pointers,
//! so that a sweep's worker threads share it (`Send + Sync`) and the launcher's law hook
//! (`launch::law::ServoLaw`) carries it from the executable's `main` to `launch sweep`
//! and `launch paper`.

use servo_node::law::{BuildLaw, BuiltinLaw};
use servo_node::ControllerConfig;

use crate::paper::TrackRunner;
use crate::seek::SeekRunner;

/// One law for the offline lab: [`LabLaw::of`] fills it from a [`BuildLaw`].
#[derive(Clone, Copy)]
pub struct LabLaw {
    /// The law's name in messages ([`BuildLaw::NAME`]).
    pub name: &'static str,
    /// How reports and `cases.csv` name the law of a controller file ([`BuildLaw::label`]).
    pub label: fn(&ControllerConfig) -> String,
    /// A seek by the one protocol ([`crate::seek::run_seek_with`]).
    pub seek: SeekRunner,
    /// Track following by the paper's protocol ([`crate::paper::run_track_following_with`]).
    pub track_following: TrackRunner,
    /// Whether it is servo-node's built-in law ([`BuiltinLaw`]: the law of the file's
    /// `mode`), whose sweeps and paper are the paper's own.
    pub builtin: bool,
}

impl LabLaw {
    /// The law `L`, built from each controller file by [`BuildLaw::build`].
    pub fn of<L: BuildLaw>() -> Self {
        Self {
            name: L::NAME,
            label: L::label,
            seek: crate::seek::run_seek_with::<L>,
            track_following: crate::paper::run_track_following_with::<L>,
            builtin: std::any::TypeId::of::<L>() == std::any::TypeId::of::<BuiltinLaw>(),
        }
    }

    /// servo-node's built-in law (the paper's controller or the decoupled law, by the
    /// file's `mode`): what every sweep and `launch paper` run by default.
    pub fn builtin() -> Self {
        Self::of::<BuiltinLaw>()
    }
}

impl Default for LabLaw {
    /// [`LabLaw::builtin`].
    fn default() -> Self {
        Self::builtin()
    }
}

impl std::fmt::Debug for LabLaw {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LabLaw")
            .field("name", &self.name)
            .field("builtin", &self.builtin)
            .finish_non_exhaustive()
    }
}
