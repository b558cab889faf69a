//! The weights blob, embedded with `include_bytes!`, decoded once into static storage.

use controller::policy::QuantError;
use controller::weights::{decode_into, WeightsError};
use controller::{Policy, QuantActor};
use core::sync::atomic::{AtomicBool, Ordering};

/// The policy blob built into this firmware (the placeholder fit until the trainer lands).
pub static BLOB: &[u8] = include_bytes!("../weights/placeholder.bin");

static mut POLICY: Policy = Policy::ZERO;
static mut QUANT: QuantActor = QuantActor::ZERO;
static TAKEN: AtomicBool = AtomicBool::new(false);

/// Why the embedded policy could not be loaded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadError {
    /// [`load`] was called twice (the statics are handed out once).
    AlreadyLoaded,
    Weights(WeightsError),
    Quant(QuantError),
}

/// Decode [`BLOB`] into the static f32 policy and quantise it into the static integer actor.
pub fn load() -> Result<(&'static Policy, &'static QuantActor), LoadError> {
    if TAKEN.swap(true, Ordering::AcqRel) {
        return Err(LoadError::AlreadyLoaded);
    }
    // SAFETY: the swap above makes this the only place that ever takes these references.
    let (policy, quant) = unsafe {
        (
            &mut *core::ptr::addr_of_mut!(POLICY),
            &mut *core::ptr::addr_of_mut!(QUANT),
        )
    };
    decode_into(BLOB, policy).map_err(LoadError::Weights)?;
    quant.quantise_from(&policy.net).map_err(LoadError::Quant)?;
    Ok((policy, quant))
}
