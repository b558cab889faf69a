//! Input scaling of the networks during training (ours): the learner sees
//! `(s − mean)/std` per state component, which puts SoC_bat (a range of a few percent over a
//! cycle) and SoC_sc on the same footing as P̃_d and τ̂ for the optimizer. It is an affine map in
//! front of the first layer, so the exported actor folds it into `w1`, `b1`
//! ([`crate::export::to_controller`]) and the controller evaluates the very same function on the
//! raw state of MODEL.md §11; the blob format and the controller are unchanged.
//!
//! The constants are DP-free: mean and standard deviation of each component over the episode
//! with the SC idle (u = 0) from the target SoC, except SoC_sc, which is idle there and takes
//! the moments of a uniform distribution over the SC window.

use hess::sim::env::Env;
use serde::{Deserialize, Serialize};

/// Per-component mean and standard deviation of the state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InputScaling {
    pub mean: [f32; 4],
    pub std: [f32; 4],
}

impl InputScaling {
    /// No scaling.
    pub const IDENTITY: Self = Self {
        mean: [0.0; 4],
        std: [1.0; 4],
    };

    /// The constants of `env` (see the module doc).
    pub fn from_env(env: &mut Env<'_>) -> Self {
        Self::from_envs(&mut [env])
    }

    /// The constants pooled over `envs` (a general policy's training drives): the moments of
    /// every idle-run state of all of them; SoC_sc over the first one's SC window (one pack).
    pub fn from_envs(envs: &mut [&mut Env<'_>]) -> Self {
        let mut rows = Vec::new();
        for env in envs.iter_mut() {
            let (target, _) = env.soc_target();
            let mut s = env.reset(target);
            loop {
                rows.push(s);
                let st = env.step(0.0);
                s = st.next_state;
                if st.done {
                    break;
                }
            }
            env.reset(target);
        }
        let n = rows.len().max(1) as f64;
        let mut mean = [0.0_f32; 4];
        let mut std = [1.0_f32; 4];
        for i in 0..4 {
            let m = rows.iter().map(|r| f64::from(r[i])).sum::<f64>() / n;
            let v = rows
                .iter()
                .map(|r| (f64::from(r[i]) - m).powi(2))
                .sum::<f64>()
                / n;
            mean[i] = m as f32;
            // A component that does not move at all keeps unit scale.
            std[i] = if v.sqrt() > 1e-6 {
                v.sqrt() as f32
            } else {
                1.0
            };
        }
        let (lo, hi) = envs.first().map_or((0.0, 1.0), |e| e.soc_window());
        mean[2] = (0.5 * (lo + hi)) as f32;
        std[2] = ((hi - lo) / 12f64.sqrt()).max(1e-6) as f32;
        Self { mean, std }
    }

    /// The scaled state.
    pub fn apply(&self, s: &[f32; 4]) -> [f32; 4] {
        let mut o = [0.0; 4];
        for i in 0..4 {
            o[i] = (s[i] - self.mean[i]) / self.std[i];
        }
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_each_component() {
        // Dyadic values, so that f32 arithmetic is exact and the expected values are too.
        let sc = InputScaling {
            mean: [1.0, 0.5, 0.75, 0.5],
            std: [2.0, 0.0078125, 0.125, 0.25],
        };
        assert_eq!(
            sc.apply(&[3.0, 0.5078125, 0.875, 0.0]),
            [1.0, 1.0, 1.0, -2.0]
        );
        assert_eq!(
            InputScaling::IDENTITY.apply(&[3.0, 0.5, 0.7, 0.1]),
            [3.0, 0.5, 0.7, 0.1]
        );
    }
}
