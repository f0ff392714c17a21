//! Reading a controller file and checking every value of it, by its dotted path.

use std::path::Path;

use node_runtime::config_file::{self, LoadError, Source};

use super::error::check;
use super::*;

fn positive(field: &str, value: f64) -> Result<(), ControllerConfigError> {
    check(field, value, |v| v > 0.0, "> 0")
}

fn non_negative(field: &str, value: f64) -> Result<(), ControllerConfigError> {
    check(field, value, |v| v >= 0.0, ">= 0")
}

impl ControllerConfig {
    /// Parses a TOML document; missing fields take the paper's values. The result is not
    /// validated yet ([`crate::Controller::new`] validates).
    pub fn from_toml_str(s: &str) -> Result<Self, ControllerConfigError> {
        Ok(config_file::parse_str(s, None)?)
    }

    /// Reads and parses a TOML file (see [`ControllerConfig::from_toml_str`]).
    pub fn load(p: &Path) -> Result<Self, ControllerConfigError> {
        config_file::load(p).map_err(|e| match e {
            LoadError::Io { path, source } => ControllerConfigError::Io { path, source },
            LoadError::Parse(e) => ControllerConfigError::Parse(e),
        })
    }

    /// The controller files shipped in `crates/servo-node/controllers/`, built into the
    /// program by name (what a scenario's `controller`, a sweep's `controllers`,
    /// `servo-node --controller` and `launch sweep tune --base` accept besides a path):
    /// `paper` is the [`Default`] (and equals `paper.toml`); each other is its file's text.
    pub const BUILTIN: [(&'static str, &'static str); 5] = [
        ("paper", include_str!("../../controllers/paper.toml")),
        ("tuned", include_str!("../../controllers/tuned.toml")),
        ("adaptive", include_str!("../../controllers/adaptive.toml")),
        (
            "robust-notch",
            include_str!("../../controllers/robust-notch.toml"),
        ),
        (
            "decoupled",
            include_str!("../../controllers/decoupled.toml"),
        ),
    ];

    /// The built-in controller `name` ([`ControllerConfig::BUILTIN`]), not validated yet.
    ///
    /// # Errors
    /// [`ControllerConfigError::UnknownBuiltin`] (naming the ones there are).
    pub fn builtin(name: &str) -> Result<Self, ControllerConfigError> {
        if name == Source::PAPER {
            return Ok(Self::default());
        }
        let text = Source::lookup("controller", name, &Self::BUILTIN)?;
        let label = format!("<built-in controller {name}>");
        Ok(config_file::parse_str(text, Some(Path::new(&label)))?)
    }

    /// The controller a [`Source`] names: built in ([`ControllerConfig::builtin`]) or a
    /// file ([`ControllerConfig::load`]); not validated yet.
    ///
    /// # Errors
    /// As [`ControllerConfig::builtin`] and [`ControllerConfig::load`].
    pub fn from_source(source: &Source) -> Result<Self, ControllerConfigError> {
        match source {
            Source::Builtin(name) => Self::builtin(name),
            Source::File(p) => Self::load(p),
        }
    }

    /// Checks every value on its own and against the others. The estimator's stability
    /// depends on derived quantities and is checked by [`crate::Controller::new`].
    pub fn validate(&self) -> Result<(), ControllerConfigError> {
        // Over 120 lines on purpose: one flat check per field, in the order of the file
        // (controllers/paper.toml), so that the two read side by side; split into helpers
        // per table, each would only forward its fields.
        let t = &self.timing;
        positive("timing.ts_s", t.ts_s)?;
        check(
            "timing.td_s",
            t.td_s,
            |v| (0.0..t.ts_s).contains(&v),
            format!("0 <= td_s < timing.ts_s = {:e}", t.ts_s),
        )?;
        if t.delay_periods > node_runtime::MAX_DELAY_PERIODS {
            return Err(ControllerConfigError::OutOfRange {
                field: "timing.delay_periods".to_owned(),
                value: f64::from(t.delay_periods),
                allowed: format!(
                    "0..={} (whole periods beyond Td)",
                    node_runtime::MAX_DELAY_PERIODS
                ),
            });
        }
        let nyquist_hz = 0.5 / t.ts_s;

        let p = &self.plant;
        positive("plant.b1_um_per_v_s2", p.b1_um_per_v_s2)?;
        // The nominal PZT mode must be resolvable by the sampled estimator.
        let a1_min = -(std::f64::consts::PI * 2.0 * nyquist_hz).powi(2);
        check(
            "plant.a1_per_s2",
            p.a1_per_s2,
            |v| v < 0.0 && v > a1_min,
            format!("{a1_min:e} < a1 < 0 (PZT mode between 0 and Nyquist {nyquist_hz} Hz)"),
        )?;
        check(
            "plant.a2_per_s",
            p.a2_per_s,
            |v| v < 0.0,
            "< 0 (A2 Hurwitz, eq. 18)",
        )?;
        positive("plant.b2_um_per_v_s2", p.b2_um_per_v_s2)?;

        check(
            "ptos.omega1_hz",
            self.ptos.omega1_hz,
            |v| v > 0.0 && v < nyquist_hz,
            format!("0 < omega1_hz < Nyquist {nyquist_hz} Hz"),
        )?;
        positive("ptos.u1_max_v", self.ptos.u1_max_v)?;

        let c = &self.cnf;
        positive("cnf.q1", c.q1)?;
        non_negative("cnf.q2", c.q2)?;
        positive("cnf.u2_max_v", c.u2_max_v)?;
        non_negative("cnf.beta_small_per_um", c.beta_small_per_um)?;
        non_negative("cnf.beta_large_per_um", c.beta_large_per_um)?;
        non_negative("cnf.beta_switch_um", c.beta_switch_um)?;

        let s = &self.schedule;
        positive("schedule.zeta1_small", s.zeta1_small)?;
        positive("schedule.overshoot_factor", s.overshoot_factor)?;
        check(
            "schedule.log_offset",
            s.log_offset,
            |_| true,
            "any finite number",
        )?;
        let switch_min = (-s.log_offset).exp();
        check(
            "schedule.switch_um",
            s.switch_um,
            |v| v.ln() + s.log_offset > 0.0,
            format!("> exp(-schedule.log_offset) = {switch_min} (ζ1 > 0 above the switch)"),
        )?;
        positive("schedule.conventional_zeta1", s.conventional_zeta1)?;
        positive("schedule.track_following_zeta1", s.track_following_zeta1)?;
        if s.table.len() > MAX_SCHEDULE_ROWS {
            return Err(ControllerConfigError::TooMany {
                field: "schedule.table".to_owned(),
                count: s.table.len(),
                max: MAX_SCHEDULE_ROWS,
            });
        }
        let mut previous_um = 0.0;
        for (i, row) in s.table.iter().enumerate() {
            let at = format!("schedule.table[{i}]");
            if i == 0 {
                positive(&format!("{at}.length_um"), row.length_um)?;
            } else {
                check(
                    &format!("{at}.length_um"),
                    row.length_um,
                    |v| v > previous_um,
                    format!("> schedule.table[{}].length_um = {previous_um} (rows in increasing length)", i - 1),
                )?;
            }
            previous_um = row.length_um;
            positive(&format!("{at}.zeta1"), row.zeta1)?;
            non_negative(&format!("{at}.beta_per_um"), row.beta_per_um)?;
        }

        for (i, l) in self.estimator.l_continuous.iter().enumerate() {
            check(
                &format!("estimator.l_continuous[{i}]"),
                *l,
                |_| true,
                "a finite gain",
            )?;
        }

        for (name, list) in [("vcm", &self.notches.vcm), ("pzt", &self.notches.pzt)] {
            let stages: usize = list
                .iter()
                .map(|n| n.stages().iter().flatten().count())
                .sum();
            if stages > MAX_NOTCHES {
                // A split notch (split_pct > 0) counts twice.
                return Err(ControllerConfigError::TooMany {
                    field: format!("notches.{name}"),
                    count: stages,
                    max: MAX_NOTCHES,
                });
            }
            for (i, n) in list.iter().enumerate() {
                let at = format!("notches.{name}[{i}]");
                check(
                    &format!("{at}.freq_hz"),
                    n.freq_hz,
                    |v| v > 0.0 && v < nyquist_hz,
                    format!("0 < freq_hz < Nyquist {nyquist_hz} Hz"),
                )?;
                non_negative(&format!("{at}.zeta1"), n.zeta1)?;
                check(
                    &format!("{at}.zeta2"),
                    n.zeta2,
                    |v| v > n.zeta1,
                    format!("> {at}.zeta1 = {} (eq. 1: zeta1 < zeta2)", n.zeta1),
                )?;
                check(
                    &format!("{at}.split_pct"),
                    n.split_pct,
                    |v| (0.0..MAX_NOTCH_SPLIT_PCT).contains(&v) && n.freq_hz * (1.0 + v / 100.0) < nyquist_hz,
                    format!(
                        "0 <= split_pct < {MAX_NOTCH_SPLIT_PCT}, and freq_hz·(1 + split/100) below Nyquist {nyquist_hz} Hz"
                    ),
                )?;
            }
        }
        super::safety::validate(&self.edge, &self.write_gate)?;
        super::decoupled::validate(&self.decoupled, t.ts_s)?;
        super::adaptive::validate(&self.adaptive)
    }
}
