//! The output directory of a run: which files in it are rsph's, and what a run does with those
//! of an earlier run before it writes its own.
//!
//! - A new run into a directory that holds rsph files refuses, unless it is asked to overwrite
//!   them: then it removes them — only them: files rsph does not write are never touched.
//! - A restart into the directory of the run it continues (its `config.toml` differs only in
//!   the keys a restart may change) keeps the files and continues them (the series and frames
//!   after the checkpoint are dropped by their writers); the old `summary.json` and
//!   `last_good.rsphck` are removed first. A directory that holds another run is treated as
//!   for a new run.
//!
//! Either way no `summary.json` is left from another run: a run that fails leaves none.

use crate::config::RunConfig;
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// The files of fixed name a run writes.
const FIXED: [&str; 9] = [
    "config.toml",
    "summary.json",
    "diagnostics.csv",
    "frames.pvd",
    "boundary.vtu",
    "boundary_curves.vtu",
    "boundary_surfaces.vtu",
    "checkpoint.rsphck",
    "last_good.rsphck",
];

/// Whether `name` is a file rsph writes into an output directory (or the temporary file of
/// one being written): the names of [`FIXED`], `frame_<digits>.vtu` and
/// `particles_<digits>.csv`, and those of distributed runs: `frame_<digits>.pvtu`,
/// `frame_<digits>_p<digits>.vtu`, `boundary.pvtu` and `boundary_p<digits>.vtu`.
pub(crate) fn is_owned(name: &str) -> bool {
    let name = name.strip_suffix(".tmp").unwrap_or(name);
    let boundary_piece = name
        .strip_prefix("boundary_p")
        .and_then(|n| n.strip_suffix(".vtu"))
        .is_some_and(all_digits);
    FIXED.contains(&name) || name == "boundary.pvtu" || boundary_piece || numbered(name).is_some()
}

fn all_digits(s: &str) -> bool {
    !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit())
}

/// The number of a frame file: `frame_<k>.vtu`, `particles_<k>.csv`, and in distributed runs
/// `frame_<k>.pvtu` and its pieces `frame_<k>_p<rank>.vtu`.
pub(crate) fn numbered(name: &str) -> Option<usize> {
    let piece = |n: &str| -> Option<String> {
        let (k, r) = n.strip_suffix(".vtu")?.split_once("_p")?;
        all_digits(r).then(|| k.to_owned())
    };
    let digits = name
        .strip_prefix("frame_")
        .and_then(|n| {
            n.strip_suffix(".pvtu")
                .map(str::to_owned)
                .or_else(|| piece(n))
                .or_else(|| n.strip_suffix(".vtu").map(str::to_owned))
        })
        .or_else(|| {
            name.strip_prefix("particles_")
                .and_then(|n| n.strip_suffix(".csv"))
                .map(str::to_owned)
        })?;
    if !all_digits(&digits) {
        return None;
    }
    digits.parse().ok()
}

/// The rsph files in `dir`, sorted by name (none when it does not exist).
pub(crate) fn owned_files(dir: &Path) -> Result<Vec<String>> {
    let entries = match std::fs::read_dir(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        r => r.with_context(|| format!("reading output directory {}", dir.display()))?,
    };
    let mut names = Vec::new();
    for entry in entries {
        let entry = entry.with_context(|| format!("reading output directory {}", dir.display()))?;
        let is_file = entry.file_type().map(|t| t.is_file()).unwrap_or(false);
        if let Some(name) = entry.file_name().to_str()
            && is_file
            && is_owned(name)
        {
            names.push(name.to_owned());
        }
    }
    names.sort();
    Ok(names)
}

/// What became of the files of an earlier run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Prepared {
    /// No rsph file is left: the run writes everything anew.
    Fresh,
    /// The directory holds the run a restart continues.
    Continued,
}

/// Makes `dir` ready for the run `config`: deals with the files of an earlier run as the
/// module documentation says (the directory itself is created when the run opens its files). `restart` is the checkpoint a restart reads (never
/// removed, nor is the run's `particles.file`); `overwrite` allows removing another run's
/// files.
///
/// # Errors
/// The directory holds another run's files and `overwrite` is not set (the message lists
/// them), or a file cannot be removed.
pub(crate) fn prepare(
    dir: &Path,
    config: &RunConfig,
    restart: Option<&Path>,
    overwrite: bool,
) -> Result<Prepared> {
    // The checkpoint a restart reads and the particle file the run reads stay, whatever their
    // names, and do not make the directory another run's.
    let keep: Vec<PathBuf> = [restart, config.particles.file.as_deref()]
        .into_iter()
        .flatten()
        .filter_map(|p| std::fs::canonicalize(p).ok())
        .collect();
    let is_kept =
        |name: &str| std::fs::canonicalize(dir.join(name)).is_ok_and(|p| keep.contains(&p));
    let mut owned = owned_files(dir)?;
    owned.retain(|name| !is_kept(name));
    if owned.is_empty() {
        return Ok(Prepared::Fresh);
    }
    if restart.is_some() {
        match same_run(dir, config) {
            Ok(()) => {
                for name in ["summary.json", "last_good.rsphck"] {
                    if owned.iter().any(|n| n == name) {
                        remove(&dir.join(name))?;
                    }
                }
                return Ok(Prepared::Continued);
            }
            Err(why) if !overwrite => bail!(
                "output directory {} holds the files of another run ({why}); give --overwrite \
                 to replace them, or another --out",
                dir.display()
            ),
            Err(_) => {}
        }
    } else if !overwrite {
        bail!(
            "output directory {} holds the files of an earlier run ({}); give --overwrite to \
             replace them, --restart <checkpoint> to continue that run, or another --out",
            dir.display(),
            listing(&owned)
        );
    }
    for name in &owned {
        remove(&dir.join(name))?;
    }
    Ok(Prepared::Fresh)
}

/// Whether the rsph files of `dir` are those of a run that `config` continues: its
/// `config.toml` differs from `config` only in the keys a restart may change.
fn same_run(dir: &Path, config: &RunConfig) -> std::result::Result<(), String> {
    let path = dir.join("config.toml");
    let text = std::fs::read_to_string(&path).map_err(|_| "no readable config.toml".to_owned())?;
    let differences = config
        .restart_differences(&text)
        .map_err(|_| "its config.toml is not valid TOML".to_owned())?;
    if differences.is_empty() {
        return Ok(());
    }
    let keys: Vec<&str> = differences.iter().map(|d| d.key.as_str()).collect();
    Err(format!("its config.toml differs in {}", keys.join(", ")))
}

/// A few of `names`, and how many there are.
fn listing(names: &[String]) -> String {
    let shown: Vec<&str> = names.iter().take(4).map(String::as_str).collect();
    if names.len() > shown.len() {
        format!("{}, … {} files", shown.join(", "), names.len())
    } else {
        shown.join(", ")
    }
}

fn remove(path: &PathBuf) -> Result<()> {
    std::fs::remove_file(path).with_context(|| format!("removing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rsph_owns_its_own_names_only() {
        for name in [
            "config.toml",
            "summary.json",
            "frames.pvd",
            "frames.pvd.tmp",
            "frame_00012.vtu",
            "frame_123456.vtu",
            "particles_00000.csv",
            "checkpoint.rsphck",
            "last_good.rsphck.tmp",
            "boundary.vtu",
            "diagnostics.csv",
            "frame_00012.pvtu",
            "frame_00012_p0003.vtu",
            "boundary.pvtu",
            "boundary_p0001.vtu",
        ] {
            assert!(is_owned(name), "{name}");
        }
        for name in [
            "notes.txt",
            "frame_.vtu",
            "frame_12a.vtu",
            "frame_00012.vtu.bak",
            "my.rsphck",
            "particles.csv",
            "config.toml~",
            "frame_00012_p.vtu",
            "frame_00012_px1.vtu",
            "boundary_p.vtu",
            "frame_00012.pvtu.bak",
        ] {
            assert!(!is_owned(name), "{name}");
        }
        assert_eq!(numbered("frame_00012.vtu"), Some(12));
        assert_eq!(numbered("particles_00003.csv"), Some(3));
        assert_eq!(numbered("frames.pvd"), None);
        assert_eq!(numbered("frame_00012.pvtu"), Some(12));
        assert_eq!(numbered("frame_00007_p0002.vtu"), Some(7));
    }
}
