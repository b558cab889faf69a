//! `hess study run`: compute one shard's units into a study directory.
//!
//! ```text
//! OUT/study.json                  the study manifest: fingerprint, cases, units, battery-only references
//! OUT/lock                        an OS lock: shared by every run of this study, exclusive while one sets up
//! OUT/<case>/                     the case's sweep store (sizing::store): lock, meta.json,
//! OUT/<case>/candidates/NsXpY.json    one file per unit, stamped with the study fingerprint and unit id
//! OUT/report/                     the merged report (`hess study merge`, or an unsharded run)
//! ```
//!
//! `study.json` is the same bytes for every run of a study (it holds nothing about the run), so
//! shards starting together on many nodes may all write it. A directory holding another study is
//! refused, naming both.

use super::plan::Plan;
use super::shard::Shard;
use crate::io::atomic::write_atomic;
use crate::sizing::store::{self, Lock, MODEL_VERSION};
use crate::sizing::sweep::{self, CaseInfo, Reference};
use anyhow::{anyhow, bail, Context, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The manifest of a study directory.
pub const STUDY_FILE: &str = crate::io::outdir::STUDY_FILE;
/// Largest `study.json` read: it lists each case (~300 bytes) and its candidates (~10 bytes
/// each), so 64 MiB holds over 100,000 cases of 60 candidates.
pub const MAX_MANIFEST_BYTES: u64 = 64 << 20;
/// The merged report's folder under a study directory (the default of `hess study merge --out`).
pub const REPORT_DIR: &str = "report";

/// `study.json`: what a merge needs without the study file or its inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyManifest {
    pub study: String,
    pub description: String,
    pub fingerprint: String,
    pub model_version: u32,
    pub rule: String,
    pub units: usize,
    pub cases: Vec<CaseManifest>,
}

/// One case of `study.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseManifest {
    pub dir: String,
    #[serde(flatten)]
    pub info: CaseInfo,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
    /// The input fingerprint of the case's store and of each of its unit files.
    pub fingerprint: String,
    pub candidates: Vec<String>,
    /// Estimated CPU of one unit [s] (for naming the shard of a missing unit).
    pub unit_cpu_s: f64,
    pub battery_only: Reference,
}

impl StudyManifest {
    /// The manifest of `plan` (computes the battery-only reference of every case).
    pub fn of(plan: &Plan) -> Result<StudyManifest> {
        let s = &plan.study;
        let refs: Vec<Reference> = s
            .cases
            .par_iter()
            .map(|c| {
                sweep::battery_only(&c.preset, &c.cycle, c.era.as_deref())
                    .with_context(|| format!("{}: battery-only reference", c.label))
            })
            .collect::<Result<_>>()?;
        let cases = s
            .cases
            .iter()
            .enumerate()
            .zip(refs)
            .map(|((i, c), r)| CaseManifest {
                dir: c.dir.clone(),
                info: c.info(),
                variant: c.variant.clone(),
                fingerprint: plan.case_fingerprints[i].clone(),
                candidates: c.candidates.iter().map(|x| x.to_string()).collect(),
                unit_cpu_s: plan
                    .units
                    .iter()
                    .find(|u| u.case == i)
                    .map_or(0.0, |u| u.cpu_s),
                battery_only: r,
            })
            .collect();
        Ok(StudyManifest {
            study: s.name.clone(),
            description: s.description.clone(),
            fingerprint: plan.fingerprint.clone(),
            model_version: MODEL_VERSION,
            rule: s.rule.to_string(),
            units: plan.units.len(),
            cases,
        })
    }

    /// "study `smoke` (fingerprint …, 162 units)".
    pub fn describe(&self) -> String {
        format!(
            "study `{}` (fingerprint {}, {} units, model version {})",
            self.study, self.fingerprint, self.units, self.model_version
        )
    }

    /// The manifest in `dir`: `Ok(None)` if there is none.
    pub fn read(dir: &Path) -> Result<Option<StudyManifest>> {
        let path = dir.join(STUDY_FILE);
        let Some(text) = crate::io::read_stored_text(&path, MAX_MANIFEST_BYTES, "study manifest")?
        else {
            return Ok(None);
        };
        let f: Stamped = serde_json::from_str(&text)
            .with_context(|| format!("{} is not a study manifest", path.display()))?;
        let Some(digest) = &f.digest else {
            bail!(
                "{}: has no digest of its content (written by an older hess): run `hess study run` again",
                path.display()
            );
        };
        if f.manifest.digest()? != *digest {
            bail!(
                "{}: its content does not match its digest {digest} (edited since it was written): run `hess study run` again to rewrite it",
                path.display()
            );
        }
        Ok(Some(f.manifest))
    }

    /// SHA-256 (first 16 bytes, hex) of this manifest's compact JSON.
    fn digest(&self) -> Result<String> {
        use sha2::{Digest, Sha256};
        let json = serde_json::to_string(self)?;
        Ok(Sha256::digest(json.as_bytes())[..16]
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect())
    }

    /// The text of `study.json`: this manifest and its digest.
    pub fn bytes(&self) -> Result<Vec<u8>> {
        let stamped = Stamped {
            manifest: self.clone(),
            digest: Some(self.digest()?),
        };
        let mut s = serde_json::to_string_pretty(&stamped)?;
        s.push('\n');
        Ok(s.into_bytes())
    }
}

/// `study.json` as written: the manifest and the digest of its content, so a hand-edited
/// manifest is refused by `study merge` (and rewritten by `study run`).
#[derive(Serialize, Deserialize)]
struct Stamped {
    #[serde(flatten)]
    manifest: StudyManifest,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    digest: Option<String>,
}

/// A study directory in use by this run: its lock held shared until the value is dropped.
pub struct StudyDir {
    pub dir: PathBuf,
    _lock: File,
}

impl StudyDir {
    /// Claim `out` for the study of `manifest`: set it up if new, check it if not; refused if it
    /// holds another study.
    pub fn open(out: &Path, manifest: &StudyManifest) -> Result<StudyDir> {
        std::fs::create_dir_all(out)
            .with_context(|| format!("cannot create directory {}", out.display()))?;
        let lock_path = out.join(store::LOCK_FILE);
        let lock = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .with_context(|| format!("cannot open the lock file {}", lock_path.display()))?;
        let refuse = |old: &StudyManifest| {
            anyhow!(
                "{} holds the results of {}, not of this {}: choose another --out, or delete the directory to start over",
                out.display(),
                old.describe(),
                manifest.describe()
            )
        };
        if store::try_lock(&lock, &lock_path, Lock::Exclusive)? {
            match StudyManifest::read(out) {
                Ok(Some(old)) if old.fingerprint != manifest.fingerprint => {
                    return Err(refuse(&old))
                }
                Ok(Some(old)) if old == *manifest => {}
                // a FIFO or device there: an error, never written through
                Err(e)
                    if matches!(
                        e.downcast_ref::<crate::io::ReadError>(),
                        Some(crate::io::ReadError::NotRegular { .. })
                    ) =>
                {
                    return Err(e)
                }
                // new, damaged, or of an older layout: (re)write it
                _ => write_atomic(&out.join(STUDY_FILE), &manifest.bytes()?)?,
            }
            if !store::wait_shared(&lock, &lock_path)? {
                bail!(
                    "{}: another hess run took the directory over while this one set it up",
                    out.display()
                );
            }
        } else if !store::wait_shared(&lock, &lock_path)? {
            bail!(
                "{}: another hess run has held the directory exclusively for over {} s; is it stopped?",
                out.display(),
                store::SETUP_WAIT.as_secs()
            );
        }
        // shared lock held: the manifest every current user agreed to
        match StudyManifest::read(out)? {
            Some(m) if m.fingerprint == manifest.fingerprint => {}
            Some(m) => return Err(refuse(&m)),
            None => bail!(
                "{} is in use by another hess run but has no {STUDY_FILE} (deleted?); wait for it to end, or choose another --out",
                out.display()
            ),
        }
        Ok(StudyDir {
            dir: out.to_path_buf(),
            _lock: lock,
        })
    }
}

/// How a run went: `hess study run --json`.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    pub study: String,
    pub fingerprint: String,
    pub shard: String,
    /// Where the shard came from (`--shard 1/4`, the Slurm array task, …).
    pub shard_source: String,
    pub dir: String,
    pub units_total: usize,
    pub units_in_shard: usize,
    pub computed: usize,
    /// Found finished on disk (an earlier run, or another shard).
    pub reused: usize,
    /// The plan's estimate of the computed units' CPU [s].
    pub estimated_cpu_s: f64,
    /// Their measured solve time: thread CPU time, and wall time [s].
    pub compute_cpu_s: f64,
    pub compute_wall_s: f64,
    /// Wall time the solver threads spent around the solves [s]: writing the unit files (and
    /// looking for one another shard may have written meanwhile).
    pub store_wall_s: f64,
    /// `store_wall_s` / solve wall time [%]: what the engine adds to each unit.
    pub unit_overhead_pct: f64,
    /// The wait at the end for the last files to reach the disk [s] (once per run).
    pub flush_wait_s: f64,
    /// From the start of the run (study loaded) to its end [s]; `setup_s` of it before the first
    /// solve (study directory, stores, scans, references) and `flush_wait_s` after the last.
    pub wall_s: f64,
    pub setup_s: f64,
    pub threads: usize,
    /// Peak resident memory of the process [MiB].
    pub peak_rss_mib: f64,
    /// Files of the merged report (an unsharded run only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub report_files: Vec<String>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// Peak resident memory of this process [MiB].
pub fn peak_rss_mib() -> f64 {
    #[cfg(unix)]
    {
        // SAFETY: `ru` is a valid, writable rusage for the duration of the call.
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) } == 0 {
            // kilobytes on Linux
            return ru.ru_maxrss as f64 / 1024.0;
        }
    }
    0.0
}

/// Compute the units of `shard` of `plan` into `out` (files only; the report is the merge's).
pub fn run(
    plan: &Plan,
    out: &Path,
    shard: Shard,
    shard_source: &str,
    progress: bool,
) -> Result<RunReport> {
    run_with(
        plan,
        out,
        shard,
        shard_source,
        progress,
        &sweep::Hook::default(),
    )
}

/// [`run`] reporting each finished unit to `hook` (the Python API).
pub fn run_with(
    plan: &Plan,
    out: &Path,
    shard: Shard,
    shard_source: &str,
    progress: bool,
    hook: &sweep::Hook,
) -> Result<RunReport> {
    let start = Instant::now();
    let manifest = StudyManifest::of(plan)?;
    // before the directory is claimed: a sizing store's or a comparison's is refused, not
    // written into (its files would sit beside the units and the merged report)
    crate::io::outdir::refuse_foreign(out, "hess study run", crate::io::outdir::RunKind::Study)?;
    let _dir = StudyDir::open(out, &manifest)?;
    let mine = plan.units_of(shard);
    // this shard's candidates, per case
    let mut by_case: Vec<Vec<usize>> = vec![Vec::new(); plan.study.cases.len()];
    for u in &mine {
        by_case[u.case].push(u.candidate);
    }
    let mut jobs = Vec::new();
    let mut refs = Vec::new();
    let mut est = Vec::new();
    for (i, ks) in by_case.iter().enumerate() {
        if ks.is_empty() {
            continue;
        }
        let case = plan.study.cases[i].clone();
        let job = sweep::open_job(case, out, false, Some(&plan.fingerprint), Some(ks))?;
        refs.push(manifest.cases[i].battery_only.clone());
        est.push((job.pending(), manifest.cases[i].unit_cpu_s));
        jobs.push(job);
    }
    let setup_s = start.elapsed().as_secs_f64();
    let stats = sweep::compute_with(&mut jobs, &refs, progress, hook)?;
    let computed: usize = stats.computed.iter().sum();
    let estimated: f64 = stats
        .computed
        .iter()
        .zip(&est)
        .map(|(&n, &(_, cpu))| n as f64 * cpu)
        .sum();
    let warnings: Vec<String> = jobs.iter().flat_map(|j| j.warnings.clone()).collect();
    Ok(RunReport {
        study: plan.study.name.clone(),
        fingerprint: plan.fingerprint.clone(),
        shard: shard.to_string(),
        shard_source: shard_source.to_string(),
        dir: out.display().to_string(),
        units_total: plan.units.len(),
        units_in_shard: mine.len(),
        computed,
        reused: mine.len() - computed,
        estimated_cpu_s: estimated,
        compute_cpu_s: stats.compute_cpu_s,
        compute_wall_s: stats.compute_wall_s,
        store_wall_s: stats.store_wall_s,
        unit_overhead_pct: if stats.compute_wall_s > 0.0 {
            100.0 * stats.store_wall_s / stats.compute_wall_s
        } else {
            0.0
        },
        flush_wait_s: stats.flush_wait_s,
        wall_s: start.elapsed().as_secs_f64(),
        setup_s,
        threads: rayon::current_num_threads(),
        peak_rss_mib: peak_rss_mib(),
        report_files: Vec::new(),
        warnings,
    })
}
