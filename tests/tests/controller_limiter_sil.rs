//! The controller's limiter against the plant's own (f64) feasibility check: on small packs, where
//! the SoC window and the SC current limit bind all the time, and from the window edges, the plant
//! never has to project a controller command and the SoC window is never left.

use controller::Path as CtrlPath;
use hess::sim::strategy::sil::{self, SilRun};
use std::path::PathBuf;

#[test]
fn small_packs_bind_the_limits_but_never_the_plant() {
    let w = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../firmware-example/weights/placeholder.bin");
    let mut window = 0;
    let mut current = 0;
    for (vehicle, cycle) in [
        ("sedan", "cltc_p"),
        ("suv", "wltc_3b"),
        ("bus", "china_city_bus"),
        ("truck", "mine_downhill"),
    ] {
        for sc in ["4s1p", "10s1p", "30s2p"] {
            for soc_sc0 in [0.5, 0.75, 1.0] {
                for path in [CtrlPath::F32, CtrlPath::Int] {
                    let run = SilRun {
                        vehicle,
                        cycle: Some(cycle),
                        sc: Some(sc),
                        weights: &w,
                        soc_sc0,
                        era: None,
                        path,
                        record_trace: false,
                    };
                    let (r, stats) =
                        sil::run(&run).unwrap_or_else(|e| panic!("{vehicle} {sc}: {e:#}"));
                    let s = &r.summary;
                    let (lo, hi) = (s.min_soc_sc.unwrap(), s.max_soc_sc.unwrap());
                    assert!(
                        (0.5..=1.0).contains(&lo) && (0.5..=1.0).contains(&hi),
                        "{vehicle} {sc} {soc_sc0} {path:?}: SoC_sc [{lo}, {hi}]"
                    );
                    assert_eq!(
                        s.sc_limited_steps, 0,
                        "{vehicle} {sc} {soc_sc0} {path:?}: the plant had to project a controller command"
                    );
                    assert!(s.cost_cny.is_finite());
                    window += stats.soc_window_limited_steps;
                    current += stats.current_limited_steps;
                }
            }
        }
    }
    eprintln!("limiter active: SoC window {window} steps, SC current {current} steps");
    assert!(
        window > 1000,
        "the SoC-window limit should bind often on these packs ({window})"
    );
    assert!(
        current > 0,
        "the SC current limit should bind on a 4s1p pack ({current})"
    );
}
