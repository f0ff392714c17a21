//! The one `/proc` process scanner: every live process but this one, with its parent and
//! its command line, and the processes of an instance (those whose command line names
//! `--instance {instance}`: every node and launcher of a run, trial or test).

use std::time::{Duration, Instant};

/// A live process (a zombie is gone but for its parent's wait, and holds nothing: it is
/// never listed).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Process {
    /// Its pid.
    pub pid: i32,
    /// Its parent's pid.
    pub ppid: i32,
    /// Its command line, the executable first.
    pub args: Vec<String>,
}

impl Process {
    /// The command line, its arguments joined by spaces.
    pub fn line(&self) -> String {
        self.args.join(" ")
    }

    /// Whether one of its arguments is `arg` (a node's role: `plant-node`, `monitor`,
    /// `record`, …).
    pub fn has_arg(&self, arg: &str) -> bool {
        self.args.iter().any(|a| a == arg)
    }

    /// Whether its command line names `--instance {instance}`.
    pub fn of_instance(&self, instance: &str) -> bool {
        self.args
            .windows(2)
            .any(|w| w[0] == "--instance" && w[1] == instance)
    }
}

/// Every live process with a command line (kernel threads have none), this one excepted;
/// none when `/proc` cannot be read.
pub fn processes() -> Vec<Process> {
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
        // `stat` after the command name in parentheses: `S ppid …`.
        let Some((state, ppid)) = std::fs::read_to_string(e.path().join("stat"))
            .ok()
            .and_then(|s| {
                let mut f = s.rsplit_once(')')?.1.split_whitespace();
                Some((f.next()?.to_string(), f.next()?.parse::<i32>().ok()?))
            })
        else {
            continue;
        };
        if state.starts_with('Z') {
            continue;
        }
        let mut args: Vec<String> = raw
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        // The command line ends in a NUL.
        if args.last().is_some_and(|a| a.is_empty()) {
            args.pop();
        }
        if args.is_empty() {
            continue;
        }
        out.push(Process { pid, ppid, args });
    }
    out
}

/// The processes whose command line names `--instance {instance}`, this one excepted.
pub fn of_instance(instance: &str) -> Vec<Process> {
    processes()
        .into_iter()
        .filter(|p| p.of_instance(instance))
        .collect()
}

/// The children of `pid`.
pub fn children_of(pid: i32) -> Vec<Process> {
    processes().into_iter().filter(|p| p.ppid == pid).collect()
}

/// Waits at most `limit` for a process of `instance` with the argument `role`
/// (`plant-node`, `servo-node`, `monitor`) to exist; returns its pid.
pub fn wait_for(instance: &str, role: &str, limit: Duration) -> Result<i32, String> {
    let t0 = Instant::now();
    loop {
        if let Some(p) = of_instance(instance).into_iter().find(|p| p.has_arg(role)) {
            return Ok(p.pid);
        }
        if t0.elapsed() > limit {
            return Err(format!("no {role} of instance {instance} within {limit:?}"));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Waits at most `limit` until no process of `instance` is left; past it, kills those
/// left (SIGKILL) and the error lists them.
pub fn wait_none_left(instance: &str, limit: Duration) -> Result<(), String> {
    let t0 = Instant::now();
    loop {
        let left = of_instance(instance);
        if left.is_empty() {
            return Ok(());
        }
        if t0.elapsed() > limit {
            let list: Vec<String> = left
                .iter()
                .map(|p| format!("{} ({})", p.pid, p.line()))
                .collect();
            for p in &left {
                signal_pid(p.pid, libc::SIGKILL);
            }
            return Err(format!(
                "processes of the instance still running after {limit:?}: {}",
                list.join(", ")
            ));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Sends `sig` to `pid`.
pub fn signal_pid(pid: i32, sig: i32) {
    // SAFETY: kill(2) has no memory-safety preconditions.
    unsafe { libc::kill(pid, sig) };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procs::Child;
    use std::path::Path;

    #[test]
    fn a_child_is_found_by_its_instance_its_name_and_its_parent_and_is_gone_once_reaped() {
        let d = std::env::temp_dir().join(format!("launch-scan-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let inst = format!("scan-test-{}", std::process::id());
        // `sh -c SCRIPT NAME ARGS…`: the command line keeps the arguments.
        let args: Vec<String> = [
            "-c",
            "while :; do sleep 0.05; done",
            "plant-node",
            "--instance",
            &inst,
        ]
        .map(String::from)
        .to_vec();
        let mut c = Child::spawn(Path::new("/bin/sh"), &args, &d, "sh").unwrap();
        assert_eq!(
            wait_for(&inst, "plant-node", Duration::from_secs(20)),
            Ok(c.pid())
        );
        let found = of_instance(&inst);
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(found[0].ppid, std::process::id() as i32);
        assert!(found[0]
            .line()
            .ends_with(&format!("plant-node --instance {inst}")));
        assert!(children_of(std::process::id() as i32)
            .iter()
            .any(|p| p.pid == c.pid()));
        assert!(of_instance("scan-test-none").is_empty());
        c.kill();
        assert_eq!(wait_none_left(&inst, Duration::from_secs(5)), Ok(()));
        let _ = std::fs::remove_dir_all(d);
    }
}
