//! One child process: started from an executable with its stdout (and stderr) in files
//! of a directory, signalled while it has not been reaped, polled, waited for with a
//! limit, and killed and reaped on drop.

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use super::scan::signal_pid;

/// How often [`Child::wait`] looks at the child.
const WAIT_POLL: Duration = Duration::from_millis(2);

/// Where a child's stderr goes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Stderr {
    /// Into `{name}.err` beside `{name}.out` (the default).
    #[default]
    File,
    /// Onto this process's own stderr (the supervisor's children: their messages are the
    /// launcher's).
    Inherit,
}

/// How a child is started, beside its executable, arguments and log files.
#[derive(Debug, Clone, Copy, Default)]
pub struct Options {
    /// Where its stderr goes (default: its `.err` file).
    pub stderr: Stderr,
    /// The signal the kernel sends it when this process dies (`PR_SET_PDEATHSIG`; default:
    /// none).
    pub parent_death_signal: Option<i32>,
}

/// Why a child did not start.
#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    /// A log file could not be created.
    #[error("cannot create {}: {source}", path.display())]
    Log {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The executable did not start.
    #[error("cannot start {} {}: {source}", exe.display(), args.join(" "))]
    Start {
        /// The executable.
        exe: PathBuf,
        /// Its arguments.
        args: Vec<String>,
        /// Why.
        source: std::io::Error,
    },
}

/// How a child ended, as the launcher and the fault report say it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// It exited with this code.
    Code(i32),
    /// A signal ended it.
    Signal(i32),
    /// Neither (not seen on Linux).
    Other,
}

impl Ended {
    /// How `st` ended.
    pub fn of(st: ExitStatus) -> Ended {
        use std::os::unix::process::ExitStatusExt;
        match (st.code(), st.signal()) {
            (Some(c), _) => Ended::Code(c),
            (None, Some(s)) => Ended::Signal(s),
            _ => Ended::Other,
        }
    }

    /// The fault report's short form: `exit 12`, `signal 9`, `unknown`.
    pub fn short(self) -> String {
        match self {
            Ended::Code(c) => format!("exit {c}"),
            Ended::Signal(s) => format!("signal {s}"),
            Ended::Other => "unknown".into(),
        }
    }
}

impl std::fmt::Display for Ended {
    /// The launcher's form: `exit code 12`, `killed by signal 9`, `ended`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Ended::Code(c) => write!(f, "exit code {c}"),
            Ended::Signal(s) => write!(f, "killed by signal {s}"),
            Ended::Other => f.write_str("ended"),
        }
    }
}

/// A child process and the files its output goes to. Dropped while it runs, it is
/// killed (SIGKILL) and reaped.
#[derive(Debug)]
pub struct Child {
    what: String,
    out: PathBuf,
    err: Option<PathBuf>,
    child: std::process::Child,
    status: Option<ExitStatus>,
}

impl Child {
    /// Starts `exe args…` as `name`, stdin from /dev/null, stdout into `dir/{name}.out`
    /// and stderr into `dir/{name}.err`.
    pub fn spawn(exe: &Path, args: &[String], dir: &Path, name: &str) -> Result<Child, SpawnError> {
        Child::spawn_with(exe, args, dir, name, Options::default())
    }

    /// [`Child::spawn`] with [`Options`].
    pub fn spawn_with(
        exe: &Path,
        args: &[String],
        dir: &Path,
        name: &str,
        opts: Options,
    ) -> Result<Child, SpawnError> {
        let file = |ext: &str| {
            let path = dir.join(format!("{name}.{ext}"));
            std::fs::File::create(&path)
                .map(|f| (f, path.clone()))
                .map_err(|source| SpawnError::Log { path, source })
        };
        let (out_file, out) = file("out")?;
        let mut cmd = Command::new(exe);
        cmd.args(args).stdin(Stdio::null()).stdout(out_file);
        let err = match opts.stderr {
            Stderr::File => {
                let (err_file, err) = file("err")?;
                cmd.stderr(err_file);
                Some(err)
            }
            Stderr::Inherit => None,
        };
        if let Some(sig) = opts.parent_death_signal {
            // SAFETY: prctl is async-signal-safe; nothing else runs between fork and exec.
            unsafe {
                cmd.pre_exec(move || {
                    libc::prctl(libc::PR_SET_PDEATHSIG, sig);
                    Ok(())
                });
            }
        }
        let child = cmd.spawn().map_err(|source| SpawnError::Start {
            exe: exe.to_path_buf(),
            args: args.to_vec(),
            source,
        })?;
        Ok(Child {
            what: name.to_string(),
            out,
            err,
            child,
            status: None,
        })
    }

    /// What it is, for messages (its name: `launch`, `plant-node`, …).
    pub fn what(&self) -> &str {
        &self.what
    }

    /// The pid.
    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    /// What it wrote on stdout so far.
    pub fn stdout(&self) -> String {
        std::fs::read_to_string(&self.out).unwrap_or_default()
    }

    /// What it wrote on stderr so far (nothing when it went to ours).
    pub fn stderr(&self) -> String {
        self.err
            .as_ref()
            .and_then(|p| std::fs::read_to_string(p).ok())
            .unwrap_or_default()
    }

    /// Sends `sig` unless it has been reaped (its pid may be another's by then).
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

    /// Its exit status if it was reaped already (without looking again).
    pub fn status(&self) -> Option<ExitStatus> {
        self.status
    }

    /// Kills it (SIGKILL) unless it has ended, and reaps it.
    pub fn kill(&mut self) -> Option<ExitStatus> {
        if self.poll().is_none() {
            self.signal(libc::SIGKILL);
            self.status = self.child.wait().ok();
        }
        self.status
    }

    /// Waits at most `limit` for a whole line of its stdout (one that ends in a newline)
    /// that `pick` takes, and gives what `pick` made of it (the first such line). Fails,
    /// saying what it wrote, when the child ends without one or the limit passes (the
    /// child is then left running: its owner decides).
    pub fn wait_for_stdout<T>(
        &mut self,
        limit: Duration,
        mut pick: impl FnMut(&str) -> Option<T>,
    ) -> Result<T, String> {
        let t0 = Instant::now();
        loop {
            let ended = self.poll().is_some();
            let out = self.stdout();
            // Only whole lines: the child may be writing the last one now.
            let whole = out.rfind('\n').map_or("", |end| &out[..end]);
            if let Some(v) = whole.lines().find_map(&mut pick) {
                return Ok(v);
            }
            if ended || t0.elapsed() > limit {
                return Err(format!(
                    "{} {} without the line looked for; stdout:\n{out}\nstderr:\n{}",
                    self.what,
                    if ended { "ended" } else { "ran past the limit" },
                    self.stderr()
                ));
            }
            std::thread::sleep(WAIT_POLL);
        }
    }

    /// Waits at most `limit` for it to end; past it, kills it and says so.
    pub fn wait(&mut self, limit: Duration) -> Result<ExitStatus, String> {
        let t0 = Instant::now();
        loop {
            if let Some(st) = self.poll() {
                return Ok(st);
            }
            if t0.elapsed() > limit {
                self.kill();
                return Err(format!(
                    "{} did not end within {limit:?}: killed",
                    self.what
                ));
            }
            std::thread::sleep(WAIT_POLL);
        }
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        // Whatever path its owner took, nothing is left running or unreaped behind it.
        self.kill();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("launch-procs-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn sh(script: &str) -> Vec<String> {
        vec!["-c".into(), script.into()]
    }

    #[test]
    fn a_child_writes_its_logs_and_its_exit_code_is_seen() {
        let d = scratch("logs");
        let mut c = Child::spawn(
            Path::new("/bin/sh"),
            &sh("echo out; echo err >&2; exit 3"),
            &d,
            "x",
        )
        .unwrap();
        let st = c.wait(Duration::from_secs(20)).unwrap();
        assert_eq!(Ended::of(st), Ended::Code(3));
        assert_eq!(Ended::of(st).short(), "exit 3");
        assert_eq!(Ended::of(st).to_string(), "exit code 3");
        assert_eq!(c.stdout(), "out\n");
        assert_eq!(c.stderr(), "err\n");
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn a_child_past_its_limit_is_killed_and_a_dropped_one_is_reaped() {
        let d = scratch("kill");
        let mut c = Child::spawn(Path::new("/bin/sleep"), &["30".into()], &d, "s").unwrap();
        let e = c.wait(Duration::from_millis(50)).unwrap_err();
        assert!(e.contains("s did not end within"), "{e}");
        assert_eq!(Ended::of(c.status().unwrap()), Ended::Signal(libc::SIGKILL));
        assert_eq!(Ended::of(c.status().unwrap()).short(), "signal 9");
        let c = Child::spawn(Path::new("/bin/sleep"), &["30".into()], &d, "t").unwrap();
        let pid = c.pid();
        drop(c);
        // Reaped: the pid is no child of ours any more.
        // SAFETY: waitpid with no status pointer.
        let r = unsafe { libc::waitpid(pid, std::ptr::null_mut(), libc::WNOHANG) };
        assert_eq!(r, -1);
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn a_line_of_stdout_is_waited_for_and_a_child_that_ends_without_it_says_what_it_wrote() {
        let d = scratch("line");
        let mut c = Child::spawn(
            Path::new("/bin/sh"),
            &sh("echo starting; sleep 0.05; echo listening on 42; exec sleep 30"),
            &d,
            "l",
        )
        .unwrap();
        let port = c.wait_for_stdout(Duration::from_secs(20), |l| {
            l.strip_prefix("listening on ")?.parse::<u16>().ok()
        });
        assert_eq!(port, Ok(42));
        assert!(c.poll().is_none(), "still running");
        let mut c = Child::spawn(Path::new("/bin/sh"), &sh("echo nothing else"), &d, "n").unwrap();
        let e = c
            .wait_for_stdout(Duration::from_secs(20), |l| {
                l.strip_prefix("listening").map(str::to_string)
            })
            .unwrap_err();
        assert!(
            e.contains("n ended without the line") && e.contains("nothing else"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn a_missing_executable_is_a_start_error() {
        let d = scratch("missing");
        let e = Child::spawn(Path::new("/nonexistent/exe"), &[], &d, "m").unwrap_err();
        assert!(matches!(e, SpawnError::Start { .. }), "{e}");
        let _ = std::fs::remove_dir_all(d);
    }
}
