//! TD3 (Fujimoto et al. 2018): twin critics, target networks, target-policy smoothing, delayed
//! actor and target updates; and the DRL-BC actor loss (paper Eq. drlbc_actor_loss)
//!
//! ```text
//! L_actor = −mean(Q₁(s, π(s))) / mean|Q₁(s, π(s))|  +  λ_BC · L_BC(π(s), u*_DP(s))
//! ```
//!
//! (the Q term normalised by its own detached magnitude, as in TD3+BC, so λ_BC means the same
//! whatever the reward scale; plain TD3 uses −mean Q₁). Online networks live on the autodiff
//! device, the targets are deep copies on the plain device (their own parameter ids, so no
//! optimizer can touch them) moved by Polyak averaging.

use crate::bc;
use crate::nets::{deep_copy, soft_update, tensor2, Actor, Critics};
use crate::replay::Batch;
use crate::rng::SplitMix64;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use controller::N_IN;
use serde::{Deserialize, Serialize};

/// TD3 hyper-parameters (the paper's standard values by default).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Td3Config {
    pub gamma: f64,
    /// Polyak factor of the target updates.
    pub tau: f64,
    pub lr_actor: f64,
    pub lr_critic: f64,
    pub batch: usize,
    /// Actor and target updates every `policy_delay` critic updates.
    pub policy_delay: u64,
    /// Target-policy smoothing: σ and clip of the noise on the target action (unit action).
    pub target_noise: f64,
    pub target_noise_clip: f64,
    /// Width of the critics' two hidden layers.
    pub critic_hidden: usize,
}

impl Default for Td3Config {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            tau: 0.005,
            lr_actor: 3e-4,
            lr_critic: 3e-4,
            batch: 256,
            policy_delay: 2,
            target_noise: 0.2,
            target_noise_clip: 0.5,
            critic_hidden: crate::nets::CRITIC_HIDDEN,
        }
    }
}

/// What one update measured.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct UpdateStats {
    pub critic_loss: f64,
    /// Mean Q₁ of the actor's actions and the BC loss, when the actor moved (else NaN).
    pub actor_q: f64,
    pub actor_bc: f64,
}

/// The learner: online and target networks and their optimizers.
pub struct Td3 {
    pub cfg: Td3Config,
    pub actor: Actor,
    pub critics: Critics,
    pub actor_target: Actor,
    pub critics_target: Critics,
    pub opt_actor: ModuleOptimizer,
    pub opt_critics: ModuleOptimizer,
    /// Critic updates done so far.
    pub updates: u64,
    /// Target-smoothing noise.
    pub rng: SplitMix64,
    pub train_device: Device,
    pub plain_device: Device,
}

impl Td3 {
    /// Start from an actor (e.g. the BC actor) and fresh critics from `seed`.
    pub fn new(
        cfg: Td3Config,
        actor: Actor,
        seed: u64,
        train_device: &Device,
        plain_device: &Device,
    ) -> Self {
        let critics = Critics::new(seed, cfg.critic_hidden, train_device);
        Self {
            actor_target: deep_copy(&actor, plain_device),
            critics_target: deep_copy(&critics, plain_device),
            actor,
            critics,
            cfg,
            opt_actor: AdamConfig::new().with_epsilon(1e-8).init(),
            opt_critics: AdamConfig::new().with_epsilon(1e-8).init(),
            updates: 0,
            rng: SplitMix64::stream(seed, "td3-target-noise"),
            train_device: train_device.clone(),
            plain_device: plain_device.clone(),
        }
    }

    /// Re-synchronise both targets with the online networks (after a critic pre-training).
    pub fn reset_targets(&mut self) {
        self.actor_target = deep_copy(&self.actor, &self.plain_device);
        self.critics_target = deep_copy(&self.critics, &self.plain_device);
    }

    /// The TD target `y = r + γ (1 − done) min(Q₁', Q₂')(s', clip(π'(s') + ε, −1, 1))` on the
    /// plain device.
    fn td_target(&mut self, b: &Batch) -> Tensor<2> {
        let n = b.len();
        let d = &self.plain_device;
        let s2 = tensor2(b.s2.clone(), n, N_IN, d);
        let (sigma, clip) = (self.cfg.target_noise, self.cfg.target_noise_clip);
        let noise: Vec<f32> = (0..n)
            .map(|_| (self.rng.normal() * sigma).clamp(-clip, clip) as f32)
            .collect();
        let a2 = (self.actor_target.forward(s2.clone()) + tensor2(noise, n, 1, d)).clamp(-1.0, 1.0);
        let (q1, q2) = self.critics_target.forward(s2, a2);
        let r = tensor2(b.r.clone(), n, 1, d);
        let nd = tensor2(b.not_done.clone(), n, 1, d);
        r + nd.mul(q1.min_pair(q2)).mul_scalar(self.cfg.gamma)
    }

    /// Regress both critics on targets `y` (`[n, 1]`, any device) at (s, a) of `b`.
    pub fn critic_step(&mut self, b: &Batch, y: Tensor<2>, lr: f64) -> f64 {
        let n = b.len();
        let td = &self.train_device;
        let s = tensor2(b.s.clone(), n, N_IN, td);
        let a = tensor2(b.a.clone(), n, 1, td);
        let y = Tensor::from_data(y.into_data(), td);
        let (q1, q2) = self.critics.forward(s, a);
        let loss = (q1 - y.clone()).powi_scalar(2).mean() + (q2 - y).powi_scalar(2).mean();
        let value = f64::from(loss.clone().into_scalar::<f32>());
        let grads = GradientsParams::from_grads(loss.backward(), &self.critics);
        // Module clones share their tensors (reference counts), so this copies nothing.
        self.critics = self.opt_critics.step(lr, self.critics.clone(), grads);
        value
    }

    /// One actor step on the states of `b`. `lambda_bc = None`: plain TD3 (−mean Q₁);
    /// `Some(λ)`: the DRL-BC loss with Q normalised by its detached mean magnitude.
    pub fn actor_step(&mut self, b: &Batch, lambda_bc: Option<f64>) -> (f64, f64) {
        let n = b.len();
        let td = &self.train_device;
        let s = tensor2(b.s.clone(), n, N_IN, td);
        let pi = self.actor.forward(s.clone());
        let q = self.critics.q1(s, pi.clone());
        let q_mean = q.clone().mean();
        let q_value = f64::from(q_mean.clone().into_scalar::<f32>());
        let (loss, bc_value) = match lambda_bc {
            None => (q_mean.neg(), f64::NAN),
            Some(lambda) => {
                let scale = q.abs().mean().detach().clamp_min(1e-6);
                let y = tensor2(b.label.clone(), n, 1, td);
                let w = tensor2(b.label_w.clone(), n, 1, td);
                let has_label = b.label_w.iter().any(|w| *w > 0.0);
                let q_term = q_mean.neg().div(scale);
                if has_label && lambda > 0.0 {
                    let l_bc = bc::loss(pi, y, w);
                    let v = f64::from(l_bc.clone().into_scalar::<f32>());
                    (q_term + l_bc.mul_scalar(lambda), v)
                } else {
                    (q_term, f64::NAN)
                }
            }
        };
        let grads = GradientsParams::from_grads(loss.backward(), &self.actor);
        self.actor = self
            .opt_actor
            .step(self.cfg.lr_actor, self.actor.clone(), grads);
        (q_value, bc_value)
    }

    /// Polyak update of the critics' targets, and of the actor's if the actor moved.
    pub fn update_targets(&mut self, actor_moved: bool) {
        let tau = self.cfg.tau;
        if actor_moved {
            self.actor_target = soft_update(self.actor_target.clone(), &self.actor, tau);
        }
        self.critics_target = soft_update(self.critics_target.clone(), &self.critics, tau);
    }

    /// One TD3 update: critics every call; actor (unless `train_actor` is false: critic
    /// warm-up) and targets every `policy_delay` calls.
    pub fn update(&mut self, b: &Batch, lambda_bc: Option<f64>, train_actor: bool) -> UpdateStats {
        let y = self.td_target(b);
        let critic_loss = self.critic_step(b, y, self.cfg.lr_critic);
        self.updates += 1;
        let mut st = UpdateStats {
            critic_loss,
            actor_q: f64::NAN,
            actor_bc: f64::NAN,
        };
        if self.updates.is_multiple_of(self.cfg.policy_delay) {
            if train_actor {
                let (q, bc) = self.actor_step(b, lambda_bc);
                st.actor_q = q;
                st.actor_bc = bc;
            }
            self.update_targets(train_actor);
        }
        st
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::{device, train_device};
    use crate::nets::param_values;
    use crate::replay::{Replay, Transition};

    /// A one-step bandit: reward −(a − a*(s))², a*(s) = 0.5·s₀ (episodes end after one step).
    /// TD3's actor must find a*.
    fn bandit_replay(n: usize) -> Replay {
        let mut g = SplitMix64::new(5);
        let mut r = Replay::new(n);
        for _ in 0..n {
            let x = g.range(-1.0, 1.0) as f32;
            let a = g.range(-1.0, 1.0) as f32;
            let s = [x, 0.5, 0.75, 0.0];
            r.push(&Transition {
                s,
                a,
                r: -(a - 0.5 * x).powi(2),
                s2: s,
                done: true,
                label: f32::NAN,
                label_w: 0.0,
            });
        }
        r
    }

    fn actor_error(actor: &Actor) -> f64 {
        let d = device();
        let a = deep_copy(actor, &d);
        let xs: Vec<f32> = (0..21).map(|i| -1.0 + 0.1 * i as f32).collect();
        let flat: Vec<f32> = xs.iter().flat_map(|x| [*x, 0.5, 0.75, 0.0]).collect();
        let y: Vec<f32> = a
            .forward(tensor2(flat, xs.len(), N_IN, &d))
            .into_data()
            .try_into_vec()
            .unwrap();
        xs.iter()
            .zip(&y)
            .map(|(x, y)| f64::from((y - 0.5 * x).abs()))
            .fold(0.0, f64::max)
    }

    #[test]
    fn td3_solves_a_bandit() {
        let (td, d) = (train_device(), device());
        let replay = bandit_replay(4096);
        let mut agent = Td3::new(
            Td3Config {
                lr_actor: 1e-3,
                lr_critic: 1e-3,
                ..Td3Config::default()
            },
            Actor::new(42, &td),
            42,
            &td,
            &d,
        );
        let before = actor_error(&agent.actor);
        let mut rng = SplitMix64::new(1);
        let mut last = UpdateStats::default();
        for _ in 0..1500 {
            let b = replay.sample(128, &mut rng);
            last = agent.update(&b, None, true);
        }
        let after = actor_error(&agent.actor);
        assert!(
            after < 0.1 && after < before / 3.0,
            "max |π − a*| {before} -> {after}, {last:?}"
        );
        assert!(last.critic_loss < 1e-2, "{last:?}");
    }

    #[test]
    fn warm_up_keeps_the_actor_and_targets_follow_slowly() {
        let (td, d) = (train_device(), device());
        let replay = bandit_replay(512);
        let mut agent = Td3::new(Td3Config::default(), Actor::new(42, &td), 42, &td, &d);
        let a0 = param_values(&agent.actor);
        let ct0 = param_values(&agent.critics_target);
        let mut rng = SplitMix64::new(1);
        for _ in 0..10 {
            let b = replay.sample(64, &mut rng);
            agent.update(&b, Some(1.0), false);
        }
        assert!(
            param_values(&agent.actor) == a0,
            "actor moved during critic warm-up"
        );
        assert!(
            param_values(&agent.actor_target) == a0,
            "actor target moved"
        );
        let ct = param_values(&agent.critics_target);
        assert!(ct != ct0, "targets must follow the critics");
        // ... but only by a τ-sized step: still far closer to their start than the critics are.
        let c = param_values(&agent.critics);
        let dist = |a: &[Vec<f32>], b: &[Vec<f32>]| -> f64 {
            a.iter()
                .flatten()
                .zip(b.iter().flatten())
                .map(|(x, y)| f64::from(x - y).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        assert!(dist(&ct, &ct0) < 0.1 * dist(&c, &ct0));
    }

    #[test]
    fn bc_term_pulls_towards_labels() {
        let (td, d) = (train_device(), device());
        let mut replay = Replay::new(256);
        let mut g = SplitMix64::new(9);
        for _ in 0..256 {
            let x = g.range(-1.0, 1.0) as f32;
            let s = [x, 0.5, 0.75, 0.0];
            replay.push(&Transition {
                s,
                a: g.range(-1.0, 1.0) as f32,
                r: -1.0,
                s2: s,
                done: true,
                label: 0.5 * x,
                label_w: 1.0,
            });
        }
        // Every action earns −1 and ends the episode, so Q is flat: only the BC term can move
        // the actor to a*.
        let mut agent = Td3::new(
            Td3Config {
                lr_actor: 1e-3,
                ..Td3Config::default()
            },
            Actor::new(42, &td),
            42,
            &td,
            &d,
        );
        let before = actor_error(&agent.actor);
        let mut rng = SplitMix64::new(1);
        for _ in 0..800 {
            let b = replay.sample(128, &mut rng);
            agent.update(&b, Some(10.0), true);
        }
        let after = actor_error(&agent.actor);
        assert!(after < 0.1 && after < before / 3.0, "{before} -> {after}");
    }
}
