//! Activation functions of the actor: a fast f32 tanh and an integer (Q12) tanh.
//!
//! libm's `tanhf` costs about 150 instructions per call on a Cortex-M4F (128 calls per step would eat
//! most of the step budget), so the f32 path uses a rational approximation and the integer path a
//! 513-entry table with linear interpolation. Both are pure functions of their input and use only
//! `+ - * /` and comparisons (no `mul_add`), so the host and the MCU produce identical bits.

use crate::tanh_table::TANH_Q12;

/// Largest |x| for which [`tanh_fast`] evaluates the rational; beyond it the result is ±1.
/// (The rational reaches 1 there; same clamp as Eigen's `ptanh_float`.)
const TANH_CLAMP: f32 = 7.905_311;

/// Below this |x| the result is x itself (tanh x = x − x³/3 …, and x³/3 < ½ ulp(x) there).
const TANH_LINEAR: f32 = 0.000_4;

/// tanh(x) by a 13/6 rational (the coefficients of Eigen's `ptanh_float`), clamped to ±1.
///
/// Maximum absolute error against the exact tanh: ≤ [`TANH_FAST_MAX_ABS_ERROR`] for every finite
/// x (measured by the unit test `fast_tanh_error_bound` on a dense grid over [-10, 10] and at the
/// clamp points, against f64 tanh). NaN maps to NaN; the limiter rejects it downstream.
#[inline]
pub fn tanh_fast(x: f32) -> f32 {
    let a = x.clamp(-TANH_CLAMP, TANH_CLAMP);
    if a.abs() < TANH_LINEAR {
        return a;
    }
    let x2 = a * a;
    let mut p = -2.760_768_5e-16_f32;
    p = p * x2 + 2.000_188e-13;
    p = p * x2 + -8.604_672e-11;
    p = p * x2 + 5.122_297e-8;
    p = p * x2 + 1.485_722_4e-5;
    p = p * x2 + 6.372_619_3e-4;
    p = p * x2 + 4.893_524_6e-3;
    p *= a;
    let mut q = 1.198_258_4e-6_f32;
    q = q * x2 + 1.185_347_1e-4;
    q = q * x2 + 2.268_434_6e-3;
    q = q * x2 + 4.893_525e-3;
    // The rational overshoots 1 by an ulp near the clamp; keep the output inside [-1, 1].
    (p / q).clamp(-1.0, 1.0)
}

/// Documented bound of |tanh_fast(x) − tanh(x)| (absolute), checked by a unit test.
pub const TANH_FAST_MAX_ABS_ERROR: f32 = 1.0e-6;

/// One in Q12 fixed point (the integer path's activation format).
pub const Q12_ONE: i32 = 1 << 12;

/// Table spacing in Q12 units (1/32 → 128).
const TABLE_STEP_SHIFT: u32 = 7;

/// tanh of a Q12 value, returned in Q12 (|result| ≤ 4096), by table lookup with linear
/// interpolation over [−8, 8) (513 entries, beyond that tanh is 4096 in Q12 anyway). Table step
/// 1/32: interpolation error ≤ h²/8·max|tanh''| ≈ 9.4e-5, plus the table's own rounding
/// (½ LSB = 1.2e-4) and the output rounding; the unit test `int_tanh_error_bound` checks
/// ≤ [`TANH_Q12_MAX_ABS_ERROR`] against f64 tanh. Branch-free on Cortex-M4 (one `SSAT`).
#[inline]
pub fn tanh_q12(z: i32) -> i32 {
    const HALF_SPAN: i32 = 256 << TABLE_STEP_SHIFT; // 8.0 in Q12
    let u = (z.clamp(-HALF_SPAN, HALF_SPAN - 1) + HALF_SPAN) as u32; // 0 ..= 65535
    let idx = (u >> TABLE_STEP_SHIFT) as usize; // 0 ..= 511
    let frac = (u & ((1 << TABLE_STEP_SHIFT) - 1)) as i32;
    match (TANH_Q12.get(idx), TANH_Q12.get(idx + 1)) {
        (Some(&lo), Some(&hi)) => {
            let lo = i32::from(lo);
            let hi = i32::from(hi);
            lo + (((hi - lo) * frac + (1 << (TABLE_STEP_SHIFT - 1))) >> TABLE_STEP_SHIFT)
        }
        _ => 0,
    }
}

/// Documented bound of |tanh_q12(z)/4096 − tanh(z/4096)|, checked by a unit test:
/// table rounding ½/4096 + interpolation (1/32)²/8·max|tanh''| (0.770) + output rounding ½/4096
/// = 1.22e-4 + 9.40e-5 + 1.22e-4 = 3.38e-4.
pub const TANH_Q12_MAX_ABS_ERROR: f64 = 3.4e-4;

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

    #[test]
    fn table_matches_tanh() {
        for (i, &v) in TANH_Q12.iter().enumerate() {
            let exact = ((i as f64 - 256.0) / 32.0).tanh() * 4096.0;
            assert_eq!(i32::from(v), exact.round() as i32, "entry {i}");
        }
    }

    #[test]
    fn fast_tanh_error_bound() {
        let mut worst = 0.0_f64;
        let n = 2_000_000;
        for k in 0..=n {
            let x = -10.0 + 20.0 * (k as f64) / (n as f64);
            let xf = x as f32;
            let err = (f64::from(tanh_fast(xf)) - f64::from(xf).tanh()).abs();
            worst = worst.max(err);
        }
        for x in [
            TANH_CLAMP,
            -TANH_CLAMP,
            TANH_LINEAR,
            -TANH_LINEAR,
            0.0,
            f32::MAX,
            f32::MIN,
        ] {
            let err = (f64::from(tanh_fast(x)) - f64::from(x).tanh()).abs();
            worst = worst.max(err);
        }
        std::println!("tanh_fast max abs error = {worst:e}");
        assert!(
            worst <= f64::from(TANH_FAST_MAX_ABS_ERROR),
            "worst {worst:e}"
        );
    }

    #[test]
    fn fast_tanh_is_odd_and_bounded() {
        // Not claimed: strict monotonicity (near |x| ≈ 7.9 the f32 rational wiggles by a few ulp).
        for k in -100_000..=100_000 {
            let x = k as f32 * 1.0e-4;
            let t = tanh_fast(x);
            assert!((-1.0..=1.0).contains(&t));
            assert_eq!(t, -tanh_fast(-x));
        }
        assert!(tanh_fast(f32::NAN).is_nan());
        assert_eq!(tanh_fast(f32::INFINITY), 1.0);
        assert_eq!(tanh_fast(f32::NEG_INFINITY), -1.0);
    }

    #[test]
    fn int_tanh_error_bound() {
        let mut worst = 0.0_f64;
        for z in -40_000..=40_000 {
            let err = (f64::from(tanh_q12(z)) / 4096.0 - (f64::from(z) / 4096.0).tanh()).abs();
            worst = worst.max(err);
        }
        for z in [i32::MIN, i32::MAX, i32::MIN + 1] {
            assert_eq!(tanh_q12(z).abs(), Q12_ONE);
        }
        std::println!("tanh_q12 max abs error = {worst:e}");
        assert!(worst <= TANH_Q12_MAX_ABS_ERROR, "worst {worst:e}");
    }
}
