//! The ranges of the training settings (`hess-train --set`), one table per configuration, as
//! the preset keys have theirs: every numeric setting with its range and the reason for it.
//! A value out of range is refused before anything is trained, naming its key path; keys the
//! command line sets (method, backend, scenario, seed) cannot be overridden. Issue 22 item 8:
//! a negative `delta_frac` and `critic_hidden: 0` panicked, `critic_hidden: 100000` aborted on
//! a 40 GB allocation, and a learning rate of −1, γ = 2, SoC starts of 5 or a replay buffer of
//! 0 trained without a word.

use anyhow::{bail, Result};
use serde_json::Value;

/// One numeric setting: its key path (`.` between keys, `*` for every element of a list), the
/// closed or open bounds and the reason.
pub struct Range {
    pub key: &'static str,
    pub lo: f64,
    /// `lo` itself is allowed.
    pub lo_incl: bool,
    pub hi: f64,
    pub hi_incl: bool,
    pub why: &'static str,
}

const fn closed(key: &'static str, lo: f64, hi: f64, why: &'static str) -> Range {
    Range {
        key,
        lo,
        lo_incl: true,
        hi,
        hi_incl: true,
        why,
    }
}

const fn open_lo(key: &'static str, lo: f64, hi: f64, why: &'static str) -> Range {
    Range {
        key,
        lo,
        lo_incl: false,
        hi,
        hi_incl: true,
        why,
    }
}

const SOC: &str = "a state of charge SoC_sc lies in [0, 1]";
const UPDATES: &str = "10⁹ updates are weeks of training on one core";
const EVAL: &str = "at least one update between evaluations";
const BATCH: &str =
    "at least one sample; 65,536 samples a batch is far past what the small networks use";
const LR: &str = "a learning rate is positive; above 1 Adam diverges at once";
const ROUNDS: &str =
    "each round is a set of rollouts and a fit; 1,000 rounds are far beyond any useful schedule";

/// The BC stage's keys (under `bc.` in a specialist's configuration, at the top of a general
/// one's).
macro_rules! bc_keys {
    ($p:literal) => {
        [
            closed(concat!($p, "expert_starts.*"), 0.0, 1.0, SOC),
            closed(concat!($p, "dagger_rounds"), 0.0, 1000.0, ROUNDS),
            closed(concat!($p, "updates_initial"), 0.0, 1e9, UPDATES),
            closed(concat!($p, "updates_per_round"), 0.0, 1e9, UPDATES),
            closed(concat!($p, "fit.batch"), 1.0, 65536.0, BATCH),
            open_lo(concat!($p, "fit.learning_rate"), 0.0, 1.0, LR),
            open_lo(concat!($p, "fit.learning_rate_final"), 0.0, 1.0, LR),
            open_lo(
                concat!($p, "weighting.Curvature.delta_frac"),
                0.0,
                1.0,
                "the curvature is measured at ±delta_frac·rating around the label: a positive fraction of the converter rating",
            ),
            closed(
                concat!($p, "weighting.Curvature.clip"),
                1.0,
                1e6,
                "the weights are clipped to [1/clip, clip]: clip ≥ 1",
            ),
            closed(concat!($p, "eval_every"), 1.0, 1e9, EVAL),
        ]
    };
}

/// The ranges of a specialist's configuration ([`crate::train::TrainConfig`]).
pub fn specialist() -> Vec<Range> {
    let mut r: Vec<Range> = bc_keys!("bc.").into_iter().collect();
    r.extend([
        closed("bc.dagger_starts.*", 0.0, 1.0, SOC),
        closed("rl.td3.gamma", 0.0, 0.9999, "a discount factor below 1 keeps the return bounded (γ = 1 over a cycle of 1,800 steps is no longer a discount)"),
        open_lo("rl.td3.tau", 0.0, 1.0, "the Polyak factor mixes the target networks: (0, 1]"),
        open_lo("rl.td3.lr_actor", 0.0, 1.0, LR),
        open_lo("rl.td3.lr_critic", 0.0, 1.0, LR),
        closed("rl.td3.batch", 1.0, 65536.0, BATCH),
        closed("rl.td3.policy_delay", 1.0, 1000.0, "the actor updates every policy_delay critic updates: at least 1"),
        closed("rl.td3.target_noise", 0.0, 1.0, "σ of the noise on the unit action [−1, 1]"),
        closed("rl.td3.target_noise_clip", 0.0, 1.0, "a clip of the noise on the unit action [−1, 1]"),
        closed("rl.td3.critic_hidden", 1.0, 4096.0, "a critic has hidden² weights per layer: at least one neuron, and 4,096 (16 M weights) is far past the shipped 256; 100,000 was a 40 GB allocation"),
        closed("rl.updates", 0.0, 1e9, UPDATES),
        closed("rl.random_steps", 0.0, 1e9, UPDATES),
        closed("rl.prefill_steps", 0.0, 1e9, UPDATES),
        closed("rl.critic_pretrain_updates", 0.0, 1e9, UPDATES),
        closed("rl.critic_warmup_updates", 0.0, 1e9, UPDATES),
        closed("rl.expl_noise", 0.0, 1.0, "σ of the exploration noise on the unit action [−1, 1]"),
        closed("rl.lambda0", 0.0, 1e3, "the BC term's weight λ_BC is not negative; 1,000 leaves the critic no say"),
        closed("rl.lambda_min", 0.0, 1e3, "the BC term's weight λ_BC is not negative; 1,000 leaves the critic no say"),
        open_lo("rl.lambda_half_life", 0.0, 1e12, "a half-life in updates is positive"),
        closed("rl.episode_starts.*", 0.0, 1.0, SOC),
        closed("rl.eval_every", 1.0, 1e9, EVAL),
        closed("rl.buffer", 1.0, 1e8, "the replay buffer holds at least one transition; 10⁸ transitions are ~10 GB"),
        closed("rl.terminal_weight", 0.0, 1e6, "the terminal term's weight is not negative"),
        closed("rl.terminal_cap", 0.0, 1e9, "the cap of the terminal term is not negative"),
    ]);
    r
}

/// The ranges of a general policy's configuration ([`crate::general::GeneralConfig`]).
pub fn general() -> Vec<Range> {
    let mut r: Vec<Range> = bc_keys!("").into_iter().collect();
    r.extend([
        closed("dagger_rollouts", 1.0, 1000.0, ROUNDS),
        closed("dagger_start_range.*", 0.0, 1.0, SOC),
        closed("synth_train", 0.0, 1000.0, "each synthetic drive is simulated with its DP every round: 1,000 is far beyond the shipped 6"),
        closed("synth_validation", 0.0, 1000.0, "each synthetic drive is simulated with its DP every round: 1,000 is far beyond the shipped 2"),
        closed("synth_duration_s", 60.0, 86400.0, "a drive of at least a minute and at most a day"),
        closed("synth_tempo.*", 1.0, hess::cycle::tempo::MAX_TEMPO_FACTOR, "a faster driver on the same roads: 1 is the cycle as it is; 1.5 takes 120 km/h past every preset's top speed"),
        closed("validation_starts.*", 0.0, 1.0, SOC),
        open_lo("band", 0.0, 0.5, "a band around the target SoC_sc: positive, at most half the window"),
    ]);
    r
}

/// Keys the command line sets: overriding them with `--set` would train something the run's
/// name and outputs do not say.
pub const FIXED_SPECIALIST: &[(&str, &str)] = &[
    ("method", "the method is the subcommand (bc, td3, drl-bc)"),
    ("backend", "the backend is the build's (a cargo feature)"),
    ("vehicle", "the scenario is the command's argument"),
    ("cycle", "the scenario is the command's argument"),
    ("sc", "the scenario is the command's argument (or --sc)"),
    ("seed", "the seed is --seed"),
];

/// As [`FIXED_SPECIALIST`], for `--general`.
pub const FIXED_GENERAL: &[(&str, &str)] = &[
    ("backend", "the backend is the build's (a cargo feature)"),
    ("vehicle", "the vehicle is --vehicle"),
    ("sc", "the pack is --sc"),
    ("era", "the era is --era"),
    ("seed", "the seed is --seed"),
];

/// Every `(key path, value)` of `v` at `key` (`*` expands a list).
fn values<'a>(v: &'a Value, key: &str) -> Vec<(String, &'a Value)> {
    let mut at = vec![(String::new(), v)];
    for part in key.split('.') {
        let mut next = Vec::new();
        for (path, x) in at {
            if part == "*" {
                if let Some(list) = x.as_array() {
                    next.extend(
                        list.iter()
                            .enumerate()
                            .map(|(i, e)| (format!("{path}[{i}]"), e)),
                    );
                }
            } else if let Some(e) = x.get(part) {
                let p = if path.is_empty() {
                    part.to_string()
                } else {
                    format!("{path}.{part}")
                };
                next.push((p, e));
            }
        }
        at = next;
    }
    at
}

/// Refuse a `patch` that sets a key of `fixed`, and a `merged` configuration (as JSON) with a
/// number outside its range: every problem at once, one line each, naming the key path.
pub fn check(
    patch: &Value,
    merged: &Value,
    ranges: &[Range],
    fixed: &[(&str, &str)],
) -> Result<()> {
    let mut problems = Vec::new();
    for (k, why) in fixed {
        if patch.get(k).is_some() {
            problems.push(format!("key `{k}` cannot be set: {why}"));
        }
    }
    for r in ranges {
        for (path, x) in values(merged, r.key) {
            let Some(n) = x.as_f64() else { continue };
            let lo_ok = if r.lo_incl { n >= r.lo } else { n > r.lo };
            let hi_ok = if r.hi_incl { n <= r.hi } else { n < r.hi };
            if !(lo_ok && hi_ok) {
                problems.push(format!(
                    "key `{path}`: {n} is outside {}{}, {}{}: {}",
                    if r.lo_incl { "[" } else { "(" },
                    r.lo,
                    r.hi,
                    if r.hi_incl { "]" } else { ")" },
                    r.why
                ));
            }
        }
    }
    if !problems.is_empty() {
        bail!("--set: {}", problems.join("\n  "));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::general::GeneralConfig;
    use crate::train::{Method, TrainConfig};
    use serde_json::json;

    fn drl() -> TrainConfig {
        TrainConfig::new(Method::DrlBc, "sedan", "cltc_p", "109s1p", 1, None)
    }

    /// Every key of every range exists in the defaults (a renamed field would leave its range
    /// checking nothing), and the defaults pass.
    #[test]
    fn every_range_names_a_setting_and_the_defaults_pass() {
        let mut v = serde_json::to_value(drl()).unwrap();
        // the curvature weighting's keys exist only when it is chosen
        v["bc"]["weighting"] = json!({"Curvature": {"delta_frac": 0.02, "clip": 10.0}});
        for r in specialist() {
            assert!(!values(&v, r.key).is_empty(), "{}", r.key);
        }
        check(&json!({}), &v, &specialist(), FIXED_SPECIALIST).unwrap();
        let mut g = serde_json::to_value(GeneralConfig::new("sedan", "109s1p", None, 1)).unwrap();
        g["weighting"] = json!({"Curvature": {"delta_frac": 0.02, "clip": 10.0}});
        for r in general() {
            assert!(!values(&g, r.key).is_empty(), "{}", r.key);
        }
        check(&json!({}), &g, &general(), FIXED_GENERAL).unwrap();
    }

    /// The replays of issue 22 item 8, each refused naming its key.
    #[test]
    fn out_of_range_settings_and_fixed_keys_are_refused() {
        let c = drl();
        for (patch, key) in [
            (
                json!({"bc": {"weighting": {"Curvature": {"delta_frac": -0.1, "clip": 10.0}}}}),
                "bc.weighting.Curvature.delta_frac",
            ),
            (
                json!({"rl": {"td3": {"critic_hidden": 0}}}),
                "rl.td3.critic_hidden",
            ),
            (
                json!({"rl": {"td3": {"critic_hidden": 100000}}}),
                "rl.td3.critic_hidden",
            ),
            (
                json!({"bc": {"fit": {"learning_rate": -1.0}}}),
                "bc.fit.learning_rate",
            ),
            (
                json!({"rl": {"episode_starts": [0.7, 5.0]}}),
                "rl.episode_starts[1]",
            ),
            (
                json!({"bc": {"expert_starts": [-1.0]}}),
                "bc.expert_starts[0]",
            ),
            (json!({"rl": {"td3": {"gamma": 2.0}}}), "rl.td3.gamma"),
            (json!({"rl": {"buffer": 0}}), "rl.buffer"),
            (json!({"method": "td3"}), "method"),
            (json!({"backend": "wgpu"}), "backend"),
        ] {
            let e = format!("{:#}", c.merged(&patch).unwrap_err());
            assert!(e.contains(&format!("key `{key}`")), "{patch}: {e}");
        }
        // every problem at once
        let e = format!(
            "{:#}",
            c.merged(&json!({"rl": {"td3": {"gamma": 2.0, "tau": 0.0}}}))
                .unwrap_err()
        );
        assert!(
            e.contains("`rl.td3.gamma`") && e.contains("`rl.td3.tau`"),
            "{e}"
        );
        // a value in range passes
        c.merged(&json!({"rl": {"td3": {"critic_hidden": 64}, "buffer": 1000}}))
            .unwrap();
        let g = GeneralConfig::new("sedan", "109s1p", None, 1);
        for (patch, key) in [
            (json!({"synth_duration_s": 1}), "synth_duration_s"),
            (json!({"fit": {"batch": 0}}), "fit.batch"),
            (json!({"backend": "x"}), "backend"),
            (json!({"validation_starts": [2.0]}), "validation_starts[0]"),
        ] {
            let e = format!("{:#}", g.merged(&patch).unwrap_err());
            assert!(e.contains(&format!("key `{key}`")), "{patch}: {e}");
        }
    }
}
