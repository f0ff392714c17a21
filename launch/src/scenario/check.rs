//! The checks of a parsed scenario, section by section, with the dotted key names in one
//! place (the `[safety]` table's own checks are in [`crate::safety`], the `[bridge]`
//! table's in [`crate::bridge`]). [`super::Scenario::from_file`] runs them in order; the
//! first refusal is the one reported.

use std::path::{Path, PathBuf};

use plant_node::DriveConfig;
use servo_node::ControllerConfig;

use super::{
    ClockMode, MonitorConfig, RealtimeConfig, ScenarioError, ScenarioFile, Source, Transport,
    MAX_REFERENCE_UM, MAX_SAMPLES, MAX_SEEKS,
};

/// Makes the [`ScenarioError::Field`] errors of one scenario file.
#[derive(Clone, Copy)]
pub(super) struct Fields<'a> {
    /// The scenario file, for messages.
    pub path: &'a Path,
}

impl Fields<'_> {
    /// `field` = `value` is refused: only `allowed` is.
    pub fn err(&self, field: &str, value: String, allowed: String) -> ScenarioError {
        ScenarioError::Field {
            path: self.path.to_path_buf(),
            field: field.to_string(),
            value,
            allowed,
        }
    }
}

/// The instance name: `instance`, or else `name`.
pub(super) fn instance(file: &ScenarioFile, f: Fields) -> Result<wire::Instance, ScenarioError> {
    let instance_name = file.instance.clone().unwrap_or_else(|| file.name.clone());
    wire::Instance::new(&instance_name).map_err(|e| {
        f.err(
            if file.instance.is_some() {
                "instance"
            } else {
                "name"
            },
            format!("{instance_name:?}"),
            e.to_string(),
        )
    })
}

/// `samples` and `transport` against `clock`.
pub(super) fn run_length_and_clock(file: &ScenarioFile, f: Fields) -> Result<(), ScenarioError> {
    if file.samples == 0 || file.samples > MAX_SAMPLES {
        return Err(f.err(
            "samples",
            file.samples.to_string(),
            format!("must be in 1..={MAX_SAMPLES} (one hour at 40 kHz)"),
        ));
    }
    if file.transport == Transport::Inproc && file.clock == ClockMode::Realtime {
        return Err(f.err(
            "transport",
            "\"inproc\"".into(),
            "the in-process runner has no wall clock: use clock = \"lockstep\" with it".into(),
        ));
    }
    Ok(())
}

/// The seek schedule: at most [`MAX_SEEKS`], inside the run, in strictly increasing
/// `at_sample`, references finite and within ±[`MAX_REFERENCE_UM`].
pub(super) fn seeks(file: &ScenarioFile, f: Fields) -> Result<(), ScenarioError> {
    if file.seek.len() > MAX_SEEKS {
        return Err(f.err(
            "seek",
            format!("{} entries", file.seek.len()),
            format!("at most {MAX_SEEKS} seeks (the servo's queue)"),
        ));
    }
    let mut prev: Option<u64> = None;
    for (i, s) in file.seek.iter().enumerate() {
        if s.at_sample >= file.samples {
            return Err(f.err(
                &format!("seek[{i}].at_sample"),
                s.at_sample.to_string(),
                format!("must be below samples = {}", file.samples),
            ));
        }
        if prev.is_some_and(|p| s.at_sample <= p) {
            return Err(f.err(
                &format!("seek[{i}].at_sample"),
                s.at_sample.to_string(),
                "seeks must be in strictly increasing at_sample".into(),
            ));
        }
        prev = Some(s.at_sample);
        if !s.yr_um.is_finite() || s.yr_um.abs() > MAX_REFERENCE_UM {
            return Err(f.err(
                &format!("seek[{i}].yr_um"),
                s.yr_um.to_string(),
                format!("must be finite and within ±{MAX_REFERENCE_UM} µm"),
            ));
        }
    }
    Ok(())
}

/// The track-following stretches: non-empty and inside the run.
pub(super) fn track_following(file: &ScenarioFile, f: Fields) -> Result<(), ScenarioError> {
    for (i, t) in file.track_following.iter().enumerate() {
        if t.from_sample >= t.to_sample || t.to_sample > file.samples {
            return Err(f.err(
                &format!("track_following[{i}]"),
                format!("{}..{}", t.from_sample, t.to_sample),
                format!(
                    "must satisfy from_sample < to_sample <= samples = {}",
                    file.samples
                ),
            ));
        }
    }
    Ok(())
}

/// The `[realtime]` table: margins within one 25 ms, a SCHED_FIFO priority in 1..=99.
pub(super) fn realtime(rt: &RealtimeConfig, f: Fields) -> Result<(), ScenarioError> {
    if rt.spin_margin_us > 25_000 {
        return Err(f.err(
            "realtime.spin_margin_us",
            rt.spin_margin_us.to_string(),
            "must be in 0..=25000".into(),
        ));
    }
    if let Some(u) = rt.yield_margin_us.filter(|u| *u > 25_000) {
        return Err(f.err(
            "realtime.yield_margin_us",
            u.to_string(),
            "must be in 0..=25000".into(),
        ));
    }
    if let Some(p) = rt.priority {
        if !node_runtime::rt::PRIORITY_RANGE.contains(&p) {
            return Err(f.err(
                "realtime.priority",
                p.to_string(),
                "must be in 1..=99".into(),
            ));
        }
    }
    Ok(())
}

/// The `[monitor]` table (its track pitch is checked against the controller's by
/// [`track_pitch`]).
pub(super) fn monitor(
    m: &MonitorConfig,
    transport: Transport,
    f: Fields,
) -> Result<(), ScenarioError> {
    if !(1..=51).contains(&m.drain_interval_ms) {
        return Err(f.err(
            "monitor.drain_interval_ms",
            m.drain_interval_ms.to_string(),
            "must be in 1..=51 (half of the 100 ms that its 4096-message buffers hold at 40 kHz)"
                .into(),
        ));
    }
    if !(-20..=19).contains(&m.nice) {
        return Err(f.err(
            "monitor.nice",
            m.nice.to_string(),
            "must be in -20..=19".into(),
        ));
    }
    if !(1..=monitor::view::MAX_VIEW_EVERY).contains(&m.view_every) {
        return Err(f.err(
            "monitor.view_every",
            m.view_every.to_string(),
            format!("must be in 1..={} (ticks)", monitor::view::MAX_VIEW_EVERY),
        ));
    }
    if let Some(addr) = &m.plotjuggler {
        if addr.parse::<std::net::SocketAddr>().is_err() {
            return Err(f.err(
                "monitor.plotjuggler",
                addr.clone(),
                "must be an IP address and port, e.g. \"127.0.0.1:9870\" (PlotJuggler's UDP server)".into(),
            ));
        }
    }
    let outputs = m.mcap || m.plotjuggler.is_some() || m.view_service;
    if outputs && !m.enabled {
        return Err(f.err(
            "monitor.enabled",
            "false".into(),
            "mcap, plotjuggler and view_service are the monitor's: set enabled = true".into(),
        ));
    }
    if m.enabled && transport == Transport::Inproc {
        return Err(f.err(
            "monitor.enabled",
            "true".into(),
            "the monitor records an ipc run; use transport = \"ipc\"".into(),
        ));
    }
    Ok(())
}

/// The drive `"paper"` or the file that `drive` names (relative to `base`).
pub(super) fn drive(
    file: &ScenarioFile,
    path: &Path,
    base: &Path,
) -> Result<(DriveConfig, Source), ScenarioError> {
    let source = Source::parse(&file.drive).resolve(base);
    let d = DriveConfig::from_source(&source).map_err(|e| ScenarioError::Referenced {
        path: path.to_path_buf(),
        field: "drive",
        file: PathBuf::from(source.to_string()),
        message: e.to_string(),
    })?;
    Ok((d, source))
}

/// The controller that `controller` names: built in (`"paper"`, `"adaptive"`, ...:
/// [`ControllerConfig::BUILTIN`]) or a file (relative to `base`).
pub(super) fn controller(
    file: &ScenarioFile,
    path: &Path,
    base: &Path,
) -> Result<(ControllerConfig, Source), ScenarioError> {
    let source = Source::parse(&file.controller).resolve(base);
    let c = ControllerConfig::from_source(&source).map_err(|e| ScenarioError::Referenced {
        path: path.to_path_buf(),
        field: "controller",
        file: PathBuf::from(source.to_string()),
        message: e.to_string(),
    })?;
    Ok((c, source))
}

/// `monitor.track_pitch_nm`, if given, against the controller's
/// `write_gate.track_pitch_um` (the drive has one pitch).
pub(super) fn track_pitch(
    m: &MonitorConfig,
    controller: &ControllerConfig,
    f: Fields,
) -> Result<(), ScenarioError> {
    let pitch_nm = controller.write_gate.track_pitch_um * 1e3;
    if let Some(p) = m.track_pitch_nm {
        if (p - pitch_nm).abs() > 1e-9 * pitch_nm {
            return Err(f.err(
                "monitor.track_pitch_nm",
                p.to_string(),
                format!(
                    "the drive has one track pitch: the controller's \
                     write_gate.track_pitch_um gives {pitch_nm} nm (leave this key out, \
                     or change the controller file)"
                ),
            ));
        }
    }
    Ok(())
}

/// The drive with `[safety]` applied, validated again.
pub(super) fn drive_with_safety(
    file: &ScenarioFile,
    drive: &mut DriveConfig,
    drive_source: &Source,
    path: &Path,
) -> Result<(), ScenarioError> {
    file.safety.apply_to(drive);
    drive.validate().map_err(|e| ScenarioError::Referenced {
        path: path.to_path_buf(),
        field: "drive",
        file: PathBuf::from(drive_source.to_string()),
        message: format!("with [safety] applied: {e}"),
    })
}

/// The `[servo]` table: an external servo runs over ipc, runs its own law (no `mode`),
/// and its program exists ([`crate::servo::ServoConfig::check`]).
pub(super) fn external_servo(
    file: &ScenarioFile,
    instance: &wire::Instance,
    base: &Path,
    f: Fields,
) -> Result<Option<crate::servo::ExternalServo>, ScenarioError> {
    let Some(servo) = &file.servo else {
        return Ok(None);
    };
    if file.transport == Transport::Inproc {
        return Err(f.err(
            "servo.command",
            format!("{:?}", servo.command),
            "an external servo is a process of its own: use transport = \"ipc\"".into(),
        ));
    }
    if let Some(m) = file.mode {
        return Err(f.err(
            "mode",
            format!("{:?}", m.as_str()),
            "an external servo ([servo] command) runs its own law: leave `mode` out".into(),
        ));
    }
    servo
        .check(instance.as_str(), base)
        .map(Some)
        .map_err(|(k, v, a)| f.err(&k, v, a))
}
