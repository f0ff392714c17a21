//! One trial of each fault case: start the loop, inject the fault at a random moment,
//! let it end, and check what the survivors wrote ([`super::checks`]). About 600 lines: one
//! function per case with its own checks, each read top to bottom as the trial runs.

use std::path::PathBuf;
use std::time::Duration;

use plant_node::protection::Protection;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use wire::Instance;

use super::checks::{
    coast_drift, monitor_record, nothing_left, plant_record, servo_record, ticks_to_safe_state,
    FREE_FLIGHT_RESIDUAL_UM,
};
use super::ticks::wait_for_ticks;
use super::{Facts, FaultCase, FaultChecks};
use node_runtime::procs::scan::{wait_for, wait_none_left};
use node_runtime::procs::{signal_pid, Child, Ended};

/// How long a trial's processes may take to start (a watchdog against a hang, never a
/// verdict on speed: a busy host may take seconds).
const START_LIMIT: Duration = Duration::from_secs(60);
/// How long a trial's run may take to end once its fault is in (a watchdog too).
const END_LIMIT: Duration = Duration::from_secs(120);
/// How long after a trial its processes may take to be gone.
const GONE_LIMIT: Duration = Duration::from_secs(5);
/// Samples of a trial's real-time run (0.4 s).
pub const TRIAL_SAMPLES: u64 = 16_000;
/// Samples of a trial's lockstep plant.
pub const LOCKSTEP_SAMPLES: u64 = 4_000;
/// How long the servo is stopped in `stop-servo`, ms.
pub const STOP_MS: u64 = 50;

/// One trial's setting.
pub struct Trial {
    /// The case.
    pub case: FaultCase,
    /// The launcher's executable (every node too).
    pub exe: PathBuf,
    /// The trial's directory.
    pub dir: PathBuf,
    /// Its own instance.
    pub instance: Instance,
    /// Its random choices.
    pub rng: ChaCha8Rng,
    /// What it fails on.
    pub checks: FaultChecks,
}

impl Trial {
    fn arg(&self, name: &str) -> String {
        self.dir.join(name).display().to_string()
    }

    /// Starts `launch run` on a real-time scenario of this trial.
    fn launch(&self, name: &str, safe_output: &str, samples: u64) -> Result<Child, String> {
        self.launch_with(name, safe_output, samples, "stop")
    }

    /// [`Trial::launch`] with `[safety] servo_exit`.
    fn launch_with(
        &self,
        name: &str,
        safe_output: &str,
        samples: u64,
        servo_exit: &str,
    ) -> Result<Child, String> {
        let (seek, quiet, tf) = (samples / 8, samples / 4, samples * 3 / 8);
        let text = format!(
            "name = \"faults\"\nclock = \"realtime\"\nsamples = {samples}\n\
             disturbances_from_sample = {quiet}\n\
             [[seek]]\nat_sample = {seek}\nyr_um = 1.0\n\
             [[track_following]]\nfrom_sample = {tf}\nto_sample = {samples}\n\
             [cpu]\nplant = 1\nservo = 0\nmonitor = 1\n\
             [monitor]\nenabled = true\n\
             [safety]\nsafe_output = \"{safe_output}\"\nservo_exit = \"{servo_exit}\"\n"
        );
        let path = self.dir.join(format!("{name}.toml"));
        std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
        let args = [
            "run".to_string(),
            path.display().to_string(),
            "--out".into(),
            self.arg(name),
            "--instance".into(),
            self.instance.to_string(),
        ];
        Child::spawn(&self.exe, &args, &self.dir, name).map_err(|e| e.to_string())
    }

    /// Starts a node of this trial (`plant-node run …`, `servo-node run …`).
    fn node(&self, role: &str, name: &str, args: &[&str]) -> Result<Child, String> {
        let mut a = vec![role.to_string(), "run".into(), "--instance".into()];
        a.push(self.instance.to_string());
        a.extend(args.iter().map(|s| s.to_string()));
        Child::spawn(&self.exe, &a, &self.dir, name).map_err(|e| e.to_string())
    }

    /// A check whose verdict depends on how the host schedules the processes: an error
    /// under [`FaultChecks::Full`], kept in `facts` under [`FaultChecks::AnyHost`].
    fn host_dependent(&self, facts: &mut Facts, finding: String) -> Result<(), String> {
        match self.checks {
            FaultChecks::Full => Err(finding),
            FaultChecks::AnyHost => {
                facts.host_dependent.push(finding);
                Ok(())
            }
        }
    }

    /// A random wait of `lo..hi` ms, said in the facts.
    fn delay_ms(&mut self, lo: u64, hi: u64) -> u64 {
        self.rng.gen_range(lo..hi)
    }
}

fn expect_exit(p: &mut Child, want: i32) -> Result<String, String> {
    let st = p.wait(END_LIMIT)?;
    let how = Ended::of(st).short();
    if st.code() == Some(want) {
        Ok(how)
    } else {
        Err(format!(
            "{} ended with {how}, expected exit {want}: {}",
            p.what(),
            last_lines(&p.stderr())
        ))
    }
}

fn last_lines(s: &str) -> String {
    let lines: Vec<&str> = s.lines().rev().take(3).collect();
    lines.into_iter().rev().collect::<Vec<_>>().join(" / ")
}

fn protection(output: node_runtime::safety::SafeOutput) -> Protection {
    let cfg = plant_node::ProtectionConfig {
        safe_output: output,
        ..Default::default()
    };
    // The default drive's VCM limit; the trial scenarios use the paper's drive.
    Protection::from_config(
        &cfg,
        plant_node::DriveConfig::default().vcm.amplifier_limit_v,
    )
    .expect("the default protection is valid")
}

/// Runs one trial of `t.case`; `Err` says which check failed.
pub fn run(t: &mut Trial) -> Result<Facts, String> {
    std::fs::create_dir_all(&t.dir).map_err(|e| format!("{}: {e}", t.dir.display()))?;
    // Every process's relative files go into the trial's folder.
    let facts = match t.case {
        FaultCase::KillServo => kill_node(t, "servo-node", 12),
        FaultCase::KillPlant => kill_node(t, "plant-node", 11),
        FaultCase::KillMonitor => kill_node(t, "monitor", 13),
        FaultCase::KillLauncher => kill_launcher(t),
        FaultCase::StopServo => stop_servo(t, "coast"),
        FaultCase::StopServoHold => stop_servo(t, "hold"),
        FaultCase::RestartPlant => restart_plant(t),
        FaultCase::RestartServo => restart_servo(t),
        FaultCase::NonfiniteSample => nonfinite_sample(t),
        FaultCase::BusyInstance => busy_instance(t),
    };
    // Whatever happened, nothing of the trial may be left.
    let left = nothing_left(&t.instance, GONE_LIMIT);
    match (facts, left) {
        (Ok(f), Ok(())) => Ok(f),
        (Err(e), _) => Err(e),
        (Ok(_), Err(e)) => Err(e),
    }
}

/// SIGKILL of one node of a running loop at a random moment; the launcher stops the rest
/// and exits with that node's code.
fn kill_node(t: &mut Trial, role: &str, code: i32) -> Result<Facts, String> {
    let mut l = t.launch("run", "coast", TRIAL_SAMPLES)?;
    let victim = wait_for(t.instance.as_str(), role, START_LIMIT)?;
    wait_for(t.instance.as_str(), "plant-node", START_LIMIT)?;
    // After the loop has run 2000 ticks (past the seek at 50 ms), 150 ms before its end
    // at the latest (a slow start on a loaded machine must not move the kill past it).
    wait_for_ticks(&t.instance, 2_000, START_LIMIT)?;
    let delay = t.delay_ms(0, 200);
    std::thread::sleep(Duration::from_millis(delay));
    signal_pid(victim, libc::SIGKILL);
    let exit = expect_exit(&mut l, code)?;
    let run = t.dir.join("run");
    let mut facts = Facts {
        exit,
        injected_at_ms: delay,
        ..Facts::default()
    };
    if role != "plant-node" {
        let p = plant_record(&run, &protection(Default::default()))?;
        facts.ticks = Some(p.summary.ticks);
        facts.trips = Some(p.safety.trips);
        facts.safe_state = Some(
            wire::safe_state_name(p.summary.final_safe_state.0)
                .unwrap_or("?")
                .into(),
        );
        if role == "servo-node" {
            if p.summary.answered == 0 {
                return Err("the servo answered no tick before it was killed".into());
            }
            let d = ticks_to_safe_state(&p.trace, p.trace.len())
                .ok_or("the plant never took its safe state after the servo died")?;
            facts.detect_ticks = Some(d);
        }
    }
    if role != "servo-node" {
        servo_record(&run)?;
    }
    if role != "monitor" {
        monitor_record(&run)?;
    }
    Ok(facts)
}

/// SIGKILL of the launcher itself: its children get SIGTERM (their parent-death
/// signal) and end at a sample boundary with their records; the dead launcher's
/// iceoryx2 resources are removed when the instance next starts (a second run here).
fn kill_launcher(t: &mut Trial) -> Result<Facts, String> {
    let mut l = t.launch("run", "coast", TRIAL_SAMPLES)?;
    wait_for(t.instance.as_str(), "plant-node", START_LIMIT)?;
    wait_for_ticks(&t.instance, 2_000, START_LIMIT)?;
    let delay = t.delay_ms(0, 200);
    std::thread::sleep(Duration::from_millis(delay));
    l.signal(libc::SIGKILL);
    let exit = Ended::of(l.wait(END_LIMIT)?).short();
    wait_none_left(t.instance.as_str(), END_LIMIT)?;
    let run = t.dir.join("run");
    let p = plant_record(&run, &protection(Default::default()))?;
    servo_record(&run)?;
    monitor_record(&run)?;
    // The next start on the instance cleans what the dead launcher held (when its
    // children's own exit has not already: iceoryx2 cleans dead nodes it meets), and says
    // so.
    let stale = loop_ipc::services::instance_services_exist(&t.instance);
    let mut again = t.launch("again", "coast", 400)?;
    expect_exit(&mut again, 0)?;
    let said = again.stderr();
    if stale && !said.contains("removed the stale resources") {
        return Err(format!(
            "the next run did not say it removed the dead launcher's resources: {}",
            last_lines(&said)
        ));
    }
    Ok(Facts {
        exit,
        injected_at_ms: delay,
        ticks: Some(p.summary.ticks),
        trips: Some(p.safety.trips),
        stale_cleaned: Some(stale),
        ..Facts::default()
    })
}

/// SIGSTOP of the servo for [`STOP_MS`], then SIGCONT: the drive takes its safe output
/// at the M-th missed command; with `coast` the arm is in free flight (its drift within
/// [`coast_drift`]'s bound); the servo comes back and the run ends normally.
fn stop_servo(t: &mut Trial, output: &str) -> Result<Facts, String> {
    let mut l = t.launch("run", output, TRIAL_SAMPLES)?;
    let servo = wait_for(t.instance.as_str(), "servo-node", START_LIMIT)?;
    wait_for(t.instance.as_str(), "plant-node", START_LIMIT)?;
    // In the track following (from tick 6000 on), 50 ms before the run's end at the latest.
    wait_for_ticks(&t.instance, 6_000, START_LIMIT)?;
    let delay = t.delay_ms(0, 100);
    std::thread::sleep(Duration::from_millis(delay));
    signal_pid(servo, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(STOP_MS));
    signal_pid(servo, libc::SIGCONT);
    // Held through the stop, the arm may end at a crash stop: the launcher then says the
    // loop lost the head (exit 16); a coasting drive must end normally.
    let st = l.wait(END_LIMIT)?;
    let exit = Ended::of(st).short();
    let run = t.dir.join("run");
    let out = if output == "hold" {
        node_runtime::safety::SafeOutput::Hold
    } else {
        node_runtime::safety::SafeOutput::Coast
    };
    let m = protection(out).trip_after_misses;
    let p = plant_record(&run, &protection(out))?;
    let (_, tele) = servo_record(&run)?;
    monitor_record(&run)?;
    let host: Vec<node_runtime::host::sched::HostSample> =
        wire::trace::read_csv(&run.join("host.csv"))
            .map_err(|e| format!("the launcher's host samples: {e}"))?;
    let outages = monitor::report::explain_outages(&p.trace, &tele, &host);
    let mut facts = Facts {
        exit,
        injected_at_ms: delay,
        ticks: Some(p.summary.ticks),
        trips: Some(p.safety.trips),
        ..Facts::default()
    };
    // What the stop looks like in wall-clock time is the host's: on a busy machine the
    // plant may be descheduled through part of the stop too, and see a shorter outage,
    // or none. `plant_record` checked what holds on any host (every run of M misses took
    // the safe state at the M-th).
    let stop_ticks = STOP_MS * 40;
    let Some(longest) = outages.iter().max_by_key(|o| o.ticks) else {
        t.host_dependent(
            &mut facts,
            "no outage in the trace of a stopped servo".into(),
        )?;
        return finish_stop_servo(&mut l, st, &p, facts, output);
    };
    facts.outage_ticks = Some(longest.ticks);
    facts.peak_pes_um = Some(longest.peak_abs_pes_um);
    facts.safe_state = wire::safe_state_name(longest.safe_state.0).map(str::to_string);
    if longest.ticks < stop_ticks / 2 {
        t.host_dependent(
            &mut facts,
            format!(
                "the longest outage is {} ticks, a {STOP_MS} ms stop is about {stop_ticks}",
                longest.ticks
            ),
        )?;
    }
    // The report must put the stop where it was: on the servo, which was not running
    // (a stopped process has slept, as the kernel counts it).
    if longest.late_side != monitor::report::LateSide::Servo
        || longest.host.map(|h| h.cause) != Some(monitor::report::OutageCause::Slept)
    {
        t.host_dependent(
            &mut facts,
            format!(
                "the stop is not explained as the servo's: late side {:?}, host {:?}",
                longest.late_side, longest.host
            ),
        )?;
    }
    let from = longest.from_seq as usize;
    facts.detect_ticks = ticks_to_safe_state(&p.trace, from + 1);
    if longest.ticks >= u64::from(m) && facts.detect_ticks.is_none() {
        return Err("no safe state in an outage of M missed commands or more".into());
    }
    if output == "coast" {
        if let Some(d) = coast_drift(&p.trace) {
            if d.residual_um > FREE_FLIGHT_RESIDUAL_UM || d.drift_um > d.bound_um {
                t.host_dependent(
                    &mut facts,
                    format!(
                        "coasting is not free flight: yV {:.3} µm off its line (at most \
                         {FREE_FLIGHT_RESIDUAL_UM}), drift {:.3} µm against the bound {:.3} µm",
                        d.residual_um, d.drift_um, d.bound_um
                    ),
                )?;
            }
            facts.drift_um = Some(d.drift_um);
            facts.bound_um = Some(d.bound_um);
            facts.velocity_um_s = Some(d.velocity_um_s);
        } else {
            t.host_dependent(&mut facts, "no coasting stretch in the trace".into())?;
        }
    } else {
        let t0 = from;
        let y0 = p.trace[t0].y_um;
        let end = (t0 + longest.ticks as usize).min(p.trace.len());
        let drift = p.trace[t0..end]
            .iter()
            .map(|r| (r.y_um - y0).abs())
            .fold(0.0, f64::max);
        facts.drift_um = Some(drift);
    }
    finish_stop_servo(&mut l, st, &p, facts, output)
}

/// The end of a `stop-servo` trial, on any host: the exit code the crash stops call for,
/// and none for a coasting drive.
fn finish_stop_servo(
    l: &mut Child,
    st: std::process::ExitStatus,
    p: &super::checks::PlantRecord,
    mut facts: Facts,
    output: &str,
) -> Result<Facts, String> {
    let exit = facts.exit.clone();
    facts.crash_stops = Some(p.summary.crash_stops);
    let want = if p.summary.crash_stops > 0 { 16 } else { 0 };
    if st.code() != Some(want) {
        return Err(format!(
            "the run ended with {exit} after {} crash stops, expected exit {want}: {}",
            p.summary.crash_stops,
            last_lines(&l.stderr())
        ));
    }
    // Without protection (hold) an outage may well end at a crash stop: that is what the
    // comparison shows. A coasting drive must not.
    if output == "coast" && p.summary.crash_stops != 0 {
        return Err(format!("{} crash stops", p.summary.crash_stops));
    }
    Ok(facts)
}

/// A hot restart: the servo of a run whose plant keeps running (`servo_exit =
/// "keep-running"`) is killed (SIGKILL) at a random moment; the drive coasts; a new
/// servo-node started by hand after a random wait takes the loop over; the launcher ends
/// with the servo's exit code (12) and the plant's complete report.
fn restart_servo(t: &mut Trial) -> Result<Facts, String> {
    let mut l = t.launch_with("run", "coast", TRIAL_SAMPLES, "keep-running")?;
    let servo = wait_for(t.instance.as_str(), "servo-node", START_LIMIT)?;
    wait_for(t.instance.as_str(), "plant-node", START_LIMIT)?;
    wait_for_ticks(&t.instance, 2_000, START_LIMIT)?;
    let delay = t.delay_ms(0, 100);
    std::thread::sleep(Duration::from_millis(delay));
    signal_pid(servo, libc::SIGKILL);
    let gap = t.delay_ms(5, 50);
    std::thread::sleep(Duration::from_millis(gap));
    let tele = t.arg("telemetry-new.csv");
    // A trace of the run's length: the default (4 000 000 rows, 0.7 GB) is allocated and
    // touched before the servo answers, which takes about 0.3 s here.
    let rows = TRIAL_SAMPLES.to_string();
    let mut again = t.node(
        "servo-node",
        "servo-new",
        &["--cpu", "0", "--trace", &tele, "--trace-capacity", &rows],
    )?;
    expect_exit(&mut again, 0)?;
    let exit = expect_exit(&mut l, 12)?;
    let run = t.dir.join("run");
    let p = plant_record(&run, &protection(Default::default()))?;
    let new: Vec<wire::ServoTelemetry> = wire::trace::read_csv(&t.dir.join("telemetry-new.csv"))
        .map_err(|e| format!("telemetry-new.csv: {e}"))?;
    let first = new.first().ok_or("the new servo answered nothing")?.seq as usize;
    // The drive was in its safe state when the new servo came, and applies its commands
    // from the first one the plant hears (it reconnects every 40 ticks while no servo
    // answers).
    if p.trace[first.saturating_sub(1)].safe_state == wire::SAFE_NONE {
        return Err(format!(
            "no safe state at tick {first}, when the new servo came"
        ));
    }
    let taken = (first..p.trace.len())
        .find(|&k| p.trace[k].miss == 0)
        .ok_or("the new servo's commands never reached the drive")?;
    if p.summary.servo_takeovers < 1 {
        return Err("the plant counted no take-over".into());
    }
    Ok(Facts {
        exit,
        injected_at_ms: delay,
        ticks: Some(p.summary.ticks),
        trips: Some(p.safety.trips),
        detect_ticks: ticks_to_safe_state(&p.trace, first),
        takeover_ticks: Some((taken - first) as u64),
        outage_ticks: Some(
            (taken
                - p.trace[..first]
                    .iter()
                    .rposition(|r| r.miss == 0)
                    .unwrap_or(0)) as u64,
        ),
        ..Facts::default()
    })
}

/// A lockstep plant killed (SIGKILL) under a running servo, and a new plant started: the
/// servo sees the new run id, resynchronises and answers the new plant to its end.
fn restart_plant(t: &mut Trial) -> Result<Facts, String> {
    let tele = t.arg("telemetry.csv");
    let summary = t.arg("servo.json");
    let mut servo = t.node(
        "servo-node",
        "servo",
        &[
            "--plant-loss",
            "wait",
            "--trace",
            &tele,
            "--summary",
            &summary,
        ],
    )?;
    let mut first = t.node("plant-node", "plant-a", &["--clock", "lockstep"])?;
    wait_for_ticks(&t.instance, 100, START_LIMIT)?;
    let delay = t.delay_ms(0, 100);
    std::thread::sleep(Duration::from_millis(delay));
    first.signal(libc::SIGKILL);
    first.wait(END_LIMIT)?;
    let samples = LOCKSTEP_SAMPLES.to_string();
    let (truth, plant_json) = (t.arg("truth.csv"), t.arg("plant.json"));
    let mut second = t.node(
        "plant-node",
        "plant-b",
        &[
            "--clock",
            "lockstep",
            "--samples",
            &samples,
            "--trace",
            &truth,
            "--summary",
            &plant_json,
        ],
    )?;
    let exit = expect_exit(&mut second, 0)?;
    expect_exit(&mut servo, 0)?;
    let p = plant_record(&t.dir, &protection(Default::default()))?;
    if p.summary.answered != p.summary.ticks {
        return Err(format!(
            "the new plant had {} of {} ticks answered",
            p.summary.answered, p.summary.ticks
        ));
    }
    let (_, tele) = servo_record(&t.dir)?;
    let restarts = tele.last().map_or(0, |m| m.plant_restarts_total);
    if restarts < 1 {
        return Err("the servo counted no plant restart".into());
    }
    Ok(Facts {
        exit,
        injected_at_ms: delay,
        ticks: Some(p.summary.ticks),
        restarts: Some(restarts),
        ..Facts::default()
    })
}

/// A lockstep plant publishes one non-finite measurement at a random tick: the servo
/// refuses it at its edge, counts it, and every command stays finite.
fn nonfinite_sample(t: &mut Trial) -> Result<Facts, String> {
    let k = t.rng.gen_range(100..LOCKSTEP_SAMPLES - 100);
    let (tele, summary) = (t.arg("telemetry.csv"), t.arg("servo.json"));
    let mut servo = t.node(
        "servo-node",
        "servo",
        &["--trace", &tele, "--summary", &summary],
    )?;
    let (samples, at) = (LOCKSTEP_SAMPLES.to_string(), k.to_string());
    let (truth, plant_json) = (t.arg("truth.csv"), t.arg("plant.json"));
    let mut plant = t.node(
        "plant-node",
        "plant",
        &[
            "--clock",
            "lockstep",
            "--samples",
            &samples,
            "--inject-nonfinite-sample",
            &at,
            "--trace",
            &truth,
            "--summary",
            &plant_json,
        ],
    )?;
    let exit = expect_exit(&mut plant, 0)?;
    expect_exit(&mut servo, 0)?;
    let p = plant_record(&t.dir, &protection(Default::default()))?;
    let (_, tele) = servo_record(&t.dir)?;
    let refused = tele.last().map_or(0, |m| m.samples_refused_total);
    if refused != 1 {
        return Err(format!("the servo refused {refused} samples, not the one"));
    }
    if p.trace
        .iter()
        .any(|r| !(r.u_vcm_applied_v.is_finite() && r.u_pzt_applied_v.is_finite()))
    {
        return Err("a non-finite input reached the drive".into());
    }
    Ok(Facts {
        exit,
        injected_at_ms: 0,
        injected_at_tick: Some(k),
        ticks: Some(p.summary.ticks),
        refused: Some(refused),
        ..Facts::default()
    })
}

/// A second `launch run` on the instance of a running loop: refused before it starts
/// anything; the running loop is untouched.
fn busy_instance(t: &mut Trial) -> Result<Facts, String> {
    let mut first = t.launch("run", "coast", 24_000)?;
    wait_for(t.instance.as_str(), "plant-node", START_LIMIT)?;
    wait_for_ticks(&t.instance, 2_000, START_LIMIT)?;
    let delay = t.delay_ms(0, 200);
    std::thread::sleep(Duration::from_millis(delay));
    let mut second = t.launch("second", "coast", 24_000)?;
    let code = node_runtime::ExitCode::InstanceBusy as i32;
    let exit = expect_exit(&mut second, code)?;
    let err = second.stderr();
    if !err.contains(t.instance.as_str()) {
        return Err(format!(
            "the refusal does not name the instance: {}",
            last_lines(&err)
        ));
    }
    if t.dir.join("second").exists() {
        return Err("the refused run made a run directory (it started something)".into());
    }
    expect_exit(&mut first, 0)?;
    let run = t.dir.join("run");
    let p = plant_record(&run, &protection(Default::default()))?;
    servo_record(&run)?;
    // Its monitor recorded this run alone (a second run's monitor never joined it); on
    // two cores the refused process's start-up may cost it CPU time, and it counts what
    // that made it lose.
    let m = crate::report::MonitorBrief::read(&run.join("monitor"))?;
    Ok(Facts {
        exit,
        injected_at_ms: delay,
        ticks: Some(p.summary.ticks),
        monitor_lost: Some(m.lost),
        ..Facts::default()
    })
}
