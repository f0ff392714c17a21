//! The one TOML loader of every configuration file (drive, family, controller, sweep,
//! board, shim, scenario), and the one "`paper` or a file" source of a drive or a
//! controller.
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
//! assert_eq!(Source::parse("paper"), Source::Paper);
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

/// Where a drive or a controller configuration comes from: the paper's built-in one
/// (written `paper`), or a TOML file.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Source {
    /// The built-in configuration of the paper (the `Default` of the config type).
    Paper,
    /// A file.
    File(PathBuf),
}

impl Source {
    /// The name that stands for [`Source::Paper`] wherever a file may be named.
    pub const PAPER: &'static str = "paper";

    /// `paper` or a file (any other text is a path, not checked here).
    pub fn parse(s: &str) -> Source {
        if s == Self::PAPER {
            Source::Paper
        } else {
            Source::File(PathBuf::from(s))
        }
    }

    /// The same source with a relative file taken against `base_dir` (see [`rebase`]).
    pub fn resolve(&self, base_dir: &Path) -> Source {
        match self {
            Source::Paper => Source::Paper,
            Source::File(p) => Source::File(rebase(base_dir, p)),
        }
    }

    /// The file, if it is one.
    pub fn path(&self) -> Option<&Path> {
        match self {
            Source::Paper => None,
            Source::File(p) => Some(p),
        }
    }
}

impl std::str::FromStr for Source {
    type Err = std::convert::Infallible;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(Source::parse(s))
    }
}

/// `paper` or the file's path as text.
impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Source::Paper => f.write_str(Self::PAPER),
            Source::File(p) => write!(f, "{}", p.display()),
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
    fn paper_or_a_file() {
        assert_eq!("paper".parse::<Source>().unwrap(), Source::Paper);
        assert_eq!(Source::Paper.resolve(Path::new("a")), Source::Paper);
        let f = Source::parse("c.toml").resolve(Path::new("a"));
        assert_eq!(f, Source::File(PathBuf::from("a/c.toml")));
        assert_eq!(f.to_string(), "a/c.toml");
        assert_eq!(Source::Paper.to_string(), "paper");
        assert_eq!(Source::Paper.path(), None);
    }
}
