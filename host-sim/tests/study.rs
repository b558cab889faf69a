//! `hess study plan|run|merge` end to end on a small study: a Sedan sweep and a Bus grid on a
//! 240-step cut of CLTC-P (70 units, well under a second of CPU per full run).

mod common;

use common::hess;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Output;

/// The first 240 rows of CLTC-P as `dir/trip.csv` (`bump` km/h added to one speed: other inputs).
fn write_trip(dir: &Path, bump: f64) {
    let mut c = hess::cycle::Cycle::builtin("cltc_p").unwrap();
    let rows = 240;
    c.time_s.truncate(rows);
    c.speed_kmh.truncate(rows);
    c.grade_pct.truncate(rows);
    c.payload_kg.truncate(rows);
    let mid = (1..rows).find(|&k| c.speed_kmh[k] > 20.0).unwrap();
    c.speed_kmh[mid] += bump;
    std::fs::write(dir.join("trip.csv"), c.to_csv_string()).unwrap();
}

/// The test study: every Sedan candidate, and the Bus at two sizes × two eras × two
/// temperatures; inputs named relative to the study file.
fn study_text(temp_hi: f64) -> String {
    format!(
        "[study]\nname = \"cli-test\"\n\
         [[scenario]]\nlabel = \"Sedan trip\"\nvehicle = \"sedan\"\ncycle = \"trip.csv\"\npaper_sc = \"109s1p\"\n\
         [[scenario]]\nvehicle = \"bus\"\ncycle = \"trip.csv\"\nsc = [\"166s1p\", \"100s2p\"]\neras = [\"2026\", \"2030\"]\n\
         [scenario.grid]\n\"aging.temp_k\" = [288.15, {temp_hi:?}]\n"
    )
}

const UNITS: usize = 62 + 8;

struct Fixture {
    _tmp: tempfile::TempDir,
    root: PathBuf,
    study: PathBuf,
}

fn fixture() -> Fixture {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().to_path_buf();
    let inputs = root.join("inputs");
    std::fs::create_dir_all(&inputs).unwrap();
    write_trip(&inputs, 0.0);
    let study = inputs.join("study.toml");
    std::fs::write(&study, study_text(308.15)).unwrap();
    Fixture {
        _tmp: tmp,
        root,
        study,
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json(o: &Output) -> Value {
    assert!(o.status.success(), "hess failed: {}", stderr(o));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// `hess study run STUDY --out OUT [extra…] --quiet --json` (from another working directory, so
/// the study's relative inputs must resolve against the study file).
fn run(study: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "study",
        "run",
        s(study),
        "--out",
        s(out),
        "--quiet",
        "--json",
    ];
    args.extend_from_slice(extra);
    std::process::Command::new(env!("CARGO_BIN_EXE_hess"))
        .args(&args)
        .current_dir(std::env::temp_dir())
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("JOB_COMPLETION_INDEX")
        .output()
        .unwrap()
}

/// Every file under `dir` (relative path → bytes), sorted.
fn tree(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().display().to_string();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

fn unit_files(out: &Path) -> Vec<PathBuf> {
    let mut v = Vec::new();
    for case in std::fs::read_dir(out).unwrap() {
        let c = case.unwrap().path().join("candidates");
        if c.is_dir() {
            for f in std::fs::read_dir(&c).unwrap() {
                let p = f.unwrap().path();
                if p.extension().is_some_and(|x| x == "json") {
                    v.push(p);
                }
            }
        }
    }
    v.sort();
    v
}

#[test]
fn plan_prints_units_cpu_memory_and_shard_sizes() {
    let f = fixture();
    let o = hess(&["study", "plan", s(&f.study), "--shards", "3"]);
    let text = String::from_utf8(o.stdout.clone()).unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    for needle in [
        &format!("{UNITS} units in 5 cases") as &str,
        "sedan_trip_2026 ",
        "bus_trip_2030__aging.temp_k=308.15",
        "3 shard(s), 1 CPU(s) each",
        "0/3",
        "2/3",
        "sbatch (with margins for a slower node): --array=0-2 --cpus-per-task=1 --time=00:05:00 --mem=",
    ] {
        assert!(text.contains(needle), "`{needle}` missing:\n{text}");
    }
    let v = json(&hess(&[
        "study",
        "plan",
        s(&f.study),
        "--shards",
        "3",
        "--cpus-per-task",
        "2",
        "--json",
    ]));
    assert_eq!(v["units"], UNITS);
    let shards = v["shards"].as_array().unwrap();
    let sizes: Vec<u64> = shards
        .iter()
        .map(|x| x["units"].as_u64().unwrap())
        .collect();
    assert_eq!(sizes.iter().sum::<u64>(), UNITS as u64);
    assert!(
        sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 2,
        "{sizes:?}"
    );
    let cpu: f64 = v["cpu_s"].as_f64().unwrap();
    assert!(cpu > 0.0);
    for sh in shards {
        assert!(sh["memory_bytes"].as_u64().unwrap() > 8 << 20);
        assert!(sh["wall_s"].as_f64().unwrap() < sh["cpu_s"].as_f64().unwrap());
    }
    assert_eq!(v["sbatch"]["cpus_per_task"], 2);
}

#[test]
fn shards_cover_every_unit_once_rerun_skips_and_merge_equals_the_unsharded_run() {
    let f = fixture();
    let whole = f.root.join("whole");
    let r = json(&run(&f.study, &whole, &[]));
    assert_eq!(
        (r["computed"].as_u64(), r["shard"].as_str()),
        (Some(UNITS as u64), Some("0/1"))
    );
    assert!(r["report_files"].as_array().unwrap().len() >= 5);

    let sharded = f.root.join("sharded");
    let mut total = 0;
    for k in 0..3 {
        let r = json(&run(&f.study, &sharded, &["--shard", &format!("{k}/3")]));
        let n = r["units_in_shard"].as_u64().unwrap();
        // run one after another: a unit of two shards would be found finished by the second
        assert_eq!(r["computed"].as_u64(), Some(n), "shard {k}: {r}");
        assert!(r["report_files"].is_null(), "a shard writes no report");
        total += n;
    }
    assert_eq!(
        total, UNITS as u64,
        "the shards do not cover the study exactly"
    );
    let files = unit_files(&sharded);
    assert_eq!(files.len(), UNITS);
    let fp = json(&hess(&["study", "plan", s(&f.study), "--json"]))["fingerprint"].clone();
    for p in &files {
        let v: Value = serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        let case = p.parent().unwrap().parent().unwrap().file_name().unwrap();
        let unit = format!(
            "{}/{}",
            case.to_str().unwrap(),
            p.file_stem().unwrap().to_str().unwrap()
        );
        assert_eq!(
            (&v["study"], v["unit"].as_str()),
            (&fp, Some(unit.as_str()))
        );
    }

    // a rerun of a shard computes nothing; after a lost file, only that unit
    let r = json(&run(&f.study, &sharded, &["--shard", "1/3"]));
    assert_eq!(r["computed"], 0);
    assert_eq!(r["reused"], r["units_in_shard"]);
    std::fs::remove_file(&files[3]).unwrap();
    let mut recomputed = 0;
    for k in 0..3 {
        recomputed += json(&run(&f.study, &sharded, &["--shard", &format!("{k}/3")]))["computed"]
            .as_u64()
            .unwrap();
    }
    assert_eq!(recomputed, 1);

    let m = json(&hess(&["study", "merge", s(&sharded), "--json"]));
    assert_eq!(m["units"], UNITS);
    let a = tree(&whole.join("report"));
    let b = tree(&sharded.join("report"));
    assert_eq!(
        a.iter().map(|x| &x.0).collect::<Vec<_>>(),
        b.iter().map(|x| &x.0).collect::<Vec<_>>()
    );
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(
            x == y,
            "{name} differs between the merged shards and the unsharded run"
        );
    }
    let names: Vec<&str> = a.iter().map(|x| x.0.as_str()).collect();
    for want in [
        "study.md",
        "cases.csv",
        "results.json",
        "fig6_sedan_trip_2026.svg",
        "candidates/sedan_trip_2026.csv",
    ] {
        assert!(names.contains(&want), "{want} not in {names:?}");
    }
    let md = String::from_utf8(a.iter().find(|x| x.0 == "study.md").unwrap().1.clone()).unwrap();
    assert!(
        md.contains("| Sedan trip | 2026 |") && md.contains("aging.temp_k=308.15"),
        "{md}"
    );
    // a merge into another report directory writes the same bytes there
    let other = f.root.join("elsewhere");
    json(&hess(&[
        "study",
        "merge",
        s(&sharded),
        "--out",
        s(&other),
        "--json",
    ]));
    assert_eq!(tree(&other), a);
}

#[test]
fn a_study_with_other_inputs_is_refused_by_name() {
    let f = fixture();
    let out = f.root.join("out");
    json(&run(&f.study, &out, &["--shard", "0/2"]));
    let manifest = std::fs::read(out.join("study.json")).unwrap();
    // another grid value, then other cycle data under the same file name
    let other_dir = f.root.join("other");
    std::fs::create_dir_all(&other_dir).unwrap();
    let other = other_dir.join("study.toml");
    std::fs::write(&other, study_text(318.15)).unwrap();
    write_trip(&other_dir, 0.0);
    let bumped_dir = f.root.join("bumped");
    std::fs::create_dir_all(&bumped_dir).unwrap();
    let bumped = bumped_dir.join("study.toml");
    std::fs::write(&bumped, study_text(308.15)).unwrap();
    write_trip(&bumped_dir, 1.0);
    let fp = |p: &Path| {
        json(&hess(&["study", "plan", s(p), "--json"]))["fingerprint"]
            .as_str()
            .unwrap()
            .to_string()
    };
    let ours = fp(&f.study);
    for p in [&other, &bumped] {
        let o = run(p, &out, &["--shard", "1/2"]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(
            e.contains(&format!(
                "holds the results of study `cli-test` (fingerprint {ours}"
            )) && e.contains(&format!(
                "not of this study `cli-test` (fingerprint {}",
                fp(p)
            )),
            "{e}"
        );
        assert!(!e.contains("panicked"), "{e}");
    }
    assert_eq!(std::fs::read(out.join("study.json")).unwrap(), manifest);
}

#[test]
fn merge_names_the_missing_and_damaged_units_and_writes_nothing() {
    let f = fixture();
    let out = f.root.join("out");
    json(&run(&f.study, &out, &["--shard", "0/2"]));
    json(&run(&f.study, &out, &["--shard", "1/2"]));
    let files = unit_files(&out);
    std::fs::remove_file(&files[0]).unwrap();
    std::fs::write(&files[5], "{\"scenario\": 1").unwrap();
    let report = f.root.join("report");
    let o = hess(&[
        "study",
        "merge",
        s(&out),
        "--out",
        s(&report),
        "--shards",
        "2",
    ]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    let id = |p: &PathBuf| {
        format!(
            "{}/{}",
            p.parent()
                .unwrap()
                .parent()
                .unwrap()
                .file_name()
                .unwrap()
                .to_str()
                .unwrap(),
            p.file_stem().unwrap().to_str().unwrap()
        )
    };
    assert!(e.contains(&format!("2 of {UNITS} units missing: ")), "{e}");
    assert!(e.contains(&format!("{} (shard ", id(&files[0]))), "{e}");
    assert!(
        e.contains(&id(&files[5])) && e.contains("not a candidate file"),
        "{e}"
    );
    assert!(
        !report.exists(),
        "a failed merge wrote {}",
        report.display()
    );
    let o = hess(&["study", "merge", s(&f.root)]);
    assert!(
        stderr(&o).contains("has no study.json: not a study directory"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn the_shard_comes_from_slurm_or_kubernetes_when_not_given() {
    let f = fixture();
    let out = f.root.join("out");
    let go = |vars: &[(&str, &str)], extra: &[&str]| {
        let mut args = vec![
            "study",
            "run",
            s(&f.study),
            "--out",
            s(&out),
            "--quiet",
            "--json",
        ];
        args.extend_from_slice(extra);
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_hess"));
        c.args(&args)
            .env_remove("SLURM_ARRAY_TASK_ID")
            .env_remove("JOB_COMPLETION_INDEX");
        for (k, v) in vars {
            c.env(k, v);
        }
        c.output().unwrap()
    };
    let r = json(&go(
        &[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_MIN", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "5"),
        ],
        &[],
    ));
    assert_eq!(r["shard"], "1/5");
    assert!(r["shard_source"]
        .as_str()
        .unwrap()
        .contains("SLURM_ARRAY_TASK_ID=4"));
    let r = json(&go(&[("JOB_COMPLETION_INDEX", "2")], &["--shards", "5"]));
    assert_eq!(r["shard"], "2/5");
    let o = go(&[("JOB_COMPLETION_INDEX", "2")], &[]);
    assert!(stderr(&o).contains("pass --shards N"), "{}", stderr(&o));
    let o = go(&[], &["--shard", "5/5"]);
    assert!(
        stderr(&o).contains("--shard: shard `5/5`: shard index 5 is not below the shard count 5"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_bad_study_file_gets_every_problem_with_its_key_path() {
    let f = fixture();
    let bad = f.study.with_file_name("bad.toml");
    std::fs::write(
        &bad,
        "[study]\nname = \"x\"\n[[scenario]]\nvehicle = \"sedan\"\ncycle = \"nope.csv\"\n\
         [[scenario]]\nvehicle = \"suv\"\nsc = \"some\"\n[scenario.overrides]\ndp.soc_points = 1\n",
    )
    .unwrap();
    let o = hess(&["study", "plan", s(&bad)]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    for needle in [
        &format!("{}: 3 problems:", bad.display()) as &str,
        "key `scenario[0].cycle`: ",
        "nope.csv",
        "key `scenario[1].sc`: must be \"all\" or a non-empty list",
        "key `scenario[1].overrides.dp.soc_points`: 1 is outside",
    ] {
        assert!(e.contains(needle), "`{needle}` missing:\n{e}");
    }
    let o = hess(&["study", "plan", "/dev/zero"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
}
