//! The HESS DP (MODEL.md §10): fast kernel against the scalar plant step, pruning against
//! exhaustive search, terminal SoC, energy identity, and DP ≤ simple strategies.
//! The Bus by default; the six paper scenarios are `#[ignore]`d as slow (CI runs them with
//! `--include-ignored`).

mod common;
use common::{dp_setup as setup, rand01};

use hess::config::Preset;
use hess::cycle::Cycle;
use hess::dp::engine::{self, INFEASIBLE};
use hess::dp::{self, DpSetup, HessProblem, Isa, KernelMode};
use hess::paper::SCENARIOS;
use hess::plant::PlantState;
use hess::sim::strategy::{BatteryOnly, ConstantSplit};

/// The kernel's restated arithmetic agrees with `Plant::step_at` on random (state, control, step)
/// triples: same feasibility, cost to 1e-12 relative, next state exactly.
#[test]
fn kernel_agrees_with_scalar_plant_step() {
    for (veh, cyc, sc) in [
        ("bus", "china_city_bus", "166s1p"),
        ("sedan", "cltc_p", "109s1p"),
        ("truck", "mine_downhill", "200s5p"),
    ] {
        let s = setup(veh, cyc, sc);
        let p = s.problem(KernelMode::Pruned).unwrap();
        let plant = &s.scenario.plant;
        let rating = plant.dcdc.rating_w;
        let mut checked = 0;
        for n in 0..20_000u64 {
            let k = (rand01(3 * n) * p.voc_v().len() as f64) as usize;
            let x = 0.5 + 0.5 * rand01(3 * n + 1);
            let u = rating * (2.0 * rand01(3 * n + 2) - 1.0);
            let state = PlantState {
                soc_bat: plant.battery.soc0,
                soc_sc: x,
                q_loss: 0.0,
            };
            let scalar = plant.step_at(p.voc_v()[k], &state, u, s.p_d_w[k]).ok();
            let fast = p.kernel_stage(k, x, u);
            match (scalar, fast) {
                (None, None) => {}
                (Some(o), Some((c, next))) => {
                    // relative to the magnitude of the terms (the sum can cancel to ~0 when the
                    // battery charges the SC's share back)
                    let ce = plant.cost.electricity_cny(1.0, plant.ts_s);
                    let scale = o.cost_deg_cny.abs() + ce * (o.p_bat_int_w.abs() + u.abs());
                    let rel = (c - o.cost_cny()).abs() / scale;
                    assert!(
                        rel <= 1e-12,
                        "{veh} k {k} x {x} u {u}: {c} vs {}",
                        o.cost_cny()
                    );
                    assert_eq!(next, o.soc_sc_next);
                    checked += 1;
                }
                (a, b) => panic!("{veh} k {k} x {x} u {u}: feasibility differs {a:?} vs {b:?}"),
            }
        }
        assert!(checked > 5_000, "{veh}: only {checked} feasible samples");
    }
}

/// Pruned, exhaustive and every available instruction set give identical tables (bit for bit),
/// and the scalar-plant reference agrees to 1e-12 relative on a shortened horizon.
#[test]
fn pruning_and_isa_are_exact() {
    let s = setup("bus", "china_city_bus", "166s1p");
    let ex = engine::backward(&s.problem(KernelMode::Exhaustive).unwrap());
    let mut pruned = s.problem(KernelMode::Pruned).unwrap();
    let pr = engine::backward(&pruned);
    assert_eq!(ex.value, pr.value);
    assert_eq!(ex.policy, pr.policy);
    for isa in [Isa::Avx2, Isa::Portable] {
        pruned.set_isa(isa);
        let t = engine::backward(&pruned);
        assert_eq!(t.value, pr.value, "{isa:?}");
        assert_eq!(t.policy, pr.policy, "{isa:?}");
    }
    // scalar reference on the last 40 steps
    let plant = &s.scenario.plant;
    let n = s.p_d_w.len();
    let dpc = &s.scenario.preset.dp;
    let tail = |mode| {
        HessProblem::new(
            plant,
            dpc,
            s.p_d_w[n - 40..].to_vec(),
            s.voc_v[n - 40..].to_vec(),
            mode,
        )
        .unwrap()
    };
    let a = engine::backward(&tail(KernelMode::Scalar));
    let b = engine::backward(&tail(KernelMode::Pruned));
    for (ra, rb) in a.value.iter().zip(&b.value) {
        // relative to the largest feasible cost-to-go of the step (values can cross zero)
        let scale = ra
            .iter()
            .filter(|v| **v < INFEASIBLE)
            .fold(0.0f64, |m, v| m.max(v.abs()));
        for (x, y) in ra.iter().zip(rb) {
            if *x >= INFEASIBLE || *y >= INFEASIBLE {
                assert!(*x >= INFEASIBLE && *y >= INFEASIBLE, "{x} vs {y}");
            } else {
                assert!((x - y).abs() <= 1e-12 * scale, "{x} vs {y}");
            }
        }
    }
}

/// Per scenario: final SoC within ±0.001 of 0.75, forward cost = cost-to-go at the start within
/// interpolation error, re-simulation = model to the 4th digit, energy identity, and the DP never
/// worse than battery-only or constant-split on the same vehicle.
fn check_scenario(vehicle: &str, cycle: &str, sc: &str) {
    let s = setup(vehicle, cycle, sc);
    let soc0 = s.scenario.preset.dp.soc0.clone();
    let (_, trajs) = dp::solve(&s, &soc0, KernelMode::Pruned, false).unwrap();
    let bo = s.scenario.run(&mut BatteryOnly, 0.75, false).summary;
    for t in &trajs {
        let r = &t.run.summary;
        let tag = format!("{vehicle} {cycle} {sc} soc0 {}", t.soc_sc0);
        assert!(t.feasible, "{tag}");
        let fin = r.final_soc_sc.unwrap();
        assert!((fin - 0.75).abs() <= 0.001, "{tag}: final SoC {fin}");
        let rel = (t.model_cost_cny - t.value0_cny).abs() / t.value0_cny;
        assert!(
            rel <= 1e-3,
            "{tag}: forward {} vs V0 {} ({rel:e})",
            t.model_cost_cny,
            t.value0_cny
        );
        // The DP's model holds V_oc(k) at the battery-only run's; the re-simulation integrates
        // SoC_bat, which ends higher when the SC has supplied energy (largest measured: 1.34e-4,
        // Sedan from SoC_sc 0.95, whose SC gives up 0.2 of its window).
        let rel = (r.cost_cny - t.model_cost_cny).abs() / t.model_cost_cny;
        assert!(
            rel <= 3e-4,
            "{tag}: re-simulated {} vs model {}",
            r.cost_cny,
            t.model_cost_cny
        );
        // energy identity: storage internals = demand + battery, SC and DC/DC losses
        let lhs = r.energy_internal_kwh;
        let rhs = r.energy_demand_kwh + r.loss_battery_kwh + r.loss_sc_kwh + r.loss_dcdc_kwh;
        assert!(
            (lhs - rhs).abs() <= 1e-9 * lhs.abs().max(1.0),
            "{tag}: {lhs} vs {rhs}"
        );
        // the SC's energy balance: Σu·Ts = E_sc,0 − E_sc,N
        let pack = s.scenario.plant.sc.as_ref().unwrap();
        let de_kwh = (pack.energy_j(t.soc_sc0) - pack.energy_j(fin)) / 3.6e6;
        assert!((r.energy_sc_out_kwh - de_kwh).abs() <= 1e-9, "{tag}");
        assert_eq!(r.sc_limited_steps, 0, "{tag}: DP controls are feasible");
        if t.soc_sc0 == 0.75 {
            assert!(
                r.cost_cny <= bo.cost_cny,
                "{tag}: DP {} > battery-only {}",
                r.cost_cny,
                bo.cost_cny
            );
            // A constant split ends wherever it ends; the DP is optimal among policies with the
            // same terminal state, so it is run with the split's final SoC as its terminal target
            // (±soc_final_tol) and must not cost more, up to the price of the energy in that
            // terminal window (the DP may end anywhere inside it).
            for f in [0.1, 0.3, 0.6, 1.0] {
                let cs = s
                    .scenario
                    .run(&mut ConstantSplit { fraction: f }, 0.75, false)
                    .summary;
                let x_f = cs.final_soc_sc.unwrap();
                let tol = s.scenario.preset.dp.soc_final_tol;
                if !(0.5 + tol..=1.0 - tol).contains(&x_f) {
                    continue;
                }
                let mut matched = DpSetup {
                    scenario: s.scenario.clone(),
                    voc_v: s.voc_v.clone(),
                    p_d_w: s.p_d_w.clone(),
                    reference_window_steps: s.reference_window_steps,
                };
                matched.scenario.preset.dp.soc_final = x_f;
                let (_, tr) = dp::solve(&matched, &[0.75], KernelMode::Pruned, false).unwrap();
                let d = &tr[0].run.summary;
                let window_cny = s
                    .scenario
                    .plant
                    .cost
                    .electricity_cny(pack.energy_j(x_f + tol) - pack.energy_j(x_f - tol), 1.0);
                assert!(
                    d.cost_cny <= cs.cost_cny + window_cny,
                    "{tag}: DP to SoC {x_f:.4}: {} > constant-split {f}: {} (+ window {window_cny})",
                    d.cost_cny,
                    cs.cost_cny
                );
            }
        }
    }
}

#[test]
fn bus_dp_properties() {
    check_scenario("bus", "china_city_bus", "166s1p");
}

#[test]
#[ignore = "slow (six scenarios, ~1 min); CI runs it with --include-ignored"]
fn six_paper_scenarios_dp_properties() {
    for sc in SCENARIOS {
        check_scenario(sc.vehicle, sc.cycle, sc.paper_sc);
    }
}

/// The DP refuses a non-Markov aging model with a clear error.
#[test]
fn exact_aging_is_refused() {
    let text = format!(
        "{}\n[aging]\nmode = \"exact\"\n",
        hess::config::builtin_text("bus").unwrap()
    );
    let p = Preset::from_toml_str("exact.toml", &text).unwrap();
    let c = Cycle::builtin("china_city_bus").unwrap();
    let s = DpSetup::new(&p, &c, "166s1p".parse().unwrap(), None).unwrap();
    let e = s.problem(KernelMode::Pruned).err().unwrap().to_string();
    assert!(e.contains("frozen"), "{e}");
}

/// Pruning is exact on the smallest, the paper's and the largest candidate of every scenario:
/// pruned and exhaustive backward passes give bit-identical tables, and identical forward
/// controls from every initial SoC.
#[test]
#[ignore = "slow (18 exhaustive passes); CI runs it with --include-ignored"]
fn pruning_is_exact_across_candidates() {
    for sc in SCENARIOS {
        let p = Preset::load(sc.vehicle).unwrap();
        let all = hess::sizing::candidate_configs(&p);
        let picks = [
            all[0].to_string(),
            sc.paper_sc.to_string(),
            all[all.len() - 1].to_string(),
        ];
        for cand in picks {
            let s = setup(sc.vehicle, sc.cycle, &cand);
            let ex = s.problem(KernelMode::Exhaustive).unwrap();
            let pr = s.problem(KernelMode::Pruned).unwrap();
            let (te, tp) = (engine::backward(&ex), engine::backward(&pr));
            assert_eq!(te.value, tp.value, "{} {cand}", sc.label);
            assert_eq!(te.policy, tp.policy, "{} {cand}", sc.label);
            for x0 in [0.5, 0.75, 0.95] {
                let (fe, fp) = (engine::forward(&ex, &te, x0), engine::forward(&pr, &tp, x0));
                assert_eq!(fe.controls, fp.controls, "{} {cand} {x0}", sc.label);
            }
        }
    }
}

/// Keeping only every e-th cost-to-go row (long horizons, issue 10.8) changes nothing: the kept
/// rows and policies equal those of the full tables, and the forward passes (controls, states,
/// costs) are the same bit for bit, for segments shorter than, equal to and longer than the
/// horizon.
#[test]
fn keeping_fewer_rows_is_exact_bus() {
    keeping_fewer_rows_is_exact(&[("bus", "china_city_bus", "166s1p")]);
}

/// The same on the paper candidate of all six scenarios.
#[test]
#[ignore = "slow (six scenarios); CI runs it with --include-ignored"]
fn keeping_fewer_rows_is_exact_six_scenarios() {
    let cases: Vec<(&str, &str, &str)> = SCENARIOS
        .iter()
        .map(|s| (s.vehicle, s.cycle, s.paper_sc))
        .collect();
    keeping_fewer_rows_is_exact(&cases);
}

fn keeping_fewer_rows_is_exact(cases: &[(&str, &str, &str)]) {
    for &(veh, cyc, sc) in cases {
        let s = setup(veh, cyc, sc);
        let soc0 = &s.scenario.preset.dp.soc0;
        let full = s.problem(KernelMode::Pruned).unwrap();
        let tf = engine::backward(&full);
        assert_eq!((tf.every, tf.value.len()), (1, s.p_d_w.len()), "{veh}");
        let ff = engine::forward_many(&full, &tf, soc0);
        let steps = s.p_d_w.len();
        for e in [37, steps.isqrt(), steps, steps + 5] {
            let mut lean = s.problem(KernelMode::Pruned).unwrap();
            lean.set_keep_every(e);
            let tl = engine::backward(&lean);
            assert_eq!(tl.every, e);
            assert_eq!(tl.value.len(), steps.div_ceil(e), "{veh} {e}");
            for (r, (v, p)) in tl.value.iter().zip(&tl.policy).enumerate() {
                assert_eq!(v, &tf.value[r * e], "{veh} {e} row {r}");
                assert_eq!(p, &tf.policy[r * e], "{veh} {e} row {r}");
            }
            let fl = engine::forward_many(&lean, &tl, soc0);
            for (a, b) in ff.iter().zip(&fl) {
                assert_eq!(a.controls, b.controls, "{veh} {e}");
                assert_eq!(a.states, b.states, "{veh} {e}");
                assert_eq!(
                    (a.cost, a.value0, a.feasible),
                    (b.cost, b.value0, b.feasible),
                    "{veh} {e}"
                );
            }
        }
    }
}
