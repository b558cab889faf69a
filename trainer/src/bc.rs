//! Behavioural cloning (paper Eq. bc_loss): the actor regresses the expert's unit command,
//!
//! ```text
//! L_BC = Σ_i w_i · (π(s_i) − u*_i/rating)² / Σ_i w_i
//! ```
//!
//! over minibatches of a labelled data set, with Adam. `w_i` = 1 for plain BC; the cost-weighted
//! variant puts the curvature of the DP's action value at the label there ([`crate::dataset`]).
//! The order of the minibatches comes from the trainer's seeded generator, so a fit is the same
//! on every run.

use crate::nets::{tensor2, Actor};
use crate::rng::SplitMix64;
use anyhow::Result;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use controller::N_IN;
use serde::{Deserialize, Serialize};

/// One labelled state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Policy state `[P̃_d, SoC_bat, SoC_sc, τ̂]` (as the controller computes it).
    pub s: [f32; N_IN],
    /// Expert command / rating, in [−1, 1].
    pub u_unit: f32,
    /// Loss weight (> 0).
    pub w: f32,
}

/// Weighted BC loss of a batch: `Σ w (π(s) − y)² / Σ w` (shapes `[n, 1]`).
pub fn loss(pred: Tensor<2>, target: Tensor<2>, weight: Tensor<2>) -> Tensor<1> {
    let wsum = weight.clone().sum();
    (pred - target).powi_scalar(2).mul(weight).sum().div(wsum)
}

/// A minibatch as tensors on `device`: states `[n, 4]`, labels `[n, 1]`, weights `[n, 1]`.
pub fn batch(data: &[Sample], idx: &[usize], device: &Device) -> (Tensor<2>, Tensor<2>, Tensor<2>) {
    let n = idx.len();
    let mut s = Vec::with_capacity(n * N_IN);
    let mut y = Vec::with_capacity(n);
    let mut w = Vec::with_capacity(n);
    for &i in idx {
        let d = &data[i];
        s.extend_from_slice(&d.s);
        y.push(d.u_unit);
        w.push(d.w);
    }
    (
        tensor2(s, n, N_IN, device),
        tensor2(y, n, 1, device),
        tensor2(w, n, 1, device),
    )
}

/// Minibatch-Adam settings of a fit.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FitConfig {
    pub batch: usize,
    pub learning_rate: f64,
    /// Learning rate at the end of the fit (cosine decay from `learning_rate`).
    pub learning_rate_final: f64,
}

impl Default for FitConfig {
    fn default() -> Self {
        Self {
            batch: 256,
            learning_rate: 1e-3,
            learning_rate_final: 1e-4,
        }
    }
}

/// Cosine decay from `lr0` at `t = 0` to `lr1` at `t = n`.
pub fn cosine_lr(lr0: f64, lr1: f64, t: u64, n: u64) -> f64 {
    let x = if n == 0 {
        1.0
    } else {
        (t as f64 / n as f64).min(1.0)
    };
    lr1 + 0.5 * (lr0 - lr1) * (1.0 + (std::f64::consts::PI * x).cos())
}

/// Where a fit is in its epoch: the current shuffled order and the position in it (kept in
/// checkpoints, so a resumed fit takes the same minibatches as an uninterrupted one).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FitState {
    pub order: Vec<u32>,
    pub pos: usize,
}

/// `updates` minibatch steps of `actor` on `data` (a fresh seeded shuffle at every epoch);
/// `t0`/`total` place them on the learning-rate schedule. Returns the actor and the mean loss
/// over the steps (sampled every 64th step).
#[allow(clippy::too_many_arguments)]
pub fn fit(
    mut actor: Actor,
    opt: &mut ModuleOptimizer,
    data: &[Sample],
    cfg: &FitConfig,
    state: &mut FitState,
    updates: u64,
    t0: u64,
    total: u64,
    rng: &mut SplitMix64,
    device: &Device,
) -> Result<(Actor, f64)> {
    anyhow::ensure!(!data.is_empty(), "behavioural cloning: empty data set");
    let bs = cfg.batch.min(data.len()).max(1);
    if state.order.len() != data.len() {
        // The data set grew (DAgger): start a new epoch over all of it.
        state.order = (0..data.len() as u32).collect();
        state.pos = data.len();
    }
    let (mut acc, mut n_acc) = (0.0, 0usize);
    let mut idx = Vec::with_capacity(bs);
    for t in 0..updates {
        if state.pos + bs > state.order.len() {
            rng.shuffle(&mut state.order);
            state.pos = 0;
        }
        idx.clear();
        idx.extend(
            state.order[state.pos..state.pos + bs]
                .iter()
                .map(|&i| i as usize),
        );
        state.pos += bs;
        let (s, y, w) = batch(data, &idx, device);
        let l = loss(actor.forward(s), y, w);
        // Reading the loss syncs the device; do it only every 64th step (and the last).
        if (t0 + t).is_multiple_of(64) || t + 1 == updates {
            acc += f64::from(l.clone().into_scalar::<f32>());
            n_acc += 1;
        }
        let grads = GradientsParams::from_grads(l.backward(), &actor);
        let lr = cosine_lr(cfg.learning_rate, cfg.learning_rate_final, t0 + t, total);
        actor = opt.step(lr, actor, grads);
    }
    Ok((
        actor,
        if n_acc > 0 {
            acc / n_acc as f64
        } else {
            f64::NAN
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::{device, train_device};
    use crate::nets::tensor2;
    use burn::optim::AdamConfig;

    /// A smooth reference policy of the state, like a power split with SoC regulation.
    fn reference(s: &[f32; N_IN]) -> f32 {
        (0.4 * s[0] - 1.5 * (0.75 - s[2]) + 0.1 * s[3]).tanh()
    }

    fn data(n: usize, seed: u64) -> Vec<Sample> {
        let mut g = SplitMix64::new(seed);
        (0..n)
            .map(|_| {
                let s = [
                    g.range(-3.0, 3.0) as f32,
                    g.range(0.2, 1.0) as f32,
                    g.range(0.5, 1.0) as f32,
                    g.range(0.0, 1.0) as f32,
                ];
                Sample {
                    s,
                    u_unit: reference(&s),
                    w: 1.0,
                }
            })
            .collect()
    }

    fn rms(actor: &Actor, test: &[Sample]) -> f64 {
        let d = device();
        let a = crate::nets::deep_copy(actor, &d);
        let flat: Vec<f32> = test.iter().flat_map(|x| x.s).collect();
        let y: Vec<f32> = a
            .forward(tensor2(flat, test.len(), N_IN, &d))
            .into_data()
            .try_into_vec()
            .unwrap();
        let se: f64 = y
            .iter()
            .zip(test)
            .map(|(p, t)| f64::from(p - t.u_unit).powi(2))
            .sum();
        (se / test.len() as f64).sqrt()
    }

    #[test]
    fn fit_learns_a_smooth_policy_and_is_deterministic() {
        let td = train_device();
        let train = data(2048, 1);
        let test = data(500, 2);
        let run = |chunks: &[u64]| {
            let mut actor = Actor::new(42, &td);
            let mut opt = AdamConfig::new().init();
            let mut rng = SplitMix64::new(42);
            let before = rms(&actor, &test);
            let mut st = FitState::default();
            let cfg = FitConfig::default();
            let (mut t, mut loss) = (0, 0.0);
            for &n in chunks {
                (actor, loss) = fit(
                    actor, &mut opt, &train, &cfg, &mut st, n, t, 1500, &mut rng, &td,
                )
                .unwrap();
                t += n;
            }
            (
                before,
                rms(&actor, &test),
                loss,
                crate::nets::param_values(&actor),
            )
        };
        let (before, after, loss, p1) = run(&[1500]);
        assert!(
            after < 0.03 && after < before / 5.0,
            "rms {before} -> {after} (loss {loss})"
        );
        // A fit cut in two (a checkpoint and a resume in between) takes the same steps.
        let (_, _, _, p2) = run(&[700, 800]);
        assert!(
            p1 == p2,
            "same seed must give the same weights, chunked or not"
        );
    }

    #[test]
    fn weights_select_what_matters() {
        let d = device();
        let pred = tensor2(vec![0.0, 1.0], 2, 1, &d);
        let y = tensor2(vec![0.0, 0.0], 2, 1, &d);
        let l = |w: Vec<f32>| -> f32 {
            loss(pred.clone(), y.clone(), tensor2(w, 2, 1, &d)).into_scalar()
        };
        assert_eq!(l(vec![1.0, 1.0]), 0.5);
        assert_eq!(l(vec![1.0, 0.0]), 0.0);
        assert_eq!(l(vec![0.0, 3.0]), 1.0);
    }

    #[test]
    fn cosine_schedule_ends() {
        assert_eq!(cosine_lr(1.0, 0.1, 0, 10), 1.0);
        assert!((cosine_lr(1.0, 0.1, 10, 10) - 0.1).abs() < 1e-12);
        assert!((cosine_lr(1.0, 0.1, 5, 10) - 0.55).abs() < 1e-12);
    }
}
