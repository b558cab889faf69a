//! A proptest-driven corpus per input format (issue 22): preset TOML, cycle CSV, study TOML,
//! rules TOML and the weights blob, each a valid seed file mutated by random edits (tokens of
//! the format inserted, bytes deleted or replaced) plus wholly random text. Every case must
//! give `Ok` or an error — never a panic — within 5 s. In the slow set (`#[ignore]`; CI runs
//! `--include-ignored`): 10⁵ cases in all by default (`HESS_FUZZ_CASES` per format overrides).
//! Deterministic: proptest's seed is fixed per test, so a failure reproduces.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use std::time::{Duration, Instant};

/// Longest a case may take.
const CASE_LIMIT: Duration = Duration::from_secs(5);

/// Tokens that matter to the parsers: structure, numbers at the edges of f64, odd text.
const TOKENS: &[&str] = &[
    "=",
    "[",
    "]",
    "[[",
    "]]",
    "\"",
    "'''",
    "\n",
    ",",
    ";",
    "#",
    "{",
    "}",
    ".",
    "-",
    "+",
    "1e308",
    "-1e308",
    "1e-320",
    "nan",
    "inf",
    "-inf",
    "0",
    "-0",
    "18446744073709551616",
    "9223372036854775807",
    "-1",
    "1.5",
    "true",
    "\u{0}",
    "\u{1b}[2J",
    "é",
    "\u{feff}",
    "base = \"sedan\"\n",
    "[vehicle]\n",
    "[[scenario]]\nvehicle = \"sedan\"\n",
    "[scenario.grid]\n\"aging.temp_k\" = [1, 2, 3]\n",
    "[[prices.era]]\n",
    "../../x",
    "time_s,speed_kmh\n",
    ",,,\n",
    "1,2,3,4,5\n",
];

/// `seed` with up to 8 random edits.
fn mutated(seed: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    let edit = (
        any::<prop::sample::Index>(),
        0u8..4,
        prop::sample::select(TOKENS),
        1usize..64,
        any::<u8>(),
    );
    prop::collection::vec(edit, 0..8).prop_map(move |edits| {
        let mut s = seed.clone();
        for (at, op, tok, len, byte) in edits {
            let i = at.index(s.len() + 1);
            match op {
                0 => {
                    s.splice(i..i, tok.bytes());
                }
                1 => {
                    let end = (i + len).min(s.len());
                    s.drain(i..end);
                }
                2 if i < s.len() => s[i] = byte,
                _ => {
                    // repeat a slice: long lines, many rows or tables
                    let end = (i + len).min(s.len());
                    let piece: Vec<u8> = s[i..end].to_vec();
                    for _ in 0..(len % 7) {
                        s.splice(i..i, piece.iter().copied());
                    }
                }
            }
        }
        s
    })
}

/// The seed mutated, or random bytes.
fn inputs(seed: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        8 => mutated(seed),
        1 => prop::collection::vec(any::<u8>(), 0..512),
    ]
}

fn cases(default: u32) -> u32 {
    std::env::var("HESS_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Run `check` on `cases` inputs from `seed`; a panic or a slow case fails the test.
fn fuzz(name: &str, seed: Vec<u8>, n: u32, check: impl Fn(&[u8])) {
    let config = Config {
        cases: n,
        failure_persistence: None,
        ..Config::default()
    };
    let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &[22; 32]);
    let mut runner = TestRunner::new_with_rng(config, rng);
    runner
        .run(&inputs(seed), |bytes| {
            let t0 = Instant::now();
            check(&bytes);
            let dt = t0.elapsed();
            prop_assert!(dt < CASE_LIMIT, "{name}: a case took {dt:?}");
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{name}: {e}"));
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
#[ignore = "slow: 20,000 cases"]
fn preset_toml_never_panics() {
    let seed = format!(
        "{}\n[vehicle]\nm_veh_kg = 1890\n[battery]\ncell_ah = 0.1\n",
        include_str!("../presets/sedan.toml")
    );
    fuzz("preset", seed.into_bytes(), cases(20_000), |b| {
        let _ = hess::config::Preset::from_toml_str("fuzz.toml", &text(b));
    });
}

#[test]
#[ignore = "slow: 20,000 cases"]
fn cycle_csv_never_panics() {
    let seed: String = include_str!("../../cycles/cltc_p.csv")
        .lines()
        .take(40)
        .map(|l| format!("{l}\n"))
        .collect();
    fuzz("cycle", seed.into_bytes(), cases(20_000), |b| {
        let _ = hess::cycle::Cycle::from_csv_str(
            "fuzz.csv",
            &text(b),
            hess::cycle::CycleSource::Generated,
        );
    });
}

#[test]
#[ignore = "slow: 10,000 cases"]
fn study_toml_never_panics() {
    let seed = "[study]\nname = \"f\"\nrule = \"fewest-cells-within=5\"\n\
        [[scenario]]\nvehicle = \"sedan\"\ncycle = \"cltc_p\"\nsc = [\"109s1p\", \"79s1p\"]\neras = [\"2026\"]\n\
        [scenario.overrides]\naging.rate_multiplier = 1.1\n\
        [scenario.grid]\n\"aging.temp_k\" = [288.15, 298.15]\n";
    fuzz("study", seed.as_bytes().to_vec(), cases(10_000), |b| {
        if let Ok(s) = hess::study::Study::from_toml_str("fuzz.toml", &text(b), None) {
            let _ = hess::study::Plan::new(s);
        }
    });
}

#[test]
#[ignore = "slow: 20,000 cases"]
fn rules_toml_never_panics() {
    let dir = tempfile::tempdir().unwrap();
    let cycle = dir.path().join("short.csv");
    let mut csv = String::from("time_s,speed_kmh\n");
    for t in 0..=60 {
        csv.push_str(&format!("{t},{}\n", if t < 30 { t } else { 60 - t }));
    }
    std::fs::write(&cycle, csv).unwrap();
    let out = dir.path().join("r.toml");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_hess"))
        .args([
            "rules",
            "extract",
            "--vehicle",
            "sedan",
            "--sc",
            "109s1p",
            "--cycle",
        ])
        .arg(&cycle)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let seed = std::fs::read(&out).unwrap();
    fuzz("rules", seed, cases(20_000), |b| {
        if let Ok(r) = hess::ems::rules_file::RulesFile::from_toml_str("fuzz.toml", &text(b)) {
            let t = &r.table;
            for p in [-1e9, -50e3, 0.0, 12e3, 1e9, f64::NAN] {
                for soc in [0.0, 0.5, 1.0, f64::NAN] {
                    let _ = t.command_w(p, soc);
                }
            }
        }
    });
}

#[test]
#[ignore = "slow: 30,000 cases"]
fn weights_blob_never_panics() {
    let seed = std::fs::read(format!(
        "{}/../policies/bc/sedan-cltc_p-109s1p.bin",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    fuzz("blob", seed, cases(30_000), |b| {
        let _ = hess::io::weights::decode_blob(b);
    });
}
