//! The bad-input catalogue of the surfaces of issue 22 (`size` / `study` stores, `study plan`,
//! `compare`, MPC horizons, names that become paths, messages): each test is the replay of one
//! defect (a hang, an unbounded read, a path out of its directory, unbounded work, a stale
//! output, a misleading message) with the behaviour it has now.

mod common;

use common::hess;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Longest a replay may take: a hang or an unbounded read is a failure, not a stuck CI job.
const LIMIT: Duration = Duration::from_secs(60);

/// `hess args` with stdin closed, killed (and the test failed) after [`LIMIT`]. Its output is
/// read while it runs, so a large output cannot fill the pipe and stall it.
fn hess_bounded(args: &[&str]) -> Output {
    use std::io::Read;
    let mut child = Command::new(env!("CARGO_BIN_EXE_hess"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run hess");
    let drain = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut b = Vec::new();
            let _ = r.read_to_end(&mut b);
            b
        })
    };
    let out = drain(Box::new(child.stdout.take().unwrap()));
    let errs = drain(Box::new(child.stderr.take().unwrap()));
    let t0 = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        if t0.elapsed() > LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "hess {args:?} still running after {LIMIT:?}; stderr: {}",
                String::from_utf8_lossy(&errs.join().unwrap())
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    Output {
        status,
        stdout: out.join().unwrap(),
        stderr: errs.join().unwrap(),
    }
}

/// [`hess_bounded`] on `args` followed by `extra` (the flags a test varies).
fn hess_bounded_with(args: &[&str], extra: &[&str]) -> Output {
    hess_bounded(&[args, extra].concat())
}

/// The shipped truck policy's bytes written to `path` (a foreign blob under any name).
fn write_truck_blob(path: &Path) {
    let bytes = hess::io::policies::PolicyRef::parse(TRUCK)
        .unwrap()
        .bytes()
        .unwrap();
    std::fs::write(path, bytes).unwrap();
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `o` failed cleanly (exit 1, no panic, nothing on stdout) with every needle in its error.
fn refused(o: &Output, needles: &[&str]) -> String {
    let e = err(o);
    assert_eq!(o.status.code(), Some(1), "expected a refusal: {e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(o.stdout.is_empty(), "output despite the error: {e}");
    for n in needles {
        assert!(e.contains(n), "`{n}` missing from: {e}");
    }
    e
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The first `rows` rows of CLTC-P as `dir/trip.csv`.
fn write_trip(dir: &Path, rows: usize) -> PathBuf {
    let mut c = hess::cycle::Cycle::builtin("cltc_p").unwrap();
    c.time_s.truncate(rows);
    c.speed_kmh.truncate(rows);
    c.grade_pct.truncate(rows);
    c.payload_kg.truncate(rows);
    let p = dir.join("trip.csv");
    std::fs::write(&p, c.to_csv_string()).unwrap();
    p
}

#[cfg(unix)]
/// `hess size --vehicle sedan --quiet --json` on `trip` into the store `out`.
fn size_sedan(trip: &Path, out: &Path) -> Output {
    hess_bounded(&[
        "size",
        "--vehicle",
        "sedan",
        "--quiet",
        "--json",
        "--cycle",
        s(trip),
        "--out",
        s(out),
    ])
}

/// `hess compare` of the Sedan with the 109s1p pack on `trip`, `strategies`, into `out`.
fn compare_sedan(trip: &Path, strategies: &str, out: &Path) -> Output {
    compare_sedan_with(trip, strategies, out, &[])
}

/// [`compare_sedan`] with `extra` arguments.
fn compare_sedan_with(trip: &Path, strategies: &str, out: &Path, extra: &[&str]) -> Output {
    hess_bounded_with(
        &[
            "compare",
            "--vehicle",
            "sedan",
            "--sc",
            "109s1p",
            "--cycle",
            s(trip),
            "--strategies",
            strategies,
            "--out",
            s(out),
        ],
        extra,
    )
}

fn mkfifo(p: &Path) {
    let c = std::ffi::CString::new(s(p)).unwrap();
    // SAFETY: a valid NUL-terminated path
    assert_eq!(
        unsafe { libc::mkfifo(c.as_ptr(), 0o644) },
        0,
        "mkfifo {p:?}"
    );
}

// ---- item 2: FIFOs and endless devices in the store and the study ----

#[cfg(unix)]
#[test]
fn fifo_and_dev_zero_candidate_files_are_reported_and_replaced_without_blocking() {
    let tmp = tempfile::tempdir().unwrap();
    let trip = write_trip(tmp.path(), 60);
    let out = tmp.path().join("out");
    let first = size_sedan(&trip, &out);
    assert!(first.status.success(), "{}", err(&first));
    let cands = out.join("sedan_trip_2026/candidates");
    let fifo = cands.join("79s1p.json");
    std::fs::remove_file(&fifo).unwrap();
    mkfifo(&fifo);
    let zero = cands.join("109s1p.json");
    std::fs::remove_file(&zero).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    let t0 = Instant::now();
    let again = size_sedan(&trip, &out);
    assert!(again.status.success(), "{}", err(&again));
    assert!(
        t0.elapsed() < Duration::from_secs(30),
        "took {:?}",
        t0.elapsed()
    );
    let e = err(&again);
    assert!(
        e.contains(&format!("{} is a FIFO, not a regular file", fifo.display())),
        "{e}"
    );
    assert!(
        e.contains("109s1p.json is a character device, not a regular file"),
        "{e}"
    );
    // recomputed: both are regular files again, and the results equal the first run's
    for p in [&fifo, &zero] {
        assert!(std::fs::symlink_metadata(p).unwrap().is_file(), "{p:?}");
    }
    // `hess size --json`: one object, the scenarios in `scenarios`
    let v = |o: &Output| -> serde_json::Value {
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()["scenarios"].clone()
    };
    assert_eq!(v(&first)[0]["selected"], v(&again)[0]["selected"]);
}

#[cfg(unix)]
#[test]
fn a_fifo_manifest_is_replaced_and_not_blamed_on_another_run() {
    let tmp = tempfile::tempdir().unwrap();
    let trip = write_trip(tmp.path(), 60);
    let out = tmp.path().join("out");
    let dir = out.join("sedan_trip_2026");
    std::fs::create_dir_all(&dir).unwrap();
    mkfifo(&dir.join("meta.json"));
    let o = size_sedan(&trip, &out);
    let e = err(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("meta.json: is a FIFO, not a regular file"),
        "{e}"
    );
    assert!(!e.contains("another hess run"), "{e}");
    assert!(std::fs::symlink_metadata(dir.join("meta.json"))
        .unwrap()
        .is_file());
}

/// A one-unit study on a 60-row trip.
fn small_study(root: &Path, dir_name: &str) -> PathBuf {
    write_trip(root, 60);
    let f = root.join("study.toml");
    std::fs::write(
        &f,
        format!("[study]\nname = \"t\"\n[[scenario]]\nvehicle = \"sedan\"\ncycle = \"trip.csv\"\nname = \"{dir_name}\"\nsc = [\"109s1p\", \"79s1p\"]\n"),
    )
    .unwrap();
    f
}

#[cfg(unix)]
#[test]
fn merge_reports_fifo_and_device_units_at_once() {
    let tmp = tempfile::tempdir().unwrap();
    let study = small_study(tmp.path(), "case");
    let out = tmp.path().join("out");
    let o = hess_bounded(&["study", "run", s(&study), "--out", s(&out), "--quiet"]);
    assert!(o.status.success(), "{}", err(&o));
    let cands = out.join("case/candidates");
    std::fs::remove_file(cands.join("79s1p.json")).unwrap();
    mkfifo(&cands.join("79s1p.json"));
    std::fs::remove_file(cands.join("109s1p.json")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", cands.join("109s1p.json")).unwrap();
    let t0 = Instant::now();
    let o = hess_bounded(&["study", "merge", s(&out)]);
    refused(
        &o,
        &[
            "79s1p.json: is a FIFO, not a regular file",
            "109s1p.json: is a character device",
        ],
    );
    assert!(
        t0.elapsed() < Duration::from_secs(10),
        "took {:?}",
        t0.elapsed()
    );
    // and a FIFO study.json
    std::fs::remove_file(out.join("study.json")).unwrap();
    mkfifo(&out.join("study.json"));
    refused(
        &hess_bounded(&["study", "merge", s(&out)]),
        &["study.json: is a FIFO, not a regular file"],
    );
    refused(
        &hess_bounded(&["study", "run", s(&study), "--out", s(&out), "--quiet"]),
        &["study.json: is a FIFO, not a regular file"],
    );
}

// ---- item 3: names that would lead out of their directory ----

#[test]
fn a_case_dir_leading_out_of_the_study_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let study = small_study(tmp.path(), "case");
    let out = tmp.path().join("out");
    let o = hess_bounded(&["study", "run", s(&study), "--out", s(&out), "--quiet"]);
    assert!(o.status.success(), "{}", err(&o));
    let manifest = out.join("study.json");
    let text = std::fs::read_to_string(&manifest).unwrap();
    assert!(text.contains("\"dir\": \"case\""), "{text}");
    // edited by hand: its digest no longer matches
    std::fs::write(
        &manifest,
        text.replace("\"dir\": \"case\"", "\"dir\": \"../../elsewhere\""),
    )
    .unwrap();
    refused(
        &hess_bounded(&["study", "merge", s(&out)]),
        &["study.json: its content does not match its digest"],
    );
    // and with the digest made to match, the directory check still refuses it
    std::fs::write(&manifest, &text).unwrap();
    let mut sm = hess::study::run::StudyManifest::read(&out)
        .unwrap()
        .unwrap();
    sm.cases[0].dir = "../../elsewhere".into();
    std::fs::write(&manifest, sm.bytes().unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(out.join("report"));
    let e = refused(
        &hess_bounded(&["study", "merge", s(&out)]),
        &["study.json: case 1: case directory `../../elsewhere` cannot be a file name"],
    );
    assert!(!tmp.path().join("../elsewhere").exists(), "{e}");
    assert!(!out.join("report").exists(), "a report was written: {e}");
}

#[test]
fn names_that_become_path_components_are_checked() {
    let e = hess::cycle::Cycle::from_arrays("x/../../../ESC", &[0.0, 10.0, 0.0], None, None)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("cycle name `x/../../../ESC` cannot be a file name"),
        "{e}"
    );
    // a preset's name is checked by the preset schema; the store checks every scenario name
    // it is given all the same (a name from the library API, a study)
    let tmp = tempfile::tempdir().unwrap();
    let trip = write_trip(tmp.path(), 60);
    let preset = hess::config::Preset::load("sedan").unwrap();
    let cycle = hess::cycle::Cycle::from_file(&trip).unwrap();
    let m = hess::sizing::sweep::manifest(&preset, &cycle, None).unwrap();
    let out = tmp.path().join("a/b/out");
    let e = match hess::sizing::store::Store::open_named(&out, "../../ESC", m, false) {
        Ok(_) => panic!("a scenario name with `..` was accepted"),
        Err(e) => e.to_string(),
    };
    assert!(e.starts_with("scenario directory name (from the vehicle, cycle and era names) `../../ESC` cannot be a file name"), "{e}");
    assert!(!tmp.path().join("a/ESC").exists());
}

// ---- item 4: unbounded work ----

#[test]
fn a_study_grid_over_the_case_limit_is_refused_at_once() {
    let tmp = tempfile::tempdir().unwrap();
    let values: Vec<String> = (0..100)
        .map(|i| format!("{}", 280.0 + i as f64 * 0.1))
        .collect();
    let f = tmp.path().join("big.toml");
    std::fs::write(
        &f,
        format!(
            "[study]\nname = \"big\"\n[[scenario]]\nvehicle = \"sedan\"\nsc = [\"109s1p\"]\n[scenario.grid]\n\"aging.temp_k\" = [{v}]\n\"aging.rate_multiplier\" = [{m}]\n",
            v = values.join(", "),
            m = (1..=100).map(|i| format!("{}", 1.0 + i as f64 * 0.01)).collect::<Vec<_>>().join(", ")
        ),
    )
    .unwrap();
    let t0 = Instant::now();
    refused(
        &hess_bounded(&["study", "plan", s(&f)]),
        &["key `scenario[0]`: expands to 10000 cases (1 era(s) × 100 × 100 grid values), more than the 1000 a study may have"],
    );
    assert!(
        t0.elapsed() < Duration::from_secs(5),
        "took {:?}",
        t0.elapsed()
    );
}

#[test]
fn more_shards_than_units_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let study = small_study(tmp.path(), "case");
    refused(
        &hess_bounded(&["study", "plan", s(&study), "--shards", "100000", "--sbatch"]),
        &["--shards 100000: the study has 2 units, so at most 2 shards get work"],
    );
    let o = hess_bounded(&["study", "plan", s(&study), "--shards", "2", "--sbatch"]);
    assert!(o.status.success(), "{}", err(&o));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("--array=0-1 "));
}

#[test]
fn shard_partition_of_many_units_and_shards_is_fast() {
    let ids: Vec<String> = (0..100_000).map(|i| format!("c/{i}s1p")).collect();
    let units: Vec<(&str, f64)> = ids
        .iter()
        .enumerate()
        .map(|(i, id)| (id.as_str(), (1 + i % 97) as f64))
        .collect();
    let t0 = Instant::now();
    let of = hess::study::shard::partition(&units, 100_000);
    assert!(
        t0.elapsed() < Duration::from_secs(5),
        "took {:?}",
        t0.elapsed()
    );
    let mut seen = vec![false; 100_000];
    for k in of {
        seen[k] = true;
    }
    assert!(seen.iter().all(|&x| x), "every shard gets one unit");
}

#[test]
fn mpc_horizons_are_bounded_and_clamped_to_the_cycle() {
    let tmp = tempfile::tempdir().unwrap();
    let trip = write_trip(tmp.path(), 40);
    for h in ["1e19", "18446744073709551616", "1e6000", "0.5"] {
        refused(
            &hess_bounded(&[
                "simulate",
                "--vehicle",
                "sedan",
                "--sc",
                "109s1p",
                "--cycle",
                s(&trip),
                "--strategy",
                &format!("mpc={h}"),
            ]),
            &["the horizon must lie in [1, 1e6] s", "mpc"],
        );
    }
    // the largest horizon: the window is the rest of the cycle, as for a horizon of the cycle
    let run = |h: &str| {
        let o = hess_bounded(&[
            "simulate",
            "--vehicle",
            "sedan",
            "--sc",
            "109s1p",
            "--cycle",
            s(&trip),
            "--strategy",
            &format!("mpc={h}"),
            "--json",
        ]);
        assert!(o.status.success(), "{}", err(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["cost_cny"].as_f64().unwrap()
    };
    assert_eq!(run("1e6"), run("39"));
}

#[test]
fn compare_takes_at_most_64_strategies_and_does_not_echo_the_list() {
    let list = vec!["battery-only"; 10_000].join(",");
    let e = refused(
        &hess_bounded(&[
            "compare",
            "--vehicle",
            "sedan",
            "--sc",
            "109s1p",
            "--strategies",
            &list,
        ]),
        &["10000 strategies: at most 64 can be compared in one run"],
    );
    assert!(e.len() < 400, "{} bytes of error", e.len());
    let long = format!("mpc={}", "9".repeat(100_000));
    let e = refused(
        &hess_bounded(&[
            "compare",
            "--vehicle",
            "sedan",
            "--sc",
            "109s1p",
            "--strategies",
            &long,
        ]),
        &["strategy `mpc=999", "(100004 bytes)"],
    );
    assert!(e.len() < 600, "{} bytes of error", e.len());
}

// ---- item 7: one kind of run per output directory, no stale files ----

#[test]
fn compare_rerun_removes_the_traces_it_no_longer_writes() {
    let tmp = tempfile::tempdir().unwrap();
    let trip = write_trip(tmp.path(), 40);
    let out = tmp.path().join("cmp");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let cmp = |list: &str| {
        let o = compare_sedan(&trip, list, &out);
        assert!(o.status.success(), "{}", err(&o));
    };
    cmp("battery-only,constant-split=0.5,dp");
    let traces = |d: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .filter(|n| n.starts_with("trace_"))
            .collect();
        v.sort();
        v
    };
    assert_eq!(traces(&out).len(), 3);
    cmp("battery-only");
    assert_eq!(traces(&out), ["trace_0_battery-only.csv"]);
    assert!(out.join("notes.txt").exists(), "a user's file was removed");
}

#[test]
fn output_directories_of_another_kind_of_run_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let study = small_study(tmp.path(), "sedan_trip_2026");
    let out = tmp.path().join("out");
    let o = hess_bounded(&["study", "run", s(&study), "--out", s(&out), "--quiet"]);
    assert!(o.status.success(), "{}", err(&o));
    let trip = tmp.path().join("trip.csv");
    refused(
        &hess_bounded(&[
            "size",
            "--vehicle",
            "sedan",
            "--cycle",
            s(&trip),
            "--out",
            s(&out),
            "--quiet",
        ]),
        &["is a study directory (it holds study.json)", "`hess size`"],
    );
    refused(
        &compare_sedan(&trip, "battery-only", &out),
        &["is a study directory"],
    );
    let o = hess_bounded(&["study", "merge", s(&out)]);
    assert!(o.status.success(), "the study still merges: {}", err(&o));
    // a size store refuses compare files too
    let sized = tmp.path().join("sized");
    let o = hess_bounded(&[
        "size",
        "--vehicle",
        "sedan",
        "--cycle",
        s(&trip),
        "--out",
        s(&sized),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", err(&o));
    refused(
        &compare_sedan(&trip, "battery-only", &sized),
        &["holds `hess size` results"],
    );
    // … and a study run (item 7's leftover), before any unit is written
    let before = std::fs::read_dir(&sized).unwrap().count();
    refused(
        &hess_bounded(&["study", "run", s(&study), "--out", s(&sized), "--quiet"]),
        &["holds `hess size` results", "`hess study run`"],
    );
    assert!(!sized.join("study.json").exists());
    assert_eq!(std::fs::read_dir(&sized).unwrap().count(), before);
    // a comparison's directory is refused by a study run and by a sizing
    let compared = tmp.path().join("compared");
    let o = compare_sedan(&trip, "battery-only", &compared);
    assert!(o.status.success(), "{}", err(&o));
    refused(
        &hess_bounded(&["study", "run", s(&study), "--out", s(&compared), "--quiet"]),
        &["holds `hess compare` results", "`hess study run`"],
    );
    assert!(!compared.join("study.json").exists());
    refused(
        &hess_bounded(&[
            "size",
            "--vehicle",
            "sedan",
            "--cycle",
            s(&trip),
            "--out",
            s(&compared),
            "--quiet",
        ]),
        &["holds `hess compare` results", "`hess size`"],
    );
    // a rerun of the study and of the comparison in their own directories still works
    let o = hess_bounded(&["study", "run", s(&study), "--out", s(&out), "--quiet"]);
    assert!(o.status.success(), "{}", err(&o));
    let o = compare_sedan(&trip, "battery-only", &compared);
    assert!(o.status.success(), "{}", err(&o));
}

// ---- item 6: a policy for another vehicle ----

/// The shipped truck policy (300 kW converter, 200s5p pack) and the sedan's own.
const TRUCK: &str = "builtin:drl-bc/truck-chtc_ht-200s5p";
const SEDAN: &str = "builtin:drl-bc/sedan-cltc_p-109s1p";

/// Every phrase the refusal (and the warning) of the truck policy on the sedan must have.
const TRUCK_ON_SEDAN: [&str; 3] = [
    "vehicle truck (this run: sedan)",
    "SC pack 200s5p (this run: 109s1p)",
    "action scale 300000 W (this run's DC/DC rating: 50000 W)",
];

/// The refusal of the truck policy on the sedan: names the blob, each mismatch and the flag.
fn refused_as_foreign(o: &Output) {
    let mut needles = vec![
        "policy builtin:drl-bc/truck-chtc_ht-200s5p was trained for another scenario",
        "--allow-foreign-policy",
    ];
    needles.extend(TRUCK_ON_SEDAN);
    refused(o, &needles);
}

/// `o` succeeded and printed JSON; the JSON.
fn json_of(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", err(o));
    serde_json::from_slice(&o.stdout).expect("JSON on stdout")
}

/// The `warnings` list of a JSON object (absent: empty).
fn warnings(v: &serde_json::Value) -> Vec<String> {
    v.get("warnings")
        .map(|w| {
            w.as_array()
                .expect("warnings is a list")
                .iter()
                .map(|x| x.as_str().unwrap().to_owned())
                .collect()
        })
        .unwrap_or_default()
}

/// The one warning of a run that flew the truck policy on the sedan with the flag.
fn warned_as_foreign(v: &serde_json::Value) -> String {
    let w = warnings(v);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].contains(TRUCK), "{}", w[0]);
    for n in TRUCK_ON_SEDAN {
        assert!(w[0].contains(n), "`{n}` missing from: {}", w[0]);
    }
    w[0].clone()
}

#[test]
fn compare_and_simulate_refuse_a_policy_of_another_vehicle() {
    let tmp = tempfile::tempdir().unwrap();
    let trip = write_trip(tmp.path(), 200);
    let out = tmp.path().join("out");
    let strategies = format!("dp,policy={TRUCK}");
    refused_as_foreign(&compare_sedan(&trip, &strategies, &out));
    assert!(
        !out.join("compare.json").exists(),
        "written despite the error"
    );
    // with the flag: the run, and the warning in its JSON, Markdown and text
    let o = compare_sedan_with(&trip, &strategies, &out, &["--allow-foreign-policy"]);
    assert!(o.status.success(), "{}", err(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("warning: foreign policy"), "{text}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("compare.json")).unwrap()).unwrap();
    let w = warned_as_foreign(&json);
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    assert!(md.contains(&format!("**Warning:** {w}")), "{md}");
    // f32 and integer rows of one blob: one warning; the sedan's own policy: none
    let both = format!("policy={TRUCK}:f32,policy={TRUCK}:int,policy={SEDAN}");
    let o = compare_sedan_with(&trip, &both, &out, &["--allow-foreign-policy", "--json"]);
    warned_as_foreign(&json_of(&o));
    let o = compare_sedan_with(&trip, &format!("policy={SEDAN}"), &out, &["--json"]);
    assert!(warnings(&json_of(&o)).is_empty());
    // simulate takes the same strategies
    let sim = |extra: &[&str]| {
        let strategy = format!("policy={TRUCK}");
        hess_bounded_with(
            &[
                "simulate",
                "--vehicle",
                "sedan",
                "--sc",
                "109s1p",
                "--cycle",
                s(&trip),
                "--strategy",
                &strategy,
                "--json",
            ],
            extra,
        )
    };
    refused_as_foreign(&sim(&[]));
    warned_as_foreign(&json_of(&sim(&["--allow-foreign-policy"])));
}

#[test]
fn sil_refuses_a_policy_of_another_vehicle() {
    let tmp = tempfile::tempdir().unwrap();
    let trip = write_trip(tmp.path(), 200);
    let sil = |weights: &str, extra: &[&str]| {
        hess_bounded_with(
            &[
                "sil",
                "--vehicle",
                "sedan",
                "--cycle",
                s(&trip),
                "--weights",
                weights,
            ],
            extra,
        )
    };
    refused_as_foreign(&sil(TRUCK, &[]));
    refused_as_foreign(&sil(TRUCK, &["--path", "int", "--json"]));
    let o = sil(TRUCK, &["--allow-foreign-policy"]);
    assert!(o.status.success(), "{}", err(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("warning: foreign policy"), "{text}");
    warned_as_foreign(&json_of(&sil(TRUCK, &["--allow-foreign-policy", "--json"])));
    // the sedan's own policy and the placeholder (any vehicle) fly without a word
    assert!(warnings(&json_of(&sil(SEDAN, &["--json"]))).is_empty());
    let placeholder = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../firmware-example/weights/placeholder.bin"
    );
    assert!(warnings(&json_of(&sil(placeholder, &["--json"]))).is_empty());
    // a file copy of the truck blob is the truck blob, whatever it is called
    let copy = tmp.path().join("sedan-cltc_p-109s1p.bin");
    write_truck_blob(&copy);
    refused(&sil(s(&copy), &[]), &TRUCK_ON_SEDAN);
}

#[test]
fn feasibility_refuses_an_ems_policy_of_another_vehicle() {
    let tmp = tempfile::tempdir().unwrap();
    let trip = write_trip(tmp.path(), 200);
    let feas = |ems: &str, extra: &[&str]| {
        let ems = format!("policy={ems}");
        hess_bounded_with(
            &[
                "feasibility",
                "--vehicle",
                "sedan",
                "--cycle",
                s(&trip),
                "--era",
                "2026",
                "--ems",
                &ems,
                "--json",
            ],
            extra,
        )
    };
    refused_as_foreign(&feas(TRUCK, &[]));
    let v = json_of(&feas(TRUCK, &["--allow-foreign-policy"]));
    let w = warned_as_foreign(&v);
    let rows = v["rows"].as_array().unwrap();
    assert!(!rows.is_empty());
    for r in rows {
        let note = r["ems_note"].as_str().unwrap();
        assert!(note.contains(&format!("WARNING: {w}")), "{note}");
    }
    assert!(warnings(&json_of(&feas(SEDAN, &[]))).is_empty());
    // the sensitivities fly the EMS of the feasibility analysis at every point
    let sens = |extra: &[&str]| {
        let ems = format!("policy={TRUCK}");
        hess_bounded_with(
            &[
                "sensitivity",
                "--param",
                "temp",
                "--values",
                "25",
                "--vehicle",
                "sedan",
                "--cycle",
                s(&trip),
                "--ems",
                &ems,
                "--json",
            ],
            extra,
        )
    };
    refused_as_foreign(&sens(&[]));
    warned_as_foreign(&json_of(&sens(&["--allow-foreign-policy"])));
}

#[test]
fn policies_dir_refuses_a_blob_named_for_another_scenario() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("policies");
    std::fs::create_dir_all(dir.join("drl-bc")).unwrap();
    // the truck's blob under the sedan's name (no summary beside it: the header says it all)
    let renamed = dir.join("drl-bc/sedan-cltc_p-109s1p.bin");
    write_truck_blob(&renamed);
    let policies = |extra: &[&str]| {
        hess_bounded_with(
            &["policies", "--dir", s(&dir), "--training-only", "--json"],
            extra,
        )
    };
    let mut needles = vec![s(&renamed), "--allow-foreign-policy"];
    needles.extend(TRUCK_ON_SEDAN);
    refused(&policies(&[]), &needles);
    // the specialists' runs fly the same file: refused before their DP solves
    let o = hess_bounded(&["policies", "--dir", s(&dir), "--specialists", "--json"]);
    refused(&o, &needles);
    // a general policy: the truck's blob beside the Sedan's summary
    std::fs::create_dir_all(dir.join("general")).unwrap();
    let general = |name: &str| hess::io::policies::PolicyRef::parse(name).unwrap();
    std::fs::write(
        dir.join("general/sedan.bin"),
        general("builtin:general/truck").bytes().unwrap(),
    )
    .unwrap();
    std::fs::write(
        dir.join("general/sedan.json"),
        general("builtin:general/sedan").summary_json().unwrap(),
    )
    .unwrap();
    let o = hess_bounded(&["policies", "--dir", s(&dir), "--general", "--json"]);
    refused(
        &o,
        &[
            "general/sedan.bin was trained for another scenario",
            "vehicle truck (this run: sedan)",
            "--allow-foreign-policy",
        ],
    );
    std::fs::remove_dir_all(dir.join("general")).unwrap();
    let v = json_of(&policies(&["--allow-foreign-policy"]));
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 1, "{rows:?}");
    let w = rows[0]["warning"].as_str().expect("the row's warning");
    for n in TRUCK_ON_SEDAN {
        assert!(w.contains(n), "`{n}` missing from: {w}");
    }
    // the sedan's own blob there: no warning
    std::fs::write(
        &renamed,
        hess::io::policies::PolicyRef::parse(SEDAN)
            .unwrap()
            .bytes()
            .unwrap(),
    )
    .unwrap();
    let v = json_of(&policies(&[]));
    assert!(v["rows"][0]["warning"].is_null(), "{v}");
}

// ---- item 10: messages ----

#[test]
fn messages_say_what_is_wrong() {
    refused(
        &hess(&["limiter-config", "--vehicle", "nope"]),
        &["unknown"],
    );
    let e = refused(&hess(&["limiter-config", "--vehicle", "nope"]), &[]);
    assert!(!e.contains("no default SC size"), "{e}");
    let e = refused(
        &hess(&["policies", "--dir", "/dev/null"]),
        &["/dev/null: is not a directory"],
    );
    assert!(!e.contains("does not exist"), "{e}");
    refused(
        &hess(&["policies", "--dir", "/no/such/dir"]),
        &["/no/such/dir: No such file or directory"],
    );
}

/// Issue 22 item 10: an error echoed a 100 KB argument whole (every command, clap's errors too).
#[test]
fn errors_quote_a_100_kb_argument_clipped() {
    let long = "x".repeat(100_000);
    let l = long.as_str();
    for args in [
        &["simulate", "--vehicle", l][..],
        &["simulate", "--vehicle", "sedan", "--sc", l],
        &["simulate", "--vehicle", "sedan", "--era", l],
        &["simulate", "--vehicle", "sedan", "--strategy", l],
        &["simulate", "--vehicle", "sedan", "--cycle", l],
        &["presets", "show", l],
        &["rules", "show", l],
        &["study", "plan", l],
        &["dp", "--vehicle", "sedan", "--soc0", l],
        &["feasibility", "--vehicle", "sedan", "--ems", l],
        &["weights", "inspect", l],
    ] {
        let o = hess_bounded(args);
        let e = err(&o);
        assert!(!o.status.success(), "{:?} succeeded", &args[..2]);
        assert!(!e.contains("panicked"), "{e}");
        assert!(
            e.len() < 2_000,
            "{:?}: {} bytes of error: {}",
            &args[..args.len() - 1],
            e.len(),
            &e[..300]
        );
        assert!(e.contains("… (100000 bytes)"), "{:?}: {e}", &args[..2]);
    }
}

// ---- item 5: results edited in place ----

/// `path`'s JSON with the first number of its `result` scaled by 1.5 (still a valid file).
fn edit_result(path: &Path) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let r = v["result"].as_object_mut().expect("a result object");
    let (_, x) = r
        .iter_mut()
        .find(|(_, x)| x.as_f64().is_some_and(|f| f != 0.0) && !x.is_u64())
        .expect("a float in the result");
    *x = serde_json::json!(x.as_f64().unwrap() * 1.5);
    std::fs::write(path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

#[test]
fn an_edited_candidate_file_is_recomputed_and_an_edited_unit_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let trip = write_trip(tmp.path(), 60);
    let out = tmp.path().join("out");
    let first = size_sedan(&trip, &out);
    assert!(first.status.success(), "{}", err(&first));
    let cands = out.join("sedan_trip_2026/candidates");
    let file = cands.join("79s1p.json");
    let before = std::fs::read(&file).unwrap();
    edit_result(&file);
    let again = size_sedan(&trip, &out);
    assert!(again.status.success(), "{}", err(&again));
    let e = err(&again);
    assert!(
        e.contains("79s1p.json") && e.contains("does not match its digest"),
        "{e}"
    );
    // `hess size --json`: one object, the scenarios in `scenarios`
    let v = |o: &Output| -> serde_json::Value {
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()["scenarios"].clone()
    };
    assert_eq!(v(&again)[0]["computed_now"], 1, "{}", v(&again));
    assert_eq!(v(&first)[0]["selected"], v(&again)[0]["selected"]);
    assert_eq!(
        std::fs::read(&file).unwrap(),
        before,
        "rewritten as computed"
    );
    // a unit of a study edited in place: the merge names it
    let study = small_study(tmp.path(), "case");
    let sout = tmp.path().join("sout");
    let o = hess_bounded(&["study", "run", s(&study), "--out", s(&sout), "--quiet"]);
    assert!(o.status.success(), "{}", err(&o));
    edit_result(&sout.join("case/candidates/109s1p.json"));
    refused(
        &hess_bounded(&["study", "merge", s(&sout)]),
        &["109s1p.json", "does not match its digest"],
    );
}
