//! Model-predictive control (MODEL.md §11): a receding-horizon exact DP, re-solved every step.
//!
//! At step k from the observed SoC_sc the MPC solves, on the DP's own grid and controls
//! (`dp.soc_points` × `dp.control_points`) and with the DP's own stage cost J (MODEL.md §8, §10),
//! the problem over the window of steps k … k + H − 1, H = `mpc.horizon_s` / Ts (10 s, the paper's
//! footnote 2), and sends the first control of its optimum at the exact continuous state. The
//! solve is the generic DP engine ([`crate::dp::engine::backward`]) run on the HESS problem
//! ([`crate::dp::HessProblem`], its fast kernels included) restricted to the window.
//!
//! Terminal regulation: a reference, the DP's own terminal rule at the window's end. The SoC_sc
//! after the window must lie within `dp.soc_final_tol` of `dp.soc_final` (0.75 ± 0.001); inside the
//! band the terminal cost is 0. (An energy price on the SoC difference would count the SC's energy
//! twice: the stage cost already prices u at the electricity price, MODEL.md §8.) A window that
//! reaches the cycle's end is the DP's tail problem itself, so with H ≥ the cycle's length the MPC
//! is the DP. If the band cannot be reached within H steps (an initial SoC_sc far from 0.75, or a
//! demand the battery cannot meet otherwise), the window is doubled until it can, at most to the
//! cycle's end; if even that fails the command is 0 and the plant projects it. Both are counted.
//!
//! Inputs: the [`Observation`] (k and SoC_sc) plus its one declared extra, a perfect preview of
//! P_d (the scenario's demand series, given at construction). The model's battery OCV V_oc(k) is
//! the DP's: that of the battery-only run of the same vehicle, which follows from the P_d preview
//! through the plant (MODEL.md §10), so it is no further input.

use crate::dp::engine::{self, Grid, Problem, INFEASIBLE};
use crate::dp::{battery_only_voc, HessProblem, KernelMode};
use crate::plant::Plant;
use crate::sim::scenario::Scenario;
use crate::sim::strategy::{Observation, Strategy, StrategyStats};
use anyhow::{bail, Result};
use std::time::Instant;

/// Counters of one MPC run (declared with the other strategy reports in `sim`).
pub use crate::sim::strategy::MpcStats;

/// A problem restricted to the steps `k0 .. k0 + len` (the engine sees steps 0 .. len).
struct Window<'p, P: Problem> {
    p: &'p P,
    k0: usize,
    len: usize,
}

impl<P: Problem> Problem for Window<'_, P> {
    type Step = P::Step;
    fn grid(&self) -> Grid {
        self.p.grid()
    }
    fn n_controls(&self) -> usize {
        self.p.n_controls()
    }
    fn n_steps(&self) -> usize {
        self.len
    }
    fn stage(&self, k: usize, x: f64, j: usize) -> Option<(f64, f64)> {
        self.p.stage(self.k0 + k, x, j)
    }
    fn terminal(&self, x: f64) -> Option<f64> {
        self.p.terminal(x)
    }
    fn prepare(&self, k: usize, v_next: Option<&[f64]>) -> P::Step {
        self.p.prepare(self.k0 + k, v_next)
    }
    fn best_at_node(&self, step: &P::Step, i: usize) -> (f64, u32) {
        self.p.best_at_node(step, i)
    }
    fn best_at_nodes(&self, step: &P::Step, out: &mut [(f64, u32)]) {
        self.p.best_at_nodes(step, out)
    }
    fn best_at(&self, step: &P::Step, x: f64) -> (f64, u32) {
        self.p.best_at(step, x)
    }
    fn best_at_hint(&self, step: &P::Step, x: f64, hint: u32) -> (f64, u32) {
        self.p.best_at_hint(step, x, hint)
    }
}

/// The MPC of one scenario.
pub struct Mpc<'a> {
    problem: HessProblem<'a>,
    horizon_steps: usize,
    pub stats: MpcStats,
}

impl<'a> Mpc<'a> {
    /// The MPC of `scen` (which needs an SC pack) with a horizon of `horizon_s` seconds.
    pub fn new(scen: &'a Scenario, horizon_s: f64) -> Result<Mpc<'a>> {
        Self::with_mode(scen, horizon_s, KernelMode::Pruned)
    }

    /// [`Mpc::new`] with a chosen DP kernel (all modes give the same optimum; tests compare them).
    pub fn with_mode(scen: &'a Scenario, horizon_s: f64, mode: KernelMode) -> Result<Mpc<'a>> {
        let ts = scen.plant.ts_s;
        if !(horizon_s.is_finite() && horizon_s >= ts) {
            bail!("MPC horizon {horizon_s} s: must be at least one time step ({ts} s)");
        }
        if scen.plant.sc.is_none() {
            bail!("the MPC needs an SC pack (--sc NsXpY)");
        }
        let problem = HessProblem::new(
            &scen.plant,
            &scen.preset.dp,
            scen.demand.p_d_w(),
            battery_only_voc(scen),
            mode,
        )?;
        // clamped to the cycle: a longer window solves to the end just the same, and `k + h`
        // below cannot overflow (`mpc=1e19` was 2^64 steps and wrapped)
        let n = problem.n_steps().max(1);
        let horizon_steps = ((horizon_s / ts).round().min(n as f64) as usize).max(1);
        Ok(Mpc {
            problem,
            horizon_steps,
            stats: MpcStats {
                horizon_s,
                horizon_steps,
                ..Default::default()
            },
        })
    }

    /// The optimal first control at step `k` from SoC_sc `x` over the window of the horizon
    /// (doubled while the terminal band is out of reach): (control [W], window steps), or `None`
    /// if no command is feasible even with the window to the cycle's end.
    pub fn solve_step(&self, k: usize, x: f64) -> Option<(f64, usize)> {
        let p = &self.problem;
        let n = p.n_steps();
        if k >= n {
            return None;
        }
        let mut h = self.horizon_steps;
        loop {
            let end = k.saturating_add(h).min(n);
            // the cost-to-go after step k over the rest of the window (none: the terminal rule)
            let tail = (end > k + 1).then(|| {
                let w = Window {
                    p,
                    k0: k + 1,
                    len: end - k - 1,
                };
                engine::backward(&w).value.swap_remove(0)
            });
            let step = p.prepare(k, tail.as_deref());
            let (v, j) = p.best_at(&step, x);
            if v < INFEASIBLE {
                return Some((p.controls_w()[j as usize], end - k));
            }
            if end == n {
                return None;
            }
            h = h.saturating_mul(2);
        }
    }
}

impl Strategy for Mpc<'_> {
    fn name(&self) -> String {
        format!("mpc={}", self.stats.horizon_s)
    }

    fn reset(&mut self, _plant: &Plant) {
        self.stats = MpcStats {
            horizon_s: self.stats.horizon_s,
            horizon_steps: self.horizon_steps,
            ..Default::default()
        };
    }

    fn command(&mut self, obs: &Observation, _plant: &Plant) -> f64 {
        let t0 = Instant::now();
        let r = self.solve_step(obs.k, obs.soc_sc);
        let dt = t0.elapsed().as_secs_f64();
        let s = &mut self.stats;
        s.steps += 1;
        s.solve_time_total_s += dt;
        s.solve_time_max_s = s.solve_time_max_s.max(dt);
        match r {
            Some((u, window)) => {
                s.extended_steps += usize::from(window > self.horizon_steps);
                s.longest_window_steps = s.longest_window_steps.max(window);
                u
            }
            None => {
                s.infeasible_steps += 1;
                0.0
            }
        }
    }

    fn stats(&self) -> StrategyStats {
        StrategyStats {
            mpc: Some(self.stats),
            ..Default::default()
        }
    }
}
