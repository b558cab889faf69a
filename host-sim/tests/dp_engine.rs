//! The DP engine against brute-force enumeration (MODEL.md §10).

use hess::config::{DpConfig, Preset};
use hess::cycle::Cycle;
use hess::dp::engine::{self, Grid, Problem, BIG, INFEASIBLE};
use hess::dp::{DpSetup, HessProblem, KernelMode};

mod common;
use common::rand01;

/// A toy problem whose transitions land exactly on nodes (x' = x + u on integers), with random
/// costs, random infeasible transitions and the terminal set {3}: the DP optimum must equal the
/// brute-force optimum exactly.
struct Toy {
    steps: usize,
    /// [`Problem::keep_every`].
    every: usize,
}

impl Toy {
    const CONTROLS: [f64; 5] = [-2.0, -1.0, 0.0, 1.0, 2.0];
    fn cost(k: usize, x: f64, j: usize) -> Option<f64> {
        let seed = (k * 1000 + (x as usize) * 10 + j) as u64;
        let r = rand01(seed);
        // about one transition in eight is infeasible; a few costs tie on purpose
        (r >= 0.125).then(|| (r * 8.0).floor() / 4.0)
    }
}

impl Problem for Toy {
    type Step = (usize, Option<Vec<f64>>);
    fn grid(&self) -> Grid {
        Grid::new(0.0, 6.0, 7)
    }
    fn n_controls(&self) -> usize {
        5
    }
    fn n_steps(&self) -> usize {
        self.steps
    }
    fn stage(&self, k: usize, x: f64, j: usize) -> Option<(f64, f64)> {
        let next = x + Self::CONTROLS[j];
        if !(0.0..=6.0).contains(&next) {
            return None;
        }
        Self::cost(k, x, j).map(|c| (c, next))
    }
    fn terminal(&self, x: f64) -> Option<f64> {
        (x == 3.0).then_some(0.0)
    }
    fn prepare(&self, k: usize, v_next: Option<&[f64]>) -> Self::Step {
        (k, v_next.map(|v| v.to_vec()))
    }
    fn best_at_node(&self, s: &Self::Step, i: usize) -> (f64, u32) {
        engine::reference_best(self, s.0, self.grid().node(i), s.1.as_deref())
    }
    fn best_at(&self, s: &Self::Step, x: f64) -> (f64, u32) {
        engine::reference_best(self, s.0, x, s.1.as_deref())
    }
    fn keep_every(&self) -> usize {
        self.every
    }
}

/// Cheapest cost over every control sequence from `x` at step `k` (None if none is feasible).
fn brute<P: Problem>(p: &P, k: usize, x: f64) -> Option<f64> {
    if k == p.n_steps() {
        return p.terminal(x);
    }
    (0..p.n_controls())
        .filter_map(|j| {
            let (c, next) = p.stage(k, x, j)?;
            brute(p, k + 1, next).map(|rest| c + rest)
        })
        .min_by(f64::total_cmp)
}

#[test]
fn toy_dp_equals_brute_force() {
    let p = Toy { steps: 6, every: 1 };
    let t = engine::backward(&p);
    let mut infeasible_starts = 0;
    for i in 0..7 {
        let x0 = i as f64;
        let f = engine::forward(&p, &t, x0);
        match brute(&p, 0, x0) {
            Some(b) => {
                assert_eq!(t.value[0][i], b, "V_0({i})");
                assert!(f.feasible);
                assert_eq!(f.cost, b, "forward cost from {i}");
                assert_eq!(f.value0, b);
            }
            None => {
                infeasible_starts += 1;
                assert!(t.value[0][i] >= INFEASIBLE);
                assert!(!f.feasible);
            }
        }
    }
    assert!(infeasible_starts < 7, "the toy must have feasible starts");
    // keeping every e-th row only: the same kept rows and the same forward passes
    let x0: Vec<f64> = (0..7).map(f64::from).collect();
    let full = engine::forward_many(&p, &t, &x0);
    for every in [2, 4, 6, 9] {
        let q = Toy { steps: 6, every };
        let tq = engine::backward(&q);
        assert_eq!(tq.value.len(), 6usize.div_ceil(every));
        for (r, v) in tq.value.iter().enumerate() {
            assert_eq!(v, &t.value[r * every], "every {every}, row {r}");
        }
        for (a, b) in full.iter().zip(engine::forward_many(&q, &tq, &x0)) {
            assert_eq!(
                (&a.controls, &a.states, a.cost, a.feasible),
                (&b.controls, &b.states, b.cost, b.feasible),
                "every {every}"
            );
        }
    }
}

/// Ties go to the smallest control: with all costs equal the policy is the first feasible control.
#[test]
fn ties_go_to_the_smallest_control() {
    struct Flat;
    impl Problem for Flat {
        type Step = (usize, Option<Vec<f64>>);
        fn grid(&self) -> Grid {
            Grid::new(0.0, 4.0, 5)
        }
        fn n_controls(&self) -> usize {
            3
        }
        fn n_steps(&self) -> usize {
            2
        }
        fn stage(&self, _k: usize, x: f64, j: usize) -> Option<(f64, f64)> {
            let next = x + j as f64 - 1.0;
            (0.0..=4.0).contains(&next).then_some((1.0, next))
        }
        fn terminal(&self, _x: f64) -> Option<f64> {
            Some(0.0)
        }
        fn prepare(&self, k: usize, v: Option<&[f64]>) -> Self::Step {
            (k, v.map(|v| v.to_vec()))
        }
        fn best_at_node(&self, s: &Self::Step, i: usize) -> (f64, u32) {
            engine::reference_best(self, s.0, self.grid().node(i), s.1.as_deref())
        }
        fn best_at(&self, s: &Self::Step, x: f64) -> (f64, u32) {
            engine::reference_best(self, s.0, x, s.1.as_deref())
        }
    }
    let t = engine::backward(&Flat);
    assert_eq!(t.policy[0], vec![1, 0, 0, 0, 0]);
    assert_eq!(t.value[0][..5], [2.0; 5]);
}

fn tiny_dp() -> DpConfig {
    DpConfig {
        soc_points: 101,
        control_points: 17,
        soc_final: 0.75,
        soc_final_tol: 0.001,
        soc0: vec![0.75],
        unserved_penalty_cny_per_kwh: 60.0,
    }
}

/// The HESS problem on tiny grids and a short horizon: every control sequence is enumerated
/// through the scalar plant. The DP's forward trajectory is one of them, so it can never beat the
/// brute-force optimum, and it must come within the interpolation error of it.
#[test]
fn hess_tiny_dp_matches_brute_force() {
    let preset = Preset::load("bus").unwrap();
    let cycle = Cycle::builtin("china_city_bus").unwrap();
    let setup = DpSetup::new(&preset, &cycle, "166s1p".parse().unwrap(), None).unwrap();
    let steps = 4;
    for start in [40usize, 200, 600] {
        let mut dp = tiny_dp();
        // a generous terminal set so that several sequences are feasible
        dp.soc_final_tol = 0.02;
        let pd = setup.p_d_w[start..start + steps].to_vec();
        let voc = setup.voc_v[start..start + steps].to_vec();
        for mode in [
            KernelMode::Scalar,
            KernelMode::Exhaustive,
            KernelMode::Pruned,
        ] {
            let p = HessProblem::new(&setup.scenario.plant, &dp, pd.clone(), voc.clone(), mode)
                .unwrap();
            let t = engine::backward(&p);
            for x0 in [0.65, 0.75, 0.85] {
                let best = brute(&p, 0, x0).expect("a feasible sequence exists");
                let f = engine::forward(&p, &t, x0);
                assert!(f.feasible, "{mode:?} start {start} x0 {x0}");
                assert!(f.cost >= best - 1e-12 * best.abs(), "{} < {best}", f.cost);
                let gap = (f.cost - best) / best.abs();
                // Measured: 0 for most cases, at most 7e-3 where the trajectory is driven hard
                // against the terminal set (the interpolation error of 17 controls on 4 steps).
                assert!(
                    gap <= 1e-2,
                    "{mode:?} start {start} x0 {x0}: forward {} vs brute {best} (gap {gap:e})",
                    f.cost
                );
            }
        }
    }
}

/// Infeasible everywhere (a terminal set nothing reaches) is reported as infeasible, not NaN.
#[test]
fn unreachable_terminal_set_is_infeasible() {
    let preset = Preset::load("bus").unwrap();
    let cycle = Cycle::builtin("china_city_bus").unwrap();
    let setup = DpSetup::new(&preset, &cycle, "166s1p".parse().unwrap(), None).unwrap();
    let mut dp = tiny_dp();
    dp.soc_final = 0.5;
    dp.soc_final_tol = 0.0;
    let p = HessProblem::new(
        &setup.scenario.plant,
        &dp,
        setup.p_d_w[..3].to_vec(),
        setup.voc_v[..3].to_vec(),
        KernelMode::Pruned,
    )
    .unwrap();
    let t = engine::backward(&p);
    let f = engine::forward(&p, &t, 1.0);
    assert!(!f.feasible);
    assert!(t.value[0].iter().all(|v| !v.is_nan()));
    assert!(t.value[0][100] >= INFEASIBLE && t.value[0][100] <= BIG);
}

/// A node whose only transition mixes an infeasible node with a small weight (0.01) stays
/// infeasible however many steps the horizon has (MODEL.md §10: infinite cost, so w·∞ = ∞ for
/// every w > 0). A finite stand-in for ∞ that were not re-saturated would shrink by the weight at
/// every step (1e300 · 0.01^k) and turn "feasible" after ~140 steps.
struct Leak;

impl Problem for Leak {
    type Step = Option<Vec<f64>>;
    fn grid(&self) -> Grid {
        Grid::new(0.0, 3.0, 4)
    }
    fn n_controls(&self) -> usize {
        1
    }
    fn n_steps(&self) -> usize {
        300
    }
    fn stage(&self, _k: usize, x: f64, _j: usize) -> Option<(f64, f64)> {
        // node 0 stays; every other state moves to 0.01 above the node below it
        Some((1.0, if x < 0.5 { x } else { x - 0.99 }))
    }
    fn terminal(&self, x: f64) -> Option<f64> {
        (x == 0.0).then_some(0.0)
    }
    fn prepare(&self, _k: usize, v_next: Option<&[f64]>) -> Self::Step {
        v_next.map(|v| v.to_vec())
    }
    fn best_at_node(&self, s: &Self::Step, i: usize) -> (f64, u32) {
        let k = if s.is_none() { self.n_steps() - 1 } else { 0 };
        engine::reference_best(self, k, self.grid().node(i), s.as_deref())
    }
    fn best_at(&self, s: &Self::Step, x: f64) -> (f64, u32) {
        let k = if s.is_none() { self.n_steps() - 1 } else { 0 };
        engine::reference_best(self, k, x, s.as_deref())
    }
}

#[test]
fn infeasibility_never_decays_through_interpolation() {
    let t = engine::backward(&Leak);
    // node 0 reaches the terminal set by staying: one unit of cost per step
    assert_eq!(t.value[0][0], 300.0);
    for k in 0..300 {
        for i in 1..4 {
            assert!(
                t.value[k][i] >= INFEASIBLE,
                "step {k} node {i}: {:e}",
                t.value[k][i]
            );
        }
    }
}
