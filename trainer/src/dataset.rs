//! The behavioural-cloning data set: DP feedback labels over the states an actor visits
//! (issue 11 item 3).
//!
//! - **Expert rollouts**: the DP's feedback policy itself driven closed loop through the
//!   environment (controller limiter and plant, as the actor will be) from several initial
//!   SoC_sc, every visited state labelled by the DP re-minimised at that continuous state
//!   ([`DpExpert::label_w`]). This covers the optimal tube around each start, not only the one
//!   optimal trajectory.
//! - **DAgger**: the current actor rolled out (deterministically) from a few starts; every state
//!   it visits — including the ones off the optimal tube that its own errors lead to — labelled
//!   the same way and added to the set before refitting.
//!
//! Where no DP command can reach the terminal band any more, the label is the DP's recovery
//! command ([`DpExpert::recovery_w`]: the feasible control ending nearest the target).
//!
//! **Weights** (optional, [`Weighting::Curvature`]): how much an action error costs at a state,
//! the curvature of the DP's action value around the label, `(Q(u*+δ) + Q(u*−δ) − 2·Q(u*))/δ²`,
//! normalised by the data set's median and clipped; states where the cost is flat in the command
//! matter less than states where it is steep.

use crate::bc::Sample;
use crate::eval::{self, Visit};
use crate::scaling::InputScaling;
use controller::Actor as CtrlActor;
use hess::ems::expert::DpExpert;
use hess::sim::env::Env;
use serde::{Deserialize, Serialize};

/// How samples are weighted in the BC loss.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Weighting {
    /// Every sample weighs 1 (plain BC, paper Eq. bc_loss).
    Uniform,
    /// The curvature of Q_DP in the command around the label, δ = `delta_frac` · rating,
    /// normalised by its median over the set and clipped to [1/clip, clip].
    Curvature { delta_frac: f64, clip: f64 },
}

/// Labels states with the DP expert.
pub struct Labeller<'e, 's> {
    pub expert: &'e DpExpert<'s>,
    /// The learner's input scaling (samples hold scaled states).
    pub scaling: InputScaling,
    pub rating_w: f64,
    pub soc_target: f64,
    pub weighting: Weighting,
}

/// A labelled state before weights are normalised.
#[derive(Clone, Copy, Debug)]
struct Raw {
    s: [f32; 4],
    u_unit: f32,
    /// Raw curvature (NaN: unknown, e.g. a recovery label).
    c: f64,
}

impl Labeller<'_, '_> {
    /// The DP's command at (k, SoC_sc) \[W\]: the optimum, or the recovery command where no
    /// command is DP-feasible; `None` past the end.
    pub fn command_w(&self, k: usize, soc_sc: f64) -> Option<(f64, bool)> {
        if let Some(u) = self.expert.label_w(k, soc_sc) {
            return Some((u, true));
        }
        self.expert
            .recovery_w(k, soc_sc, self.soc_target)
            .map(|u| (u, false))
    }

    /// Curvature of Q_k(soc, ·) around `u` \[CNY/W²\] (one-sided where a side is infeasible).
    fn curvature(&self, k: usize, soc_sc: f64, u: f64) -> f64 {
        let Weighting::Curvature { delta_frac, .. } = self.weighting else {
            return f64::NAN;
        };
        let d = delta_frac * self.rating_w;
        let q = |u: f64| self.expert.action_value_cny(k, soc_sc, u);
        let Some(q0) = q(u) else {
            return f64::NAN;
        };
        match (q(u + d), q(u - d)) {
            (Some(a), Some(b)) => (a + b - 2.0 * q0) / (d * d),
            (Some(a), None) | (None, Some(a)) => 2.0 * (a - q0) / (d * d),
            (None, None) => f64::NAN,
        }
    }

    fn raw(&self, v: &Visit) -> Option<Raw> {
        let (u, optimal) = self.command_w(v.k, v.soc_sc)?;
        let c = if optimal {
            self.curvature(v.k, v.soc_sc, u)
        } else {
            f64::NAN
        };
        Some(Raw {
            s: v.s,
            u_unit: (u / self.rating_w).clamp(-1.0, 1.0) as f32,
            c,
        })
    }

    /// Label visited states (weights normalised over this batch of visits).
    pub fn label(&self, visits: &[Visit]) -> Vec<Sample> {
        let raw: Vec<Raw> = visits.iter().filter_map(|v| self.raw(v)).collect();
        self.weigh(&raw)
    }

    fn weigh(&self, raw: &[Raw]) -> Vec<Sample> {
        let w: Vec<f32> = match self.weighting {
            Weighting::Uniform => vec![1.0; raw.len()],
            Weighting::Curvature { clip, .. } => {
                let mut cs: Vec<f64> = raw
                    .iter()
                    .map(|r| r.c)
                    .filter(|c| c.is_finite() && *c > 0.0)
                    .collect();
                cs.sort_by(f64::total_cmp);
                let med = cs.get(cs.len() / 2).copied().unwrap_or(1.0);
                raw.iter()
                    .map(|r| {
                        if r.c.is_finite() && r.c > 0.0 {
                            (r.c / med).clamp(1.0 / clip, clip) as f32
                        } else {
                            1.0
                        }
                    })
                    .collect()
            }
        };
        raw.iter()
            .zip(w)
            .map(|(r, w)| Sample {
                s: self.scaling.apply(&r.s),
                u_unit: r.u_unit,
                w,
            })
            .collect()
    }

    /// The DP feedback policy driven closed loop through `env` from `soc_sc0`: the visited
    /// states with their labels, and the episode.
    pub fn expert_rollout(&self, env: &mut Env<'_>, soc_sc0: f64) -> (Vec<Visit>, eval::Episode) {
        let mut visits = Vec::with_capacity(env.n_steps());
        let limited = env.fly(soc_sc0, |k, soc_sc, &s| {
            visits.push(Visit { k, soc_sc, s });
            self.command_w(k, soc_sc).map_or(0.0, |(u, _)| u) as f32
        });
        (visits, eval::summary(env, limited))
    }

    /// DAgger: roll `net` out from `soc_sc0` and label every state it visits.
    pub fn actor_rollout(
        &self,
        env: &mut Env<'_>,
        net: &CtrlActor,
        soc_sc0: f64,
    ) -> (Vec<Visit>, eval::Episode) {
        let mut visits = Vec::with_capacity(env.n_steps());
        let ep = eval::episode(env, net, soc_sc0, Some(&mut visits));
        (visits, ep)
    }
}
