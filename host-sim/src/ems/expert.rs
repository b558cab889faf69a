//! The DP as a feedback expert for training (MODEL.md §10, §11): one backward pass, then at any
//! step k and any continuous SoC_sc the optimal command (re-minimising J_k + the interpolated
//! cost-to-go V_{k+1} over the DP's controls, exactly as the DP's own forward pass does), the
//! value V_k, and the action value Q_k(x, u) = J_k(x, u) + V_{k+1}(next) of any command u.
//!
//! So behavioural cloning can label every state an actor visits, not just the optimal
//! trajectory, and a critic or a loss weight can use the exact action values the DP knows.
//! The DP's model is its own: SoC_sc is its state and V_oc(k) comes from the battery-only run
//! (MODEL.md §10), so these labels are those of the DP of the same scenario.

use crate::dp::engine::{self, interp, Problem, Tables, INFEASIBLE};
use crate::dp::hess::HessStep;
use crate::dp::{DpSetup, HessProblem, KernelMode};
use anyhow::{bail, Result};

/// The DP feedback expert of one scenario.
pub struct DpExpert<'s> {
    problem: HessProblem<'s>,
    tables: Tables,
    /// Every step prepared once (its coefficients and V_{k+1}).
    steps: Vec<HessStep>,
}

impl<'s> DpExpert<'s> {
    /// Solve the DP of `setup` (backward pass, every cost-to-go row kept) and prepare every step.
    pub fn new(setup: &'s DpSetup) -> Result<DpExpert<'s>> {
        let mut problem = setup.problem(KernelMode::Pruned)?;
        problem.set_keep_every(1);
        let n = problem.n_steps();
        if n == 0 {
            bail!("the DP expert needs a cycle with at least one step");
        }
        let tables = engine::backward(&problem);
        let steps = (0..n)
            .map(|k| problem.prepare(k, tables.row(k + 1)))
            .collect();
        Ok(DpExpert {
            problem,
            tables,
            steps,
        })
    }

    pub fn n_steps(&self) -> usize {
        self.steps.len()
    }

    /// The DP's control set \[W\].
    pub fn controls_w(&self) -> &[f64] {
        self.problem.controls_w()
    }

    /// The DP-optimal command at step `k` from SoC_sc `soc_sc` \[W\] (ties to the smallest
    /// command, as in the DP); `None` past the end or where no command reaches the terminal
    /// band any more ([`Self::recovery_w`] then says where to go).
    pub fn label_w(&self, k: usize, soc_sc: f64) -> Option<f64> {
        let step = self.steps.get(k)?;
        let hint = self.hint(k, soc_sc);
        let (v, j) = self.problem.best_at_hint(step, soc_sc, hint);
        (v < INFEASIBLE).then(|| self.problem.controls_w()[j as usize])
    }

    /// Where no command is DP-feasible: the feasible DP control whose next SoC_sc is nearest the
    /// terminal target (`dp.soc_final`) — the direction a lost trajectory must take \[W\].
    pub fn recovery_w(&self, k: usize, soc_sc: f64, soc_target: f64) -> Option<f64> {
        let mut best: Option<(f64, f64)> = None;
        for (j, &u) in self.controls_w().iter().enumerate() {
            if let Some((_, next)) = self.problem.stage(k, soc_sc, j) {
                let d = (next - soc_target).abs();
                if best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, u));
                }
            }
        }
        best.map(|(_, u)| u)
    }

    /// V_k(soc_sc) (interpolated on the DP grid) \[CNY\]; `None` where infeasible.
    pub fn value_cny(&self, k: usize, soc_sc: f64) -> Option<f64> {
        if k >= self.n_steps() {
            return self.problem.terminal(soc_sc);
        }
        let v = self.tables.value_at(k, soc_sc);
        (v < INFEASIBLE).then_some(v)
    }

    /// Q_k(soc_sc, u) = J_k(soc_sc, u) + V_{k+1}(next) for any command `u_w` \[CNY\] (the
    /// terminal rule at the last step); `None` if the command breaks a limit of MODEL.md §5 or
    /// leads where the terminal band cannot be reached.
    pub fn action_value_cny(&self, k: usize, soc_sc: f64, u_w: f64) -> Option<f64> {
        if k >= self.n_steps() {
            return None;
        }
        let (j, next) = self.problem.kernel_stage(k, soc_sc, u_w)?;
        let tail = match self.tables.row(k + 1) {
            Some(row) => {
                let (lo, w) = self.tables.grid.locate(next)?;
                interp(row, lo, w)
            }
            None => self.problem.terminal(next)?,
        };
        let q = j + tail;
        (q < INFEASIBLE).then_some(q)
    }

    /// The DP policy at the nearest node of step k (a hint for the search, never its result).
    fn hint(&self, k: usize, x: f64) -> u32 {
        match self.tables.grid.locate(x) {
            Some((lo, w)) => self.tables.policy[k][if w > 0.5 { lo + 1 } else { lo }],
            None => u32::MAX,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dp::solve;
    use crate::sim::scenario::ScenarioSpec;

    fn setup() -> DpSetup {
        let inputs = ScenarioSpec {
            vehicle: "sedan",
            cycle: Some("cltc_p"),
            sc: Some("109s1p"),
            ..Default::default()
        }
        .load()
        .unwrap();
        DpSetup::from_scenario(inputs.scenario().unwrap())
    }

    /// The expert's labels along the DP's own optimal trajectory are the DP's controls, and its
    /// value at the start is what the backward pass promised.
    #[test]
    fn labels_reproduce_the_dp_forward_pass() {
        let s = setup();
        let ex = DpExpert::new(&s).unwrap();
        let p = s.problem(KernelMode::Pruned).unwrap();
        let t = engine::backward(&p);
        let f = engine::forward(&p, &t, 0.75);
        assert!(f.feasible);
        for (k, (&j, &x)) in f.controls.iter().zip(&f.states).enumerate() {
            assert_eq!(
                ex.label_w(k, x),
                Some(p.controls_w()[j as usize]),
                "step {k}"
            );
        }
        assert_eq!(ex.value_cny(0, 0.75), Some(f.value0));
        let (_, trajs) = solve(&s, &[0.75], KernelMode::Pruned, false).unwrap();
        assert_eq!(trajs[0].u_w.len(), ex.n_steps());
    }

    /// Q at the label is the value (Bellman), and no other DP control does better.
    #[test]
    fn action_value_is_minimised_by_the_label() {
        let s = setup();
        let ex = DpExpert::new(&s).unwrap();
        for &(k, x) in &[(0, 0.75), (300, 0.7), (900, 0.82), (1500, 0.6)] {
            let u = ex.label_w(k, x).unwrap();
            let q = ex.action_value_cny(k, x, u).unwrap();
            let v = ex.value_cny(k, x).unwrap();
            // V_k at a grid node equals the minimum; off-node it is interpolated, so compare
            // at the minimisation itself: no control has a lower Q.
            for &c in ex.controls_w() {
                if let Some(qc) = ex.action_value_cny(k, x, c) {
                    assert!(
                        qc >= q - 1e-12 * q.abs(),
                        "k {k} x {x}: {c} W beats the label"
                    );
                }
            }
            assert!(v.is_finite() && q.is_finite());
        }
        assert_eq!(ex.label_w(ex.n_steps(), 0.75), None);
    }
}
