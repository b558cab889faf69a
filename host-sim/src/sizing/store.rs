//! The result store of `hess size`: one directory per scenario, `OUT/<vehicle>_<cycle>_<era>/`,
//! holding
//! - `lock`: an OS file lock (`flock`, via fs4). Every run holds it *shared* while it works; a run
//!   that finds the directory unused takes it *exclusively* for the moment it needs to check or
//!   set up the manifest (and, for `--fresh`, to clear the old results), then shares it. The OS
//!   drops the lock when its process ends, however it ends, so a killed run never blocks later
//!   ones. The file itself carries nothing and is never deleted (deleting a lock file others hold
//!   open would split the lock).
//! - `meta.json`: the manifest — the input [`fingerprint`] the directory belongs to, and which run
//!   (pid, host) set it up last.
//! - `candidates/NsXpY.json`: one finished candidate each, written atomically, carrying the
//!   fingerprint, the scenario and the candidate id; all three are checked whenever the file is
//!   reused, so a stale, copied or damaged file is reported and recomputed, never used.
//! - `summary.json`, `candidates.csv`: written by the sweep when every candidate is done.
//!
//! Runs with the same fingerprint may share a directory at any time (shards of one sweep): each
//! skips what is already on disk, and two runs finishing one candidate write identical bytes.
//! A study (`crate::study`) names its directories itself ([`Store::open_named`]) and stamps its
//! candidate files with the study's fingerprint and the unit id ([`Store::for_study`]).
//!
//! Durability: a candidate file is renamed into place complete (a reader, a kill or a concurrent
//! run never sees half of one), and flushed to disk ([`flush_file`]) by the sweep's background
//! flusher thread rather than by the thread that computed it: an `fsync` costs milliseconds on
//! a busy or networked file system, as much as a small candidate's compute, and the solver
//! threads need not wait for it. A run ends only once every file it wrote is flushed; a machine
//! crash may lose or truncate the files not yet flushed, which the next run finds missing or
//! damaged, reports and computes again.

use crate::config::Preset;
use crate::cycle::Cycle;
use crate::plant::supercap::ScConfig;
use crate::sizing::sweep::CandidateResult;
use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The version of the sweep's numbers. Bump it whenever a code change alters any candidate's
/// result (the golden-digest test below fails then): it is part of every [`fingerprint`], so
/// results of the old code are not reused.
pub const MODEL_VERSION: u32 = 1;

/// The OS lock of a scenario directory.
pub const LOCK_FILE: &str = "lock";
/// The manifest of a scenario directory.
pub const MANIFEST_FILE: &str = crate::io::outdir::STORE_MANIFEST_FILE;
/// The folder of the per-candidate files.
pub const CANDIDATES_DIR: &str = "candidates";
/// Largest candidate (or study unit) file read: a real one holds ~2.2 KB (one candidate's
/// figures), so 1 MiB is ~500× that and anything larger is not a candidate file.
pub const MAX_CANDIDATE_BYTES: u64 = 1 << 20;
/// Largest `meta.json` read: a real one is ~1 KB (a fingerprint, a description, a host name).
pub const MAX_MANIFEST_BYTES: u64 = 1 << 20;

/// How long a run waits for another one to finish setting a directory up (clearing it for
/// `--fresh` takes well under a second even for the paper's 700 candidates of one scenario).
pub(crate) const SETUP_WAIT: Duration = Duration::from_secs(30);
const SETUP_POLL: Duration = Duration::from_millis(20);

/// The directory name of one scenario (`sedan_cltc_p_2026`; `+` of an era name spelt `plus`).
pub fn scenario_name(vehicle: &str, cycle: &str, era: &str) -> String {
    format!("{vehicle}_{cycle}_{}", era.replace('+', "plus"))
}

/// SHA-256 (first 128 bits, hex) of everything a candidate's numbers depend on: [`MODEL_VERSION`],
/// the resolved preset (every key, `dp` included), the cycle's name and data, the era and the
/// solver setting. Each part is length-prefixed so no two input sets hash the same bytes.
pub fn fingerprint(preset: &Preset, cycle: &Cycle, era: &str, solver: &str) -> Result<String> {
    // Every key a DP result depends on: the online-strategy sections ([mpc], [rules]) and the
    // feasibility analysis' keys ([feasibility], the annual mileage) are left out so that tuning
    // them does not invalidate stored sweep results.
    let mut preset_value = serde_json::to_value(preset).context("cannot serialise the preset")?;
    if let Some(map) = preset_value.as_object_mut() {
        map.remove("mpc");
        map.remove("rules");
        map.remove("feasibility");
        if let Some(v) = map.get_mut("vehicle").and_then(|v| v.as_object_mut()) {
            v.remove("annual_km");
        }
    }
    let preset_json = preset_value.to_string();
    let version = MODEL_VERSION.to_string();
    let mut h = Sha256::new();
    for part in [
        "hess size",
        &version,
        &preset_json,
        &cycle.name,
        &cycle.to_csv_string(),
        era,
        solver,
    ] {
        h.update((part.len() as u64).to_le_bytes());
        h.update(part.as_bytes());
    }
    Ok(hex(&h.finalize()[..16]))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Who set a directory up.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunInfo {
    pub pid: u32,
    pub host: String,
    pub started_unix_s: u64,
}

impl RunInfo {
    fn this_process() -> RunInfo {
        RunInfo {
            pid: std::process::id(),
            host: host_name(),
            started_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
        }
    }
}

#[cfg(unix)]
fn host_name() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: `buf` is valid for writes of its whole length; the result is read only up to the
    // first NUL and never past the buffer.
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    if rc != 0 {
        return "unknown-host".into();
    }
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

#[cfg(not(unix))]
fn host_name() -> String {
    std::env::var("COMPUTERNAME").unwrap_or_else(|_| "unknown-host".into())
}

/// `meta.json`: the inputs a scenario directory belongs to.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manifest {
    pub vehicle: String,
    pub cycle: String,
    pub era: String,
    /// The preset overrides of a study's case (`aging.temp_k=288.15`); absent for a plain sweep.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
    pub fingerprint: String,
    /// Absent in directories written before the store had it.
    #[serde(default)]
    pub model_version: Option<u32>,
    #[serde(default)]
    pub set_up_by: Option<RunInfo>,
}

impl Manifest {
    pub fn new(vehicle: &str, cycle: &str, era: &str, fingerprint: String) -> Manifest {
        Manifest {
            vehicle: vehicle.into(),
            cycle: cycle.into(),
            era: era.into(),
            variant: None,
            fingerprint,
            model_version: Some(MODEL_VERSION),
            set_up_by: Some(RunInfo::this_process()),
        }
    }

    /// "sedan on cltc_p, era 2026, model version 1, fingerprint 0123…; set up by pid 42 on host h".
    pub fn describe(&self) -> String {
        let version = self
            .model_version
            .map_or("no model version".to_string(), |v| {
                format!("model version {v}")
            });
        let variant = self
            .variant
            .as_ref()
            .map_or(String::new(), |v| format!(" with {v}"));
        let mut s = format!(
            "{}{variant} on {}, era {}, {version}, fingerprint {}",
            self.vehicle, self.cycle, self.era, self.fingerprint
        );
        if let Some(r) = &self.set_up_by {
            s.push_str(&format!("; set up by pid {} on host {}", r.pid, r.host));
        }
        s
    }
}

/// One candidate file as written.
#[derive(Serialize)]
struct CandidateFileOut<'a> {
    scenario: &'a str,
    candidate: String,
    fingerprint: &'a str,
    model_version: u32,
    /// The fingerprint of the study the file was computed for (study runs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    study: Option<&'a str>,
    /// The study's id of this unit, `<scenario>/<candidate>` (study runs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    unit: Option<String>,
    result: &'a CandidateResult,
    /// SHA-256 (first 16 bytes, hex) of this file's compact JSON without the digest: a file
    /// edited in place no longer matches and is recomputed (reuse) or refused (merge).
    #[serde(skip_serializing_if = "Option::is_none")]
    digest: Option<String>,
}

impl CandidateFileOut<'_> {
    /// The digest of this content (its `digest` left out).
    fn content_digest(&self) -> Result<String, String> {
        let bare = CandidateFileOut {
            unit: self.unit.clone(),
            candidate: self.candidate.clone(),
            digest: None,
            ..*self
        };
        let json = serde_json::to_string(&bare).map_err(|e| e.to_string())?;
        Ok(hex(&Sha256::digest(json.as_bytes())[..16]))
    }
}

/// One candidate file as read: every field optional so a file of an older layout is told apart
/// from a damaged one.
#[derive(Debug, Deserialize)]
pub struct CandidateFile {
    pub scenario: Option<String>,
    pub candidate: Option<String>,
    pub fingerprint: Option<String>,
    pub model_version: Option<u32>,
    pub study: Option<String>,
    pub unit: Option<String>,
    pub result: Option<CandidateResult>,
    pub digest: Option<String>,
}

impl CandidateFile {
    /// Parse the text of a candidate file and check its digest (`Err`: why it is not one, or
    /// not the file that was written: edited by hand, or of a hess before digests).
    pub fn parse(text: &str) -> Result<CandidateFile, String> {
        let f: CandidateFile =
            serde_json::from_str(text).map_err(|e| format!("not a candidate file ({e})"))?;
        f.check_digest()?;
        Ok(f)
    }

    fn check_digest(&self) -> Result<(), String> {
        let Some(digest) = &self.digest else {
            return Err("has no digest of its content (written by an older hess)".into());
        };
        let (Some(scenario), Some(candidate), Some(fingerprint), Some(model_version), Some(result)) = (
            &self.scenario,
            &self.candidate,
            &self.fingerprint,
            self.model_version,
            &self.result,
        ) else {
            return Err("lacks a field of a candidate file".into());
        };
        let out = CandidateFileOut {
            scenario,
            candidate: candidate.clone(),
            fingerprint,
            model_version,
            study: self.study.as_deref(),
            unit: self.unit.clone(),
            result,
            digest: None,
        };
        if out.content_digest()? != *digest {
            return Err(format!(
                "its content does not match its digest {digest} (edited since it was written)"
            ));
        }
        Ok(())
    }
}

/// What a candidate file on disk is worth.
#[derive(Debug)]
pub enum Reuse {
    /// Written for this candidate of this scenario from these inputs.
    Valid(CandidateResult),
    Missing,
    /// Not readable as a candidate file (the reason).
    Corrupt(String),
    /// A file of another candidate or scenario (what it says it is).
    Misplaced(String),
    /// Computed from other inputs (their fingerprint, or "none" for a file without one).
    OtherInputs(String),
    /// Computed from these inputs, but stamped by another study (its fingerprint).
    OtherStudy(String),
}

/// An open scenario directory, locked shared for the life of the value.
#[derive(Debug)]
pub struct Store {
    dir: PathBuf,
    scenario: String,
    manifest: Manifest,
    /// The fingerprint of the study whose unit files this store writes and accepts.
    study: Option<String>,
    _lock: File,
}

impl Store {
    /// Open (creating if needed) the directory of one scenario under `out`, take its lock and
    /// check its manifest against `manifest` (this run's inputs). `fresh`: delete its results
    /// first — only when no other run uses it. Returns the store and warnings for the user.
    pub fn open(out: &Path, manifest: Manifest, fresh: bool) -> Result<(Store, Vec<String>)> {
        let scenario = scenario_name(&manifest.vehicle, &manifest.cycle, &manifest.era);
        Store::open_named(out, &scenario, manifest, fresh)
    }

    /// [`Store::open`] with the directory `out/<scenario>` named by the caller (a study's case,
    /// whose preset overrides make it another scenario than the plain vehicle's).
    pub fn open_named(
        out: &Path,
        scenario: &str,
        manifest: Manifest,
        fresh: bool,
    ) -> Result<(Store, Vec<String>)> {
        // the one place a store path is derived: a name from a preset, cycle or study must not
        // lead out of `out`
        crate::io::check_component(
            scenario,
            "scenario directory name (from the vehicle, cycle and era names)",
        )?;
        let scenario = scenario.to_string();
        let dir = out.join(&scenario);
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create directory {}", dir.display()))?;
        let lock_path = dir.join(LOCK_FILE);
        let lock = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .with_context(|| format!("cannot open the lock file {}", lock_path.display()))?;
        let meta_path = dir.join(MANIFEST_FILE);
        let mut warnings = Vec::new();
        // whether another run held the directory when this one came (the manifest is theirs)
        let shared = !try_lock(&lock, &lock_path, Lock::Exclusive)?;
        if !shared {
            // Nobody else uses the directory: check (or set up) the manifest, clear for --fresh.
            match read_manifest(&meta_path) {
                Ok(Some(old)) if old.fingerprint != manifest.fingerprint && !fresh => bail!(
                    "{} holds the results of other inputs ({}), not of this run ({}): choose another --out, or discard them (delete the directory, or `hess size --fresh`)",
                    dir.display(),
                    old.describe(),
                    manifest.describe()
                ),
                Ok(_) => {}
                Err(e) if !fresh => warnings.push(format!("{e:#}; writing a new one (every candidate file is still checked on its own)")),
                Err(_) => {}
            }
            if fresh {
                clear(&dir)?;
            }
            // renamed into place, not written through: a FIFO or device link left in its place
            // (reported above) is replaced, not written to (which would block or vanish)
            write_renamed(
                &meta_path,
                serde_json::to_string_pretty(&manifest)?.as_bytes(),
            )?;
            flush_file(&meta_path)?;
            // Share the lock now. Converting is not atomic: a run may slip in between, so the
            // manifest is checked again below.
            if !wait_shared(&lock, &lock_path)? {
                bail!("{}: another hess run took the directory over while this one set it up and held it for over {} s", dir.display(), SETUP_WAIT.as_secs());
            }
        } else {
            if fresh {
                let who = describe_on_disk(&meta_path);
                bail!(
                    "--fresh would delete the results in {} while another hess run is using the directory ({who}); wait for it to end, or choose another --out",
                    dir.display()
                );
            }
            if !wait_shared(&lock, &lock_path)? {
                bail!(
                    "{}: another hess run has held the directory exclusively (setting it up or clearing it for --fresh) for over {} s ({}); is it stopped?",
                    dir.display(),
                    SETUP_WAIT.as_secs(),
                    describe_on_disk(&meta_path)
                );
            }
        }
        // Shared lock held: the manifest is the one every current user agreed to.
        match read_manifest(&meta_path) {
            Ok(Some(m)) if m.fingerprint == manifest.fingerprint => {}
            Ok(Some(m)) => bail!(
                "{} is in use by another hess run with other inputs ({}); this run ({}) would mix its results with them: wait for it to end, or choose another --out",
                dir.display(),
                m.describe(),
                manifest.describe()
            ),
            Ok(None) => bail!(
                "{} is in use by another hess run but has no {MANIFEST_FILE} (deleted?); wait for that run to end, or choose another --out",
                dir.display()
            ),
            Err(e) if shared => bail!(
                "{e:#}, and another hess run is using the directory; wait for it to end, or choose another --out"
            ),
            Err(e) => bail!(
                "{e:#} (rewritten by this run a moment ago: is something else writing into {}?)",
                dir.display()
            ),
        }
        let store = Store {
            dir,
            scenario,
            manifest,
            study: None,
            _lock: lock,
        };
        std::fs::create_dir_all(store.dir.join(CANDIDATES_DIR)).with_context(|| {
            format!(
                "cannot create directory {}",
                store.dir.join(CANDIDATES_DIR).display()
            )
        })?;
        Ok((store, warnings))
    }

    /// The scenario directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The scenario's name (its directory name).
    pub fn scenario(&self) -> &str {
        &self.scenario
    }

    pub fn fingerprint(&self) -> &str {
        &self.manifest.fingerprint
    }

    /// This store as part of the study with fingerprint `study`: its files carry that fingerprint
    /// and their unit id, and a file stamped by another study is not reused (a file without a
    /// stamp, written by `hess size` from the same inputs, is).
    pub fn for_study(mut self, study: &str) -> Store {
        self.study = Some(study.to_string());
        self
    }

    /// The study's id of a candidate of this store: `<scenario>/<candidate>`.
    pub fn unit_id(&self, sc: ScConfig) -> String {
        format!("{}/{sc}", self.scenario)
    }

    /// The file of one candidate.
    pub fn candidate_path(&self, sc: ScConfig) -> PathBuf {
        self.dir.join(CANDIDATES_DIR).join(format!("{sc}.json"))
    }

    /// Read and check the file of one candidate.
    pub fn load(&self, sc: ScConfig) -> Reuse {
        let path = self.candidate_path(sc);
        let text = match crate::io::read_stored_text(&path, MAX_CANDIDATE_BYTES, "candidate file") {
            Ok(Some(t)) => t,
            Ok(None) => return Reuse::Missing,
            Err(e) => return Reuse::Corrupt(unprefixed(&e.to_string(), &path)),
        };
        let f = match CandidateFile::parse(&text) {
            Ok(f) => f,
            Err(e) => return Reuse::Corrupt(e),
        };
        match &f.fingerprint {
            None => return Reuse::OtherInputs("none".into()),
            Some(fp) if fp != &self.manifest.fingerprint => return Reuse::OtherInputs(fp.clone()),
            Some(_) => {}
        }
        if let (Some(ours), Some(theirs)) = (&self.study, &f.study) {
            if ours != theirs {
                return Reuse::OtherStudy(theirs.clone());
            }
        }
        if let Some(unit) = &f.unit {
            if *unit != self.unit_id(sc) {
                return Reuse::Misplaced(format!("holds unit {unit}, not {}", self.unit_id(sc)));
            }
        }
        let want = sc.to_string();
        let (scenario, candidate) = (
            f.scenario.as_deref().unwrap_or("?"),
            f.candidate.as_deref().unwrap_or("?"),
        );
        if scenario != self.scenario || candidate != want {
            return Reuse::Misplaced(format!(
                "holds candidate {candidate} of scenario {scenario}, not {want} of {}",
                self.scenario
            ));
        }
        let Some(r) = f.result else {
            return Reuse::Corrupt("has no result".into());
        };
        if r.sc != want || r.ns != sc.ns || r.np != sc.np || r.cells != sc.cells() {
            return Reuse::Misplaced(format!(
                "its result is of {} ({}s{}p, {} cells), not {want}",
                r.sc, r.ns, r.np, r.cells
            ));
        }
        Reuse::Valid(r)
    }

    /// Check the files of `all` (in parallel). Returns the reusable results (`None`: to compute)
    /// and one warning per damaged or misplaced file, one for all files of other inputs.
    pub fn scan(&self, all: &[ScConfig]) -> (Vec<Option<CandidateResult>>, Vec<String>) {
        let found: Vec<Reuse> = all.par_iter().map(|&sc| self.load(sc)).collect();
        let mut warnings = Vec::new();
        let mut other: Vec<(String, String)> = Vec::new();
        let results = found
            .into_iter()
            .zip(all)
            .map(|(reuse, &sc)| match reuse {
                Reuse::Valid(r) => Some(r),
                Reuse::Missing => None,
                Reuse::Corrupt(why) | Reuse::Misplaced(why) => {
                    warnings.push(format!(
                        "{} {why}; recomputing it",
                        self.candidate_path(sc).display()
                    ));
                    None
                }
                Reuse::OtherInputs(fp) => {
                    other.push((format!("{sc}.json"), fp));
                    None
                }
                Reuse::OtherStudy(fp) => {
                    warnings.push(format!(
                        "{} was written by another study (fingerprint {fp}); recomputing it",
                        self.candidate_path(sc).display()
                    ));
                    None
                }
            })
            .collect();
        if !other.is_empty() {
            let mut fps: Vec<&str> = other.iter().map(|(_, fp)| fp.as_str()).collect();
            fps.sort_unstable();
            fps.dedup();
            let names: Vec<&str> = other.iter().take(5).map(|(n, _)| n.as_str()).collect();
            warnings.push(format!(
                "{} candidate file(s) in {} were computed from other inputs (fingerprint {} instead of {}: {}{}); recomputing them",
                other.len(),
                self.dir.join(CANDIDATES_DIR).display(),
                fps.join(", "),
                self.manifest.fingerprint,
                names.join(", "),
                if other.len() > names.len() { ", …" } else { "" }
            ));
        }
        (results, warnings)
    }

    /// Write the file of one candidate (atomically: a reader sees the old file or the new one)
    /// and return its path; it is on disk once [`flush_file`] has been called on it (see the
    /// module doc).
    pub fn save(&self, sc: ScConfig, result: &CandidateResult) -> Result<PathBuf> {
        let file = CandidateFileOut {
            scenario: &self.scenario,
            candidate: sc.to_string(),
            fingerprint: &self.manifest.fingerprint,
            model_version: MODEL_VERSION,
            study: self.study.as_deref(),
            unit: self.study.as_ref().map(|_| self.unit_id(sc)),
            result,
            digest: None,
        };
        let file = CandidateFileOut {
            digest: Some(file.content_digest().map_err(anyhow::Error::msg)?),
            ..file
        };
        let path = self.candidate_path(sc);
        write_renamed(&path, serde_json::to_string_pretty(&file)?.as_bytes())?;
        Ok(path)
    }
}

/// Flush a file written by [`Store::save`] to disk, and its directory (the rename).
pub fn flush_file(path: &Path) -> Result<()> {
    let sync = |p: &Path| File::open(p).and_then(|f| f.sync_all());
    sync(path).with_context(|| format!("cannot flush {} to disk", path.display()))?;
    if let Some(dir) = path.parent() {
        sync(dir).with_context(|| format!("cannot flush the directory {}", dir.display()))?;
    }
    Ok(())
}

/// Write `bytes` to a temporary file beside `path` and rename it over `path`, without `fsync`
/// (see the module doc): the file appears complete or not at all. The candidate files and the
/// manifest are plain files in the store's own directory: whatever else stands at the name (a
/// FIFO, a link to a device, reported when read) is replaced, never written through as
/// [`crate::io::atomic::write_atomic`] does for outputs the user names.
fn write_renamed(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write as _;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut tmp = tempfile::Builder::new()
        .prefix(".hess-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .with_context(|| format!("cannot create a temporary file in {}", dir.display()))?;
    tmp.write_all(bytes)
        .with_context(|| format!("cannot write {}", path.display()))?;
    tmp.persist(path).map_err(|e| {
        let tempfile::PersistError { error, file } = e;
        drop(file);
        anyhow::Error::new(error).context(format!("cannot write {}", path.display()))
    })?;
    Ok(())
}

#[derive(Clone, Copy)]
pub(crate) enum Lock {
    Shared,
    Exclusive,
}

/// Try to take the lock without waiting: false if another process holds it incompatibly.
pub(crate) fn try_lock(f: &File, path: &Path, kind: Lock) -> Result<bool> {
    let r = match kind {
        Lock::Shared => fs4::FileExt::try_lock_shared(f),
        Lock::Exclusive => fs4::FileExt::try_lock(f),
    };
    match r {
        Ok(()) => Ok(true),
        Err(fs4::TryLockError::WouldBlock) => Ok(false),
        Err(fs4::TryLockError::Error(e)) => Err(e).with_context(|| {
            format!(
                "cannot lock {} (does this file system support file locks?)",
                path.display()
            )
        }),
    }
}

/// Take (or convert to) the shared lock, waiting at most [`SETUP_WAIT`] for an exclusive holder.
pub(crate) fn wait_shared(f: &File, path: &Path) -> Result<bool> {
    let start = Instant::now();
    loop {
        if try_lock(f, path, Lock::Shared)? {
            return Ok(true);
        }
        if start.elapsed() >= SETUP_WAIT {
            return Ok(false);
        }
        std::thread::sleep(SETUP_POLL);
    }
}

/// The manifest at `path`: `Ok(None)` if there is none, `Err` naming the file if it is damaged.
fn read_manifest(path: &Path) -> Result<Option<Manifest>> {
    let Some(text) = crate::io::read_stored_text(path, MAX_MANIFEST_BYTES, "sweep manifest")?
    else {
        return Ok(None);
    };
    serde_json::from_str(&text)
        .map(Some)
        .with_context(|| format!("{} is not a sweep manifest", path.display()))
}

/// A read error's message without its leading `path: `, for a line that names the path itself.
pub(crate) fn unprefixed(msg: &str, path: &Path) -> String {
    msg.strip_prefix(&format!("{}: ", path.display()))
        .unwrap_or(msg)
        .to_string()
}

fn describe_on_disk(meta_path: &Path) -> String {
    match read_manifest(meta_path) {
        Ok(Some(m)) => m.describe(),
        Ok(None) => format!("no {MANIFEST_FILE} yet"),
        Err(e) => format!("{e:#}"),
    }
}

/// `--fresh`: delete the results of a directory held exclusively (not the lock file).
fn clear(dir: &Path) -> Result<()> {
    let gone = |r: std::io::Result<()>| match r {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    };
    gone(std::fs::remove_dir_all(dir.join(CANDIDATES_DIR))).with_context(|| {
        format!(
            "--fresh: cannot clear {}",
            dir.join(CANDIDATES_DIR).display()
        )
    })?;
    for f in [MANIFEST_FILE, "summary.json", "candidates.csv"] {
        gone(std::fs::remove_file(dir.join(f)))
            .with_context(|| format!("--fresh: cannot delete {}", dir.join(f).display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sizing::sweep::{battery_only, evaluate_candidate};

    /// SHA-256 (first 64 bits) of the battery-only reference and candidate 79s1p of the Sedan on
    /// CLTC-P as serialised JSON (shortest round-trip floats: the digest sees every bit).
    const GOLDEN_RESULT_DIGEST: &str = "85251b340a8c3510";

    #[test]
    fn model_version_is_bumped_when_results_change() {
        let preset = Preset::load("sedan").unwrap();
        let cycle = Cycle::builtin("cltc_p").unwrap();
        let reference = battery_only(&preset, &cycle, None).unwrap();
        let sc = ScConfig { ns: 79, np: 1 };
        let r = evaluate_candidate(&preset, &cycle, sc, None, &reference).unwrap();
        let json = serde_json::to_string(&(&reference, &r)).unwrap();
        let digest = hex(&Sha256::digest(json.as_bytes())[..8]);
        assert_eq!(
            digest, GOLDEN_RESULT_DIGEST,
            "the sweep's numbers changed: bump MODEL_VERSION (now {MODEL_VERSION}) in host-sim/src/sizing/store.rs \
             and set GOLDEN_RESULT_DIGEST to \"{digest}\" (results of the old code must not be reused)"
        );
    }

    #[test]
    fn fingerprint_covers_every_input() {
        let p = Preset::load("sedan").unwrap();
        let c = Cycle::builtin("cltc_p").unwrap();
        let base = fingerprint(&p, &c, "2026", "Pruned").unwrap();
        assert_eq!(base, fingerprint(&p, &c, "2026", "Pruned").unwrap());
        assert_eq!(base.len(), 32);
        let mut p2 = p.clone();
        p2.dp.soc0.push(0.6);
        let mut c2 = c.clone();
        c2.speed_kmh[10] += 0.1;
        let mut c3 = c.clone();
        c3.name = "other".into();
        let mut p3 = p.clone();
        p3.feasibility.veto_score = 10.0;
        p3.vehicle.annual_km = 1000.0;
        assert_eq!(
            base,
            fingerprint(&p3, &c, "2026", "Pruned").unwrap(),
            "no DP input"
        );
        for other in [
            fingerprint(&p2, &c, "2026", "Pruned").unwrap(),
            fingerprint(&p, &c2, "2026", "Pruned").unwrap(),
            fingerprint(&p, &c3, "2026", "Pruned").unwrap(),
            fingerprint(&p, &c, "2030", "Pruned").unwrap(),
            fingerprint(&p, &c, "2026", "Exhaustive").unwrap(),
        ] {
            assert_ne!(base, other);
        }
    }

    #[test]
    fn scenario_names_spell_plus() {
        assert_eq!(scenario_name("bus", "c", "2030+"), "bus_c_2030plus");
    }
}
