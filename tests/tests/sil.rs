//! SIL: the controller crate against the plant on every built-in cycle for every built-in vehicle
//! (each with the paper's SC size), both actor paths. The SoC window is never left, the cost is
//! finite and the plant never has to project a command (the controller's limiter already kept it
//! feasible). Vehicle/cycle pairs the spec declares impossible (a single-speed vehicle above its
//! motor speed, MODEL.md §2) must fail with an error, never silently.

use controller::Path as CtrlPath;
use hess::cycle::Cycle;
use hess::sim::strategy::sil::{self, SilRun};
use std::path::PathBuf;

fn weights() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../firmware-example/weights/placeholder.bin")
}

#[test]
fn every_cycle_every_vehicle_keeps_the_soc_window() {
    let w = weights();
    let mut ran = 0;
    let mut refused = Vec::new();
    for vehicle in ["sedan", "suv", "bus", "truck"] {
        for cycle in Cycle::builtin_names() {
            for path in [CtrlPath::F32, CtrlPath::Int] {
                let run = SilRun {
                    vehicle,
                    cycle: Some(cycle),
                    sc: None,
                    weights: &w,
                    soc_sc0: 0.75,
                    era: None,
                    path,
                    record_trace: false,
                    foreign: Default::default(),
                };
                match sil::run(&run) {
                    Ok((r, stats)) => {
                        let s = &r.summary;
                        let (lo, hi) = (s.min_soc_sc.unwrap(), s.max_soc_sc.unwrap());
                        assert!(
                            (0.5..=1.0).contains(&lo) && (0.5..=1.0).contains(&hi),
                            "{vehicle} {cycle} {path:?}: SoC_sc left [0.5, 1]: [{lo}, {hi}]"
                        );
                        assert!(
                            s.cost_cny.is_finite() && s.cost_per_100km.is_finite(),
                            "{vehicle} {cycle}: cost {}",
                            s.cost_cny
                        );
                        assert_eq!(
                            s.sc_limited_steps, 0,
                            "{vehicle} {cycle} {path:?}: plant had to project commands"
                        );
                        assert_eq!(
                            stats.fault_steps, 0,
                            "{vehicle} {cycle} {path:?}: controller faults on clean data"
                        );
                        assert_eq!(stats.steps, s.steps);
                        ran += 1;
                    }
                    Err(e) => {
                        let msg = format!("{e:#}");
                        assert!(
                            msg.contains("exceeds n_max"),
                            "{vehicle}/{cycle}: unexpected error {msg}"
                        );
                        if path == CtrlPath::F32 {
                            refused.push(format!("{vehicle}/{cycle}: {msg}"));
                        }
                    }
                }
            }
        }
    }
    eprintln!(
        "SIL: {ran} runs; refused by the plant/demand model:\n  {}",
        refused.join("\n  ")
    );
    // Sedan and SUV run every cycle (their v_max exceeds every built-in trace).
    for r in &refused {
        assert!(
            !r.starts_with("sedan/") && !r.starts_with("suv/"),
            "unexpected refusal {r}"
        );
    }
    assert!(ran >= 2 * 2 * Cycle::builtin_names().len());
}

#[test]
fn bad_weights_file_is_a_clear_error() {
    let dir = std::env::temp_dir().join(format!("hess-sil-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.bin");
    std::fs::write(&bad, b"HESW\x01garbage").unwrap();
    let run = SilRun {
        vehicle: "sedan",
        cycle: None,
        sc: None,
        weights: &bad,
        soc_sc0: 0.75,
        era: None,
        path: CtrlPath::F32,
        record_trace: false,
        foreign: Default::default(),
    };
    let e = format!("{:#}", sil::run(&run).unwrap_err());
    assert!(e.contains("bad.bin"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
