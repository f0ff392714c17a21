//! The scenario's `[servo]` table: a servo of the user's own, any program that speaks the
//! servo's side of the wire contract (`crates/wire/CONTRACT.md`), in servo-node's place.
//!
//! ```toml
//! [servo]
//! command = ["python3", "{scenario_dir}/../../examples/python/pd_servo.py", "--instance", "{instance}"]
//! ready_timeout_s = 20
//! ```
//!
//! The launcher supervises it as it does its own nodes (`launch::procs::Child`: started,
//! stopped with SIGINT and SIGKILL after a grace, its exit code reported, reaped, the
//! instance's shared memory checked), and the plant, the monitor and the report do not
//! change. Its arguments may name:
//!
//! | placeholder | becomes |
//! |---|---|
//! | `{instance}` | the run's iceoryx2 instance name |
//! | `{run_dir}` | the run directory, absolute |
//! | `{scenario_dir}` | the folder of the scenario file, absolute |
//! | `{{`, `}}` | a literal `{`, `}` |
//!
//! The checks at load name the key: an empty command, an unknown placeholder, a program
//! that does not exist or is not executable (one with a `/` is a path, relative to the
//! scenario's folder; one without is looked up on `PATH`), `transport = "inproc"`, and
//! `mode` (an external servo runs its own law).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// `[servo]` of a scenario: the servo is an external program.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoConfig {
    /// The program and its arguments, with placeholders (`{instance}`, `{run_dir}`,
    /// `{scenario_dir}`).
    pub command: Vec<String>,
    /// How long the launcher waits for the servo to be ready (its `command` publisher), s,
    /// in (0, 600]. Default 20.
    #[serde(default = "default_ready_timeout_s")]
    pub ready_timeout_s: f64,
}

fn default_ready_timeout_s() -> f64 {
    20.0
}

/// The longest `ready_timeout_s`, s.
pub const MAX_READY_TIMEOUT_S: f64 = 600.0;

/// The placeholders an argument may name.
pub const PLACEHOLDERS: [&str; 3] = ["instance", "run_dir", "scenario_dir"];

/// The values of the placeholders for one run.
#[derive(Debug, Clone)]
pub struct Values<'a> {
    /// `{instance}`.
    pub instance: &'a str,
    /// `{run_dir}`: `None` at load time (the run directory does not exist yet).
    pub run_dir: Option<&'a Path>,
    /// `{scenario_dir}`.
    pub scenario_dir: &'a Path,
}

/// `arg` with its placeholders replaced; with `values.run_dir` `None`, `{run_dir}` is
/// left as it is. An unknown placeholder or an unmatched brace is an error that says so.
pub fn expand(arg: &str, values: &Values) -> Result<String, String> {
    let mut out = String::new();
    let mut rest = arg;
    while let Some(i) = rest.find(['{', '}']) {
        out += &rest[..i];
        let tail = &rest[i..];
        if let Some(t) = tail.strip_prefix("{{") {
            out.push('{');
            rest = t;
        } else if let Some(t) = tail.strip_prefix("}}") {
            out.push('}');
            rest = t;
        } else if tail.starts_with('}') {
            return Err("a lone `}` (write `}}` for a literal one)".into());
        } else {
            let Some(end) = tail.find('}') else {
                return Err("a `{` without its `}` (write `{{` for a literal one)".into());
            };
            let name = &tail[1..end];
            match name {
                "instance" => out += values.instance,
                "scenario_dir" => out += &values.scenario_dir.to_string_lossy(),
                "run_dir" => match values.run_dir {
                    Some(d) => out += &d.to_string_lossy(),
                    None => out += "{run_dir}",
                },
                _ => {
                    return Err(format!(
                        "unknown placeholder `{{{name}}}`: one of {}",
                        PLACEHOLDERS.map(|p| format!("{{{p}}}")).join(", ")
                    ))
                }
            }
            rest = &tail[end + 1..];
        }
    }
    out += rest;
    Ok(out)
}

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    p.metadata()
        .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// The program `name` (placeholders expanded) names: with a `/`, a path (relative to
/// `scenario_dir`); without, the first executable of that name on `PATH`.
pub fn resolve_program(name: &str, scenario_dir: &Path) -> Result<PathBuf, String> {
    if name.is_empty() {
        return Err("the program is empty".into());
    }
    if name.contains('/') {
        let p = scenario_dir.join(name);
        if !p.exists() {
            return Err(format!("{} does not exist", p.display()));
        }
        if !is_executable(&p) {
            return Err(format!("{} is not an executable file", p.display()));
        }
        return Ok(p);
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| is_executable(p))
        .ok_or_else(|| format!("no program `{name}` on PATH"))
}

/// A `[servo]` table checked at load: the program found, every argument's placeholders
/// known.
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalServo {
    /// The program, resolved.
    pub program: PathBuf,
    /// Its arguments as written (placeholders expanded per run: [`ExternalServo::args_for`]).
    pub templates: Vec<String>,
    /// `{instance}`.
    pub instance: String,
    /// `{scenario_dir}`, absolute.
    pub scenario_dir: PathBuf,
    /// How long the launcher waits for it to be ready.
    pub ready_timeout: std::time::Duration,
}

impl ExternalServo {
    /// The arguments of one run, every placeholder expanded (`{run_dir}` to `run_dir`,
    /// made absolute).
    pub fn args_for(&self, run_dir: &Path) -> Vec<String> {
        let run_dir = std::path::absolute(run_dir).unwrap_or_else(|_| run_dir.to_path_buf());
        let values = Values {
            instance: &self.instance,
            run_dir: Some(&run_dir),
            scenario_dir: &self.scenario_dir,
        };
        // Checked at load: every placeholder is known.
        self.templates
            .iter()
            .map(|a| expand(a, &values).unwrap_or_else(|_| a.clone()))
            .collect()
    }
}

impl ServoConfig {
    /// Checks the table for a scenario of `instance` whose file is in `scenario_dir`; the
    /// error is (dotted key, value, what is allowed).
    pub fn check(
        &self,
        instance: &str,
        scenario_dir: &Path,
    ) -> Result<ExternalServo, (String, String, String)> {
        let scenario_dir =
            std::path::absolute(scenario_dir).unwrap_or_else(|_| scenario_dir.to_path_buf());
        if !(self.ready_timeout_s > 0.0 && self.ready_timeout_s <= MAX_READY_TIMEOUT_S) {
            return Err((
                "servo.ready_timeout_s".into(),
                self.ready_timeout_s.to_string(),
                format!("must be in (0, {MAX_READY_TIMEOUT_S}] s"),
            ));
        }
        let Some(first) = self.command.first() else {
            return Err((
                "servo.command".into(),
                "[]".into(),
                "must name a program and its arguments, e.g. [\"python3\", \"my_servo.py\", \"--instance\", \"{instance}\"]".into(),
            ));
        };
        let values = Values {
            instance,
            run_dir: None,
            scenario_dir: &scenario_dir,
        };
        for (i, a) in self.command.iter().enumerate() {
            expand(a, &values)
                .map_err(|why| (format!("servo.command[{i}]"), format!("{a:?}"), why))?;
        }
        let program_name = expand(first, &values).unwrap_or_default();
        if program_name.contains("{run_dir}") {
            return Err((
                "servo.command[0]".into(),
                format!("{first:?}"),
                "the program cannot be in the run directory (it does not exist yet)".into(),
            ));
        }
        let program = resolve_program(&program_name, &scenario_dir)
            .map_err(|why| ("servo.command[0]".to_string(), format!("{first:?}"), why))?;
        Ok(ExternalServo {
            program,
            templates: self.command[1..].to_vec(),
            instance: instance.to_string(),
            scenario_dir,
            ready_timeout: std::time::Duration::from_secs_f64(self.ready_timeout_s),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(dir: &Path) -> Values<'_> {
        Values {
            instance: "bench-a",
            run_dir: None,
            scenario_dir: dir,
        }
    }

    #[test]
    fn placeholders_expand_and_unknown_ones_are_refused() {
        let d = Path::new("/s");
        let v = values(d);
        assert_eq!(
            expand("--instance={instance}", &v).unwrap(),
            "--instance=bench-a"
        );
        assert_eq!(expand("{scenario_dir}/x.py", &v).unwrap(), "/s/x.py");
        assert_eq!(expand("{run_dir}/t.csv", &v).unwrap(), "{run_dir}/t.csv");
        assert_eq!(expand("{{literal}}", &v).unwrap(), "{literal}");
        let e = expand("{instanse}", &v).unwrap_err();
        assert!(e.contains("{instance}") && e.contains("{instanse}"), "{e}");
        assert!(expand("{instance", &v).unwrap_err().contains("`{{`"));
        assert!(expand("a}b", &v).unwrap_err().contains("`}}`"));
        let run = Values {
            run_dir: Some(Path::new("/r")),
            ..v
        };
        assert_eq!(expand("{run_dir}/t", &run).unwrap(), "/r/t");
    }

    #[test]
    fn the_program_is_found_or_the_error_names_the_key() {
        let here = Path::new(env!("CARGO_MANIFEST_DIR"));
        let ok = ServoConfig {
            command: vec!["sh".into(), "-c".into(), "echo {instance} {run_dir}".into()],
            ready_timeout_s: 20.0,
        };
        let ext = ok.check("i", here).unwrap();
        assert!(ext.program.ends_with("sh"));
        assert_eq!(ext.args_for(Path::new("/r")), ["-c", "echo i /r"]);
        let cases = [
            (vec![], "servo.command"),
            (vec!["no-such-program-here".to_string()], "servo.command[0]"),
            (vec!["./no/such.py".to_string()], "servo.command[0]"),
            (vec!["Cargo.toml".to_string()], "servo.command[0]"),
            (vec!["./Cargo.toml".to_string()], "servo.command[0]"),
            (vec!["sh".into(), "{seed}".into()], "servo.command[1]"),
        ];
        for (command, key) in cases {
            let c = ServoConfig {
                command: command.clone(),
                ready_timeout_s: 20.0,
            };
            let (k, _, why) = c.check("i", here).expect_err(key);
            assert_eq!(k, key, "{command:?}: {why}");
        }
        let slow = ServoConfig {
            ready_timeout_s: 0.0,
            ..ok
        };
        assert_eq!(
            slow.check("i", here).unwrap_err().0,
            "servo.ready_timeout_s"
        );
    }
}
