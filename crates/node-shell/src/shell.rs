//! The one main path of a node binary: the command line parsed (a clap error is its
//! message and exit 2; `--help` and `--version` exit 0), the command run, then its
//! summary line on stdout (unless `--quiet`), its error as one line `NODE: …` on stderr,
//! and its exit code ([`node_runtime::ExitCode`]).
//!
//! A run stopped by SIGINT/SIGTERM ([`crate::stop_flag`]) ended as asked: exit 0, its
//! summary saying so, for every node (plant-node, servo-node, monitor, bridge-node,
//! board-emu, dsa-shim). 130 is the launcher's alone: `launch` reports that *it* was
//! interrupted, as a shell does.

use std::ffi::OsString;
use std::fmt;

use node_runtime::ExitCode;

/// A failed command: its message (one line on stderr) and its exit code.
pub trait Failure: fmt::Display {
    /// The process exit status this failure ends with.
    fn exit_code(&self) -> ExitCode;

    /// The summary line of what ran before the failure (a plant that lost its servo
    /// mid-run), printed as a finished run's is; `None` by default.
    fn partial_summary_line(&self) -> Option<String> {
        None
    }
}

/// A failure that is a message and a code, for commands without an error type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failed {
    /// The exit code.
    pub code: ExitCode,
    /// What failed, in one line.
    pub message: String,
}

impl Failed {
    /// `message` ending with `code`.
    pub fn new(code: ExitCode, message: impl fmt::Display) -> Self {
        Self {
            code,
            message: message.to_string(),
        }
    }

    /// Bad input (exit 2): an argument, a file, the timing.
    pub fn bad_input(message: impl fmt::Display) -> Self {
        Self::new(ExitCode::BadInput, message)
    }

    /// Anything else (exit 1).
    pub fn other(message: impl fmt::Display) -> Self {
        Self::new(ExitCode::Failure, message)
    }
}

impl fmt::Display for Failed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl Failure for Failed {
    fn exit_code(&self) -> ExitCode {
        self.code
    }
}

impl Failure for node_runtime::ArgError {
    fn exit_code(&self) -> ExitCode {
        ExitCode::BadInput
    }
}

/// What a command's run gave the shell to say: the summary line (stdout) or nothing,
/// and how it ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ended {
    line: Option<String>,
    error: Option<String>,
    code: ExitCode,
}

impl Ended {
    /// Done, nothing more to print (exit 0).
    pub fn ok() -> Self {
        Self {
            line: None,
            error: None,
            code: ExitCode::Ok,
        }
    }

    /// Done (exit 0) with this summary line, printed unless `quiet`.
    pub fn with_line(quiet: bool, line: impl FnOnce() -> String) -> Self {
        Self {
            line: (!quiet).then(line),
            ..Self::ok()
        }
    }

    /// Failed with `e`: its message and exit code, and (unless `quiet`) the summary line
    /// of what ran before it.
    pub fn failed(quiet: bool, e: &impl Failure) -> Self {
        Self {
            line: if quiet {
                None
            } else {
                e.partial_summary_line()
            },
            error: Some(e.to_string()),
            code: e.exit_code(),
        }
    }

    /// A run's result: its summary line (unless `quiet`) or its failure.
    pub fn of<S, E: Failure>(
        quiet: bool,
        r: Result<S, E>,
        line: impl FnOnce(&S) -> String,
    ) -> Self {
        match r {
            Ok(s) => Self::with_line(quiet, || line(&s)),
            Err(e) => Self::failed(quiet, &e),
        }
    }

    /// The exit code it ends with.
    pub fn code(&self) -> ExitCode {
        self.code
    }
}

impl<E: Failure> From<Result<(), E>> for Ended {
    fn from(r: Result<(), E>) -> Self {
        match r {
            Ok(()) => Self::ok(),
            Err(e) => Self::failed(true, &e),
        }
    }
}

/// Parses `args` (argv\[0\] first) as `C`; on a clap error prints it (help and version
/// on stdout, a usage error on stderr) and gives the exit code: 0 for `--help` and
/// `--version`, 2 ([`ExitCode::BadInput`]) for a usage error.
pub fn parse<C, I, T>(args: I) -> Result<C, ExitCode>
where
    C: clap::Parser,
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    C::try_parse_from(args).map_err(|e| {
        let _ = e.print();
        if e.use_stderr() {
            ExitCode::BadInput
        } else {
            ExitCode::Ok
        }
    })
}

/// The whole `main` of node `name`: [`parse`], `run`, then what [`Ended`] says (the
/// summary line on stdout, `name: error` on stderr), and the exit code.
pub fn main<C, I, T>(name: &str, args: I, run: impl FnOnce(C) -> Ended) -> std::process::ExitCode
where
    C: clap::Parser,
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match parse::<C, I, T>(args) {
        Ok(c) => c,
        Err(code) => return code.into(),
    };
    let ended = run(cli);
    if let Some(line) = &ended.line {
        println!("{line}");
    }
    if let Some(e) = &ended.error {
        eprintln!("{name}: {e}");
    }
    ended.code.into()
}
