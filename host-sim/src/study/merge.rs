//! `hess study merge`: read every unit file of a study directory, check that each unit of the
//! study is there exactly once, computed from the right inputs for this study, and assemble the
//! cases' results (selection, Pareto set) exactly as an unsharded run does. A merge never writes
//! into the stores: it reads `study.json` and the unit files only.

use super::run::{StudyManifest, STUDY_FILE};
use super::shard::{partition, Shard};
use crate::sizing::store::{self, CandidateFile, CANDIDATES_DIR, MAX_CANDIDATE_BYTES};
use crate::sizing::sweep::{self, CandidateResult, Rule, ScenarioResult};
use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// A merged study: its manifest and one result per case (run counters zero: a merge computes
/// nothing).
#[derive(Debug, Clone)]
pub struct StudyResult {
    pub manifest: StudyManifest,
    pub cases: Vec<ScenarioResult>,
}

/// The most problems a merge error lists one by one (the count is always given).
const LISTED: usize = 20;

/// Merge the study directory `dir`. `shards`: if given, each missing unit is named with the
/// shard (K/N) that computes it.
pub fn merge(dir: &Path, shards: Option<usize>) -> Result<StudyResult> {
    let manifest = StudyManifest::read(dir)?.with_context(|| {
        format!(
            "{} has no {STUDY_FILE}: not a study directory (`hess study run FILE --out {}` makes one)",
            dir.display(),
            dir.display()
        )
    })?;
    let rule: Rule = manifest
        .rule
        .parse()
        .with_context(|| format!("{}: rule", dir.join(STUDY_FILE).display()))?;
    let mut missing: Vec<(usize, usize)> = Vec::new();
    let mut bad: Vec<String> = Vec::new();
    let mut cases = Vec::new();
    for (ci, c) in manifest.cases.iter().enumerate() {
        // a hand-edited `dir` must not make the merge read from outside the study
        crate::io::check_component(&c.dir, "case directory")
            .with_context(|| format!("{}: case {}", dir.join(STUDY_FILE).display(), ci + 1))?;
        let cand_dir = dir.join(&c.dir).join(CANDIDATES_DIR);
        let mut found: BTreeMap<String, CandidateResult> = BTreeMap::new();
        let entries = match std::fs::read_dir(&cand_dir) {
            Ok(e) => e.collect::<std::io::Result<Vec<_>>>()?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(e).with_context(|| format!("cannot read {}", cand_dir.display())),
        };
        let mut names: Vec<String> = entries
            .iter()
            .filter_map(|e| e.file_name().to_str().map(str::to_string))
            .collect();
        names.sort();
        for name in names {
            // temporary files of a write in progress
            if name.starts_with('.') {
                continue;
            }
            let path = cand_dir.join(&name);
            let Some(stem) = name.strip_suffix(".json") else {
                bad.push(format!("{}: not a unit file", path.display()));
                continue;
            };
            let unit = format!("{}/{stem}", c.dir);
            if !c.candidates.iter().any(|x| x == stem) {
                bad.push(format!(
                    "{}: {unit} is not a unit of this study",
                    path.display()
                ));
                continue;
            }
            match check(&path, c, &unit, stem, &manifest.fingerprint) {
                Ok(r) => {
                    found.insert(stem.to_string(), r);
                }
                Err(why) => bad.push(format!("{}: {why}", path.display())),
            }
        }
        let mut cands = Vec::with_capacity(c.candidates.len());
        for (k, sc) in c.candidates.iter().enumerate() {
            match found.remove(sc) {
                Some(r) => cands.push(r),
                None => missing.push((ci, k)),
            }
        }
        if missing.is_empty() && bad.is_empty() {
            cases.push(sweep::scenario_result(
                &c.info,
                Path::new(&c.dir),
                cands,
                c.battery_only.clone(),
                0,
                rule,
                Vec::new(),
            ));
        }
    }
    if !missing.is_empty() || !bad.is_empty() {
        let mut parts = Vec::new();
        if !missing.is_empty() {
            let of = shards.map(|n| shard_of_units(&manifest, n));
            let names: Vec<String> = missing
                .iter()
                .take(LISTED)
                .map(|&(ci, k)| {
                    let c = &manifest.cases[ci];
                    let id = format!("{}/{}", c.dir, c.candidates[k]);
                    match (&of, shards) {
                        (Some(of), Some(n)) => {
                            format!("{id} (shard {})", Shard { k: of[&(ci, k)], n })
                        }
                        _ => id,
                    }
                })
                .collect();
            parts.push(format!(
                "{} of {} units missing: {}{}",
                missing.len(),
                manifest.units,
                names.join(", "),
                if missing.len() > LISTED { ", …" } else { "" }
            ));
        }
        if !bad.is_empty() {
            parts.push(format!(
                "{} unit file(s) unusable:\n  {}{}",
                bad.len(),
                bad.iter()
                    .take(LISTED)
                    .cloned()
                    .collect::<Vec<_>>()
                    .join("\n  "),
                if bad.len() > LISTED { "\n  …" } else { "" }
            ));
        }
        bail!(
            "{}: {} cannot be merged: {}\nrerun the shards that hold them (`hess study run FILE --out {} --shard K/N` computes only what is missing{})",
            dir.display(),
            manifest.describe(),
            parts.join("; "),
            dir.display(),
            if shards.is_none() && !missing.is_empty() { "; `merge --shards N` names each missing unit's shard" } else { "" }
        );
    }
    Ok(StudyResult { manifest, cases })
}

/// The shard of every unit `(case, candidate)` of the study for `n` shards (the partition of
/// the plan, from the costs `study.json` keeps).
fn shard_of_units(m: &StudyManifest, n: usize) -> BTreeMap<(usize, usize), usize> {
    let ids: Vec<(usize, usize)> = m
        .cases
        .iter()
        .enumerate()
        .flat_map(|(ci, c)| (0..c.candidates.len()).map(move |k| (ci, k)))
        .collect();
    let names: Vec<String> = ids
        .iter()
        .map(|&(ci, k)| format!("{}/{}", m.cases[ci].dir, m.cases[ci].candidates[k]))
        .collect();
    let units: Vec<(&str, f64)> = ids
        .iter()
        .zip(&names)
        .map(|(&(ci, _), id)| (id.as_str(), m.cases[ci].unit_cpu_s))
        .collect();
    ids.into_iter().zip(partition(&units, n)).collect()
}

/// The result in the unit file at `path`, if it is the file of `unit` of this study.
fn check(
    path: &Path,
    c: &super::run::CaseManifest,
    unit: &str,
    sc: &str,
    study: &str,
) -> Result<CandidateResult, String> {
    let text = crate::io::read_stored_text(path, MAX_CANDIDATE_BYTES, "unit file")
        .map_err(|e| store::unprefixed(&e.to_string(), path))?
        .ok_or("disappeared while the merge read it")?;
    let f = CandidateFile::parse(&text)?;
    match &f.fingerprint {
        Some(fp) if *fp == c.fingerprint => {}
        Some(fp) => {
            return Err(format!(
                "computed from other inputs (fingerprint {fp}, the study's {} has {})",
                c.dir, c.fingerprint
            ))
        }
        None => return Err("has no input fingerprint".into()),
    }
    if let Some(s) = &f.study {
        if s != study {
            return Err(format!(
                "written by another study (fingerprint {s}, this study's is {study})"
            ));
        }
    }
    let (scenario, candidate) = (
        f.scenario.as_deref().unwrap_or("?"),
        f.candidate.as_deref().unwrap_or("?"),
    );
    if scenario != c.dir || candidate != sc || f.unit.as_deref().is_some_and(|u| u != unit) {
        return Err(format!(
            "holds unit {}, not {unit}",
            f.unit
                .clone()
                .unwrap_or_else(|| format!("{scenario}/{candidate}"))
        ));
    }
    let r = f.result.ok_or("has no result")?;
    if r.sc != sc {
        return Err(format!("its result is of {}, not {sc}", r.sc));
    }
    Ok(r)
}
