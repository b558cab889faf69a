//! The on-board HESS controller, shared by SIL (host-sim), the host weight tools, the trainer's
//! placeholder fit and the firmware:
//! observation → state (MODEL.md §11), actor inference (f32 and integer paths), the DC/DC command
//! limiter (MODEL.md §5) and the weights blob format. `no_std`, no allocation, no panics.
//!
//! The model is documented in `docs/MODEL.md` of the repository (§11 covers this crate: the state
//! mapping, the actor paths, the limiter and the weights format); `docs/ARCHITECTURE.md` shows
//! where the crate sits.
#![no_std]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]

#[cfg(all(feature = "arm-dsp", not(target_arch = "arm")))]
compile_error!("feature `arm-dsp` needs an Arm target with the DSP extension (e.g. thumbv7em)");

pub mod activation;
pub mod limiter;
pub mod observation;
pub mod policy;
mod tanh_table;
pub mod weights;

pub use limiter::{
    ActiveLimits, ConfigError, Fault, Field, LimitedCommand, Limiter, LimiterConfig,
};
pub use observation::{Measurement, Normalisation};
pub use policy::{
    Actor, ActorView, Mlp, MlpView, QuantActor, QuantError, QuantMlp, N_H1, N_H2, N_IN,
};
pub use weights::{Meta, Policy, PolicyBlob, WeightsError};

/// Which arithmetic evaluates the actor (a selector, e.g. for a command-line flag; a control
/// step takes a [`Network`], which holds the weights of its path).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Path {
    /// f32 weights, fast tanh.
    F32,
    /// int16 weights, Q12 activations.
    Int,
}

/// The actor network a control step evaluates, with the weights its arithmetic needs: the f32
/// weights (owned by a [`Policy`] or borrowed in place from a blob, [`weights::view`]) or the
/// quantised integer actor. An integer step without an integer actor cannot be written.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Network<'a> {
    /// f32 path.
    F32(ActorView<'a>),
    /// Integer path.
    Int(&'a QuantActor),
}

impl<'a> Network<'a> {
    /// The f32 path of a decoded policy.
    pub fn f32(policy: &'a Policy) -> Self {
        Self::F32(policy.net.as_view())
    }

    /// The f32 network, or the integer one, of a policy and its quantised actor.
    pub fn select(path: Path, f32_net: ActorView<'a>, int_net: &'a QuantActor) -> Self {
        match path {
            Path::F32 => Self::F32(f32_net),
            Path::Int => Self::Int(int_net),
        }
    }

    /// Which arithmetic this network uses.
    pub fn path(&self) -> Path {
        match self {
            Self::F32(_) => Path::F32,
            Self::Int(_) => Path::Int,
        }
    }

    /// Command in W for state `s`: `action_scale_w · tanh(…)`.
    #[inline]
    pub fn forward(&self, s: &[f32; N_IN], action_scale_w: f32) -> f32 {
        match self {
            Self::F32(net) => net.forward(s, action_scale_w),
            Self::Int(q) => q.forward(s, action_scale_w),
        }
    }
}

/// One control step: fault check, observation → state (MODEL.md §11), actor, limiter (MODEL.md §5).
/// `norm` and `action_scale_w` come from the weights blob ([`Meta`], or [`weights::Header`]).
pub fn step(
    norm: &Normalisation,
    action_scale_w: f32,
    net: Network<'_>,
    limiter: &mut Limiter,
    m: &Measurement,
) -> LimitedCommand {
    if let Err(f) = limiter.validate(m) {
        return limiter.safe(f);
    }
    let s = observation::state(m, norm, limiter.config().v_sc_max_v);
    let u = net.forward(&s, action_scale_w);
    limiter.limit_validated(u, m)
}
