//! The one TOML loader of every configuration file (drive, family, controller, sweep,
//! board, shim, scenario), and the one "a built-in name or a file" source of a drive or
//! a controller.
//!
//! [`load`] reads a file and parses it with serde into the caller's raw type;
//! [`parse_str`] parses text. A refusal keeps where it is ([`TomlError`]: the file, the
//! 1-based line and column, toml's own message), so that every crate's error enum wraps
//! it in one variant and prints `path:line:col: message`. Checks of the values stay with
//! each crate. A relative path found in a file is relative to the file's folder:
//! [`rebase`] (and [`Source::resolve`]) joins it.
//!
//! ```
//! use node_runtime::config_file::{parse_str, Source};
//! use std::path::Path;
//!
//! #[derive(serde::Deserialize)]
//! #[serde(deny_unknown_fields)]
//! struct Raw {
//!     samples: u32,
//! }
//! let e = parse_str::<Raw>("\nsampels = 3\n", Some(Path::new("t.toml"))).err().unwrap();
//! assert_eq!((e.line, e.column), (2, 1));
//! assert!(e.to_string().starts_with("t.toml:2:1: unknown field `sampels`"));
//!
//! assert_eq!(Source::parse("paper"), Source::paper());
//! assert_eq!(Source::parse("adaptive").name(), Some("adaptive"));
//! let s = Source::parse("drive.toml").resolve(Path::new("scenarios"));
//! assert_eq!(s.path(), Some(Path::new("scenarios/drive.toml")));
//! ```

use std::fmt;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

/// A TOML text that is not the schema (syntax, unknown or missing key, wrong type), with
/// where toml found it. Shown as `path:line:col: message (at `the line`)`: the line names
/// the key when toml's message names only the value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "{}{line}:{column}: {message}{}",
    path.as_ref().map(|p| format!("{}:", p.display())).unwrap_or_default(),
    if line_text.is_empty() { String::new() } else { format!(" (at `{line_text}`)") }
)]
pub struct TomlError {
    /// The file the text came from (none: text given directly).
    pub path: Option<PathBuf>,
    /// 1-based line of the offending key or value (1 when toml gives no place).
    pub line: usize,
    /// 1-based column, in characters (1 when toml gives no place).
    pub column: usize,
    /// toml's message (names the key, the value or the type expected).
    pub message: String,
    /// The text of that line, trimmed (empty when toml gives no place).
    pub line_text: String,
}

impl TomlError {
    /// The error of `e` over `text` (its span turned into a line and a column).
    pub fn new(e: &toml::de::Error, text: &str, path: Option<&Path>) -> Self {
        let (line, column) = e
            .span()
            .map_or((1, 1), |s| line_column(text, s.start.min(text.len())));
        let line_text = match e.span() {
            Some(_) => text.lines().nth(line - 1).unwrap_or("").trim().to_owned(),
            None => String::new(),
        };
        Self {
            path: path.map(Path::to_path_buf),
            line,
            column,
            message: e.message().trim_end().to_owned(),
            line_text,
        }
    }
}

/// 1-based line and column (in characters) of byte offset `at` of `text`.
fn line_column(text: &str, at: usize) -> (usize, usize) {
    let mut at = at;
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

/// Why a configuration file could not be loaded: unreadable, or not the schema.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not the schema.
    #[error(transparent)]
    Parse(#[from] TomlError),
}

/// Parses TOML `text` into `T`; `path` (the file it came from, if any) is kept in the
/// error.
///
/// # Errors
/// [`TomlError`] with toml's line, column and message.
pub fn parse_str<T: DeserializeOwned>(text: &str, path: Option<&Path>) -> Result<T, TomlError> {
    toml::from_str(text).map_err(|e| TomlError::new(&e, text, path))
}

/// Reads the TOML file `path` and parses it into `T`. Relative paths inside it are the
/// caller's to [`rebase`].
///
/// # Errors
/// [`LoadError::Io`] when it cannot be read, [`LoadError::Parse`] when it is not `T`.
pub fn load<T: DeserializeOwned>(path: &Path) -> Result<T, LoadError> {
    let text = std::fs::read_to_string(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(parse_str(&text, Some(path))?)
}

/// The folder of the configuration file `path`, against which the relative paths found
/// in it are taken (`""`, the working directory, for a bare file name).
pub fn dir_of(path: &Path) -> &Path {
    path.parent().unwrap_or_else(|| Path::new(""))
}

/// A path found in a configuration file, taken against `dir` (the file's folder, see
/// [`dir_of`]) when it is relative; an absolute path is kept.
pub fn rebase(dir: &Path, found: &Path) -> PathBuf {
    if found.is_relative() {
        dir.join(found)
    } else {
        found.to_path_buf()
    }
}

/// Where a drive or a controller configuration comes from: one built into the program,
/// by name (`paper`, the paper's; for a controller also the shipped files, `tuned`,
/// `adaptive`, ...), or a TOML file.
///
/// A name is lowercase ASCII letters, digits, `-` and `_` ([`Source::is_name`]); any
/// other text is a path. A file whose path would read as a name is written `./name`
/// (and printed so). Which names exist is the config type's to say (servo-node's
/// `ControllerConfig::BUILTIN`, plant-node's `DriveConfig`: `paper` only).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Source {
    /// A configuration built into the program, by name.
    Builtin(String),
    /// A file.
    File(PathBuf),
}

impl Source {
    /// The name of the paper's built-in configuration (the `Default` of the config type).
    pub const PAPER: &'static str = "paper";

    /// The paper's built-in configuration.
    pub fn paper() -> Source {
        Source::Builtin(Self::PAPER.to_owned())
    }

    /// Whether `s` reads as the name of a built-in configuration rather than a path:
    /// non-empty, lowercase ASCII letters, digits, `-` and `_` only.
    pub fn is_name(s: &str) -> bool {
        !s.is_empty()
            && s.bytes()
                .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-' || b == b'_')
    }

    /// A built-in name or a file (see [`Source::is_name`]; neither is checked here).
    pub fn parse(s: &str) -> Source {
        if Self::is_name(s) {
            Source::Builtin(s.to_owned())
        } else {
            Source::File(PathBuf::from(s))
        }
    }

    /// The same source with a relative file taken against `base_dir` (see [`rebase`]).
    pub fn resolve(&self, base_dir: &Path) -> Source {
        match self {
            Source::Builtin(n) => Source::Builtin(n.clone()),
            Source::File(p) => Source::File(rebase(base_dir, p)),
        }
    }

    /// The file, if it is one.
    pub fn path(&self) -> Option<&Path> {
        match self {
            Source::Builtin(_) => None,
            Source::File(p) => Some(p),
        }
    }

    /// The built-in name, if it is one.
    pub fn name(&self) -> Option<&str> {
        match self {
            Source::Builtin(n) => Some(n),
            Source::File(_) => None,
        }
    }

    /// Whether it is the paper's built-in configuration.
    pub fn is_paper(&self) -> bool {
        self.name() == Some(Self::PAPER)
    }

    /// The text of built-in `name` in `table` (name, TOML text), or why not: the error
    /// lists the names there are and says how to name a file instead. `kind` names
    /// what is looked up ("controller", "drive").
    ///
    /// # Errors
    /// [`UnknownBuiltin`] when `name` is not in `table`.
    pub fn lookup<'a>(
        kind: &'static str,
        name: &str,
        table: &'a [(&'static str, &'static str)],
    ) -> Result<&'a str, UnknownBuiltin> {
        table
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, text)| *text)
            .ok_or_else(|| UnknownBuiltin {
                kind,
                name: name.to_owned(),
                known: table.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", "),
            })
    }
}

/// A name that is no built-in configuration ([`Source::lookup`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "`{name}` is no built-in {kind} (built in: {known}); a file is named by its path \
     (`{name}.toml`, `./{name}`)"
)]
pub struct UnknownBuiltin {
    /// What was looked up ("controller", "drive").
    pub kind: &'static str,
    /// The name given.
    pub name: String,
    /// The names there are, comma-separated.
    pub known: String,
}

impl std::str::FromStr for Source {
    type Err = std::convert::Infallible;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(Source::parse(s))
    }
}

/// The name, or the file's path as text (`./` before a path that would read as a name,
/// so that the text parses back to the same source).
impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Source::Builtin(n) => f.write_str(n),
            Source::File(p) => match p.to_str() {
                Some(t) if Self::is_name(t) => write!(f, "./{t}"),
                _ => write!(f, "{}", p.display()),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Raw {
        a: u32,
        #[serde(default)]
        b: Option<String>,
    }

    #[test]
    fn the_error_keeps_the_file_line_and_column() {
        let e = parse_str::<Raw>("a = 1\n  b = 2\n", Some(Path::new("d/x.toml"))).unwrap_err();
        assert_eq!(e.path.as_deref(), Some(Path::new("d/x.toml")));
        assert_eq!((e.line, e.column), (2, 7));
        assert!(e.message.contains("string"), "{e}");
        assert!(e.to_string().starts_with("d/x.toml:2:7: "), "{e}");
        assert!(e.to_string().ends_with(" (at `b = 2`)"), "{e}");
        let e = parse_str::<Raw>("a = 1\nzz = 2", None).unwrap_err();
        assert_eq!((e.line, e.column), (2, 1));
        assert!(e.to_string().starts_with("2:1: unknown field `zz`"), "{e}");
        // A missing key: toml points at the table.
        let e = parse_str::<Raw>("", None).unwrap_err();
        assert!(e.message.contains("missing field `a`"), "{e}");
    }

    #[test]
    fn columns_count_characters() {
        assert_eq!(line_column("µµ = x", 6), (1, 5));
        assert_eq!(line_column("a\nµ\n", 4), (2, 2));
        assert_eq!(line_column("ab", 1), (1, 2));
    }

    #[test]
    fn load_names_the_file_it_cannot_read() {
        let e = load::<Raw>(Path::new("/nonexistent/x.toml")).unwrap_err();
        assert!(matches!(e, LoadError::Io { .. }));
        assert!(e
            .to_string()
            .starts_with("cannot read /nonexistent/x.toml: "));
    }

    #[test]
    fn relative_paths_are_taken_against_the_files_folder() {
        assert_eq!(dir_of(Path::new("x.toml")), Path::new(""));
        assert_eq!(
            rebase(dir_of(Path::new("a/s.toml")), Path::new("d.toml")),
            Path::new("a/d.toml")
        );
        assert_eq!(
            rebase(Path::new("a"), Path::new("/d.toml")),
            Path::new("/d.toml")
        );
    }

    #[test]
    fn a_name_or_a_file() {
        assert_eq!("paper".parse::<Source>().unwrap(), Source::paper());
        assert!(Source::paper().is_paper());
        assert_eq!(Source::paper().resolve(Path::new("a")), Source::paper());
        let f = Source::parse("c.toml").resolve(Path::new("a"));
        assert_eq!(f, Source::File(PathBuf::from("a/c.toml")));
        assert_eq!(f.to_string(), "a/c.toml");
        assert_eq!(Source::paper().to_string(), "paper");
        assert_eq!(Source::paper().path(), None);
        let a = Source::parse("robust-notch");
        assert_eq!(a.name(), Some("robust-notch"));
        assert!(!a.is_paper());
        for path in ["./adaptive", "Adaptive", "x.toml", "/abs", "a/b", ""] {
            assert_eq!(
                Source::parse(path),
                Source::File(PathBuf::from(path)),
                "{path}"
            );
        }
        // A file whose path reads as a name prints so that it parses back to the file.
        let bare = Source::File(PathBuf::from("adaptive"));
        assert_eq!(bare.to_string(), "./adaptive");
        assert_eq!(
            Source::parse(&bare.to_string()).path(),
            Some(Path::new("./adaptive"))
        );
    }

    #[test]
    fn an_unknown_name_lists_the_names_there_are() {
        let table = [("paper", ""), ("tuned", "mode = 1")];
        assert_eq!(
            Source::lookup("controller", "tuned", &table),
            Ok("mode = 1")
        );
        let e = Source::lookup("controller", "tunde", &table).unwrap_err();
        assert_eq!(
            e.to_string(),
            "`tunde` is no built-in controller (built in: paper, tuned); a file is named \
             by its path (`tunde.toml`, `./tunde`)"
        );
    }
}
