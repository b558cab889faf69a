//! Instruction-set dispatch of the HESS DP's kernels: run-time detection, the `target_feature`
//! wrappers of each hot method, and the law × ISA dispatch macro. Every variant does the same
//! operations in the same order (see [`super::super::kernel`]), so all give the same bits.

use super::prices::{PriceTables, StepPrice};
use super::{HessProblem, HessStep};
use serde::Serialize;

/// Instruction set of the fast kernel, detected at run time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Isa {
    Avx512,
    Avx2,
    Portable,
}

impl Isa {
    /// The kernel to use on the running CPU: AVX2 where available (on the development machine,
    /// a Xeon with AVX-512, the AVX2 build of the kernel measured faster than the AVX-512 one,
    /// see `benches/dp.rs`), else portable. `HESS_DP_ISA=avx512|avx2|portable` chooses, capped at
    /// what the CPU supports.
    pub fn detect() -> Isa {
        let want = std::env::var("HESS_DP_ISA").unwrap_or_default();
        let best = Self::detect_unrestricted();
        match (want.as_str(), best) {
            ("avx512", b) => b,
            ("portable", _) => Isa::Portable,
            (_, Isa::Avx512) => Isa::Avx2,
            (_, b) => b,
        }
    }

    /// The best instruction set the CPU supports.
    pub fn detect_unrestricted() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx512f")
                && is_x86_feature_detected!("avx512dq")
                && is_x86_feature_detected!("avx512vl")
                && is_x86_feature_detected!("avx2")
                && is_x86_feature_detected!("fma")
            {
                return Isa::Avx512;
            }
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                return Isa::Avx2;
            }
        }
        Isa::Portable
    }

    /// `self`, capped at what the CPU supports (so never unsafe to run).
    pub(super) fn capped(self) -> Isa {
        let rank = |i: Isa| match i {
            Isa::Portable => 0,
            Isa::Avx2 => 1,
            Isa::Avx512 => 2,
        };
        let best = Isa::detect_unrestricted();
        if rank(self) <= rank(best) {
            self
        } else {
            best
        }
    }
}

/// The AVX-512 and AVX2 builds of a node-search method (`target_feature` wrappers that
/// [`law_isa_call!`] selects among).
macro_rules! isa_wrappers {
    ($avx512:ident, $avx2:ident, $method:ident, ($($arg:ident: $ty:ty),*) -> $ret:ty) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
        pub(super) unsafe fn $avx512<const EXACT: bool>(p: &HessProblem, $($arg: $ty),*) -> $ret {
            p.$method::<EXACT>($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        pub(super) unsafe fn $avx2<const EXACT: bool>(p: &HessProblem, $($arg: $ty),*) -> $ret {
            p.$method::<EXACT>($($arg),*)
        }
    };
}

isa_wrappers!(node_best_avx512, node_best_avx2, node_best, (s: &HessStep, i: usize) -> (f64, u32));
isa_wrappers!(nodes_best_avx512, nodes_best_avx2, nodes_best, (s: &HessStep, out: &mut [(f64, u32)]) -> ());

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn best_at_state_avx2<const EXACT: bool>(
    p: &HessProblem,
    s: &HessStep,
    x: f64,
    hint: u32,
) -> (f64, u32) {
    p.best_at_state::<EXACT>(s, x, hint)
}

/// The AVX2 build of [`HessProblem::bounds_row`] (the per-step setup is compiled for the
/// selected ISA too, not as baseline SSE2 code).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn bounds_row_avx2(
    p: &HessProblem,
    k: usize,
    lj: &mut [f64],
    ln0: &mut [f64],
    ln1: &mut [f64],
    lbj: &mut [f64],
) -> f64 {
    p.bounds_row(k, lj, ln0, ln1, lbj)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn new_step_price_avx2(p: &HessProblem, lj: &[f64], v: &[f64]) -> StepPrice {
    p.new_step_price(lj, v)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn price_tables_avx2(p: &HessProblem, sp: &StepPrice, v: &[f64]) -> PriceTables {
    p.price_tables(sp, v)
}

/// Calls a kernel monomorphised for the step's current law (`EXACT`) and compiled for the
/// problem's instruction set: `$avx512` / `$avx2` are the `target_feature` wrappers, `$portable`
/// the method itself.
macro_rules! law_isa_call {
    ($p:expr, $exact:expr, $avx512:ident, $avx2:ident, $portable:ident, ($($arg:expr),*)) => {
        match $p.isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: Isa::detect() returned Avx512 only after checking these features.
            Isa::Avx512 => unsafe {
                if $exact {
                    $avx512::<true>($p, $($arg),*)
                } else {
                    $avx512::<false>($p, $($arg),*)
                }
            },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: Isa::detect() returned Avx2 only after checking the feature.
            Isa::Avx2 => unsafe {
                if $exact {
                    $avx2::<true>($p, $($arg),*)
                } else {
                    $avx2::<false>($p, $($arg),*)
                }
            },
            _ => {
                if $exact {
                    $p.$portable::<true>($($arg),*)
                } else {
                    $p.$portable::<false>($($arg),*)
                }
            }
        }
    };
}
pub(super) use law_isa_call;
