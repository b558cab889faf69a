//! Output directories of the commands that write several files (`compare --out`, `size --out`,
//! `study run --out`): one directory holds one kind of run. A run refuses a directory that
//! belongs to another kind (a study's, a sizing store's, a comparison's), and a rerun removes the files of its own kind it no longer
//! writes (a `trace_3_mpc.csv` of a row that is gone), so no file beside the new ones tells of
//! an old run. Only names of the run's own pattern are ever removed, never a user's file.

use anyhow::{Context, Result};
use std::path::Path;

/// The manifest of a study directory (`hess study run --out`; `study::run::STUDY_FILE`):
/// defined here, where the check of output directories needs it, as `io` uses no other layer.
pub const STUDY_FILE: &str = "study.json";
/// The manifest of a sizing store's scenario directory (`sizing::store::MANIFEST_FILE`).
pub const STORE_MANIFEST_FILE: &str = "meta.json";
/// The file every `hess compare --out` directory holds (the comparison's JSON).
pub const COMPARE_FILE: &str = "compare.json";

/// The kinds of run that own an output directory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunKind {
    /// `hess study run` (a study directory: [`STUDY_FILE`], and a store per case inside).
    Study,
    /// `hess size` (a sizing store: scenario directories with [`STORE_MANIFEST_FILE`]).
    Store,
    /// `hess compare` ([`COMPARE_FILE`] and its CSV, Markdown and traces).
    Compare,
}

/// An output directory that belongs to another kind of run (bad input; `api::error_kind`
/// knows it).
#[derive(Debug, thiserror::Error)]
pub enum ForeignDir {
    #[error("{dir}: is a study directory (it holds {STUDY_FILE}); `{command}` would write beside its units and spoil the merge: choose another --out")]
    Study { dir: String, command: String },
    #[error("{dir}: holds `hess size` results (a scenario directory with {STORE_MANIFEST_FILE}); `{command}` would mix its files with them: choose another --out")]
    Store { dir: String, command: String },
    #[error("{dir}: holds `hess compare` results (it holds {COMPARE_FILE}); `{command}` would mix its files with them: choose another --out")]
    Compare { dir: String, command: String },
}

/// Refuse `dir` as the output of `command`, a run of kind `own`, if it belongs to another kind:
/// a study directory, a sizing store or a comparison's directory. A study directory holds a
/// store per case, so a directory with [`STUDY_FILE`] is a study's whatever else it holds.
pub fn refuse_foreign(dir: &Path, command: &str, own: RunKind) -> Result<(), ForeignDir> {
    let (d, c) = (dir.display().to_string(), command.to_string());
    let study = dir.join(STUDY_FILE).exists();
    if study && own != RunKind::Study {
        return Err(ForeignDir::Study { dir: d, command: c });
    }
    if !study && own != RunKind::Store && is_store(dir) {
        return Err(ForeignDir::Store { dir: d, command: c });
    }
    if own != RunKind::Compare && dir.join(COMPARE_FILE).exists() {
        return Err(ForeignDir::Compare { dir: d, command: c });
    }
    Ok(())
}

/// Whether `dir` holds a sizing store: a scenario directory with a manifest.
fn is_store(dir: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return false;
    };
    entries
        .flatten()
        .any(|e| e.path().join(STORE_MANIFEST_FILE).exists())
        || dir.join(STORE_MANIFEST_FILE).exists()
}

/// Remove the regular files of `dir` whose names start with `prefix` and end with `suffix` but
/// are not in `keep` (the files this run wrote). Returns the names removed, sorted.
pub fn remove_stale(
    dir: &Path,
    prefix: &str,
    suffix: &str,
    keep: &[String],
) -> Result<Vec<String>> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("cannot list {}", dir.display())),
    };
    let mut removed = Vec::new();
    for e in entries {
        let e = e.with_context(|| format!("cannot list {}", dir.display()))?;
        let Some(name) = e.file_name().to_str().map(str::to_string) else {
            continue;
        };
        let ours = name.starts_with(prefix) && name.ends_with(suffix);
        let regular = e.file_type().is_ok_and(|t| t.is_file());
        if ours && regular && !keep.contains(&name) {
            std::fs::remove_file(e.path())
                .with_context(|| format!("cannot remove the stale {}", e.path().display()))?;
            removed.push(name);
        }
    }
    removed.sort();
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_files_of_the_pattern_go_and_others_stay() {
        let d = tempfile::tempdir().unwrap();
        for n in [
            "trace_0_dp.csv",
            "trace_1_mpc.csv",
            "trace_notes.txt",
            "mine.csv",
        ] {
            std::fs::write(d.path().join(n), "x").unwrap();
        }
        let removed = remove_stale(d.path(), "trace_", ".csv", &["trace_0_dp.csv".into()]).unwrap();
        assert_eq!(removed, ["trace_1_mpc.csv"]);
        let mut left: Vec<String> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        left.sort();
        assert_eq!(left, ["mine.csv", "trace_0_dp.csv", "trace_notes.txt"]);
    }

    #[test]
    fn study_and_store_directories_are_refused() {
        let d = tempfile::tempdir().unwrap();
        refuse_foreign(d.path(), "hess compare", RunKind::Compare).unwrap();
        std::fs::create_dir(d.path().join("sedan_cltc_p_2026")).unwrap();
        std::fs::write(d.path().join("sedan_cltc_p_2026/meta.json"), "{}").unwrap();
        let e = refuse_foreign(d.path(), "hess compare", RunKind::Compare)
            .unwrap_err()
            .to_string();
        assert!(e.contains("holds `hess size` results"), "{e}");
        let e = refuse_foreign(d.path(), "hess study run", RunKind::Study)
            .unwrap_err()
            .to_string();
        assert!(e.contains("holds `hess size` results"), "{e}");
        refuse_foreign(d.path(), "hess size", RunKind::Store).unwrap();
        std::fs::write(d.path().join("study.json"), "{}").unwrap();
        // a study's own directory (a store per case inside) is the study's
        refuse_foreign(d.path(), "hess study run", RunKind::Study).unwrap();
        let e = refuse_foreign(d.path(), "hess size", RunKind::Store)
            .unwrap_err()
            .to_string();
        assert!(e.contains("is a study directory"), "{e}");
        // a comparison's directory is the comparison's only
        let c = tempfile::tempdir().unwrap();
        std::fs::write(c.path().join(COMPARE_FILE), "{}").unwrap();
        refuse_foreign(c.path(), "hess compare", RunKind::Compare).unwrap();
        for (command, kind) in [
            ("hess study run", RunKind::Study),
            ("hess size", RunKind::Store),
        ] {
            let e = refuse_foreign(c.path(), command, kind)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("holds `hess compare` results") && e.contains(command),
                "{e}"
            );
        }
    }
}
