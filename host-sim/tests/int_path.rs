//! The controller's integer actor path (the firmware's fast path) on the shipped specialist
//! policies (issue 20 item 6): flown as the trainer evaluates them (`Env::fly` on the training
//! scenario from SoC_sc 0.75), the six DRL-BC specialists' integer runs end within 0.05 points
//! of the f32 path's corrected gap and inside the ±0.001 terminal band, and every specialist's
//! JSON summary holds the current integer episode (after a change to the integer path:
//! `cargo run --release -p host-sim --example int_episodes -- policies/{bc,td3,drl-bc}/*.json`).

use controller::QuantActor;
use hess::sim::env::Env;
use std::path::Path;

/// What the summary records of one episode (the trainer's `eval::Episode`).
#[derive(Debug, PartialEq)]
struct Episode {
    cost_cny: f64,
    final_soc_sc: f64,
    corrected_cost_cny: f64,
    success: bool,
    limited_steps: usize,
}

impl Episode {
    fn from_json(v: &serde_json::Value) -> Episode {
        Episode {
            cost_cny: v["cost_cny"].as_f64().unwrap(),
            final_soc_sc: v["final_soc_sc"].as_f64().unwrap(),
            corrected_cost_cny: v["corrected_cost_cny"].as_f64().unwrap(),
            success: v["success"].as_bool().unwrap(),
            limited_steps: v["limited_steps"].as_u64().unwrap() as usize,
        }
    }
}

fn fly(env: &mut Env<'_>, soc0: f64, forward: impl Fn(&[f32; 4], f32) -> f32) -> Episode {
    let scale = env.rating_w() as f32;
    let limited = env.fly(soc0, |_, _, s| forward(s, scale));
    Episode {
        cost_cny: env.episode_cost_cny(),
        final_soc_sc: env.soc_sc(),
        corrected_cost_cny: env.corrected_cost_cny(),
        success: env.success(),
        limited_steps: limited,
    }
}

#[test]
fn integer_path_tracks_f32_on_the_shipped_specialists() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies");
    let mut drl_bc = 0;
    for method in ["bc", "td3", "drl-bc"] {
        for s in &hess::paper::SCENARIOS {
            let stem = root
                .join(method)
                .join(format!("{}-{}-{}", s.vehicle, s.cycle, s.paper_sc));
            let summary: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(stem.with_extension("json")).unwrap(),
            )
            .unwrap();
            let policy = hess::io::weights::read_blob(&stem.with_extension("bin")).unwrap();
            let inputs = hess::sim::scenario::ScenarioSpec {
                vehicle: s.vehicle,
                cycle: Some(s.cycle),
                sc: Some(s.paper_sc),
                ..Default::default()
            }
            .load()
            .unwrap();
            let scen = inputs.scenario().unwrap();
            let mut env = Env::new(&scen, policy.meta.norm).unwrap();
            let (soc0, tol) = env.soc_target();
            let f = fly(&mut env, soc0, |x, k| policy.net.forward(x, k));
            let mut q = Box::new(QuantActor::ZERO);
            q.quantise_from(&policy.net).unwrap();
            let i = fly(&mut env, soc0, |x, k| q.forward(x, k));
            let name = stem.display();
            // The same episodes the trainer recorded (f32) and would record today (int).
            assert_eq!(f, Episode::from_json(&summary["shipped_f32"]), "{name}");
            assert_eq!(
                i,
                Episode::from_json(&summary["shipped_int"]),
                "{name}: stale integer episode in the summary (see the module doc)"
            );
            let dp = summary["dp"]["corrected_cost_cny"].as_f64().unwrap();
            let gap = |e: &Episode| 100.0 * (e.corrected_cost_cny - dp) / dp;
            println!(
                "{name}: gap f32 {:.3} % int {:.3} %, final SoC_sc f32 {:.4} int {:.4}",
                gap(&f),
                gap(&i),
                f.final_soc_sc,
                i.final_soc_sc
            );
            if method == "drl-bc" {
                drl_bc += 1;
                assert!(
                    (gap(&i) - gap(&f)).abs() <= 0.05,
                    "{name}: int {} % vs f32 {} %",
                    gap(&i),
                    gap(&f)
                );
                assert!(
                    (i.final_soc_sc - soc0).abs() <= tol,
                    "{name}: int ends at {}",
                    i.final_soc_sc
                );
            }
        }
    }
    assert_eq!(drl_bc, 6);
}
