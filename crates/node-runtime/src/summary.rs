//! Result files: checked before a run, written atomically after it.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::ArgError;

/// A result file must be able to appear where asked: its folder exists, and it is not
/// a folder itself (checked before the run, not after it). `flag` names the option in
/// the error (`--trace`).
pub fn check_output_path(flag: &str, path: &Path) -> Result<(), ArgError> {
    let field = format!("{flag} {}", path.display());
    if path.is_dir() {
        return Err(ArgError::invalid(field, "is a folder: give a file name"));
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(ArgError::invalid(
            field,
            format!("folder {} does not exist", dir.display()),
        ));
    }
    Ok(())
}

/// Writes `bytes` to a temporary file beside `path` (`<path>.partial`), then renames it
/// into place: a reader sees the old file, or the whole new one, never half of one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".partial");
    let tmp = PathBuf::from(tmp);
    if let Err(e) = std::fs::write(&tmp, bytes) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}

/// `value` as pretty JSON with a final newline, written atomically ([`write_atomic`]).
pub fn write_json_atomic<T: Serialize + ?Sized>(path: &Path, value: &T) -> std::io::Result<()> {
    let mut text = serde_json::to_string_pretty(value).map_err(std::io::Error::other)?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("node-runtime-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn result_files_must_have_a_folder_to_go_to() {
        let e = check_output_path("--trace", Path::new("/nonexistent-node-rt/t.csv")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--trace /nonexistent-node-rt/t.csv: folder /nonexistent-node-rt does not exist"
        );
        let e = check_output_path("--summary", &std::env::temp_dir()).unwrap_err();
        assert!(
            e.to_string().ends_with("is a folder: give a file name"),
            "{e}"
        );
        check_output_path("--summary", Path::new("in-the-working-dir.json")).unwrap();
    }

    #[test]
    fn a_json_file_appears_whole_and_leaves_no_partial_file() {
        let d = scratch("json");
        let p = d.join("s.json");
        write_json_atomic(&p, &serde_json::json!({"ticks": 3})).unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "{\n  \"ticks\": 3\n}\n"
        );
        assert!(!d.join("s.json.partial").exists());
        // Into a folder that does not exist: an error, and nothing left.
        assert!(write_json_atomic(&d.join("no/s.json"), &1).is_err());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
