//! The networks: the paper's 4-64-64-1 actor (tanh hidden layers, tanh output; the command is
//! rating · output, exactly the controller's [`controller::Mlp`]) and TD3's twin critics
//! ((state ⊕ action/rating) → 256 → 256 → 1, ReLU, the standard TD3 critic). Initial weights come
//! from the trainer's own SplitMix64 ([`crate::rng`]), PyTorch's `Linear` default
//! U(−1/√fan_in, 1/√fan_in), so the same seed gives the same networks on every machine and
//! backend. Also: a real deep copy (new parameter ids, copied data) for target networks, and the
//! soft target update θ' ← τ·θ + (1 − τ)·θ'.

use crate::rng::SplitMix64;
use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::nn::Linear;
use burn::tensor::activation::{relu, sigmoid};
use burn::tensor::{Device, Tensor, TensorData};
use controller::{N_H1, N_H2, N_IN};

/// Default width of the critics' hidden layers (standard TD3).
pub const CRITIC_HIDDEN: usize = 256;

/// DRL-BC's critic width. The critics there only refine an actor that BC already put near the
/// DP, and 64 units did that as well as 256 (SUV CLTC-P, the one scenario where the TD3 phase
/// produced the shipped actor: 0.222 % against 0.242 % above the DP, both successful) at a
/// fifth of the cost per update (`cargo bench -p trainer --bench train`), which is what
/// brings a DRL-BC run under the 10-minute goal.
pub const DRL_BC_CRITIC_HIDDEN: usize = 64;

/// A `Linear` layer `d_in → d_out` with weights and bias drawn from U(−1/√d_in, 1/√d_in).
fn linear(rng: &mut SplitMix64, d_in: usize, d_out: usize, device: &Device) -> Linear {
    let a = 1.0 / (d_in as f64).sqrt();
    let w: Vec<f32> = (0..d_in * d_out).map(|_| rng.range(-a, a) as f32).collect();
    let b: Vec<f32> = (0..d_out).map(|_| rng.range(-a, a) as f32).collect();
    Linear {
        // burn's Linear computes y = x·W + b with W of shape [d_in, d_out].
        weight: Param::from_data(TensorData::new(w, [d_in, d_out]), device),
        bias: Some(Param::from_data(TensorData::new(b, [d_out]), device)),
    }
}

/// The actor: s → tanh(…) ∈ [−1, 1] (unit command; the controller scales it by the rating).
#[derive(Module, Debug)]
pub struct Actor {
    pub l1: Linear,
    pub l2: Linear,
    pub l3: Linear,
}

impl Actor {
    /// Deterministic initialisation from `seed`.
    pub fn new(seed: u64, device: &Device) -> Self {
        let mut rng = SplitMix64::stream(seed, "actor-init");
        Self {
            l1: linear(&mut rng, N_IN, N_H1, device),
            l2: linear(&mut rng, N_H1, N_H2, device),
            l3: linear(&mut rng, N_H2, 1, device),
        }
    }

    /// Unit command for a batch of states `[n, 4]` → `[n, 1]`.
    pub fn forward(&self, s: Tensor<2>) -> Tensor<2> {
        let h = tanh(self.l1.forward(s));
        let h = tanh(self.l2.forward(h));
        tanh(self.l3.forward(h))
    }
}

/// tanh(x) as 2·σ(2x) − 1. The backends evaluate `tanh` element by element through the C
/// library's `tanhf` (an `expm1f` inside), which a profile of a BC run found taking ~70 % of
/// the whole run; `σ` goes through the much cheaper `expf`. Same function (the difference is
/// rounding, ≤ 1e-7 absolute), same gradient (autodiff's σ' = σ(1 − σ)).
pub fn tanh<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    sigmoid(x.mul_scalar(2.0)).mul_scalar(2.0).sub_scalar(1.0)
}

/// One critic: (s, a/rating) → Q.
#[derive(Module, Debug)]
pub struct Critic {
    pub l1: Linear,
    pub l2: Linear,
    pub l3: Linear,
}

impl Critic {
    fn new(rng: &mut SplitMix64, hidden: usize, device: &Device) -> Self {
        Self {
            l1: linear(rng, N_IN + 1, hidden, device),
            l2: linear(rng, hidden, hidden, device),
            l3: linear(rng, hidden, 1, device),
        }
    }

    /// Q for `x = [s, a]` of shape `[n, 5]` → `[n, 1]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let h = relu(self.l1.forward(x));
        let h = relu(self.l2.forward(h));
        self.l3.forward(h)
    }
}

/// TD3's twin critics in one module (so one optimizer serves both).
#[derive(Module, Debug)]
pub struct Critics {
    pub q1: Critic,
    pub q2: Critic,
}

impl Critics {
    /// Deterministic initialisation from `seed`, hidden layers `hidden` wide.
    pub fn new(seed: u64, hidden: usize, device: &Device) -> Self {
        let mut rng = SplitMix64::stream(seed, "critics-init");
        Self {
            q1: Critic::new(&mut rng, hidden, device),
            q2: Critic::new(&mut rng, hidden, device),
        }
    }

    /// Both critics on states `[n, 4]` and unit actions `[n, 1]`.
    pub fn forward(&self, s: Tensor<2>, a: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let x = Tensor::cat(vec![s, a], 1);
        (self.q1.forward(x.clone()), self.q2.forward(x))
    }

    /// Q₁ only (the actor's objective).
    pub fn q1(&self, s: Tensor<2>, a: Tensor<2>) -> Tensor<2> {
        self.q1.forward(Tensor::cat(vec![s, a], 1))
    }
}

/// Replaces every float parameter by a copy of its data on `device` under a new parameter id.
struct DeepCopy<'d> {
    device: &'d Device,
}

impl ModuleMapper for DeepCopy<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        Param::from_data(param.val().into_data(), self.device)
    }
}

/// A fully independent copy of `m` on `device` (new parameter ids, copied data): what a target
/// network must be (`valid()` would share parameter ids with the online network).
pub fn deep_copy<M: Module>(m: &M, device: &Device) -> M {
    m.clone().map(&mut DeepCopy { device })
}

/// Collects the parameters of a module, flattened and without autodiff, in visiting order.
#[derive(Default)]
struct Flatten {
    params: Vec<Tensor<1>>,
}

impl ModuleVisitor for Flatten {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val().without_autodiff();
        let n = t.shape().num_elements();
        self.params.push(t.reshape([n]));
    }
}

/// θ' ← τ·θ + (1 − τ)·θ' parameter by parameter (same visiting order, same shapes).
struct SoftUpdate {
    online: std::vec::IntoIter<Tensor<1>>,
    tau: f64,
}

impl ModuleMapper for SoftUpdate {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let Some(src) = self.online.next() else {
            return param;
        };
        let tau = self.tau;
        param.map(|t| {
            let dims = t.dims();
            let src = src.to_device(&t.device()).reshape(dims);
            t.mul_scalar(1.0 - tau).add(src.mul_scalar(tau))
        })
    }
}

/// Soft target update: `target ← τ·online + (1 − τ)·target` (TD3's Polyak averaging). The
/// target keeps its own parameter ids and device.
pub fn soft_update<M: Module>(target: M, online: &M, tau: f64) -> M {
    let mut f = Flatten::default();
    online.visit(&mut f);
    target.map(&mut SoftUpdate {
        online: f.params.into_iter(),
        tau,
    })
}

/// Every float parameter of `m`, flattened in visiting order (for tests and export).
pub fn param_values<M: Module>(m: &M) -> Vec<Vec<f32>> {
    let mut f = Flatten::default();
    m.visit(&mut f);
    f.params
        .into_iter()
        .map(|t| t.into_data().try_into_vec::<f32>().unwrap_or_default())
        .collect()
}

/// `[n, d]` tensor from row-major `data` on `device`.
pub fn tensor2(data: Vec<f32>, n: usize, d: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data, [n, d]), device)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::{device, train_device};

    #[test]
    fn same_seed_same_weights_other_seed_other_weights() {
        let d = device();
        let a = param_values(&Actor::new(42, &d));
        assert!(
            a == param_values(&Actor::new(42, &d)),
            "same seed, other weights"
        );
        assert!(
            a != param_values(&Actor::new(43, &d)),
            "other seed, same weights"
        );
        assert_eq!(a.len(), 6);
        assert_eq!(a[0].len(), N_IN * N_H1);
        let c = param_values(&Critics::new(42, CRITIC_HIDDEN, &d));
        assert_eq!(c.len(), 12);
        assert_eq!(c[2].len(), CRITIC_HIDDEN * CRITIC_HIDDEN);
    }

    #[test]
    fn deep_copy_is_independent_of_the_original() {
        let td = train_device();
        let online = Critics::new(42, CRITIC_HIDDEN, &td);
        let target = deep_copy(&online, &device());
        let before = param_values(&target);
        assert_eq!(before, param_values(&online));
        // One optimizer step on the online critics must leave the target untouched.
        use burn::optim::{AdamConfig, GradientsParams};
        let mut opt = AdamConfig::new().init();
        let s = tensor2(vec![0.3; 8 * 4], 8, 4, &td);
        let a = tensor2(vec![0.1; 8], 8, 1, &td);
        let (q1, q2) = online.forward(s, a);
        let loss = (q1 - 1.0).powi_scalar(2).mean() + (q2 + 1.0).powi_scalar(2).mean();
        let grads = GradientsParams::from_grads(loss.backward(), &online);
        let online = opt.step(1e-2, online, grads);
        assert!(
            param_values(&online) != before,
            "online critics did not move"
        );
        assert!(
            param_values(&target) == before,
            "target moved with the online critics"
        );
        // And the ids differ, so no optimizer could update both.
        let ids = |m: &Critics| burn::module::list_param_ids(m);
        assert!(ids(&online).iter().all(|i| !ids(&target).contains(i)));
    }

    #[test]
    fn soft_update_is_polyak_averaging() {
        let d = device();
        let online = Actor::new(1, &d);
        let target = Actor::new(2, &d);
        let (o, t0) = (param_values(&online), param_values(&target));
        let tau = 0.005;
        let target = soft_update(target, &online, tau);
        let t1 = param_values(&target);
        for ((o, a), b) in o.iter().zip(&t0).zip(&t1) {
            for ((o, a), b) in o.iter().zip(a).zip(b) {
                let want = tau as f32 * o + (1.0 - tau as f32) * a;
                assert!(
                    (b - want).abs() <= 1e-6 * (1.0 + want.abs()),
                    "{b} vs {want}"
                );
            }
        }
        // τ = 1 copies.
        let target = soft_update(target, &online, 1.0);
        assert!(param_values(&target) == o, "tau = 1 must copy");
    }

    #[test]
    fn actor_output_is_bounded() {
        let d = device();
        let a = Actor::new(42, &d);
        let s = tensor2(vec![100.0, -3.0, 0.7, 0.5, -100.0, 1.0, 0.5, 1.0], 2, 4, &d);
        let y: Vec<f32> = a.forward(s).into_data().try_into_vec().unwrap();
        assert!(y.iter().all(|v| v.abs() <= 1.0));
    }

    #[test]
    fn tanh_via_sigmoid_is_tanh_and_saturates() {
        let d = device();
        let xs: Vec<f32> = (-400..=400)
            .map(|i| i as f32 * 0.025)
            .chain([-1e30, -88.0, 88.0, 1e30])
            .collect();
        let n = xs.len();
        let y: Vec<f32> = tanh(tensor2(xs.clone(), 1, n, &d))
            .into_data()
            .try_into_vec()
            .unwrap();
        for (x, y) in xs.iter().zip(&y) {
            assert!(
                (y - x.tanh()).abs() <= 5e-7,
                "tanh({x}) = {y}, expected {}",
                x.tanh()
            );
        }
    }
}
