//! The processes of a fault trial: started from the launcher's own executable (which is
//! every node too), found by their instance name in `/proc`, signalled, waited for with
//! a limit, and checked gone.

use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// A process of a trial, with the files its output goes to.
pub struct Proc {
    /// What it is, for messages (`launch`, `plant-node`, …).
    pub what: String,
    err_path: std::path::PathBuf,
    child: Child,
    status: Option<ExitStatus>,
}

impl Proc {
    /// Starts `exe args…` with stdout and stderr into `dir/{name}.out` and `.err`.
    pub fn start(exe: &Path, args: &[String], dir: &Path, name: &str) -> Result<Proc, String> {
        let file = |ext: &str| {
            std::fs::File::create(dir.join(format!("{name}.{ext}")))
                .map_err(|e| format!("cannot create {name}.{ext} in {}: {e}", dir.display()))
        };
        let child = Command::new(exe)
            .args(args)
            .stdin(Stdio::null())
            .stdout(file("out")?)
            .stderr(file("err")?)
            .spawn()
            .map_err(|e| format!("cannot start {} {}: {e}", exe.display(), args.join(" ")))?;
        Ok(Proc {
            what: name.to_string(),
            err_path: dir.join(format!("{name}.err")),
            child,
            status: None,
        })
    }

    /// What it wrote on stderr so far.
    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.err_path).unwrap_or_default()
    }

    /// The pid.
    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    /// Sends `sig` unless it has been reaped.
    pub fn signal(&self, sig: i32) {
        if self.status.is_none() {
            signal_pid(self.pid(), sig);
        }
    }

    /// Its exit status if it has ended (reaping it).
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    /// Waits at most `limit` for it to end; past it, kills it and says so.
    pub fn wait(&mut self, limit: Duration) -> Result<ExitStatus, String> {
        let t0 = Instant::now();
        loop {
            if let Some(st) = self.poll() {
                return Ok(st);
            }
            if t0.elapsed() > limit {
                self.signal(libc::SIGKILL);
                let _ = self.child.wait();
                return Err(format!(
                    "{} did not end within {limit:?}: killed",
                    self.what
                ));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        // A trial that failed half-way leaves nothing running behind it.
        if self.poll().is_none() {
            self.signal(libc::SIGKILL);
            let _ = self.child.wait();
        }
    }
}

/// Sends `sig` to `pid`.
pub fn signal_pid(pid: i32, sig: i32) {
    // SAFETY: kill(2) has no memory-safety preconditions.
    unsafe { libc::kill(pid, sig) };
}

/// The processes whose command line names `--instance {instance}`, as (pid, command
/// line), this one excepted: every node and launcher of a trial's instance.
pub fn processes_of(instance: &str) -> Vec<(i32, String)> {
    let me = std::process::id() as i32;
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return vec![];
    };
    let mut out = vec![];
    for e in dir.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<i32>().ok()) else {
            continue;
        };
        if pid == me {
            continue;
        }
        let Ok(raw) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<&[u8]> = raw.split(|b| *b == 0).collect();
        let names_it = args
            .windows(2)
            .any(|w| w[0] == b"--instance" && w[1] == instance.as_bytes());
        // A zombie (state Z) is gone but for its parent's wait: it holds nothing.
        let zombie = std::fs::read_to_string(e.path().join("stat"))
            .ok()
            .and_then(|s| {
                s.rsplit(')')
                    .next()
                    .map(|r| r.trim_start().starts_with('Z'))
            })
            .unwrap_or(false);
        if names_it && !zombie {
            let line = args
                .iter()
                .map(|a| String::from_utf8_lossy(a))
                .collect::<Vec<_>>()
                .join(" ");
            out.push((pid, line.trim().to_string()));
        }
    }
    out
}

/// Waits at most `limit` for a process of `instance` whose command line contains
/// `role` (`plant-node`, `servo-node`, `monitor`) to exist; returns its pid.
pub fn wait_for(instance: &str, role: &str, limit: Duration) -> Result<i32, String> {
    let t0 = Instant::now();
    loop {
        let role_arg = format!(" {role} ");
        if let Some((pid, _)) = processes_of(instance)
            .into_iter()
            .find(|(_, line)| format!(" {line} ").contains(&role_arg))
        {
            return Ok(pid);
        }
        if t0.elapsed() > limit {
            return Err(format!("no {role} of instance {instance} within {limit:?}"));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Waits at most `limit` until no process of `instance` is left; the error lists them.
pub fn wait_none_left(instance: &str, limit: Duration) -> Result<(), String> {
    let t0 = Instant::now();
    loop {
        let left = processes_of(instance);
        if left.is_empty() {
            return Ok(());
        }
        if t0.elapsed() > limit {
            let list: Vec<String> = left.iter().map(|(p, l)| format!("{p} ({l})")).collect();
            for (pid, _) in &left {
                signal_pid(*pid, libc::SIGKILL);
            }
            return Err(format!(
                "processes of the instance still running after {limit:?}: {}",
                list.join(", ")
            ));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The exit code, or `signal N`.
pub fn describe(st: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (st.code(), st.signal()) {
        (Some(c), _) => format!("exit {c}"),
        (None, Some(s)) => format!("signal {s}"),
        _ => "unknown".into(),
    }
}

/// Waits at most `limit` until the plant of `instance` has published `ticks` truths
/// (from when this is called), watching its truth service as the monitor does (a probe
/// node, not one of the loop's, so the instance guard does not count it).
pub fn wait_for_ticks(
    instance: &wire::Instance,
    ticks: u64,
    limit: Duration,
) -> Result<(), String> {
    use loop_ipc::services::{create_node, LOOP_BUFFER};
    let fail = |e: &dyn std::fmt::Display| format!("watching instance {instance}: {e}");
    let node = create_node("probe", instance).map_err(|e| fail(&e))?;
    // The recorder's truth tap alone: no subscriber on the loop's other topics.
    let sub = loop_ipc::Tap::<wire::PlantTruth>::open(&node, instance, LOOP_BUFFER)
        .map_err(|e| fail(&e))?;
    let t0 = Instant::now();
    let mut seen = 0;
    while seen < ticks {
        match sub.receive() {
            Ok(Some(_)) => seen += 1,
            Ok(None) => std::thread::sleep(Duration::from_micros(200)),
            Err(e) => return Err(fail(&format!("{e:?}"))),
        }
        if t0.elapsed() > limit {
            return Err(format!(
                "the plant of instance {instance} published {seen} of {ticks} ticks within {limit:?}"
            ));
        }
    }
    Ok(())
}
