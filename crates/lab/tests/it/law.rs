//! A law of your own in the offline lab: a sweep runs the plan's law in every case
//! (the rows named by its label), by the one seek protocol.

use indicatif::ProgressBar;
use lab::law::LabLaw;
use lab::seek::{run_seek, run_seek_with, SeekProtocol};
use lab::sweep::grid::{Directions, LengthsFile, Plan, SweepFile, PAPER};
use lab::sweep::run::{run_cases, s_to_ms};
use node_runtime::timing::LoopDelay;
use plant_node::DriveConfig;
use servo_node::law::{BuildLaw, ControlLaw, LawInput};
use servo_node::{
    ControlOutput, Controller, ControllerConfig, ControllerConfigError, Mode, SeekError,
};

/// A law that is not built in: the paper's controller in conventional mode whatever
/// the file's mode, so that a sweep of `mode = proposed` tells which law ran.
struct AlwaysConventional(Controller);

impl BuildLaw for AlwaysConventional {
    const NAME: &'static str = "always-conventional";

    fn build(cfg: &ControllerConfig) -> Result<Self, ControllerConfigError> {
        let mut c = cfg.clone();
        c.mode = Mode::Conventional;
        Controller::new(&c).map(Self)
    }
}

impl ControlLaw for AlwaysConventional {
    fn loop_delay(&self) -> LoopDelay {
        ControlLaw::loop_delay(&self.0)
    }
    fn wire_mode(&self) -> u32 {
        wire::MODE_USER
    }
    fn seek(&mut self, yr_um: f64) -> Result<(), SeekError> {
        ControlLaw::seek(&mut self.0, yr_um)
    }
    fn reference_um(&self) -> f64 {
        ControlLaw::reference_um(&self.0)
    }
    fn step(&mut self, input: &LawInput) -> ControlOutput {
        ControlLaw::step(&mut self.0, input)
    }
    fn coast(&mut self) {
        ControlLaw::coast(&mut self.0);
    }
    fn resync(&mut self, y_um: f64, v_um_per_s: f64) {
        ControlLaw::resync(&mut self.0, y_um, v_um_per_s);
    }
}

fn file(controllers: &[&str]) -> SweepFile {
    SweepFile {
        lengths: LengthsFile {
            values_um: Some(vec![0.5, 2.0, 5.0]),
            directions: Some(Directions::Forward),
            table1: Some(false),
            ..LengthsFile::default()
        },
        modes: Some(vec![Mode::Proposed]),
        controllers: Some(controllers.iter().map(|s| (*s).to_owned()).collect()),
        ..SweepFile::default()
    }
}

#[test]
fn a_sweep_runs_the_plans_law_in_every_case_and_names_its_rows_by_it() {
    let law = LabLaw::of::<AlwaysConventional>();
    assert!(!law.builtin && LabLaw::builtin().builtin);
    let plan = Plan::resolve(&file(&[PAPER]))
        .unwrap()
        .with_law(law)
        .unwrap();
    let all: Vec<usize> = (0..plan.grid.cases).collect();
    assert_eq!(all.len(), 3);
    let rows = run_cases(&plan, &all, &ProgressBar::hidden()).unwrap();

    let drive = DriveConfig::default();
    let protocol = SeekProtocol::default();
    let proposed = ControllerConfig {
        mode: Mode::Proposed,
        ..ControllerConfig::default()
    };
    let conventional = ControllerConfig {
        mode: Mode::Conventional,
        ..ControllerConfig::default()
    };
    let mut differs = false;
    for r in &rows {
        assert_eq!(r.controller, "always-conventional");
        assert_eq!(r.mode, Mode::Proposed);
        let own = run_seek_with::<AlwaysConventional>(&drive, &proposed, 1, r.length_um, &protocol)
            .unwrap();
        let own_ms = own.metrics.settling_time_s.map(s_to_ms);
        assert!(own_ms.is_some(), "{} µm settles", r.length_um);
        // Deterministic: the sweep's row is the seek run directly, to the bit.
        assert_eq!(r.settling_5pct_ms, own_ms, "{} µm", r.length_um);
        // And it is the law's: the built-in conventional control, not the file's mode.
        let builtin = run_seek(&drive, &conventional, 1, r.length_um, &protocol).unwrap();
        assert_eq!(own_ms, builtin.metrics.settling_time_s.map(s_to_ms));
        let p = run_seek(&drive, &proposed, 1, r.length_um, &protocol).unwrap();
        differs |= p.metrics.settling_time_s.map(s_to_ms) != own_ms;
    }
    assert!(
        differs,
        "proposed and conventional settle alike at every length"
    );
}

#[test]
fn a_law_of_your_own_refuses_two_controllers_of_one_label() {
    let plan = Plan::resolve(&file(&[PAPER, PAPER])).unwrap();
    // The built-in law names rows by the file as given (the paper's sweeps as ever).
    let ok = plan.clone().with_law(LabLaw::builtin()).unwrap();
    assert_eq!(ok.controller_label(&ok.case(0)), PAPER);
    let err = plan
        .with_law(LabLaw::of::<AlwaysConventional>())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("controllers")
            && err.contains("\"always-conventional\"")
            && err.contains("could not be told apart"),
        "{err}"
    );
}
