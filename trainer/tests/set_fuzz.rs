//! The sixth input format of issue 22's fuzz corpus (`host-sim/tests/fuzz_inputs.rs` holds the
//! other five): `hess-train --set` JSON, parsed as the binary parses it and merged into the
//! specialist and the general configurations (`TrainConfig::merged`, `GeneralConfig::merged`,
//! validated by `trainer::settings`). A valid patch — every setting a user may set, at its
//! default — is mutated by random edits (JSON tokens and numbers at the edges of f64 inserted,
//! bytes deleted, replaced or repeated), plus wholly random bytes. Every case must give `Ok` or
//! an error, never a panic, within 5 s. Slow set (`#[ignore]`; CI runs `--include-ignored`):
//! 20,000 cases per configuration by default (`HESS_FUZZ_CASES` overrides), with the 10⁵ of
//! the other formats. Deterministic: proptest's seed is fixed, so a failure reproduces.

#[path = "../../host-sim/tests/fuzz_engine/mod.rs"]
mod fuzz_engine;
use fuzz_engine::cases;
use serde_json::Value;
use std::sync::atomic::{AtomicUsize, Ordering};
use trainer::general::GeneralConfig;
use trainer::settings::{FIXED_GENERAL, FIXED_SPECIALIST};
use trainer::train::{Method, TrainConfig};

/// Tokens that matter to a JSON parser and to the settings' checks: structure, numbers at the
/// edges of f64 and of the integer types, odd text, the keys of the weighting variants.
const TOKENS: &[&str] = &[
    "{",
    "}",
    "[",
    "]",
    ":",
    ",",
    "\"",
    "\\",
    "\\u0000",
    "\\ud800",
    "null",
    "true",
    "false",
    "0",
    "-0",
    "-1",
    "1.5",
    "1e308",
    "-1e308",
    "1e309",
    "1e-320",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "-9223372036854775808",
    "4294967296",
    "65536",
    "\"Uniform\"",
    "{\"Curvature\": {\"delta_frac\": 0.02, \"clip\": 10.0}}",
    "\"bc\": {}",
    "\"rl\": null",
    "\"method\": \"bc\"",
    "\"seed\": 1",
    "é",
    "\u{feff}",
];

/// A configuration as a `--set` patch: every key but those the command line sets (which the
/// merge refuses outright, so a seed holding them would end every case at that check).
fn patch_of<T: serde::Serialize>(config: &T, fixed: &[(&str, &str)]) -> Vec<u8> {
    let mut v = serde_json::to_value(config).unwrap();
    let obj = v.as_object_mut().unwrap();
    for (k, _) in fixed {
        obj.remove(*k);
    }
    serde_json::to_vec_pretty(&v).unwrap()
}

/// `bytes` as `hess-train` reads `--set`: a JSON value, or the "not JSON" error.
fn parsed(bytes: &[u8]) -> Option<Value> {
    serde_json::from_slice(bytes).ok()
}

/// How many cases reached the merge, and how many the merge accepted: a corpus whose cases all
/// stop at the JSON parser, or are all refused, would test the settings' checks on nothing.
#[derive(Default)]
struct Reached {
    merged: AtomicUsize,
    accepted: AtomicUsize,
}

impl Reached {
    fn count(&self, r: anyhow::Result<impl Sized>) {
        self.merged.fetch_add(1, Ordering::Relaxed);
        if r.is_ok() {
            self.accepted.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// At least 10 % of `n` cases reach the merge, and some are accepted and some refused.
    fn check(&self, name: &str, n: u32) {
        let (m, a) = (
            self.merged.load(Ordering::Relaxed),
            self.accepted.load(Ordering::Relaxed),
        );
        eprintln!("{name}: {n} cases, {m} reached the merge, {a} accepted");
        assert!(m * 10 >= n as usize, "{name}: only {m} of {n} cases parse");
        assert!(a > 0 && a < m, "{name}: {a} of {m} merged cases accepted");
    }
}

#[test]
#[ignore = "slow: 20,000 cases"]
fn specialist_set_json_never_panics() {
    // DRL-BC: both the BC and the RL sections, so every specialist setting is in the seed
    let base = TrainConfig::new(Method::DrlBc, "sedan", "cltc_p", "109s1p", 42, None);
    let seed = patch_of(&base, FIXED_SPECIALIST);
    // the seed itself is a valid patch (else the corpus would test nothing but refusals)
    base.merged(&parsed(&seed).unwrap()).unwrap();
    let (n, reached) = (cases(20_000), Reached::default());
    fuzz_engine::fuzz(TOKENS, "specialist --set", seed, n, |b| {
        if let Some(v) = parsed(b) {
            reached.count(base.merged(&v));
        }
    });
    reached.check("specialist --set", n);
}

#[test]
#[ignore = "slow: 20,000 cases"]
fn general_set_json_never_panics() {
    let base = GeneralConfig::new("sedan", "109s1p", Some("2030"), 42);
    let seed = patch_of(&base, FIXED_GENERAL);
    base.merged(&parsed(&seed).unwrap()).unwrap();
    let (n, reached) = (cases(20_000), Reached::default());
    fuzz_engine::fuzz(TOKENS, "general --set", seed, n, |b| {
        if let Some(v) = parsed(b) {
            reached.count(base.merged(&v));
        }
    });
    reached.check("general --set", n);
}
