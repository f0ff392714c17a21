//! `launch doctor`: what this host can do for a 40 kHz loop (the library is
//! [`host_doctor`]); and the quick doctor the launcher runs before a real-time
//! run, whose file the nodes embed.

use std::path::Path;

use host_doctor::{self as doctor, render, DoctorOptions, DoctorReport, DoctorVerdict};

/// The quick doctor's file in a run directory.
pub const DOCTOR_FILE: &str = "doctor.json";

/// `launch doctor` options.
#[derive(clap::Args, Debug, Clone)]
pub struct DoctorArgs {
    /// Length of the timer floor (the plant's pacer, no IPC), s, in (0, 60].
    #[arg(long, default_value_t = doctor::FULL_FLOOR_S, allow_negative_numbers = true)]
    pub seconds: f64,
    /// CPU of the floor and the sleep probes (default: 1, the plant's CPU in the default
    /// scenario; 0 on a one-CPU machine). The gap probe spins on every CPU.
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
    /// Print the report as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Why `launch doctor` did not print a report.
#[derive(Debug, thiserror::Error)]
pub enum DoctorError {
    /// A flag out of its range (exit 2).
    #[error("{0}")]
    Usage(#[from] node_runtime::ArgError),
    /// A probe thread could not start, or the report could not be written (exit 1).
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

/// `launch doctor`: validates the flags, runs the checks and the probes, prints the
/// report (whatever the verdict).
pub fn run(a: &DoctorArgs) -> Result<(), DoctorError> {
    let opts = DoctorOptions::full(a.seconds, a.cpu.unwrap_or_else(doctor::default_cpu));
    opts.validate()?;
    eprintln!(
        "doctor: static checks, then {} s of pauses on every CPU, {} timer sleeps and a {} s floor on cpu {} ...",
        opts.gap_seconds, opts.sleeps, opts.floor_seconds, opts.cpu
    );
    let t0_ns = node_runtime::clock::monotonic_ns();
    let r = doctor::run(&opts)?;
    eprintln!(
        "doctor: done in {:.2} s",
        (node_runtime::clock::monotonic_ns() - t0_ns) as f64 * 1e-9
    );
    if a.json {
        let text = serde_json::to_string_pretty(&r).map_err(std::io::Error::other)?;
        println!("{text}");
    } else {
        print!("{}", render::render(&r));
    }
    Ok(())
}

/// Before a real-time run: the quick doctor (under half a second), its report written
/// to `dir`/[`DOCTOR_FILE`] for the nodes' `--doctor`, one line on stderr (a loud one
/// when the host cannot hold 40 kHz). `cpu` is the plant's.
pub fn quick(dir: &Path, cpu: Option<usize>) -> Result<DoctorVerdict, String> {
    let opts = DoctorOptions::quick(cpu.unwrap_or_else(doctor::default_cpu));
    opts.validate().map_err(|e| e.to_string())?;
    let t0_ns = node_runtime::clock::monotonic_ns();
    let r: DoctorReport = doctor::run(&opts).map_err(|e| format!("the quick doctor: {e}"))?;
    let took_s = (node_runtime::clock::monotonic_ns() - t0_ns) as f64 * 1e-9;
    let path = dir.join(DOCTOR_FILE);
    node_runtime::summary::write_json_atomic(&path, &r)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    let v = r.verdict();
    if !v.warn(&format!("launch [quick doctor, {took_s:.2} s]")) {
        eprintln!("launch [quick doctor, {took_s:.2} s]: host {}", v.line());
    }
    Ok(v)
}
