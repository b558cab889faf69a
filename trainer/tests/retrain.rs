//! Slow end-to-end checks of `hess-train` (ignored by default; CI runs them with
//! `--include-ignored`): a from-scratch DRL-BC retrain of one paper scenario meets the issue's
//! goal, and an interrupted run resumes to the very blob an uninterrupted run writes.

use std::path::Path;
use trainer::train::{self, Method, Outcome, Outputs, Quiet, RunOptions, Summary, TrainConfig};

fn finished(o: Outcome) -> Summary {
    match o {
        Outcome::Finished(s) => *s,
        other => panic!("the run did not finish: {other:?}"),
    }
}

fn outputs(dir: &Path, cfg: &TrainConfig) -> Outputs {
    Outputs::new(dir, cfg.method, &cfg.vehicle, &cfg.cycle, &cfg.sc)
}

/// The Sedan CLTC-P scenario at its Table 4 size, retrained from scratch with the shipped
/// defaults (seed 42): DRL-BC within 0.5 % of the DP on the corrected cost on both arithmetic
/// paths, and the terminal SoC_sc criterion met.
#[test]
#[ignore = "slow: trains DRL-BC from scratch (minutes)"]
fn retrain_sedan_drl_bc_meets_the_goal() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = TrainConfig::new(Method::DrlBc, "sedan", "cltc_p", "109s1p", 42, None);
    let s = finished(
        train::run(
            &cfg,
            &outputs(dir.path(), &cfg),
            &RunOptions::default(),
            &Quiet,
        )
        .unwrap(),
    );
    eprintln!(
        "retrained DRL-BC sedan: gap {:+.3} % (int {:+.3} %), final SoC_sc {:.4}, {:.0} s, shipped from {} step {}",
        s.gap_pct,
        s.gap_int_pct,
        s.shipped_f32.final_soc_sc,
        s.wall_s,
        s.shipped_phase,
        s.shipped_step
    );
    assert!(
        s.shipped_f32.success,
        "terminal SoC_sc {}",
        s.shipped_f32.final_soc_sc
    );
    assert!(s.gap_pct <= 0.5, "f32 gap {} %", s.gap_pct);
    assert!(s.gap_int_pct <= 0.5, "integer gap {} %", s.gap_int_pct);
}

/// A small DRL-BC configuration that passes through every stage (BC with a DAgger round,
/// prefill, critic warm-up, TD3 with the BC term) in seconds.
fn small_drl_bc() -> TrainConfig {
    TrainConfig::new(Method::DrlBc, "sedan", "cltc_p", "109s1p", 42, None)
        .merged(&serde_json::json!({
            "bc": {"updates_initial": 600, "dagger_rounds": 1, "updates_per_round": 300},
            "rl": {"updates": 1500, "prefill_steps": 800, "critic_warmup_updates": 300, "eval_every": 500}
        }))
        .unwrap()
}

/// Killed and restarted any number of times (here: stopped every 0.5 s of wall time), a run ends
/// with the same blob, byte for byte, as one that ran straight through.
#[test]
#[ignore = "slow: several short training sessions"]
fn interrupted_run_resumes_to_the_same_blob() {
    let cfg = small_drl_bc();
    let straight = tempfile::tempdir().unwrap();
    let a = finished(
        train::run(
            &cfg,
            &outputs(straight.path(), &cfg),
            &RunOptions::default(),
            &Quiet,
        )
        .unwrap(),
    );
    let cut = tempfile::tempdir().unwrap();
    let out = outputs(cut.path(), &cfg);
    let opts = RunOptions {
        checkpoint_every_s: 0.0,
        stop_after_s: Some(0.5),
    };
    let mut sessions = 0;
    let b = loop {
        sessions += 1;
        assert!(sessions < 200, "no progress after {sessions} sessions");
        match train::run(&cfg, &out, &opts, &Quiet).unwrap() {
            Outcome::Finished(s) => break *s,
            Outcome::Stopped => assert!(out.checkpoint.exists(), "stopped without a checkpoint"),
            Outcome::AlreadyDone(p) => panic!("{} already done", p.display()),
        }
    };
    assert!(
        sessions > 1,
        "the run was never interrupted; lower stop_after_s"
    );
    assert_eq!(b.resumed as usize, sessions - 1);
    let blob_a = std::fs::read(outputs(straight.path(), &cfg).blob).unwrap();
    let blob_b = std::fs::read(&out.blob).unwrap();
    assert!(
        blob_a == blob_b,
        "resumed blob differs from the uninterrupted one"
    );
    assert_eq!(a.shipped_f32, b.shipped_f32);
    assert_eq!(a.updates, b.updates);
    // A finished run leaves no checkpoint behind, and a rerun of the same configuration is a no-op.
    assert!(!out.checkpoint.exists());
    assert!(matches!(
        train::run(&cfg, &out, &opts, &Quiet).unwrap(),
        Outcome::AlreadyDone(_)
    ));
}
