//! The actor network: a const-generic MLP `I → H1 → H2 → 1` with tanh hidden layers and a tanh
//! output scaled to ±action scale (the DC/DC rating). Two evaluation paths share one set of weights:
//!
//! - [`Mlp::forward`]: f32 with [`tanh_fast`]; additions in a fixed left-to-right order and no
//!   `mul_add`, so Rust/LLVM emit separate multiply and add (LLVM never contracts `a*b + c` into an
//!   FMA unless asked) and the host and the Cortex-M4F give the same bits.
//! - [`QuantMlp::forward`]: int16 weights with one scale per neuron in the first layer and one per
//!   layer after it, the normalised demand in Q11 and the unit-range inputs (SoC_bat, SoC_sc, τ̂)
//!   in Q14, Q12 activations, i32 accumulators (overflow excluded by construction, see
//!   [`QuantMlp::quantise_from`]) and the table tanh [`tanh_q12`]; bit-exact on every platform.

use crate::activation::{tanh_fast, tanh_q12, Q12_ONE};
use core::fmt;

/// Default layer sizes of the paper's actor (4-64-64-1).
pub const N_IN: usize = 4;
/// Width of the first hidden layer.
pub const N_H1: usize = 64;
/// Width of the second hidden layer.
pub const N_H2: usize = 64;

/// f32 actor weights; `w1[j][i]` is the weight from input `i` to neuron `j`.
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp<const I: usize, const H1: usize, const H2: usize> {
    pub w1: [[f32; I]; H1],
    pub b1: [f32; H1],
    pub w2: [[f32; H1]; H2],
    pub b2: [f32; H2],
    pub w3: [f32; H2],
    pub b3: f32,
}

/// The paper's actor.
pub type Actor = Mlp<N_IN, N_H1, N_H2>;
/// Borrowed weights of the paper's actor.
pub type ActorView<'a> = MlpView<'a, N_IN, N_H1, N_H2>;

/// Dot product accumulated left to right starting from `bias` (the order is part of the contract).
#[inline(always)]
fn dot_f32<const N: usize>(bias: f32, w: &[f32; N], x: &[f32; N]) -> f32 {
    let mut acc = bias;
    for (a, b) in w.iter().zip(x.iter()) {
        acc += a * b;
    }
    acc
}

impl<const I: usize, const H1: usize, const H2: usize> Mlp<I, H1, H2> {
    /// All weights zero (a policy that always commands 0); `const` so it can sit in `.bss`.
    pub const ZERO: Self = Self {
        w1: [[0.0; I]; H1],
        b1: [0.0; H1],
        w2: [[0.0; H1]; H2],
        b2: [0.0; H2],
        w3: [0.0; H2],
        b3: 0.0,
    };

    /// Number of scalar parameters (weights and biases).
    pub const PARAMS: usize = I * H1 + H1 + H1 * H2 + H2 + H2 + 1;

    /// Network output in [-1, 1] (before scaling by the action scale).
    pub fn forward_unit(&self, x: &[f32; I]) -> f32 {
        self.as_view().forward_unit(x)
    }

    /// Command in W: `action_scale_w · tanh(…)`, so |result| ≤ action_scale_w for finite input.
    pub fn forward(&self, x: &[f32; I], action_scale_w: f32) -> f32 {
        self.forward_unit(x) * action_scale_w
    }

    /// Borrow the weights as a view (the one implementation of inference works on views).
    pub fn as_view(&self) -> MlpView<'_, I, H1, H2> {
        MlpView {
            w1: &self.w1,
            b1: &self.b1,
            w2: &self.w2,
            b2: &self.b2,
            w3: &self.w3,
            b3: self.b3,
        }
    }

    /// Visit every parameter in the weights-format order (w1 row-major, b1, w2, b2, w3, b3).
    pub fn for_each_param(&self, mut f: impl FnMut(f32)) {
        self.w1.iter().flatten().for_each(|v| f(*v));
        self.b1.iter().for_each(|v| f(*v));
        self.w2.iter().flatten().for_each(|v| f(*v));
        self.b2.iter().for_each(|v| f(*v));
        self.w3.iter().for_each(|v| f(*v));
        f(self.b3);
    }

    /// Mutable visit in the same order as [`Self::for_each_param`]; stops at the first error.
    pub fn try_for_each_param_mut<E>(
        &mut self,
        mut f: impl FnMut(&mut f32) -> Result<(), E>,
    ) -> Result<(), E> {
        for v in self.w1.iter_mut().flatten() {
            f(v)?;
        }
        for v in self.b1.iter_mut() {
            f(v)?;
        }
        for v in self.w2.iter_mut().flatten() {
            f(v)?;
        }
        for v in self.b2.iter_mut() {
            f(v)?;
        }
        for v in self.w3.iter_mut() {
            f(v)?;
        }
        f(&mut self.b3)
    }
}

/// Borrowed f32 actor weights: from an owned [`Mlp`] ([`Mlp::as_view`]) or straight from a
/// validated blob in flash ([`crate::weights::view`]), which saves the 18 KB RAM copy on an MCU.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MlpView<'a, const I: usize, const H1: usize, const H2: usize> {
    pub w1: &'a [[f32; I]; H1],
    pub b1: &'a [f32; H1],
    pub w2: &'a [[f32; H1]; H2],
    pub b2: &'a [f32; H2],
    pub w3: &'a [f32; H2],
    pub b3: f32,
}

impl<const I: usize, const H1: usize, const H2: usize> MlpView<'_, I, H1, H2> {
    /// Network output in [-1, 1] (before scaling by the action scale).
    pub fn forward_unit(&self, x: &[f32; I]) -> f32 {
        let mut h1 = [0.0_f32; H1];
        for (h, (row, b)) in h1.iter_mut().zip(self.w1.iter().zip(self.b1.iter())) {
            *h = tanh_fast(dot_f32(*b, row, x));
        }
        let mut h2 = [0.0_f32; H2];
        for (h, (row, b)) in h2.iter_mut().zip(self.w2.iter().zip(self.b2.iter())) {
            *h = tanh_fast(dot_f32(*b, row, &h1));
        }
        tanh_fast(dot_f32(self.b3, self.w3, &h2))
    }

    /// Command in W: `action_scale_w · tanh(…)`.
    pub fn forward(&self, x: &[f32; I], action_scale_w: f32) -> f32 {
        self.forward_unit(x) * action_scale_w
    }
}

/// Integer-path format of input 0, the normalised demand P̃_d: Q11 (one LSB = 1/2048), so ±16
/// fits in i16.
pub const INPUT_Q_SHIFT: u32 = 11;
/// Largest |P̃_d| the integer path represents; the observation mapping clamps P̃_d to this.
pub const INPUT_ABS_MAX: f32 = 15.0;
/// Integer-path format of every other input (SoC_bat, SoC_sc, τ̂: each in [0, 1] for every
/// measurement the limiter accepts): Q14 (one LSB = 1/16384). Q11 there put the SoC_sc input's
/// rounding at ±2.4e-4, a quarter of the ±0.001 terminal band; Q14 takes it to ±3.1e-5.
pub const UNIT_INPUT_Q_SHIFT: u32 = 14;
/// Largest |input| the Q14 inputs represent, 32767/16384 ≈ 2 (twice the range they take).
pub const UNIT_INPUT_ABS_MAX: f32 = 32_767.0 / 16_384.0;

/// Fixed-point rescale from an accumulator to Q12: `factor = mult · 2^−(32 + post_shift)`,
/// applied as the high word of the 64-bit product (one `SMMUL`) and a rounding right shift.
/// (No saturation needed: |result| < 2^30, and [`tanh_q12`] saturates its input.)
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Requant {
    pub mult: i32,
    pub post_shift: u32,
}

impl Requant {
    /// All-zero rescale (maps everything to 0); zero so a `static` `QuantMlp::ZERO` sits in `.bss`.
    const ZERO: Self = Self {
        mult: 0,
        post_shift: 0,
    };

    /// Represent `factor` as `mult · 2^−(32 + post_shift)` with `mult` in [2^30, 2^31) and
    /// a total shift in 33..=62, i.e. factor in [2^−32, 0.125) ≈ [2.3e-10, 0.125) — far wider
    /// than any real network needs (factor = weight LSB · input LSB · 4096 ≈ 1e-5).
    fn from_factor(factor: f64) -> Option<Self> {
        if !(factor.is_finite() && factor > 0.0 && factor < 0.125) {
            return None;
        }
        let mut shift = 0_u32;
        let mut m = factor;
        while m < (1u64 << 30) as f64 {
            m *= 2.0;
            shift += 1;
        }
        let mut mult = libm::round(m) as i64;
        if mult >= 1 << 31 {
            mult >>= 1;
            shift -= 1;
        }
        if !(33..=62).contains(&shift) {
            return None;
        }
        Some(Self {
            mult: mult as i32,
            post_shift: shift - 32,
        })
    }

    #[inline(always)]
    fn apply(self, acc: i32) -> i32 {
        let hi = ((i64::from(acc) * i64::from(self.mult)) >> 32) as i32;
        // post_shift ≥ 1 by construction (`from_factor`); the mask only keeps the shift defined.
        ((hi >> (self.post_shift.wrapping_sub(1) & 31)) + 1) >> 1
    }
}

/// Why a float network could not be quantised; each variant names the field and the value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum QuantError {
    /// A weight or bias is NaN or infinite (`index` counts within the field, row-major).
    NonFinite {
        field: &'static str,
        index: usize,
        value: f32,
    },
    /// A layer's (or a first-layer neuron's) rescale factor (accumulator LSB × 4096) is outside
    /// what int16 weights and i32 accumulators carry, [2^−32, 0.125): its weights (largest |w|
    /// given) or biases are too large.
    ScaleOutOfRange {
        field: &'static str,
        max_abs_weight: f32,
        factor: f64,
    },
}

impl fmt::Display for QuantError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFinite {
                field,
                index,
                value,
            } => write!(
                f,
                "cannot quantise `{field}`[{index}] = {value}: not finite"
            ),
            Self::ScaleOutOfRange {
                field,
                max_abs_weight,
                factor,
            } => write!(
                f,
                "cannot quantise `{field}` (largest |weight| {max_abs_weight:e}): its rescale \
                 factor {factor:e} is outside [2^-32, 0.125) that int16 weights with i32 \
                 accumulators carry"
            ),
        }
    }
}

impl core::error::Error for QuantError {}

/// Integer actor: int16 weights, i32 biases in accumulator units. The first layer has one scale
/// (and rescale) per neuron, the two after it one per layer.
#[derive(Clone, Debug, PartialEq)]
pub struct QuantMlp<const I: usize, const H1: usize, const H2: usize> {
    pub w1: [Row<I>; H1],
    pub b1: [i32; H1],
    /// One rescale per first-layer neuron.
    pub r1: [Requant; H1],
    pub w2: [Row<H1>; H2],
    pub b2: [i32; H2],
    pub r2: Requant,
    pub w3: Row<H2>,
    pub b3: i32,
    pub r3: Requant,
    /// Real value of one weight LSB per layer, the coarsest of the layer (the first layer's LSB
    /// differs by neuron and by input format); for inspection and error analysis.
    pub weight_scale: [f32; 3],
}

/// The paper's actor, integer path.
pub type QuantActor = QuantMlp<N_IN, N_H1, N_H2>;

/// A row of int16 weights (or activations), 4-byte aligned so pairs load as one 32-bit word and
/// the DSP build can use `SMLAD` (two 16×16 multiply-accumulates per instruction).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(C, align(4))]
pub struct Row<const N: usize>(pub [i16; N]);

impl<const N: usize> Row<N> {
    /// All zero.
    pub const ZERO: Self = Self([0; N]);
}

#[inline(always)]
fn pack(lo: i16, hi: i16) -> u32 {
    u32::from(lo as u16) | (u32::from(hi as u16) << 16)
}

/// `acc + lo(a)·lo(b) + hi(a)·hi(b)` on signed 16-bit halves, wrapping like the Arm `SMLAD`
/// instruction (which the `arm-dsp` feature uses; the portable version is bit-identical).
#[inline(always)]
fn mac2(acc: i32, a: u32, b: u32) -> i32 {
    #[cfg(feature = "arm-dsp")]
    {
        let r: i32;
        // SAFETY: SMLAD only reads and writes the named registers (ARMv7E-M DSP extension).
        unsafe {
            core::arch::asm!(
                "smlad {r}, {a}, {b}, {acc}",
                r = lateout(reg) r,
                a = in(reg) a,
                b = in(reg) b,
                acc = in(reg) acc,
                options(pure, nomem, nostack, preserves_flags)
            );
        }
        r
    }
    #[cfg(not(feature = "arm-dsp"))]
    {
        let p_lo = i32::from(a as u16 as i16) * i32::from(b as u16 as i16);
        let p_hi = i32::from((a >> 16) as u16 as i16) * i32::from((b >> 16) as u16 as i16);
        acc.wrapping_add(p_lo).wrapping_add(p_hi)
    }
}

/// i16 × i16 dot product in i32 from `bias`, two products at a time (exact: no overflow by
/// construction, see [`QuantMlp::quantise_from`], so the summation order does not matter).
/// `skip` leading elements were already accumulated (by the DSP kernel) and are left out.
#[inline(always)]
fn dot_i16_portable<const N: usize>(bias: i32, w: &Row<N>, x: &Row<N>, skip: usize) -> i32 {
    let mut acc = bias;
    let (w, x) = match (w.0.get(skip..), x.0.get(skip..)) {
        (Some(w), Some(x)) => (w, x),
        _ => return acc,
    };
    let wc = w.chunks_exact(2);
    let xc = x.chunks_exact(2);
    let tail = wc.remainder().iter().zip(xc.remainder().iter());
    for (wp, xp) in wc.zip(xc) {
        if let ([w0, w1], [x0, x1]) = (wp, xp) {
            acc = mac2(acc, pack(*w0, *w1), pack(*x0, *x1));
        }
    }
    for (a, b) in tail {
        acc = acc.wrapping_add(i32::from(*a) * i32::from(*b));
    }
    acc
}

/// Dot product: the DSP build streams 8 elements per block with `LDRD` (post-increment) and
/// `SMLAD` — 8 instructions per 8 multiply-accumulates; the rest (and every other build) takes
/// the portable path. Both give the same exact integer.
#[inline(always)]
fn dot_i16<const N: usize>(bias: i32, w: &Row<N>, x: &Row<N>) -> i32 {
    #[cfg(feature = "arm-dsp")]
    {
        let mut acc = bias;
        let mut wp = w.0.as_ptr();
        let mut xp = x.0.as_ptr();
        for _ in 0..N / 8 {
            // SAFETY: each block reads 16 bytes from `wp` and from `xp`, and there are N/8 blocks,
            // so every read lies inside the two `[i16; N]` arrays; `Row` is 4-byte aligned and
            // blocks start at multiples of 16 bytes, as LDRD requires. Only the named registers
            // and the two (incremented) pointers change.
            unsafe {
                core::arch::asm!(
                    "ldrd {a}, {b}, [{wp}], #8",
                    "ldrd {c}, {d}, [{xp}], #8",
                    "smlad {acc}, {a}, {c}, {acc}",
                    "smlad {acc}, {b}, {d}, {acc}",
                    "ldrd {a}, {b}, [{wp}], #8",
                    "ldrd {c}, {d}, [{xp}], #8",
                    "smlad {acc}, {a}, {c}, {acc}",
                    "smlad {acc}, {b}, {d}, {acc}",
                    wp = inout(reg) wp,
                    xp = inout(reg) xp,
                    acc = inout(reg) acc,
                    a = out(reg) _,
                    b = out(reg) _,
                    c = out(reg) _,
                    d = out(reg) _,
                    options(readonly, nostack, preserves_flags)
                );
            }
        }
        let mut done = N / 8 * 8;
        if N % 8 >= 4 {
            // SAFETY: as above, one more 8-byte block inside both arrays (N − done ≥ 4), at a
            // multiple of 16 bytes from the 4-byte aligned start.
            unsafe {
                core::arch::asm!(
                    "ldrd {a}, {b}, [{wp}]",
                    "ldrd {c}, {d}, [{xp}]",
                    "smlad {acc}, {a}, {c}, {acc}",
                    "smlad {acc}, {b}, {d}, {acc}",
                    wp = in(reg) wp,
                    xp = in(reg) xp,
                    acc = inout(reg) acc,
                    a = out(reg) _,
                    b = out(reg) _,
                    c = out(reg) _,
                    d = out(reg) _,
                    options(readonly, nostack, preserves_flags)
                );
            }
            done += 4;
        }
        dot_i16_portable(acc, w, x, done)
    }
    #[cfg(not(feature = "arm-dsp"))]
    {
        dot_i16_portable(bias, w, x, 0)
    }
}

/// Two rows against the same input: `(b0 + w0·x, b1 + w1·x)`. The DSP build loads each input
/// word once for both rows (7 instructions per 8 multiply-accumulates); results equal
/// [`dot_i16`]'s exactly.
#[inline(always)]
fn dot2_i16<const N: usize>(b0: i32, b1: i32, w0: &Row<N>, w1: &Row<N>, x: &Row<N>) -> (i32, i32) {
    #[cfg(feature = "arm-dsp")]
    {
        if N % 8 == 0 {
            let (mut a0, mut a1) = (b0, b1);
            let mut p0 = w0.0.as_ptr();
            let mut p1 = w1.0.as_ptr();
            let mut xp = x.0.as_ptr();
            for _ in 0..N / 8 {
                // SAFETY: each block reads 16 bytes from each of `p0`, `p1`, `xp`; N/8 blocks stay
                // inside the three `[i16; N]` arrays (4-byte aligned `Row`s, 16-byte steps).
                unsafe {
                    core::arch::asm!(
                        "ldrd {c}, {d}, [{xp}], #8",
                        "ldrd {a}, {b}, [{p0}], #8",
                        "smlad {a0}, {a}, {c}, {a0}",
                        "smlad {a0}, {b}, {d}, {a0}",
                        "ldrd {a}, {b}, [{p1}], #8",
                        "smlad {a1}, {a}, {c}, {a1}",
                        "smlad {a1}, {b}, {d}, {a1}",
                        "ldrd {c}, {d}, [{xp}], #8",
                        "ldrd {a}, {b}, [{p0}], #8",
                        "smlad {a0}, {a}, {c}, {a0}",
                        "smlad {a0}, {b}, {d}, {a0}",
                        "ldrd {a}, {b}, [{p1}], #8",
                        "smlad {a1}, {a}, {c}, {a1}",
                        "smlad {a1}, {b}, {d}, {a1}",
                        xp = inout(reg) xp,
                        p0 = inout(reg) p0,
                        p1 = inout(reg) p1,
                        a0 = inout(reg) a0,
                        a1 = inout(reg) a1,
                        a = out(reg) _,
                        b = out(reg) _,
                        c = out(reg) _,
                        d = out(reg) _,
                        options(readonly, nostack, preserves_flags)
                    );
                }
            }
            return (a0, a1);
        }
    }
    (dot_i16(b0, w0, x), dot_i16(b1, w1, x))
}

/// One integer layer `out = tanh_q12(requant(W·x + b))`, two rows at a time.
#[inline(always)]
fn layer_i16<const N: usize, const M: usize>(
    w: &[Row<N>; M],
    b: &[i32; M],
    r: Requant,
    x: &Row<N>,
    out: &mut Row<M>,
) {
    let mut rows = w.chunks_exact(2);
    let mut biases = b.chunks_exact(2);
    let mut outs = out.0.chunks_exact_mut(2);
    for ((rw, rb), ro) in (&mut rows).zip(&mut biases).zip(&mut outs) {
        if let ([w0, w1], [b0, b1], [o0, o1]) = (rw, rb, ro) {
            let (a0, a1) = dot2_i16(*b0, *b1, w0, w1, x);
            *o0 = tanh_q12(r.apply(a0)) as i16;
            *o1 = tanh_q12(r.apply(a1)) as i16;
        }
    }
    let rest = rows
        .remainder()
        .iter()
        .zip(biases.remainder().iter())
        .zip(outs.into_remainder().iter_mut());
    for ((row, bias), o) in rest {
        *o = tanh_q12(r.apply(dot_i16(*bias, row, x))) as i16;
    }
}

/// Quantise input 0 (the normalised demand) to Q11, saturating at ±[`INPUT_ABS_MAX`] (NaN → 0,
/// but the limiter's fault path rejects NaN measurements before they get here).
///
/// Rounding is micromath's `round`, `(v + ½·sign(v)) as i32`: 44 instructions per step cheaper
/// than `libm::roundf` on the M4F, and equal to round-half-away-from-zero except at
/// v = ±0.49999997 (the f32 just below ½, where the addition rounds up to ±1): one LSB on two
/// inputs (unit test `input_rounding_matches_exact_rounding`, every value at and next to a half).
#[inline]
pub fn quantise_input(x: f32) -> i16 {
    let c = x.clamp(-INPUT_ABS_MAX, INPUT_ABS_MAX);
    micromath::F32Ext::round(c * (1 << INPUT_Q_SHIFT) as f32) as i16
}

/// Quantise a unit-range input (every input but the first) to Q14, saturating at
/// ±[`UNIT_INPUT_ABS_MAX`] (NaN → 0); rounding as [`quantise_input`].
#[inline]
pub fn quantise_unit_input(x: f32) -> i16 {
    let c = x.clamp(-UNIT_INPUT_ABS_MAX, UNIT_INPUT_ABS_MAX);
    micromath::F32Ext::round(c * (1 << UNIT_INPUT_Q_SHIFT) as f32) as i16
}

/// Input `i` of the state in its integer format: the normalised demand (input 0) in Q11, every
/// other input in Q14.
#[inline(always)]
fn quantise_input_at(i: usize, x: f32) -> i16 {
    if i == 0 {
        quantise_input(x)
    } else {
        quantise_unit_input(x)
    }
}

/// Format of input `i` of the first layer: (real value of one LSB, largest |input| in LSBs).
fn input_format(i: usize) -> (f64, f64) {
    let (shift, max) = if i == 0 {
        (INPUT_Q_SHIFT, INPUT_ABS_MAX)
    } else {
        (UNIT_INPUT_Q_SHIFT, UNIT_INPUT_ABS_MAX)
    };
    let scale = f64::from(1_u32 << shift);
    (1.0 / scale, f64::from(max) * scale)
}

/// Format of every input of the hidden layers: Q12 activations, |h| ≤ 4096 LSBs.
fn hidden_format(_: usize) -> (f64, f64) {
    (1.0 / f64::from(Q12_ONE), f64::from(Q12_ONE))
}

/// The smallest accumulator LSB a neuron is given (its rescale factor 2^−28, inside the range
/// [`Requant`] carries): weights so small that they round to 0 at this LSB (|w|·input LSB below
/// 2^−41, i.e. |w| < 2^−27 on the Q14 inputs) are below any effect on a Q12 activation.
const ACC_LSB_MIN: f64 = 1.0 / (1_u64 << 40) as f64;

/// One neuron's accumulator LSB `s` (the real value of one unit of its i32 sum): the smallest such
/// that every weight `w_i·lsb_i/s` fits in i16 and no accumulator can overflow i32 for inputs up
/// to `max_i` LSBs (`format(i)` = (lsb_i, max_i)), floored at [`ACC_LSB_MIN`]. Returns `s` and
/// the neuron's largest |weight|. `w_index` is the row's first index in `w_field` and `b_index`
/// its bias's index in `b_field`, for the errors.
fn neuron_scale(
    row: &[f32],
    b: f32,
    format: fn(usize) -> (f64, f64),
    (w_field, w_index): (&'static str, usize),
    (b_field, b_index): (&'static str, usize),
) -> Result<(f64, f32), QuantError> {
    let mut max_w = 0.0_f32;
    let mut max_scaled = 0.0_f64;
    let mut l1 = 0.0_f64;
    let mut in_sum = 0.0_f64;
    for (i, w) in row.iter().enumerate() {
        if !w.is_finite() {
            return Err(QuantError::NonFinite {
                field: w_field,
                index: w_index + i,
                value: *w,
            });
        }
        let (lsb, in_max) = format(i);
        // Exact: lsb is a power of two.
        let scaled = f64::from(w.abs()) * lsb;
        max_w = max_w.max(w.abs());
        max_scaled = max_scaled.max(scaled);
        l1 += scaled * in_max;
        in_sum += in_max;
    }
    if !b.is_finite() {
        return Err(QuantError::NonFinite {
            field: b_field,
            index: b_index,
            value: b,
        });
    }
    // |acc| ≤ Σ(|w_i|·lsb_i/s + ½)·max_i + |b|/s + ½ must stay below 2^31 − 1.
    let headroom = 2_147_483_647.0 - 0.5 * (in_sum + 1.0) - 1.0;
    let need = (l1 + f64::from(b.abs())) / headroom;
    Ok(((max_scaled / 32_767.0).max(need).max(ACC_LSB_MIN), max_w))
}

/// A whole layer at one accumulator LSB: the largest any of its neurons needs.
fn layer_scale<'a>(
    rows: impl Iterator<Item = (&'a [f32], f32)>,
    format: fn(usize) -> (f64, f64),
    (w_field, b_field): (&'static str, &'static str),
) -> Result<(f64, f32), QuantError> {
    let (mut s, mut max_w) = (ACC_LSB_MIN, 0.0_f32);
    let mut w_index = 0;
    for (b_index, (row, b)) in rows.enumerate() {
        let (sj, mj) = neuron_scale(row, b, format, (w_field, w_index), (b_field, b_index))?;
        s = s.max(sj);
        max_w = max_w.max(mj);
        w_index += row.len();
    }
    Ok((s, max_w))
}

/// The rescale from accumulator LSB `s` to Q12, or the error naming the layer.
fn requant(field: &'static str, s: f64, max_w: f32) -> Result<Requant, QuantError> {
    let factor = s * f64::from(Q12_ONE);
    Requant::from_factor(factor).ok_or(QuantError::ScaleOutOfRange {
        field,
        max_abs_weight: max_w,
        factor,
    })
}

/// Weight `w` on an input of LSB `lsb` at accumulator LSB `s`.
fn q_weight(w: f32, lsb: f64, s: f64) -> i16 {
    libm::round(f64::from(w) * lsb / s).clamp(-32_767.0, 32_767.0) as i16
}

/// Bias `b` at accumulator LSB `s`.
fn q_bias(b: f32, s: f64) -> i32 {
    libm::round(f64::from(b) / s) as i32
}

impl<const I: usize, const H1: usize, const H2: usize> QuantMlp<I, H1, H2> {
    /// All-zero network (commands 0); `const` so it can sit in `.bss`.
    pub const ZERO: Self = Self {
        w1: [Row::ZERO; H1],
        b1: [0; H1],
        r1: [Requant::ZERO; H1],
        w2: [Row::ZERO; H2],
        b2: [0; H2],
        r2: Requant::ZERO,
        w3: Row::ZERO,
        b3: 0,
        r3: Requant::ZERO,
        weight_scale: [0.0; 3],
    };

    /// Quantise `net` into `self` in place (no large temporaries on the stack).
    ///
    /// Every neuron of the first layer gets its own scale, the hidden and output layers one each
    /// (per-neuron scales there were measured to change nothing: MODEL.md §11): the larger of
    /// max|w|·input LSB/32767 and the bound that keeps every accumulator inside i32 for the largest
    /// possible input (P̃_d ≤ 15·2048 in Q11, the other inputs ≤ 32767 in Q14, Q12 activations
    /// ≤ 4096), so the i32 sums never wrap and the result is exact integer math.
    pub fn quantise_from(&mut self, net: &Mlp<I, H1, H2>) -> Result<(), QuantError> {
        self.quantise_from_view(&net.as_view())
    }

    /// [`Self::quantise_from`] for borrowed weights (e.g. a blob in flash).
    pub fn quantise_from_view(&mut self, net: &MlpView<'_, I, H1, H2>) -> Result<(), QuantError> {
        let neuron1 = |j: usize, row: &[f32; I], b: f32| -> Result<(f64, Requant), QuantError> {
            let (s, m) = neuron_scale(row, b, input_format, ("w1", j * I), ("b1", j))?;
            Ok((s, requant("w1", s, m)?))
        };
        // Validate everything before writing anything (`self` is untouched on error); the first
        // layer's per-neuron scales are recomputed below rather than kept in a stack array.
        for (j, (row, b)) in net.w1.iter().zip(net.b1.iter()).enumerate() {
            neuron1(j, row, *b)?;
        }
        let (s2, m2) = layer_scale(
            net.w2
                .iter()
                .map(|r| r.as_slice())
                .zip(net.b2.iter().copied()),
            hidden_format,
            ("w2", "b2"),
        )?;
        let (s3, m3) = layer_scale(
            core::iter::once((net.w3.as_slice(), net.b3)),
            hidden_format,
            ("w3", "b3"),
        )?;
        let r2 = requant("w2", s2, m2)?;
        let r3 = requant("w3", s3, m3)?;
        let hid_lsb = hidden_format(0).0;
        // The coarsest real weight LSB of the first layer: s/lsb on its finest input.
        let finest_in = (0..I).map(|i| input_format(i).0).fold(1.0_f64, f64::min);
        let mut ws1 = 0.0_f64;
        for (j, (((qr, qb), qrq), (row, b))) in self
            .w1
            .iter_mut()
            .zip(self.b1.iter_mut())
            .zip(self.r1.iter_mut())
            .zip(net.w1.iter().zip(net.b1.iter()))
            .enumerate()
        {
            let (s, r) = neuron1(j, row, *b)?;
            for (i, (q, w)) in qr.0.iter_mut().zip(row.iter()).enumerate() {
                *q = q_weight(*w, input_format(i).0, s);
            }
            *qb = q_bias(*b, s);
            *qrq = r;
            ws1 = ws1.max(s / finest_in);
        }
        for (qr, r) in self.w2.iter_mut().zip(net.w2.iter()) {
            for (q, w) in qr.0.iter_mut().zip(r.iter()) {
                *q = q_weight(*w, hid_lsb, s2);
            }
        }
        for (q, b) in self.b2.iter_mut().zip(net.b2.iter()) {
            *q = q_bias(*b, s2);
        }
        for (q, w) in self.w3.0.iter_mut().zip(net.w3.iter()) {
            *q = q_weight(*w, hid_lsb, s3);
        }
        self.b3 = q_bias(net.b3, s3);
        self.r2 = r2;
        self.r3 = r3;
        self.weight_scale = [ws1 as f32, (s2 / hid_lsb) as f32, (s3 / hid_lsb) as f32];
        Ok(())
    }

    /// Network output in Q12 (|result| ≤ 4096).
    pub fn forward_q12(&self, x: &[f32; I]) -> i32 {
        let mut xq = Row::<I>::ZERO;
        for (i, (q, v)) in xq.0.iter_mut().zip(x.iter()).enumerate() {
            *q = quantise_input_at(i, *v);
        }
        let mut h1 = Row::<H1>::ZERO;
        let first = self.w1.iter().zip(self.b1.iter()).zip(self.r1.iter());
        for (h, ((row, b), r)) in h1.0.iter_mut().zip(first) {
            *h = tanh_q12(r.apply(dot_i16(*b, row, &xq))) as i16;
        }
        let mut h2 = Row::<H2>::ZERO;
        layer_i16(&self.w2, &self.b2, self.r2, &h1, &mut h2);
        tanh_q12(self.r3.apply(dot_i16(self.b3, &self.w3, &h2)))
    }

    /// Command in W: `action_scale_w · y/4096` (one f32 multiply, exact on every IEEE platform).
    pub fn forward(&self, x: &[f32; I], action_scale_w: f32) -> f32 {
        self.forward_q12(x) as f32 * (action_scale_w / Q12_ONE as f32)
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

    /// Deterministic xorshift for test weights (seed 42).
    pub(crate) struct Rng(u64);
    impl Rng {
        pub(crate) fn new() -> Self {
            Self(42)
        }
        pub(crate) fn next_f32(&mut self) -> f32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        }
    }

    fn random_actor(scale1: f32, scale2: f32) -> std::boxed::Box<Actor> {
        let mut rng = Rng::new();
        let mut net = std::boxed::Box::new(Actor::ZERO);
        let mut k = 0;
        net.try_for_each_param_mut::<()>(|v| {
            let s = if k < N_IN * N_H1 + N_H1 {
                scale1
            } else {
                scale2
            };
            *v = rng.next_f32() * s;
            k += 1;
            Ok(())
        })
        .unwrap();
        net
    }

    #[allow(clippy::needless_range_loop)]
    fn reference_f64(net: &Actor, x: &[f32; N_IN]) -> f64 {
        let mut h1 = [0.0_f64; N_H1];
        for j in 0..N_H1 {
            let mut a = f64::from(net.b1[j]);
            for i in 0..N_IN {
                a += f64::from(net.w1[j][i]) * f64::from(x[i]);
            }
            h1[j] = a.tanh();
        }
        let mut h2 = [0.0_f64; N_H2];
        for j in 0..N_H2 {
            let mut a = f64::from(net.b2[j]);
            for i in 0..N_H1 {
                a += f64::from(net.w2[j][i]) * h1[i];
            }
            h2[j] = a.tanh();
        }
        let mut a = f64::from(net.b3);
        for i in 0..N_H2 {
            a += f64::from(net.w3[i]) * h2[i];
        }
        a.tanh()
    }

    fn test_inputs() -> std::vec::Vec<[f32; N_IN]> {
        let mut rng = Rng::new();
        (0..5000)
            .map(|_| {
                [
                    rng.next_f32() * 4.0,
                    0.5 + 0.5 * rng.next_f32().abs(),
                    0.5 + 0.5 * rng.next_f32().abs(),
                    rng.next_f32().abs(),
                ]
            })
            .collect()
    }

    #[test]
    fn f32_path_matches_f64_reference() {
        let net = random_actor(1.0, 0.25);
        let mut worst = 0.0_f64;
        for x in test_inputs() {
            let e = (f64::from(net.forward_unit(&x)) - reference_f64(&net, &x)).abs();
            worst = worst.max(e);
        }
        std::println!("f32 path vs f64 exact-tanh reference: max |Δ| = {worst:e} (unit output)");
        assert!(worst < 2.0e-5, "{worst:e}");
    }

    /// The integer path against the f32 path over 5,000 states (seed 42); the figure is printed
    /// and bounded. Reproduce: `cargo test -p controller int_vs_f32 -- --nocapture`.
    #[test]
    fn int_vs_f32_max_error() {
        let net = random_actor(1.0, 0.25);
        let mut q = std::boxed::Box::new(QuantActor::ZERO);
        q.quantise_from(&net).unwrap();
        let mut worst = 0.0_f64;
        for x in test_inputs() {
            let yf = f64::from(net.forward_unit(&x));
            let yq = f64::from(q.forward_q12(&x)) / 4096.0;
            worst = worst.max((yf - yq).abs());
        }
        std::println!("int vs f32: max |Δ| = {worst:e} of the action scale");
        assert!(worst < 5.0e-3, "{worst:e}");
    }

    /// micromath's rounding against exact round-half-away-from-zero (f64), for both input
    /// formats (P̃_d in Q11 to ±15, the rest in Q14 to ±32767/16384): equal everywhere on a dense
    /// grid over the whole input range, and at most one step off just below the halves.
    #[test]
    fn input_rounding_matches_exact_rounding() {
        /// (quantiser, largest |input|, scale)
        type Format = (fn(f32) -> i16, f32, f64);
        let formats: [Format; 2] = [
            (quantise_input, INPUT_ABS_MAX, 2048.0),
            (quantise_unit_input, UNIT_INPUT_ABS_MAX, 16_384.0),
        ];
        for (quantise, max, scale) in formats {
            let exact = |x: f32| libm::round(f64::from(x.clamp(-max, max)) * scale) as i16;
            let n = 2_000_000;
            for k in 0..=n {
                let x = -1.1 * max + 2.2 * max * (k as f32) / (n as f32);
                assert_eq!(quantise(x), exact(x), "{x}");
            }
            let mut differ = 0;
            let top = exact(max) as i32;
            for h in -top..top {
                let half = ((f64::from(h) + 0.5) / scale) as f32;
                for x in [
                    half,
                    f32::from_bits(half.to_bits() - 1),
                    f32::from_bits(half.to_bits() + 1),
                ] {
                    let d = i32::from(quantise(x)) - i32::from(exact(x));
                    assert!(d.abs() <= 1, "{x}");
                    differ += usize::from(d != 0);
                }
            }
            // Only the two inputs whose scaled value is ±0.49999997 (the f32 just below ½)
            // round up.
            assert_eq!(differ, 2, "scale {scale}");
            assert_eq!(quantise(f32::NAN), 0);
            assert_eq!(quantise(f32::INFINITY), top as i16);
            assert_eq!(quantise(f32::NEG_INFINITY), -top as i16);
        }
        assert_eq!(quantise_unit_input(1.0), 16_384);
        assert_eq!(quantise_unit_input(0.75), 12_288);
    }

    /// Exact values on a 2-2-2 network: every quantised integer and three outputs, computed
    /// independently (Python, from the formulas documented on `quantise_from_view`, `Requant`
    /// and `tanh_q12`). E.g. for x = (0.5, 0.75): neuron 0 of the first layer sums
    /// 0.5 + 0.25 = 3072/4096 → tanh = 2602/4096, neuron 1 0.5·0.75 − 0.125 = 1024/4096 →
    /// 1003/4096; the second layer gives 1934 and 3348, the output tanh(0.266) = 1064/4096.
    #[test]
    fn quantised_network_exact_values() {
        let net = Mlp::<2, 2, 2> {
            w1: [[1.0, 0.0], [0.0, 0.5]],
            b1: [0.25, -0.125],
            w2: [[1.0, -0.5], [0.25, 2.0]],
            b2: [0.0, 0.5],
            w3: [-1.0, 0.75],
            b3: 0.125,
        };
        let mut q = QuantMlp::<2, 2, 2>::ZERO;
        q.quantise_from(&net).unwrap();
        // One scale per first-layer neuron: both use the whole int16 range (one scale for the
        // layer would have left neuron 1's weight at 32767/16 = 2048).
        assert_eq!(q.w1, [Row([32_767, 0]), Row([0, 32_767])]);
        assert_eq!(q.b1, [16_776_704, -134_213_632]);
        let r = |post_shift| Requant {
            mult: 1_073_774_593,
            post_shift,
        };
        assert_eq!(q.r1, [r(12), r(16)]);
        // One scale for the second layer, set by its largest weight (2.0).
        assert_eq!(q.w2, [Row([16_384, -8_192]), Row([4_096, 32_767])]);
        assert_eq!(q.b2, [0, 33_553_408]);
        assert_eq!(q.r2, r(12));
        assert_eq!(q.w3, Row([-32_767, 24_575]));
        assert_eq!(q.b3, 16_776_704);
        assert_eq!(q.r3, r(13));
        assert_eq!(q.forward_q12(&[0.5, 0.75]), 1064);
        assert_eq!(q.forward_q12(&[-2.0, 0.25]), 3210);
        assert_eq!(q.forward_q12(&[15.0, 1.0]), 504);
        // Beyond the formats' ranges the inputs saturate at their edges.
        assert_eq!(
            q.forward_q12(&[1.0e9, 5.0]),
            q.forward_q12(&[15.0, UNIT_INPUT_ABS_MAX])
        );
    }

    /// A neuron (or a whole network) whose weights are all but zero quantises to zeros instead of
    /// failing (its accumulator LSB is floored), and the rest of the layer keeps its own scale.
    #[test]
    fn vanishing_weights_quantise_to_zero() {
        let mut net = random_actor(1.0, 0.25);
        let full = {
            let mut q = std::boxed::Box::new(QuantActor::ZERO);
            q.quantise_from(&net).unwrap();
            q
        };
        net.w1[7] = [1.0e-30; N_IN];
        net.b1[7] = -1.0e-30;
        let mut q = std::boxed::Box::new(QuantActor::ZERO);
        q.quantise_from(&net).unwrap();
        assert_eq!(q.w1[7], Row([0; N_IN]));
        assert_eq!(q.b1[7], 0);
        for j in (0..N_H1).filter(|j| *j != 7) {
            assert_eq!(
                (q.w1[j], q.b1[j], q.r1[j]),
                (full.w1[j], full.b1[j], full.r1[j])
            );
        }
        let tiny = {
            let mut n = std::boxed::Box::new(Actor::ZERO);
            n.try_for_each_param_mut::<()>(|v| {
                *v = 1.0e-20;
                Ok(())
            })
            .unwrap();
            n
        };
        q.quantise_from(&tiny).unwrap();
        assert_eq!(q.forward_q12(&[1.0, 0.5, 0.7, 0.2]), 0);
    }

    #[test]
    fn zero_network_commands_zero() {
        let net = Actor::ZERO;
        assert_eq!(net.forward(&[1.0, 0.5, 0.7, 0.2], 50_000.0), 0.0);
        let mut q = QuantActor::ZERO;
        q.quantise_from(&net).unwrap();
        assert_eq!(q.forward(&[1.0, 0.5, 0.7, 0.2], 50_000.0), 0.0);
    }

    #[test]
    fn quantisation_rejects_non_finite() {
        let mut net = random_actor(1.0, 0.25);
        net.w2[3][7] = f32::NAN;
        let mut q = std::boxed::Box::new(QuantActor::ZERO);
        let e = q.quantise_from(&net).unwrap_err();
        assert!(
            matches!(e, QuantError::NonFinite { field: "w2", index, value }
                if index == 3 * N_H1 + 7 && value.is_nan()),
            "{e:?}"
        );
        assert_eq!(
            std::format!("{e}"),
            "cannot quantise `w2`[199] = NaN: not finite"
        );
        // Untouched on error.
        assert_eq!(*q, QuantActor::ZERO);
    }

    #[test]
    fn quantisation_error_names_the_layer_and_value() {
        let mut net = random_actor(1.0, 0.25);
        net.w1[5][2] = 3.0e38;
        let mut q = std::boxed::Box::new(QuantActor::ZERO);
        let e = q.quantise_from(&net).unwrap_err();
        assert!(
            matches!(e, QuantError::ScaleOutOfRange { field: "w1", max_abs_weight, .. }
                if max_abs_weight == 3.0e38),
            "{e:?}"
        );
        let msg = std::format!("{e}");
        assert!(msg.contains("`w1`") && msg.contains("3e38"), "{msg}");
    }

    #[test]
    fn requant_represents_factor() {
        for f in [1.0e-6, 3.7e-3, 0.1, 0.06, 1.0e-9] {
            let r = Requant::from_factor(f).unwrap();
            let back = f64::from(r.mult) / (2.0_f64).powi(32 + r.post_shift as i32);
            assert!(((back - f) / f).abs() < 1.0e-9, "{f}");
        }
        assert!(Requant::from_factor(0.0).is_none());
        assert!(Requant::from_factor(f64::NAN).is_none());
        assert!(Requant::from_factor(0.125).is_none());
        assert!(Requant::from_factor(1.0e-12).is_none());
    }

    #[test]
    fn extreme_inputs_do_not_overflow() {
        // Largest weights the scale allows, extreme inputs: the exact i64 sum must equal the i32 one.
        let net = random_actor(50.0, 5.0);
        let mut q = std::boxed::Box::new(QuantActor::ZERO);
        q.quantise_from(&net).unwrap();
        // Largest |input| in LSBs per first-layer column: P̃_d in Q11, the rest in Q14.
        let x_max = |i: usize| i64::from(quantise_input_at(i, 1.0e9));
        assert_eq!((x_max(0), x_max(1)), (30_720, 32_767));
        for (row, b) in q.w1.iter().zip(q.b1.iter()) {
            let worst: i64 = i64::from(*b).abs()
                + row
                    .0
                    .iter()
                    .enumerate()
                    .map(|(i, w)| i64::from(*w).abs() * x_max(i))
                    .sum::<i64>();
            assert!(worst < i64::from(i32::MAX));
        }
        for (row, b) in q.w2.iter().zip(q.b2.iter()) {
            let worst: i64 = i64::from(*b).abs()
                + row
                    .0
                    .iter()
                    .map(|w| i64::from(*w).abs() * 4096)
                    .sum::<i64>();
            assert!(worst < i64::from(i32::MAX));
        }
        let worst: i64 = i64::from(q.b3).abs()
            + q.w3
                .0
                .iter()
                .map(|w| i64::from(*w).abs() * 4096)
                .sum::<i64>();
        assert!(worst < i64::from(i32::MAX));
        let y = q.forward_q12(&[f32::MAX, f32::MIN, 1.0, 0.0]);
        assert!(y.abs() <= 4096);
    }
}
