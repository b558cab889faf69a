//! MODEL.md §8 energy identity and §5 exact SC update, on full runs of the built-in scenarios.

use hess::config::Preset;
use hess::cycle::Cycle;
use hess::sim::scenario::Scenario;
use hess::sim::simulate::RunResult;
use hess::sim::strategy::{BatteryOnly, ConstantSplit, Strategy};

/// Σ(P_bat,int + u)·Ts = Σ P_d,delivered·Ts + Σ(battery ohmic + SC ohmic + DC/DC) losses.
fn assert_identity(r: &RunResult, what: &str) {
    let (mut lhs, mut rhs, mut scale) = (0.0, 0.0, 0.0);
    for o in &r.outcomes {
        lhs += o.p_bat_int_w + o.u_w;
        rhs += (o.p_d_w - o.shortfall_w) + o.loss_bat_w + o.loss_sc_w + o.loss_dcdc_w;
        scale += (o.p_bat_int_w + o.u_w).abs();
    }
    let rel = (lhs - rhs).abs() / scale;
    assert!(rel <= 1e-9, "{what}: relative error {rel:e}");
    // the cost split adds up
    let s = &r.summary;
    let parts = s.cost_traction_per_100km + s.cost_loss_per_100km + s.cost_degradation_per_100km;
    assert!(
        (parts - s.cost_per_100km).abs() <= 1e-9 * s.cost_per_100km,
        "{what}"
    );
}

fn scenario(v: &str, c: &str, sc: Option<&str>) -> Scenario {
    let p = Preset::load(v).unwrap();
    let cyc = Cycle::builtin(c).unwrap();
    Scenario::new(&p, &cyc, sc.map(|s| s.parse().unwrap()), None).unwrap()
}

const CASES: [(&str, &str, &str); 6] = [
    ("sedan", "cltc_p", "109s1p"),
    ("suv", "cltc_p", "244s1p"),
    ("bus", "china_city_bus", "166s1p"),
    ("truck", "chtc_ht", "200s5p"),
    ("truck", "mine_downhill", "200s5p"),
    ("truck", "mine_uphill", "200s5p"),
];

#[test]
fn energy_identity_battery_only() {
    for (v, c, _) in CASES {
        let r = scenario(v, c, None).run(&mut BatteryOnly, 0.0, true);
        assert_identity(&r, &format!("{v}/{c} battery-only"));
        assert_eq!(r.summary.loss_sc_kwh, 0.0);
    }
}

#[test]
fn energy_identity_with_sc() {
    for (v, c, sc) in CASES {
        for f in [0.3, 0.7] {
            let mut s = ConstantSplit { fraction: f };
            let r = scenario(v, c, Some(sc)).run(&mut s as &mut dyn Strategy, 0.75, true);
            assert_identity(&r, &format!("{v}/{c} {sc} split {f}"));
            assert!(r.summary.loss_dcdc_kwh > 0.0 && r.summary.loss_sc_kwh > 0.0);
        }
    }
}

/// Along a whole run the SC's stored-energy change equals Σ u·Ts exactly (the §5 update conserves
/// energy independent of R_sc), and SoC_sc never leaves [0.5, 1].
#[test]
fn sc_energy_bookkeeping() {
    for (v, c, sc) in CASES {
        let scen = scenario(v, c, Some(sc));
        let pack = scen.plant.sc.clone().unwrap();
        let r = scen.run(&mut ConstantSplit { fraction: 0.5 }, 0.75, true);
        let sum_u: f64 = r.outcomes.iter().map(|o| o.u_w * scen.plant.ts_s).sum();
        let s = &r.summary;
        let de = pack.energy_j(0.75) - pack.energy_j(s.final_soc_sc.unwrap());
        let scale: f64 = r.outcomes.iter().map(|o| o.u_w.abs()).sum();
        assert!(
            (de - sum_u).abs() <= 1e-9 * scale,
            "{v}/{c}: {de} vs {sum_u}"
        );
        assert!(s.min_soc_sc.unwrap() >= 0.5 - 1e-12 && s.max_soc_sc.unwrap() <= 1.0 + 1e-12);
    }
}

/// MODEL.md §10's known open point: the Sedan's CLTC-P peaks exceed the battery-only pack limit on
/// some steps at r_cell = 8.2 mΩ; the run reports it (never hides it) and a smaller r_cell removes it.
#[test]
fn sedan_pack_limit_is_reported() {
    let r = scenario("sedan", "cltc_p", None).run(&mut BatteryOnly, 0.0, false);
    assert!(r.summary.over_limit_steps > 0 && r.summary.shortfall_kwh > 0.0 && r.summary.flagged);
    let text = hess::config::builtin_text("sedan").unwrap().to_string()
        + "\n[battery_cell]\nr_cell_ohm = 0.004\n";
    let p = Preset::from_toml_str("low-r.toml", &text).unwrap();
    let c = Cycle::builtin("cltc_p").unwrap();
    let r = Scenario::new(&p, &c, None, None)
        .unwrap()
        .run(&mut BatteryOnly, 0.0, false);
    assert_eq!(r.summary.over_limit_steps, 0);
}
