//! The bad-input catalogue of the sizing sweep's result store (`hess size --out DIR`, issue 10
//! items 3, 4 and 10): concurrent runs, killed runs, stale / copied / damaged candidate files,
//! and results that round-trip exactly through summary.json and candidates.csv.
//!
//! Most tests sweep the Sedan (62 candidates) on a short cut of CLTC-P written to a temporary
//! CSV; the concurrency tests use the whole cycle so the first run is still busy when the
//! second starts.

use hess::cycle::Cycle;
use hess::sizing::store::{Store, CANDIDATES_DIR, MANIFEST_FILE};
use hess::sizing::sweep::{self, ScenarioResult, SizeOptions};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const SEDAN_CANDIDATES: usize = 62;
/// The scenario directory of the Sedan on `trip.csv` (see [`write_trip`]).
const SCENARIO: &str = "sedan_trip_2026";

/// The first `rows` rows of CLTC-P as `dir/trip.csv`; `bump` km/h is added to one mid speed so
/// two files with the same name hold different inputs.
fn write_trip(dir: &Path, rows: usize, bump: f64) -> PathBuf {
    let mut c = Cycle::builtin("cltc_p").unwrap();
    let rows = rows.min(c.time_s.len());
    c.time_s.truncate(rows);
    c.speed_kmh.truncate(rows);
    c.grade_pct.truncate(rows);
    c.payload_kg.truncate(rows);
    let mid = (1..rows).find(|&k| c.speed_kmh[k] > 20.0).unwrap();
    c.speed_kmh[mid] += bump;
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join("trip.csv");
    std::fs::write(&p, c.to_csv_string()).unwrap();
    p
}

fn opts(out: &Path, fresh: bool) -> SizeOptions {
    SizeOptions {
        out_dir: out.to_path_buf(),
        rule: sweep::DEFAULT_RULE.parse().unwrap(),
        era: None,
        fresh,
        progress: false,
    }
}

fn size(out: &Path, trip: &Path, fresh: bool) -> anyhow::Result<ScenarioResult> {
    sweep::run_vehicle("sedan", Some(trip.to_str().unwrap()), &opts(out, fresh))
}

fn hess_size(out: &Path, trip: &Path, extra: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_hess"));
    cmd.args(["size", "--vehicle", "sedan", "--quiet", "--json", "--cycle"])
        .arg(trip)
        .arg("--out")
        .arg(out)
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    cmd
}

fn run(mut cmd: Command) -> Output {
    cmd.output().expect("run hess")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json_of(o: &Output) -> Value {
    assert!(o.status.success(), "hess size failed: {}", stderr(o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    v["scenarios"][0].clone()
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Wait until `p` exists (the first run has got that far), while `child` still runs.
fn wait_for(p: &Path, child: &mut Child) {
    let start = Instant::now();
    while !p.exists() {
        if let Some(status) = child.try_wait().unwrap() {
            panic!(
                "the first run ended ({status}) before {} appeared",
                p.display()
            );
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "{} never appeared",
            p.display()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn candidate_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir.join(CANDIDATES_DIR))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    v.sort();
    v
}

/// Every candidate file of `dir` is complete, names itself and carries `fingerprint`; returns
/// their results by candidate name.
fn check_candidate_files(dir: &Path, fingerprint: &str) -> Vec<(String, Value)> {
    let files = candidate_files(dir);
    assert_eq!(files.len(), SEDAN_CANDIDATES, "{}", dir.display());
    files
        .iter()
        .map(|p| {
            let v = read_json(p);
            let name = p.file_stem().unwrap().to_str().unwrap().to_string();
            assert_eq!(v["fingerprint"], fingerprint, "{}", p.display());
            assert_eq!(v["candidate"], name.as_str(), "{}", p.display());
            assert_eq!(v["scenario"], SCENARIO, "{}", p.display());
            assert_eq!(v["result"]["sc"], name.as_str(), "{}", p.display());
            (name, v["result"].clone())
        })
        .collect()
}

fn same_bits(a: &Value, b: &Value, at: &str, checked: &mut usize) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert_eq!(x.to_bits(), y.to_bits(), "{at}: {x:e} vs {y:e}");
            *checked += 1;
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (k, (x, y)) in x.iter().zip(y).enumerate() {
                same_bits(x, y, &format!("{at}[{k}]"), checked);
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(
                x.keys().collect::<Vec<_>>(),
                y.keys().collect::<Vec<_>>(),
                "{at}"
            );
            for (k, v) in x {
                same_bits(v, &y[k], &format!("{at}.{k}"), checked);
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

/// The candidates of a summary are those of the candidate files, bit for bit.
fn same_as_files(files: &[(String, Value)], candidates: &Value, checked: &mut usize) {
    let cands = candidates.as_array().unwrap();
    assert_eq!(cands.len(), files.len());
    for c in cands {
        let name = c["sc"].as_str().unwrap();
        let (_, file) = files.iter().find(|(n, _)| n == name).unwrap();
        same_bits(file, c, name, checked);
    }
}

// ---- item 3: a lock on the output directory -------------------------------------------------

/// Two runs with other inputs into one directory: the second is refused, naming the first's
/// inputs; the first completes with only its own results.
#[test]
fn a_run_with_other_inputs_is_refused_and_the_first_completes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let trip_a = write_trip(&tmp.path().join("a"), usize::MAX, 0.0);
    let trip_b = write_trip(&tmp.path().join("b"), usize::MAX, 1.0);
    let dir = out.join(SCENARIO);
    let mut first = hess_size(&out, &trip_a, &[]).spawn().unwrap();
    wait_for(&dir.join(MANIFEST_FILE), &mut first);
    let fp_a = read_json(&dir.join(MANIFEST_FILE))["fingerprint"]
        .as_str()
        .unwrap()
        .to_string();
    for extra in [&[][..], &["--fresh"][..]] {
        if first.try_wait().unwrap().is_some() {
            // finished already (a slow machine): a --fresh run may then rightly take over
            break;
        }
        let second = run(hess_size(&out, &trip_b, extra));
        let err = stderr(&second);
        assert!(!second.status.success(), "{extra:?}: second run accepted");
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            err.contains(&fp_a),
            "{extra:?}: the first run is not named: {err}"
        );
        assert!(err.contains("sedan on trip"), "{err}");
    }
    let first = first.wait_with_output().unwrap();
    let r = json_of(&first);
    assert_eq!(r["candidates_total"], SEDAN_CANDIDATES);
    assert_eq!(r["computed_now"], SEDAN_CANDIDATES);
    let files = check_candidate_files(&dir, &fp_a);
    let summary = read_json(&dir.join("summary.json"));
    let mut n = 0;
    same_as_files(&files, &summary["candidates"], &mut n);
}

/// Two runs with the same inputs share one directory: both succeed with identical results.
#[test]
fn runs_with_the_same_inputs_share_a_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let trip = write_trip(&tmp.path().join("a"), usize::MAX, 0.0);
    let dir = out.join(SCENARIO);
    let mut first = hess_size(&out, &trip, &[]).spawn().unwrap();
    wait_for(&dir.join(MANIFEST_FILE), &mut first);
    let second = run(hess_size(&out, &trip, &[]));
    let first = first.wait_with_output().unwrap();
    let (a, b) = (json_of(&first), json_of(&second));
    for r in [&a, &b] {
        assert_eq!(r["candidates_total"], SEDAN_CANDIDATES);
        let (now, resumed) = (r["computed_now"].as_u64(), r["resumed"].as_u64());
        assert_eq!(now.unwrap() + resumed.unwrap(), SEDAN_CANDIDATES as u64);
    }
    let mut n = 0;
    same_bits(&a["candidates"], &b["candidates"], "candidates", &mut n);
    assert_eq!(a["selected"], b["selected"]);
    let fp = read_json(&dir.join(MANIFEST_FILE))["fingerprint"]
        .as_str()
        .unwrap()
        .to_string();
    check_candidate_files(&dir, &fp);
}

/// `--fresh` deletes results: refused while another run (here: this test, holding the store
/// open) uses the directory, whose files stay; allowed once it is alone.
#[test]
fn fresh_is_refused_while_the_directory_is_in_use() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let trip = write_trip(&tmp.path().join("a"), 301, 0.0);
    let r = size(&out, &trip, false).unwrap();
    let dir = PathBuf::from(&r.dir);
    let preset = hess::config::Preset::load("sedan").unwrap();
    let cycle = Cycle::load(trip.to_str().unwrap()).unwrap();
    let manifest = sweep::manifest(&preset, &cycle, None).unwrap();
    let fp = manifest.fingerprint.clone();
    let (held, _) = Store::open(&out, manifest, false).unwrap();
    let o = run(hess_size(&out, &trip, &["--fresh"]));
    let err = stderr(&o);
    assert!(!o.status.success(), "--fresh accepted while in use");
    assert!(err.contains("--fresh would delete"), "{err}");
    assert!(
        err.contains(&format!("pid {}", std::process::id())),
        "{err}"
    );
    check_candidate_files(&dir, &fp);
    // a run of the same inputs may still join
    let o = run(hess_size(&out, &trip, &[]));
    assert_eq!(json_of(&o)["resumed"], SEDAN_CANDIDATES);
    drop(held);
    let o = run(hess_size(&out, &trip, &["--fresh"]));
    assert_eq!(json_of(&o)["computed_now"], SEDAN_CANDIDATES);
}

/// A run with other inputs is refused while the directory is in use, even when it is the first
/// to write anything there (deterministic: this test holds the directory for inputs B).
#[test]
fn a_live_run_is_named_in_the_refusal() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let trip_a = write_trip(&tmp.path().join("a"), 301, 0.0);
    let trip_b = write_trip(&tmp.path().join("b"), 301, 1.0);
    let preset = hess::config::Preset::load("sedan").unwrap();
    let cycle_b = Cycle::load(trip_b.to_str().unwrap()).unwrap();
    let manifest_b = sweep::manifest(&preset, &cycle_b, None).unwrap();
    let fp_b = manifest_b.fingerprint.clone();
    let (held, _) = Store::open(&out, manifest_b, false).unwrap();
    let o = run(hess_size(&out, &trip_a, &[]));
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("in use by another hess run with other inputs"),
        "{err}"
    );
    assert!(err.contains(&fp_b), "{err}");
    assert!(
        err.contains(&format!("pid {}", std::process::id())),
        "{err}"
    );
    drop(held);
    // alone now, but the directory still belongs to B: refused until discarded
    let o = run(hess_size(&out, &trip_a, &[]));
    assert!(
        stderr(&o).contains("holds the results of other inputs"),
        "{}",
        stderr(&o)
    );
    let o = run(hess_size(&out, &trip_a, &["--fresh"]));
    assert_eq!(json_of(&o)["computed_now"], SEDAN_CANDIDATES);
}

/// A killed run leaves no lock behind: the next run (and --fresh) proceed and resume.
#[test]
fn a_killed_run_does_not_block_the_next() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let trip = write_trip(&tmp.path().join("a"), usize::MAX, 0.0);
    let dir = out.join(SCENARIO);
    let mut child = hess_size(&out, &trip, &[]).spawn().unwrap();
    // candidates run by Ns: 85s1p is finished well before the last
    wait_for(&dir.join(CANDIDATES_DIR).join("85s1p.json"), &mut child);
    child.kill().unwrap();
    child.wait().unwrap();
    let start = Instant::now();
    let r = json_of(&run(hess_size(&out, &trip, &[])));
    assert!(start.elapsed() < Duration::from_secs(120));
    assert!(r["resumed"].as_u64().unwrap() >= 1, "{}", r["resumed"]);
    let r = json_of(&run(hess_size(&out, &trip, &["--fresh"])));
    assert_eq!(r["computed_now"], SEDAN_CANDIDATES);
}

// ---- item 4: every candidate file carries the fingerprint and its id ------------------------

/// meta.json deleted and the inputs changed: no old result is reused.
#[test]
fn stale_candidates_without_a_manifest_are_not_reused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let trip = tmp.path().join("a");
    let a = size(&out, &write_trip(&trip, 301, 0.0), false).unwrap();
    std::fs::remove_file(Path::new(&a.dir).join(MANIFEST_FILE)).unwrap();
    let b = size(&out, &write_trip(&trip, 301, 1.0), false).unwrap();
    assert_eq!(b.computed_now, SEDAN_CANDIDATES, "old results reused");
    assert!(
        b.warnings
            .iter()
            .any(|w| w.contains("62 candidate file(s)") && w.contains("other inputs")),
        "{:?}",
        b.warnings
    );
    // the same numbers as a sweep of B into an empty directory
    let clean = size(&tmp.path().join("clean"), &trip.join("trip.csv"), false).unwrap();
    let ser = |r: &ScenarioResult| serde_json::to_string(&r.candidates).unwrap();
    assert_eq!(ser(&b), ser(&clean));
}

/// 80s1p.json copied over 79s1p.json: detected, 79s1p recomputed to its own numbers.
#[test]
fn a_copied_candidate_file_is_detected() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let trip = write_trip(&tmp.path().join("a"), 301, 0.0);
    let a = size(&out, &trip, false).unwrap();
    let cands = Path::new(&a.dir).join(CANDIDATES_DIR);
    std::fs::copy(cands.join("80s1p.json"), cands.join("79s1p.json")).unwrap();
    let b = size(&out, &trip, false).unwrap();
    assert_eq!(b.computed_now, 1);
    assert!(
        b.warnings
            .iter()
            .any(|w| w.contains("79s1p.json") && w.contains("holds candidate 80s1p")),
        "{:?}",
        b.warnings
    );
    assert_eq!(
        serde_json::to_string(&a.candidates).unwrap(),
        serde_json::to_string(&b.candidates).unwrap()
    );
    assert_eq!(a.selected, b.selected);
    // a file of another scenario is caught the same way
    let v = read_json(&cands.join("81s1p.json"));
    let moved = v.to_string().replace(SCENARIO, "sedan_cltc_p_2026");
    std::fs::write(cands.join("81s1p.json"), moved).unwrap();
    let c = size(&out, &trip, false).unwrap();
    assert_eq!(c.computed_now, 1);
    assert!(
        c.warnings.iter().any(|w| w.contains("81s1p.json")),
        "{:?}",
        c.warnings
    );
}

/// A damaged candidate file: a warning naming it at once (while the run still has its work
/// ahead), the run recomputes it and succeeds, and never advises --fresh (which would discard
/// the good files).
#[test]
fn a_damaged_candidate_file_is_reported_at_once_and_recomputed() {
    use std::io::BufRead;
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let trip = write_trip(&tmp.path().join("a"), usize::MAX, 0.0);
    let a = size(&out, &trip, false).unwrap();
    let cands = Path::new(&a.dir).join(CANDIDATES_DIR);
    let good = std::fs::read(cands.join("90s1p.json")).unwrap();
    std::fs::write(cands.join("79s1p.json"), "{ not json").unwrap();
    std::fs::write(cands.join("90s1p.json"), &good[..good.len() / 2]).unwrap();
    // lost candidates (as after a crash) give the run work to do after the warnings
    let lost: Vec<PathBuf> = candidate_files(Path::new(&a.dir))
        .into_iter()
        .filter(|p| p.file_stem().unwrap().to_str().unwrap().starts_with('9'))
        .filter(|p| !p.ends_with("90s1p.json"))
        .collect();
    assert!(lost.len() >= 10, "{}", lost.len());
    for p in &lost {
        std::fs::remove_file(p).unwrap();
    }
    let mut child = hess_size(&out, &trip, &[]).spawn().unwrap();
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut warned = String::new();
    for _ in 0..2 {
        let mut line = String::new();
        err.read_line(&mut line).unwrap();
        warned.push_str(&line);
    }
    let still_running = child.try_wait().unwrap().is_none();
    // drain stderr beside stdout (a full pipe would stall the child)
    let rest = std::thread::spawn(move || {
        let mut rest = String::new();
        std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
        rest
    });
    let o = child.wait_with_output().unwrap();
    let rest = rest.join().unwrap();
    assert!(o.status.success(), "{warned}{rest}");
    assert!(still_running, "the warnings came only at the end: {warned}");
    for f in ["79s1p.json", "90s1p.json"] {
        assert!(
            warned
                .lines()
                .any(|l| l.starts_with("warning:") && l.contains(f) && l.contains("recomputing")),
            "{f}: {warned}"
        );
    }
    assert!(
        !warned.contains("--fresh") && !rest.contains("--fresh"),
        "{warned}{rest}"
    );
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    let r = &r["scenarios"];
    assert_eq!(r[0]["computed_now"], 2 + lost.len());
    let mut n = 0;
    let before = serde_json::to_value(&a.candidates).unwrap();
    same_bits(&before, &r[0]["candidates"], "candidates", &mut n);
}

// ---- item 10: summary.json and candidates.csv round-trip exactly ----------------------------

/// Every number of summary.json and candidates.csv, parsed back, is bit for bit the number of
/// its candidate file (serde_json without `float_roundtrip` was 1 ULP off in ~3 % of them).
#[test]
fn summary_and_csv_equal_the_candidate_files_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let trip = write_trip(&tmp.path().join("a"), usize::MAX, 0.0);
    let r = size(&out, &trip, false).unwrap();
    let dir = PathBuf::from(&r.dir);
    // rerun: everything comes from the files now
    let r2 = size(&out, &trip, false).unwrap();
    assert_eq!(r2.resumed, SEDAN_CANDIDATES);
    let fp = read_json(&dir.join(MANIFEST_FILE))["fingerprint"]
        .as_str()
        .unwrap()
        .to_string();
    let files = check_candidate_files(&dir, &fp);
    let summary = read_json(&dir.join("summary.json"));
    let mut n = 0;
    same_as_files(&files, &summary["candidates"], &mut n);
    let mut rdr = csv::Reader::from_path(dir.join("candidates.csv")).unwrap();
    let head = rdr.headers().unwrap().clone();
    let mut rows = 0;
    for rec in rdr.records() {
        let rec = rec.unwrap();
        let (_, file) = files.iter().find(|(n, _)| n == &rec[0]).unwrap();
        let soc0: f64 = rec[head.iter().position(|h| h == "soc_sc0").unwrap()]
            .parse()
            .unwrap();
        let per = file["per_soc0"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["soc_sc0"].as_f64() == Some(soc0))
            .unwrap();
        for (h, cell) in head.iter().zip(rec.iter()) {
            let want = per.get(h).or_else(|| file.get(h)).unwrap();
            if let Some(w) = want.as_f64() {
                let got: f64 = cell.parse().unwrap();
                assert_eq!(
                    got.to_bits(),
                    w.to_bits(),
                    "{} {h}: {cell} vs {w:e}",
                    &rec[0]
                );
                n += 1;
            }
        }
        rows += 1;
    }
    assert_eq!(rows, 3 * SEDAN_CANDIDATES);
    assert!(n > 3000, "only {n} numbers checked");
}
