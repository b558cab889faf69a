//! The on-board HESS controller, shared by SIL (host-sim), the host weight tools and the firmware
//! (and meant for the trainer, which is not written yet):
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

pub use limiter::{ActiveLimits, Fault, Field, LimitedCommand, Limiter, LimiterConfig};
pub use observation::{Measurement, Normalisation};
pub use policy::{Actor, ActorView, Mlp, MlpView, QuantActor, QuantMlp, N_H1, N_H2, N_IN};
pub use weights::{Meta, Policy, PolicyBlob, WeightsError};

/// Which arithmetic evaluates the actor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Path {
    /// f32 weights, fast tanh.
    F32,
    /// int16 weights, Q12 activations.
    Int,
}

/// One control step: fault check, observation → state, actor, limiter.
///
/// `quant` is required for [`Path::Int`]; when it is missing the step faults safely.
pub fn step(
    policy: &Policy,
    quant: Option<&QuantActor>,
    limiter: &mut Limiter,
    m: &Measurement,
    path: Path,
) -> LimitedCommand {
    step_view(
        &policy.meta.norm,
        policy.meta.action_scale_w,
        &policy.net.as_view(),
        quant,
        limiter,
        m,
        path,
    )
}

/// [`step`] on borrowed f32 weights (e.g. used in place from a blob in flash, see
/// [`weights::view`]); the one implementation of a control step.
pub fn step_view(
    norm: &Normalisation,
    action_scale_w: f32,
    net: &ActorView<'_>,
    quant: Option<&QuantActor>,
    limiter: &mut Limiter,
    m: &Measurement,
    path: Path,
) -> LimitedCommand {
    if limiter.validate(m).is_err() {
        // `limit` repeats the check and returns the safe command with the fault flag.
        return limiter.limit(0.0, m);
    }
    let s = observation::state(m, norm, limiter.config().v_sc_max_v);
    let u = match (path, quant) {
        (Path::F32, _) => net.forward(&s, action_scale_w),
        (Path::Int, Some(q)) => q.forward(&s, action_scale_w),
        (Path::Int, None) => f32::NAN,
    };
    limiter.limit(u, m)
}
