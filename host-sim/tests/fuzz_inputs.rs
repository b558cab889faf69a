//! A proptest-driven corpus per input format (issue 22): preset TOML, cycle CSV, study TOML,
//! rules TOML and the weights blob, each a valid seed file mutated by random edits (tokens of
//! the format inserted, bytes deleted or replaced) plus wholly random text. Every case must
//! give `Ok` or an error — never a panic — within 5 s. In the slow set (`#[ignore]`; CI runs
//! `--include-ignored`): 10⁵ cases in all by default (`HESS_FUZZ_CASES` per format overrides).
//! Deterministic: proptest's seed is fixed per test, so a failure reproduces.

mod fuzz_engine;
use fuzz_engine::cases;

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
    fuzz_engine::fuzz(TOKENS, "preset", seed.into_bytes(), cases(20_000), |b| {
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
    fuzz_engine::fuzz(TOKENS, "cycle", seed.into_bytes(), cases(20_000), |b| {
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
    fuzz_engine::fuzz(
        TOKENS,
        "study",
        seed.as_bytes().to_vec(),
        cases(10_000),
        |b| {
            if let Ok(s) = hess::study::Study::from_toml_str("fuzz.toml", &text(b), None) {
                let _ = hess::study::Plan::new(s);
            }
        },
    );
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
    fuzz_engine::fuzz(TOKENS, "rules", seed, cases(20_000), |b| {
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
    fuzz_engine::fuzz(TOKENS, "blob", seed, cases(30_000), |b| {
        let _ = hess::io::weights::decode_blob(b);
    });
}
