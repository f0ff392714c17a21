//! Sharding and merging: `--shard I/N` runs the cases whose number is I − 1 modulo N
//! (round robin, as cargo-nextest's `--partition count:I/N`: long and short seeks spread
//! evenly), and `launch sweep merge` checks that N shards of one grid are all there, once
//! each, and writes what the unsharded sweep writes, byte for byte.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::grid::Grid;
use super::run::CaseRow;

/// Version of the `sweep.json` layout.
pub const SWEEP_FORMAT: u32 = 1;

/// One shard of a sweep: `index` of `count`, 1-based.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 1 ..= count.
    pub index: usize,
    /// Number of shards, >= 1.
    pub count: usize,
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || format!("--shard {s:?}: expected I/N with 1 <= I <= N (e.g. 2/8)");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// Whether case `case` belongs to this shard.
    pub fn holds(&self, case: usize) -> bool {
        case % self.count == self.index - 1
    }

    /// The cases of this shard among `total`, in order.
    pub fn cases(&self, total: usize) -> Vec<usize> {
        (self.index - 1..total).step_by(self.count).collect()
    }
}

/// `sweep.json`: the grid a directory's `cases.csv` belongs to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// [`SWEEP_FORMAT`].
    pub format: u32,
    /// The `launch` version that wrote it.
    pub launch_version: String,
    /// The resolved grid.
    pub grid: Grid,
    /// The shard this directory holds, `None` for a whole sweep.
    pub shard: Option<Shard>,
}

impl Manifest {
    /// The manifest of a sweep (or one shard of it) run by this build.
    pub fn new(grid: Grid, shard: Option<Shard>) -> Self {
        Self {
            format: SWEEP_FORMAT,
            launch_version: env!("CARGO_PKG_VERSION").to_owned(),
            grid,
            shard,
        }
    }
}

/// Why shards could not be merged.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// A file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// `sweep.json` does not parse.
    #[error("{}: {message}", path.display())]
    Manifest {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// `cases.csv` does not parse.
    #[error("{}: {source}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: super::csv::CsvError,
    },
    /// The shards do not make one sweep.
    #[error("merge: {0}")]
    Mismatch(String),
}

/// Reads one shard directory (`sweep.json` and `cases.csv`).
///
/// # Errors
/// [`MergeError`] naming the file.
pub fn read_dir(dir: &Path) -> Result<(Manifest, Vec<CaseRow>), MergeError> {
    let mpath = dir.join(super::files::MANIFEST);
    let text = std::fs::read_to_string(&mpath).map_err(|source| MergeError::Io {
        path: mpath.clone(),
        source,
    })?;
    let manifest: Manifest = serde_json::from_str(&text).map_err(|e| MergeError::Manifest {
        path: mpath.clone(),
        message: e.to_string(),
    })?;
    if manifest.format != SWEEP_FORMAT {
        return Err(MergeError::Manifest {
            path: mpath,
            message: format!(
                "format {} (this build reads format {SWEEP_FORMAT})",
                manifest.format
            ),
        });
    }
    let cpath = dir.join(super::files::CASES);
    let file = std::fs::File::open(&cpath).map_err(|source| MergeError::Io {
        path: cpath.clone(),
        source,
    })?;
    let rows =
        super::csv::read_rows(std::io::BufReader::new(file)).map_err(|source| MergeError::Csv {
            path: cpath,
            source,
        })?;
    Ok((manifest, rows))
}

/// Merges shards: every one of the same grid and shard count, each index once, each
/// holding exactly its cases. Returns the grid and all rows in case order.
///
/// # Errors
/// [`MergeError::Mismatch`] saying which shard is missing, doubled or foreign.
pub fn merge(
    parts: Vec<(PathBuf, Manifest, Vec<CaseRow>)>,
) -> Result<(Grid, Vec<CaseRow>), MergeError> {
    let Some((first_dir, first, _)) = parts.first() else {
        return Err(MergeError::Mismatch("no shard directory given".to_owned()));
    };
    let (first_dir, first) = (first_dir.clone(), first.clone());
    let grid = first.grid.clone();
    let count = match first.shard {
        Some(s) => s.count,
        None => {
            return Err(MergeError::Mismatch(format!(
                "{} holds a whole sweep, not a shard",
                first_dir.display()
            )))
        }
    };
    let mut seen: Vec<Option<PathBuf>> = vec![None; count];
    let mut rows: Vec<Option<CaseRow>> = vec![None; grid.cases];
    for (dir, m, part) in parts {
        let shard = m.shard.ok_or_else(|| {
            MergeError::Mismatch(format!(
                "{} holds a whole sweep, not a shard",
                dir.display()
            ))
        })?;
        if m.grid != grid {
            return Err(MergeError::Mismatch(format!(
                "{} ran another grid than {} (lengths, modes, files or their contents differ)",
                dir.display(),
                first_dir.display()
            )));
        }
        if m.launch_version != first.launch_version {
            return Err(MergeError::Mismatch(format!(
                "{} was written by launch {}, {} by launch {}",
                dir.display(),
                m.launch_version,
                first_dir.display(),
                first.launch_version
            )));
        }
        if shard.count != count {
            return Err(MergeError::Mismatch(format!(
                "{} is shard {shard} of {} shards, {} of {count}",
                dir.display(),
                shard.count,
                first_dir.display()
            )));
        }
        if let Some(other) = &seen[shard.index - 1] {
            return Err(MergeError::Mismatch(format!(
                "shard {shard} given twice: {} and {}",
                other.display(),
                dir.display()
            )));
        }
        seen[shard.index - 1] = Some(dir.clone());
        let expected = shard.cases(grid.cases);
        let got: Vec<usize> = part.iter().map(|r| r.case).collect();
        if got != expected {
            return Err(MergeError::Mismatch(format!(
                "{} (shard {shard}) holds {} rows, not its {} cases in order: an unfinished or \
                 edited shard",
                dir.display(),
                got.len(),
                expected.len()
            )));
        }
        for r in part {
            let i = r.case;
            rows[i] = Some(r);
        }
    }
    let missing: Vec<String> = seen
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(i, _)| format!("{}/{count}", i + 1))
        .collect();
    if !missing.is_empty() {
        return Err(MergeError::Mismatch(format!(
            "shard(s) {} missing",
            missing.join(", ")
        )));
    }
    let rows = rows
        .into_iter()
        .map(|r| r.expect("every shard present with all its cases covers every case"))
        .collect();
    Ok((grid, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_cases_round_robin() {
        let s: Vec<Shard> = (1..=3).map(|i| format!("{i}/3").parse().unwrap()).collect();
        let mut all: Vec<usize> = s.iter().flat_map(|s| s.cases(10)).collect();
        assert_eq!(s[1].cases(10), vec![1, 4, 7]);
        all.sort_unstable();
        assert_eq!(all, (0..10).collect::<Vec<_>>());
        assert!(s[2].holds(8) && !s[2].holds(9));
    }

    #[test]
    fn a_shard_is_i_of_n_with_i_from_one_to_n() {
        assert_eq!("1/1".parse::<Shard>(), Ok(Shard { index: 1, count: 1 }));
        for bad in ["0/2", "3/2", "1/0", "2", "a/b", ""] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.contains("1 <= I <= N"), "{bad}: {e}");
        }
    }
}
