//! DP-potential reward shaping (ours; an option of TD3 and DRL-BC, [`crate::train`]): the
//! reward of a transition gets `Φ_{k+1}(x') − Φ_k(x)` with the potential Φ_k(x) = −V_k(x)/scale,
//! V_k the DP's cost-to-go of the same scenario. Along any episode the added terms telescope to
//! `Φ_N(x_N) − Φ_0(x_0)` with Φ_N ≡ 0 and x_0 fixed, so the episode's return changes by a
//! constant and the optimal policy is the same (Ng, Harada & Russell 1999); but each step's
//! shaped reward is now −(J_k + V_{k+1}(x') − V_k(x))/scale, minus the DP advantage of the action
//! taken (0 for the DP's own action), so the critic learns the action-dependent part of the cost
//! instead of the demand-driven cost that no action changes.
//!
//! Where the DP has no finite V_k(x) (the terminal band is out of reach from x at step k), V is
//! extended from the nearest feasible grid node by the value of the SC energy between the two
//! states plus the environment's quadratic terminal penalty for the distance, so Φ stays finite
//! and keeps pointing back to the feasible tube.

use hess::ems::expert::DpExpert;
use hess::sim::env::{Env, RewardConfig};

/// Φ of every step.
pub struct Potential<'e, 's> {
    expert: &'e DpExpert<'s>,
    /// Feasible grid-node range `[lo, hi]` of V_k per step (None: no feasible node).
    range: Vec<Option<(f64, f64)>>,
    scale_cny: f64,
    soc_target: f64,
    soc_tol: f64,
    terminal_weight: f64,
    terminal_cap: f64,
    /// Price of SC energy between two SoC: `sc_energy_change_cny(a, b)`.
    plant: &'s hess::plant::Plant,
}

impl<'e, 's> Potential<'e, 's> {
    /// Find the feasible node range of every step (the DP grid: `dp.soc_points` nodes over the
    /// SC window).
    pub fn new(expert: &'e DpExpert<'s>, env: &Env<'s>, reward: &RewardConfig) -> Self {
        let (lo, hi) = env.soc_window();
        let n_nodes = env.scenario().preset.dp.soc_points.max(2);
        let nodes: Vec<f64> = (0..n_nodes)
            .map(|i| lo + (hi - lo) * i as f64 / (n_nodes - 1) as f64)
            .collect();
        let range = (0..expert.n_steps())
            .map(|k| {
                let f: Vec<f64> = nodes
                    .iter()
                    .copied()
                    .filter(|&x| expert.value_cny(k, x).is_some())
                    .collect();
                Some((*f.first()?, *f.last()?))
            })
            .collect();
        let (soc_target, soc_tol) = env.soc_target();
        Self {
            expert,
            range,
            scale_cny: env.cost_scale_cny(reward),
            soc_target,
            soc_tol,
            terminal_weight: reward.terminal_weight,
            terminal_cap: reward.terminal_cap,
            plant: env.plant(),
        }
    }

    /// The extended cost-to-go V_k(x) \[CNY\] (0 at and after the last step).
    pub fn value_cny(&self, k: usize, x: f64) -> f64 {
        if k >= self.expert.n_steps() {
            return 0.0;
        }
        if let Some(v) = self.expert.value_cny(k, x) {
            return v;
        }
        let Some(Some((lo, hi))) = self.range.get(k).copied() else {
            return 0.0;
        };
        let edge = x.clamp(lo, hi);
        let v = self.expert.value_cny(k, edge).unwrap_or(0.0);
        let e = (x - edge) / self.soc_tol;
        // SC energy valued at the electricity price, plus the terminal regulation penalty.
        v + self.plant.sc_energy_change_cny(x, edge).abs()
            + self.scale_cny * self.terminal_weight * (e * e).min(self.terminal_cap)
    }

    /// Φ_k(x) = −V_k(x)/scale.
    pub fn phi(&self, k: usize, x: f64) -> f64 {
        -self.value_cny(k, x) / self.scale_cny
    }

    /// The shaping term of a transition (k, x) → (k + 1, x').
    pub fn shaping(&self, k: usize, x: f64, x_next: f64) -> f64 {
        self.phi(k + 1, x_next) - self.phi(k, x)
    }

    /// The reward's cost scale \[CNY\].
    pub fn scale_cny(&self) -> f64 {
        self.scale_cny
    }

    /// The terminal target and tolerance (for tests and reports).
    pub fn target(&self) -> (f64, f64) {
        (self.soc_target, self.soc_tol)
    }
}
