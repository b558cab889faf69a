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
                        foreign: Default::default(),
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

/// Issue 9 item 4: the SoC window is data. A preset with `sc_cell.soc_min = 0.6` gives the
/// controller (SIL, both paths) and the plant the same window: the limiter's configuration says
/// 0.6, the controller drives the small packs down to 0.6 (its SoC-window limit binds) but never
/// below, and the plant never has to project a command (with a 0.5 literal in the controller it
/// would, every time the controller went below 0.6).
#[test]
fn preset_soc_window_reaches_the_controller() {
    let text = format!(
        "{}\n[sc_cell]\nsoc_min = 0.6\n\n[dp]\nsoc0 = [0.6, 0.75, 0.95]\n",
        hess::config::builtin_text("sedan").unwrap()
    );
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let file = dir.join(format!("sedan-soc-min-0.6-{}.toml", std::process::id()));
    std::fs::write(&file, text).unwrap();
    let vehicle = file.to_str().unwrap();
    let preset = hess::config::Preset::load(vehicle).unwrap();
    assert_eq!(preset.sc_cell.soc_min, 0.6);
    let w = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../firmware-example/weights/placeholder.bin");
    let mut window = 0;
    let mut lowest = f64::INFINITY;
    for sc in ["10s1p", "30s2p", "109s1p"] {
        let cfg = sil::limiter_config(&preset, sc.parse().unwrap()).unwrap();
        // The controller's window is the preset's, rounded to the f32 at or inside it.
        assert!(f64::from(cfg.soc_sc_min) >= 0.6 && f64::from(cfg.soc_sc_min) < 0.6 + 1e-7);
        assert_eq!(cfg.soc_sc_max, 1.0);
        // The plant's pack has the same window, and SIL uses the same mapping.
        let cycle = hess::cycle::Cycle::load("cltc_p").unwrap();
        let scen =
            hess::sim::scenario::Scenario::new(&preset, &cycle, Some(sc.parse().unwrap()), None)
                .unwrap();
        assert_eq!(scen.plant.sc.as_ref().unwrap().soc_min, 0.6);
        assert_eq!(sil::Sil::limiter_config(&scen.plant), Some(cfg));
        for soc_sc0 in [0.6, 0.75] {
            for path in [CtrlPath::F32, CtrlPath::Int] {
                let run = SilRun {
                    vehicle,
                    cycle: Some("cltc_p"),
                    sc: Some(sc),
                    weights: &w,
                    soc_sc0,
                    era: None,
                    path,
                    record_trace: false,
                    foreign: Default::default(),
                };
                let (r, stats) = sil::run(&run).unwrap_or_else(|e| panic!("{sc}: {e:#}"));
                let s = &r.summary;
                let lo = s.min_soc_sc.unwrap();
                assert!(lo >= 0.6, "{sc} {soc_sc0} {path:?}: SoC_sc went to {lo}");
                assert_eq!(
                    s.sc_limited_steps, 0,
                    "{sc} {soc_sc0} {path:?}: the plant had to project a controller command"
                );
                assert_eq!(stats.fault_steps, 0, "{sc} {soc_sc0} {path:?}: faults");
                window += stats.soc_window_limited_steps;
                if soc_sc0 > 0.6 {
                    lowest = lowest.min(lo);
                }
            }
        }
    }
    std::fs::remove_file(&file).ok();
    eprintln!("soc_min = 0.6: SoC-window limit active on {window} steps, lowest SoC_sc {lowest}");
    assert!(
        window > 100,
        "the 0.6 limit should bind on small packs ({window})"
    );
    // From 0.75 the controller uses the window down to its edge.
    assert!(
        lowest < 0.601,
        "the controller should use the window down to 0.6 ({lowest})"
    );
}

/// The firmware's limiter file (firmware-example/config/limiter.toml, read by its build.rs) is
/// exactly what `hess limiter-config` writes for the vehicle and pack it names: it cannot go
/// stale when a preset or the mapping changes.
#[test]
fn committed_firmware_limits_match_the_generator() {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../firmware-example/config/limiter.toml");
    let committed = std::fs::read_to_string(&path).unwrap();
    let field = |key: &str| {
        committed
            .lines()
            .find_map(|l| l.strip_prefix(&format!("{key} = \"")))
            .and_then(|v| v.strip_suffix('"'))
            .unwrap_or_else(|| panic!("{}: no `{key}`", path.display()))
            .to_string()
    };
    let (vehicle, sc) = (field("vehicle"), field("sc"));
    let generated = sil::limiter_config_file(&vehicle, Some(&sc), None).unwrap();
    assert_eq!(
        committed,
        generated,
        "{} is stale: run `hess limiter-config --vehicle {vehicle} --sc {sc} --out firmware-example/config/limiter.toml`",
        path.display()
    );
    // It is the Sedan with the paper's pack (not a hand-typed 18s10p).
    assert_eq!((vehicle.as_str(), sc.as_str()), ("sedan", "109s1p"));
}
