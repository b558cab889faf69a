//! Helpers shared by host-sim's integration tests (`mod common;` in each test file).
#![allow(dead_code)] // each test binary uses its own subset

use hess::config::Preset;
use hess::cycle::Cycle;
use hess::dp::DpSetup;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root (host-sim's parent), where the tests find README.md, policies/, studies/.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Deterministic pseudo-random numbers in [0, 1): SplitMix64 of `seed`, so a test's random
/// draws are the same on every machine and run.
pub fn rand01(seed: u64) -> f64 {
    let mut z = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// The DP setup of a built-in vehicle on a built-in cycle with an SC pack `NsXpY`.
pub fn dp_setup(vehicle: &str, cycle: &str, sc: &str) -> DpSetup {
    let p = Preset::load(vehicle).unwrap();
    let c = Cycle::builtin(cycle).unwrap();
    DpSetup::new(&p, &c, sc.parse().unwrap(), None).unwrap()
}

/// Run the `hess` binary of this build with `args`.
pub fn hess(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hess"))
        .args(args)
        .output()
        .expect("run hess")
}

/// `hess args` must succeed; its standard output.
pub fn ok_stdout(args: &[&str]) -> String {
    let o = hess(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}
