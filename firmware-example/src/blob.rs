//! The weights blob (chosen and checked by build.rs), embedded with `include_bytes!` (4-byte
//! aligned), validated once at boot.
//! The f32 weights are used in place from flash ([`controller::weights::view`], no 18 KB RAM
//! copy); the integer actor is quantised from them into static RAM.

use controller::weights::{view, WeightsError};
use controller::{ActorView, Network, Normalisation, QuantActor, QuantError, N_H1, N_H2, N_IN};
use core::fmt;
use core::sync::atomic::{AtomicBool, Ordering};

/// Forces 4-byte alignment of the embedded bytes so the f32 parameters can be borrowed in place.
#[repr(C, align(4))]
struct Aligned<B: ?Sized>(B);

static ALIGNED: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/policy.bin")));

/// The policy blob built into this firmware: the shipped policy (build.rs `POLICY_METHOD`) of the limiter file's
/// vehicle and pack (`HESS_POLICY_BLOB` selects another; build.rs checks it).
pub static BLOB: &[u8] = &ALIGNED.0;

static mut QUANT: QuantActor = QuantActor::ZERO;
static TAKEN: AtomicBool = AtomicBool::new(false);

/// Why the embedded policy could not be loaded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoadError {
    /// [`load`] was called twice (the static integer actor is handed out once).
    AlreadyLoaded,
    Weights(WeightsError),
    Quant(QuantError),
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::AlreadyLoaded => f.write_str("the embedded policy was already loaded"),
            Self::Weights(e) => write!(f, "embedded weights blob: {e}"),
            Self::Quant(e) => write!(f, "embedded weights blob: {e}"),
        }
    }
}

impl core::error::Error for LoadError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::AlreadyLoaded => None,
            Self::Weights(e) => Some(e),
            Self::Quant(e) => Some(e),
        }
    }
}

/// The loaded policy: f32 weights in flash, integer actor in RAM.
#[derive(Clone, Copy)]
pub struct Loaded {
    pub norm: Normalisation,
    pub action_scale_w: f32,
    pub net: ActorView<'static>,
    pub quant: &'static QuantActor,
}

impl Loaded {
    /// The f32 network (weights in flash).
    pub fn f32(&self) -> Network<'static> {
        Network::F32(self.net)
    }

    /// The integer network (quantised actor in RAM).
    pub fn int(&self) -> Network<'static> {
        Network::Int(self.quant)
    }
}

/// Validate [`BLOB`] (length, CRC, version, shapes, finite values), borrow its f32 weights and
/// quantise them into the static integer actor.
pub fn load() -> Result<Loaded, LoadError> {
    if TAKEN.swap(true, Ordering::AcqRel) {
        return Err(LoadError::AlreadyLoaded);
    }
    let (header, _provenance, net) = view::<N_IN, N_H1, N_H2>(BLOB).map_err(LoadError::Weights)?;
    // SAFETY: the swap above makes this the only place that ever takes this reference.
    let quant = unsafe { &mut *core::ptr::addr_of_mut!(QUANT) };
    quant.quantise_from_view(&net).map_err(LoadError::Quant)?;
    Ok(Loaded {
        norm: header.norm,
        action_scale_w: header.action_scale_w,
        net,
        quant,
    })
}
