//! Fast stage-cost kernels of the HESS DP: the arithmetic of [`crate::plant::Plant::step_at`]
//! (MODEL.md §4–§8) restated lane-wise on blocks of [`LANES`] controls so it vectorises.
//!
//! The physics still has one definition: the SC side of every (state, control) pair is
//! precomputed by the plant's own functions, and `host-sim/tests/dp_hess.rs` checks kernel and
//! scalar step agree on random (state, control, step) triples. Only +, −, ×, ÷, √ and a
//! polynomial exp are used (no fused multiply-add), so every instruction-set variant selected at
//! run time gives bit-identical results.

/// Controls evaluated together (one AVX-512 register of f64).
pub const LANES: usize = 8;

/// A large finite stand-in for +∞: `BIG·0 = 0` exactly, so a neighbour with zero interpolation
/// weight never turns into NaN (MODEL.md §10), and sums of a few BIGs stay finite.
pub const BIG: f64 = 1e300;
/// Any value at or above this is infeasible (the smallest non-zero interpolation weight is
/// 1e-9 after snapping, so an infeasible neighbour contributes ≥ 1e291).
pub const INFEASIBLE: f64 = 1e280;

/// exp(x) by Cody–Waite range reduction and a degree-13 Taylor polynomial: branch-free and
/// vectorisable (libm's exp is a call that blocks auto-vectorisation). Relative error ≤ 5e-16
/// on [-700, 700] (checked against `f64::exp` in the unit tests); arguments are clamped there.
#[inline(always)]
pub fn exp_poly(x: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // 1.5·2^52: adding it rounds to an integer held in the low mantissa bits.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let x = x.clamp(-700.0, 700.0);
    let t = x * LOG2E + MAGIC;
    let n = t - MAGIC;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    // Estrin's scheme on 1/k!, k = 0..=13 (|r| ≤ 0.347, truncation error < 1e-17 relative):
    // a dependency depth of ~8 operations instead of Horner's 26.
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let q0 = 1.0 + r;
    let q1 = 0.5 + r * (1.0 / 6.0);
    let q2 = 1.0 / 24.0 + r * (1.0 / 120.0);
    let q3 = 1.0 / 720.0 + r * (1.0 / 5_040.0);
    let q4 = 1.0 / 40_320.0 + r * (1.0 / 362_880.0);
    let q5 = 1.0 / 3_628_800.0 + r * (1.0 / 39_916_800.0);
    let q6 = 1.0 / 479_001_600.0 + r * (1.0 / 6_227_020_800.0);
    let s0 = q0 + r2 * q1;
    let s1 = q2 + r2 * q3;
    let s2 = q4 + r2 * q5;
    let t0 = s0 + r4 * s1;
    let t1 = s2 + r4 * q6;
    let p = t0 + r8 * t1;
    let ni = (t.to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64);
    let scale = f64::from_bits(((ni + 1023) as u64) << 52);
    p * scale
}

/// Everything of one time step the battery side needs (MODEL.md §4, §7, §8), with the
/// step-independent constants folded.
#[derive(Debug, Clone, Copy)]
pub struct StepCoeffs {
    pub p_d_w: f64,
    pub voc_v: f64,
    pub voc2: f64,
    /// 4·R_bat
    pub four_r: f64,
    pub r_ohm: f64,
    /// V_asset/EoL · coeff/Np · Ts/3600 · Q_ref^e · multiplier: C_deg = a·|I|·exp(e0 + e1·|I|).
    pub a_deg: f64,
    pub e0: f64,
    pub e1: f64,
    /// price_ele·Ts/3.6e6: C_ele = ce·(P_bat,int + u).
    pub ce: f64,
    pub exact_law: bool,
}

/// Stage cost J_k for battery terminal power `p_bat` and SC command `u` (MODEL.md §4, §7, §8),
/// or [`BIG`] beyond the pack limit. Scalar form of the lane loops below.
#[inline(always)]
pub fn stage_cost(c: &StepCoeffs, p_bat: f64, u: f64) -> f64 {
    if c.exact_law {
        stage_cost_law::<true>(c, p_bat, u)
    } else {
        stage_cost_law::<false>(c, p_bat, u)
    }
}

#[inline(always)]
pub(crate) fn stage_cost_law<const EXACT: bool>(c: &StepCoeffs, p: f64, u: f64) -> f64 {
    let (deg, p_int) = battery_parts_lane::<EXACT>(c, p);
    let cost = deg + c.ce * (p_int + u);
    if c.voc2 - c.four_r * p < 0.0 {
        BIG
    } else {
        cost
    }
}

/// The two parts of J at battery power `p` (MODEL.md §4, §7): degradation cost C_deg and the
/// battery's internal power P_bat,int, with the discriminant clamped at 0 (callers test the pack
/// limit), branch-free for the lane loops.
#[inline(always)]
pub fn battery_parts_lane<const EXACT: bool>(c: &StepCoeffs, p: f64) -> (f64, f64) {
    let disc = c.voc2 - c.four_r * p;
    let s = disc.max(0.0).sqrt();
    let i = if EXACT {
        2.0 * p / (c.voc_v + s)
    } else {
        p / c.voc_v
    };
    let ai = i.abs();
    (
        c.a_deg * ai * exp_poly(c.e0 + c.e1 * ai),
        p + i * i * c.r_ohm,
    )
}

/// The SC side of one grid state for a block of controls, precomputed once per candidate.
/// Structure of arrays, `LANES` entries per block.
#[derive(Debug, Clone, Default)]
pub struct BlockTables {
    /// Power the DC/DC delivers to the bus, so P_bat = P_d − bus_w (MODEL.md §6).
    pub bus_w: Vec<f64>,
    /// 0 for a feasible SC step, BIG otherwise (and for padding controls).
    pub pen: Vec<f64>,
    /// Same plus BIG where the exact next state misses the terminal set (last step).
    pub pen_term: Vec<f64>,
    /// Lower interpolation node of the exact next state and the upper node's weight.
    pub lo: Vec<u32>,
    pub w1: Vec<f64>,
}

/// Values J_k + interpolated cost-to-go of one block, from precomputed tables at offset `o`.
/// `v_next` has one padding entry past the last node.
#[inline(always)]
pub fn eval_block_tables<const EXACT: bool>(
    c: &StepCoeffs,
    t: &BlockTables,
    o: usize,
    u: &[f64],
    v_next: &[f64],
    terminal: bool,
    out: &mut [f64; LANES],
) {
    let bus: &[f64; LANES] = t.bus_w[o..o + LANES].try_into().unwrap();
    let pen: &[f64; LANES] = if terminal {
        t.pen_term[o..o + LANES].try_into().unwrap()
    } else {
        t.pen[o..o + LANES].try_into().unwrap()
    };
    let lo: &[u32; LANES] = t.lo[o..o + LANES].try_into().unwrap();
    let w1: &[f64; LANES] = t.w1[o..o + LANES].try_into().unwrap();
    let u: &[f64; LANES] = u.try_into().unwrap();
    let mut j = [0.0; LANES];
    for l in 0..LANES {
        j[l] = stage_cost_law::<EXACT>(c, c.p_d_w - bus[l], u[l]) + pen[l];
    }
    if terminal {
        *out = j;
        return;
    }
    // every `lo` ≤ v_next.len() − 2: the clamp is a no-op that lets the compiler drop the
    // bounds checks
    assert!(v_next.len() >= 2);
    let top = v_next.len() - 2;
    for l in 0..LANES {
        let k = (lo[l] as usize).min(top);
        let v = (1.0 - w1[l]) * v_next[k] + w1[l] * v_next[k + 1];
        out[l] = j[l] + v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_poly_matches_libm() {
        let mut worst: f64 = 0.0;
        let mut x = -700.0;
        while x < 700.0 {
            let (a, b) = (exp_poly(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
            x += 0.0137;
        }
        for i in 0..200_000 {
            let x = -10.0 + i as f64 * 1e-4;
            let (a, b) = (exp_poly(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
        }
        assert!(worst < 5e-16, "worst relative error {worst:e}");
        assert_eq!(exp_poly(0.0), 1.0);
    }
}
