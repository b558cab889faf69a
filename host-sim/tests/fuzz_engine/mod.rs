//! The mutation engine of the fuzz corpus (issue 22), shared by `host-sim/tests/fuzz_inputs.rs`
//! (five formats) and `trainer/tests/set_fuzz.rs` (`--set` JSON, by `#[path]`): a valid seed
//! mutated by up to 8 random edits (a format token inserted, bytes deleted, a byte replaced, a
//! slice repeated), or wholly random bytes; every case must give `Ok` or an error, never a
//! panic, within [`CASE_LIMIT`]. proptest's seed is fixed, so a failure reproduces.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use std::time::{Duration, Instant};

/// Longest a case may take.
pub const CASE_LIMIT: Duration = Duration::from_secs(5);

/// `seed` with up to 8 random edits drawing inserted text from `tokens`.
fn mutated(seed: Vec<u8>, tokens: &'static [&'static str]) -> impl Strategy<Value = Vec<u8>> {
    let edit = (
        any::<prop::sample::Index>(),
        0u8..4,
        prop::sample::select(tokens),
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
                    // repeat a slice: long lines, many rows, deep nesting, repeated keys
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
fn inputs(seed: Vec<u8>, tokens: &'static [&'static str]) -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        8 => mutated(seed, tokens),
        1 => prop::collection::vec(any::<u8>(), 0..512),
    ]
}

/// `default` cases, or `HESS_FUZZ_CASES`.
pub fn cases(default: u32) -> u32 {
    std::env::var("HESS_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Run `check` on `n` inputs from `seed` and `tokens` (named `name` in a failure); a panic or a slow case fails the test.
pub fn fuzz(
    tokens: &'static [&'static str],
    name: &str,
    seed: Vec<u8>,
    n: u32,
    check: impl Fn(&[u8]),
) {
    let config = Config {
        cases: n,
        failure_persistence: None,
        ..Config::default()
    };
    let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &[22; 32]);
    let mut runner = TestRunner::new_with_rng(config, rng);
    runner
        .run(&inputs(seed, tokens), |bytes| {
            let t0 = Instant::now();
            check(&bytes);
            let dt = t0.elapsed();
            prop_assert!(dt < CASE_LIMIT, "{name}: a case took {dt:?}");
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{name}: {e}"));
}
