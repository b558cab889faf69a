//! The HESS problem of MODEL.md §10 on the generic engine: state SoC_sc on `dp.soc_points` nodes
//! over the SC window, control u on `dp.control_points` points over ±rating, stage cost J_k from
//! the plant step at V_oc(k) of the battery-only run of the same vehicle (SC mass included),
//! terminal set |SoC_sc,N − soc_final| ≤ soc_final_tol on the exact next state.
//!
//! Fast path: everything independent of k (SC side, next-state interpolation, feasibility) is
//! precomputed once per candidate; per step only the battery side runs, in blocks of
//! [`LANES`] controls with run-time selected AVX-512 / AVX2 / portable code, and blocks whose
//! lower bound exceeds the best value found are skipped (exact branch and bound: J_k has a
//! closed-form lower bound per block, see [`HessProblem::lb_stages`]; the interpolated cost-to-go
//! is bounded below by the minimum of the nodes it mixes).

use super::engine::{interp, reference_best, Grid, Problem, BIG, INFEASIBLE};
use super::kernel::{eval_block_tables, stage_cost, BlockTables, StepCoeffs, LANES};
use crate::plant::{Plant, PlantState};
use crate::presets::{AgingMode, CurrentLaw, DpConfig};
use crate::supercap::ScPack;
use anyhow::{bail, Result};
use serde::Serialize;
use std::cell::Cell;
use std::sync::OnceLock;

/// How each minimisation over the controls is done. All give the same optimum; `Scalar` steps
/// [`Plant::step_at`] for every transition (the reference), `Exhaustive` evaluates every control
/// with the fast kernel, `Pruned` adds exact branch and bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum KernelMode {
    Pruned,
    Exhaustive,
    Scalar,
}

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
}

/// Relative slack of the pruning test, covering rounding in the bounds (far above it, far below
/// any cost difference that matters).
const PRUNE_SLACK: f64 = 1e-9;

/// The HESS DP problem of one vehicle + SC pack on one cycle.
pub struct HessProblem<'a> {
    pub plant: &'a Plant,
    sc: ScPack,
    grid: Grid,
    /// Controls, padded with zeros to a whole number of blocks.
    u: Vec<f64>,
    m: usize,
    m_pad: usize,
    n_blocks: usize,
    p_d_w: Vec<f64>,
    voc_v: Vec<f64>,
    base: StepCoeffs,
    tables: BlockTables,
    /// Per block: range of the bus power over every node and control of the block.
    blk_bus_min: Vec<f64>,
    blk_bus_max: Vec<f64>,
    /// Per (node, block): table offsets of the first and last SC-feasible control (the feasible
    /// controls of a block are contiguous; u32::MAX if none).
    blk_first: Vec<u32>,
    blk_last: Vec<u32>,
    /// The same as interpolation data, structure of arrays per (node, block): lower node and
    /// weight at the first (`f`) and last (`l`) feasible control, and 0 or BIG if none is.
    blk_fl: Vec<u32>,
    blk_fw: Vec<f64>,
    blk_ll: Vec<u32>,
    blk_lw: Vec<f64>,
    blk_pen: Vec<f64>,
    /// Per (node, block): some control is feasible and ends in the terminal set.
    blk_term: Vec<bool>,
    /// Per (node, block): the nodes [lo, hi] that the interpolated cost-to-go of any SC-feasible
    /// control in this block or after it (`sfx`), or in this block or before it (`pfx`), mixes
    /// (lo > hi if none): the bound that ends the scan away from the incumbent.
    sfx_lo: Vec<u32>,
    sfx_hi: Vec<u32>,
    pfx_lo: Vec<u32>,
    pfx_hi: Vec<u32>,
    soc_final: f64,
    soc_final_tol: f64,
    pub mode: KernelMode,
    isa: Isa,
    zeros: Vec<f64>,
    /// [`Self::lb_stages`] of every step (steps × blocks): J_k's bounds do not depend on the
    /// cost-to-go, so the backward pass and the forward passes share one computation.
    lbj_all: OnceLock<Vec<f64>>,
}

/// What one step prepares: coefficients, per-block stage-cost bounds, the next cost-to-go and a
/// sparse table for its range minima.
pub struct HessStep {
    k: usize,
    c: StepCoeffs,
    v_next: Option<Vec<f64>>,
    lbj: Vec<f64>,
    rmq: Vec<f64>,
    /// min of `lbj` over the blocks from b on (`sfx`) and up to b (`pfx`).
    sfx_j: Vec<f64>,
    pfx_j: Vec<f64>,
    /// The block of the previous node's best control, tried first at the next node.
    guess: Cell<u32>,
    /// Per block: a tangent of g(P) = C_deg(P) + ce·P_bat,int(P) at P0, g(P0) + g'(P0)·(P − P0),
    /// and the magnitude of its terms (for the rounding slack); `tan_g1` is NaN where the
    /// block's battery powers are not all ≥ 0 (see [`HessProblem::tangents`]).
    tan_p0: Vec<f64>,
    tan_g0: Vec<f64>,
    tan_g1: Vec<f64>,
    tan_scale: Vec<f64>,
}

impl<'a> HessProblem<'a> {
    /// `voc_v[k]`: the battery OCV of the battery-only run of this vehicle (SC mass included);
    /// `p_d_w[k]`: the demand of the same run.
    pub fn new(
        plant: &'a Plant,
        dp: &DpConfig,
        p_d_w: Vec<f64>,
        voc_v: Vec<f64>,
        mode: KernelMode,
    ) -> Result<HessProblem<'a>> {
        let Some(sc) = plant.sc.clone() else {
            bail!("the DP needs an SC pack");
        };
        if plant.aging.p.mode != AgingMode::Frozen {
            bail!("the DP needs a Markov aging model: set aging.mode = \"frozen\" (MODEL.md §7); mode \"exact\" carries hidden state");
        }
        if p_d_w.len() != voc_v.len() || p_d_w.is_empty() {
            bail!("the DP needs a non-empty demand with one V_oc per step");
        }
        if plant.cost.electricity_cny_kwh < 0.0 {
            bail!("the DP's bounds need a non-negative electricity price");
        }
        let grid = Grid::new(sc.soc_min, sc.soc_max, dp.soc_points);
        let m = dp.control_points;
        let rating = plant.dcdc.rating_w;
        let m_pad = m.div_ceil(LANES) * LANES;
        let n_blocks = m_pad / LANES;
        let mut u: Vec<f64> = (0..m)
            .map(|j| {
                if j + 1 == m {
                    rating
                } else {
                    -rating + 2.0 * rating * j as f64 / (m - 1) as f64
                }
            })
            .collect();
        u.resize(m_pad, 0.0);
        let n = grid.n;
        let b = &plant.battery;
        let a = &plant.aging;
        let zrt = a.p.z * a.gas_constant * a.p.temp_k;
        let base = StepCoeffs {
            p_d_w: 0.0,
            voc_v: 0.0,
            voc2: 0.0,
            four_r: 4.0 * b.r_ohm,
            r_ohm: b.r_ohm,
            a_deg: plant.cost.battery_asset_cny / plant.cost.eol_loss * a.p.coeff / b.np as f64
                * plant.ts_s
                / 3600.0
                * a.p.q_ref.powf(a.p.q_ref_exponent)
                * a.p.rate_multiplier,
            e0: -a.p.activation_j_mol / zrt,
            e1: a.p.c_rate_j_mol / b.q_ah / zrt,
            ce: plant.cost.electricity_cny_kwh * plant.ts_s / 3.6e6,
            exact_law: b.law == CurrentLaw::Exact,
        };
        let size = n * m_pad;
        let mut t = BlockTables {
            bus_w: vec![0.0; size],
            pen: vec![BIG; size],
            pen_term: vec![BIG; size],
            lo: vec![0; size],
            w1: vec![0.0; size],
        };
        let mut blk_bus_min = vec![f64::INFINITY; n_blocks];
        let mut blk_bus_max = vec![f64::NEG_INFINITY; n_blocks];
        let mut blk_first = vec![u32::MAX; n * n_blocks];
        let mut blk_last = vec![u32::MAX; n * n_blocks];
        let mut blk_term = vec![false; n * n_blocks];
        for i in 0..n {
            let soc = grid.node(i);
            for (j, &uj) in u.iter().enumerate().take(m) {
                let o = i * m_pad + j;
                let bb = j / LANES;
                // The SC side from the plant's own functions (MODEL.md §5, §6).
                let i_sc = sc.current_a(soc, uj);
                let bus = plant.dcdc.bus_power_w(sc.terminal_power_w(i_sc, uj));
                t.bus_w[o] = bus;
                blk_bus_min[bb] = blk_bus_min[bb].min(bus);
                blk_bus_max[bb] = blk_bus_max[bb].max(bus);
                let Ok((next, _, _)) = plant.sc_side(soc, uj) else {
                    continue;
                };
                let Some((lo, w)) = grid.locate(next) else {
                    continue;
                };
                t.pen[o] = 0.0;
                t.lo[o] = lo as u32;
                t.w1[o] = w;
                let nb = i * n_blocks + bb;
                if blk_first[nb] == u32::MAX {
                    blk_first[nb] = o as u32;
                }
                blk_last[nb] = o as u32;
                if (next - dp.soc_final).abs() <= dp.soc_final_tol {
                    t.pen_term[o] = 0.0;
                    blk_term[nb] = true;
                }
            }
        }
        let q = n * n_blocks;
        let (mut sfx_lo, mut sfx_hi) = (vec![u32::MAX; q], vec![0u32; q]);
        let (mut pfx_lo, mut pfx_hi) = (vec![u32::MAX; q], vec![0u32; q]);
        for i in 0..n {
            // per block: the node range of its own feasible controls
            let mut own = vec![(u32::MAX, 0u32); n_blocks];
            for j in 0..m {
                let o = i * m_pad + j;
                if t.pen[o] == 0.0 {
                    let e = &mut own[j / LANES];
                    e.0 = e.0.min(t.lo[o]);
                    e.1 = e.1.max((t.lo[o] + 1).min(n as u32 - 1));
                }
            }
            let mut acc = (u32::MAX, 0u32);
            for bb in (0..n_blocks).rev() {
                acc = (acc.0.min(own[bb].0), acc.1.max(own[bb].1));
                (sfx_lo[i * n_blocks + bb], sfx_hi[i * n_blocks + bb]) = acc;
            }
            let mut acc = (u32::MAX, 0u32);
            for bb in 0..n_blocks {
                acc = (acc.0.min(own[bb].0), acc.1.max(own[bb].1));
                (pfx_lo[i * n_blocks + bb], pfx_hi[i * n_blocks + bb]) = acc;
            }
        }
        let (mut blk_fl, mut blk_fw) = (vec![0u32; q], vec![0.0; q]);
        let (mut blk_ll, mut blk_lw) = (vec![0u32; q], vec![0.0; q]);
        let mut blk_pen = vec![BIG; q];
        for k in 0..q {
            if blk_first[k] != u32::MAX {
                let (f, l) = (blk_first[k] as usize, blk_last[k] as usize);
                (blk_fl[k], blk_fw[k]) = (t.lo[f], t.w1[f]);
                (blk_ll[k], blk_lw[k]) = (t.lo[l], t.w1[l]);
                blk_pen[k] = 0.0;
            }
        }
        Ok(HessProblem {
            plant,
            sc,
            grid,
            u,
            m,
            m_pad,
            n_blocks,
            p_d_w,
            voc_v,
            base,
            tables: t,
            blk_bus_min,
            blk_bus_max,
            blk_first,
            blk_last,
            blk_fl,
            blk_fw,
            blk_ll,
            blk_lw,
            blk_pen,
            blk_term,
            sfx_lo,
            sfx_hi,
            pfx_lo,
            pfx_hi,
            soc_final: dp.soc_final,
            soc_final_tol: dp.soc_final_tol,
            mode,
            isa: Isa::detect(),
            zeros: vec![0.0; n + 1],
            lbj_all: OnceLock::new(),
        })
    }

    /// Use instruction set `isa`, capped at what the CPU supports (so never unsafe).
    pub fn set_isa(&mut self, isa: Isa) {
        let rank = |i: Isa| match i {
            Isa::Portable => 0,
            Isa::Avx2 => 1,
            Isa::Avx512 => 2,
        };
        let best = Isa::detect_unrestricted();
        self.isa = if rank(isa) <= rank(best) { isa } else { best };
    }

    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// The control values [W] (without padding).
    pub fn controls_w(&self) -> &[f64] {
        &self.u[..self.m]
    }

    pub fn voc_v(&self) -> &[f64] {
        &self.voc_v
    }

    /// The step coefficients of step k.
    pub fn coeffs(&self, k: usize) -> StepCoeffs {
        let voc = self.voc_v[k];
        StepCoeffs {
            p_d_w: self.p_d_w[k],
            voc_v: voc,
            voc2: voc * voc,
            ..self.base
        }
    }

    /// Stage cost and exact next state through the fast kernel's arithmetic (for the
    /// kernel-vs-plant agreement test): `None` if infeasible.
    pub fn kernel_stage(&self, k: usize, x: f64, u_w: f64) -> Option<(f64, f64)> {
        let c = self.coeffs(k);
        let (bus, next) = self.sc_side_lane(x, u_w)?;
        let j = stage_cost(&c, c.p_d_w - bus, u_w);
        (j < INFEASIBLE).then_some((j, next))
    }

    /// The SC side at a continuous state, the arithmetic of [`Plant::sc_side`] without its
    /// error plumbing: (bus power, next SoC), `None` outside the limits of MODEL.md §5.
    #[inline(always)]
    fn sc_side_lane(&self, x: f64, u: f64) -> Option<(f64, f64)> {
        let sc = &self.sc;
        let i_sc = sc.current_a(x, u);
        let bus = self.plant.dcdc.bus_power_w(sc.terminal_power_w(i_sc, u));
        let sq = sc.soc_sq_next(x, u, self.plant.ts_s);
        let ok = u.abs() <= self.plant.dcdc.rating_w
            && sq >= sc.soc_min * sc.soc_min
            && sq <= sc.soc_max * sc.soc_max
            && i_sc.abs() <= sc.i_max_a;
        ok.then(|| (bus, sq.sqrt()))
    }

    /// Lower bound of J_k over the controls of each block, whose battery powers lie in [lo, hi] (the range
    /// of P_d − bus over the block); evaluated lane-wise over the blocks.
    ///
    /// Every SC loss is ≥ 0, so u ≥ h(bus) with h the lossless inverse of the converter (bus/η
    /// discharging, η·bus charging), and J = C_deg(P) + ce·(P_int(P) + u) ≥ C_deg(P) + E(P) with
    /// E(P) = ce·(P_int(P) + h(P_d − P)). C_deg is smallest at the P closest to 0 (|I| grows with
    /// |P|); E is convex (P_int convex, h(P_d − P) convex with the kink at P = P_d), minimised
    /// where P_int'(P) equals the slope of h. Both minima are closed forms; their sum bounds J.
    ///
    /// Blocks wholly beyond the pack limit get BIG.
    #[inline(always)]
    fn lb_stages(&self, c: &StepCoeffs) -> Vec<f64> {
        let nb = self.n_blocks;
        let eta = self.plant.dcdc.efficiency;
        let p_max = c.voc2 / c.four_r;
        let stationary = |s: f64| {
            if c.exact_law {
                c.voc2 * (1.0 - 1.0 / (s * s)) / c.four_r
            } else {
                (s - 1.0) * c.voc2 / (2.0 * c.r_ohm)
            }
        };
        let (p1, p2) = (stationary(1.0 / eta), stationary(eta));
        let p_min = if p1 <= c.p_d_w {
            p1
        } else if p2 >= c.p_d_w {
            p2
        } else {
            c.p_d_w
        };
        // points per block: [deg at P closest to 0, E at clamp(p_min), E at lo, E at hi]
        let mut pts = vec![0.0; 4 * nb];
        let mut valid = vec![false; nb];
        for b in 0..nb {
            let lo = c.p_d_w - self.blk_bus_max[b];
            let hi = (c.p_d_w - self.blk_bus_min[b]).min(p_max);
            valid[b] = !(lo.is_nan() || hi.is_nan() || lo > hi);
            let (lo, hi) = if valid[b] { (lo, hi) } else { (0.0, 0.0) };
            pts[4 * b] = 0f64.clamp(lo, hi);
            pts[4 * b + 1] = p_min.clamp(lo, hi);
            pts[4 * b + 2] = lo;
            pts[4 * b + 3] = hi;
        }
        let mut deg = vec![0.0; 4 * nb];
        let mut ele = vec![0.0; 4 * nb];
        for q in 0..4 * nb {
            let p = pts[q];
            let disc = c.voc2 - c.four_r * p;
            let sq = disc.max(0.0).sqrt();
            let i = if c.exact_law {
                2.0 * p / (c.voc_v + sq)
            } else {
                p / c.voc_v
            };
            let ai = i.abs();
            let d = c.a_deg * ai * super::kernel::exp_poly(c.e0 + c.e1 * ai);
            let bus = c.p_d_w - p;
            let h = if bus >= 0.0 { bus / eta } else { bus * eta };
            let e = c.ce * ((p + i * i * c.r_ohm) + h);
            let ok = disc >= 0.0;
            deg[q] = if ok { d } else { BIG };
            ele[q] = if ok { e } else { f64::INFINITY };
        }
        (0..nb)
            .map(|b| {
                let e = ele[4 * b + 1].min(ele[4 * b + 2]).min(ele[4 * b + 3]);
                if valid[b] && e.is_finite() {
                    deg[4 * b] + e
                } else {
                    BIG
                }
            })
            .collect()
    }

    /// Tangents of g(P) = C_deg(P) + ce·P_bat,int(P) (J = g(P_bat) + ce·u, MODEL.md §4, §7, §8)
    /// at the middle of each block's battery-power range. For P ≥ 0 the current I(P) is convex
    /// and increasing (I'' = 2R/D^{3/2} > 0 for the exact law, linear otherwise), C_deg is convex
    /// and increasing in I ≥ 0 and P_int = P + I²R is convex, so g is convex on [0, P_max] and
    /// lies above every tangent: a per-control lower bound of J with no square root or exp.
    fn tangents(&self, s: &mut HessStep) {
        let c = &s.c;
        let nb = self.n_blocks;
        let p_max = c.voc2 / c.four_r;
        let rating = self.plant.dcdc.rating_w;
        s.tan_p0 = vec![0.0; nb];
        s.tan_g0 = vec![0.0; nb];
        s.tan_g1 = vec![f64::NAN; nb];
        s.tan_scale = vec![0.0; nb];
        for b in 0..nb {
            let lo = c.p_d_w - self.blk_bus_max[b];
            let hi = (c.p_d_w - self.blk_bus_min[b]).min(p_max);
            if !(lo >= 0.0 && hi >= lo) {
                continue;
            }
            let p0 = 0.5 * (lo + hi);
            let d = c.voc2 - c.four_r * p0;
            if d.is_nan() || d <= 0.0 {
                continue;
            }
            let sq = d.sqrt();
            let (i, di) = if c.exact_law {
                (2.0 * p0 / (c.voc_v + sq), 1.0 / sq)
            } else {
                (p0 / c.voc_v, 1.0 / c.voc_v)
            };
            let ex = (c.e0 + c.e1 * i).exp();
            let g0 = c.a_deg * i * ex + c.ce * (p0 + i * i * c.r_ohm);
            let g1 = c.a_deg * ex * (1.0 + c.e1 * i) * di + c.ce * (1.0 + 2.0 * i * c.r_ohm * di);
            s.tan_p0[b] = p0;
            s.tan_g0[b] = g0;
            s.tan_g1[b] = g1;
            s.tan_scale[b] = g0.abs() + (g1 * (hi - lo)).abs() + c.ce * rating;
        }
    }

    /// Whether block `b` at node `i` may hold a value ≤ `cut`, by the tangent bound of
    /// [`Self::tangents`] plus the exact interpolated cost-to-go of each control.
    #[inline(always)]
    fn tangent_admits(&self, s: &HessStep, v: &[f64], i: usize, b: usize, cut: f64) -> bool {
        let g1 = s.tan_g1[b];
        if g1.is_nan() {
            return true;
        }
        let o = i * self.m_pad + b * LANES;
        let t = &self.tables;
        let bus: &[f64; LANES] = t.bus_w[o..o + LANES].try_into().unwrap();
        let pen: &[f64; LANES] = t.pen[o..o + LANES].try_into().unwrap();
        let lo: &[u32; LANES] = t.lo[o..o + LANES].try_into().unwrap();
        let w1: &[f64; LANES] = t.w1[o..o + LANES].try_into().unwrap();
        let u: &[f64; LANES] = self.u[b * LANES..(b + 1) * LANES].try_into().unwrap();
        let (g0, p0, ce, pd) = (s.tan_g0[b], s.tan_p0[b], s.c.ce, s.c.p_d_w);
        let mut m = f64::INFINITY;
        for l in 0..LANES {
            let k = lo[l] as usize;
            let vv = (1.0 - w1[l]) * v[k] + w1[l] * v[k + 1];
            let val = g0 + g1 * ((pd - bus[l]) - p0) + ce * u[l] + pen[l] + vv;
            m = m.min(val);
        }
        m <= cut + PRUNE_SLACK * (s.tan_scale[b] + cut.abs())
    }

    /// Range minimum of the next cost-to-go over nodes [a, b].
    #[inline(always)]
    fn rmq(&self, s: &HessStep, a: usize, b: usize) -> f64 {
        let n = self.grid.n;
        let len = b - a + 1;
        let l = (usize::BITS - 1 - len.leading_zeros()) as usize;
        s.rmq[l * n + a].min(s.rmq[l * n + b + 1 - (1 << l)])
    }

    /// Lower bound of the cost-to-go part of block `b` at node `i`.
    #[inline(always)]
    fn lbv_node(&self, s: &HessStep, i: usize, b: usize) -> f64 {
        let nb = i * self.n_blocks + b;
        if s.v_next.is_none() {
            return if self.blk_term[nb] { 0.0 } else { BIG };
        }
        let (first, last) = (self.blk_first[nb], self.blk_last[nb]);
        if first == u32::MAX {
            return BIG;
        }
        // The next state falls from the first feasible control to the last; the interpolated
        // cost-to-go is piecewise linear in it, so its minimum over the block is at an end or at a
        // node in between.
        let v = s.v_next.as_deref().unwrap_or(&self.zeros);
        let t = &self.tables;
        let (fa, la) = (first as usize, last as usize);
        let (lo_a, lo_z) = (t.lo[fa] as usize, t.lo[la] as usize);
        let ends = interp(v, lo_a, t.w1[fa]).min(interp(v, lo_z, t.w1[la]));
        if lo_z < lo_a {
            ends.min(self.rmq(s, lo_z + 1, lo_a))
        } else {
            ends
        }
    }

    #[inline(always)]
    fn eval_node_block<const EXACT: bool>(
        &self,
        s: &HessStep,
        v: &[f64],
        i: usize,
        b: usize,
        best: &mut (f64, u32),
    ) {
        let mut out = [0.0; LANES];
        let o = i * self.m_pad + b * LANES;
        let u = &self.u[b * LANES..(b + 1) * LANES];
        eval_block_tables::<EXACT>(&s.c, &self.tables, o, u, v, s.v_next.is_none(), &mut out);
        fold_best(&out, b, best);
    }

    #[inline(always)]
    fn node_best<const EXACT: bool>(&self, s: &HessStep, i: usize) -> (f64, u32) {
        const MAX_BLOCKS: usize = 64;
        let v: &[f64] = s.v_next.as_deref().unwrap_or(&self.zeros);
        let mut best = (f64::INFINITY, 0u32);
        let nb = self.n_blocks;
        if self.mode == KernelMode::Exhaustive || nb > MAX_BLOCKS {
            for b in 0..nb {
                self.eval_node_block::<EXACT>(s, v, i, b, &mut best);
            }
            return (best.0.min(BIG), best.1);
        }
        if s.v_next.is_some() {
            if let Some(r) = self.node_best_scan::<EXACT>(s, v, i) {
                return r;
            }
        }
        let mut lb = [0.0f64; MAX_BLOCKS];
        if s.v_next.is_none() {
            for (b, l) in lb.iter_mut().enumerate().take(nb) {
                *l = s.lbj[b] + self.lbv_node(s, i, b);
            }
        } else {
            // lbv_node's bound from the structure-of-arrays copy (same operands, same value)
            let q0 = i * nb;
            let fl = &self.blk_fl[q0..q0 + nb];
            let fw = &self.blk_fw[q0..q0 + nb];
            let ll = &self.blk_ll[q0..q0 + nb];
            let lw = &self.blk_lw[q0..q0 + nb];
            let pen = &self.blk_pen[q0..q0 + nb];
            for b in 0..nb {
                let (a, z) = (fl[b] as usize, ll[b] as usize);
                let mut m = interp(v, a, fw[b]).min(interp(v, z, lw[b]));
                for &vk in &v[z + 1..=a.max(z)] {
                    m = m.min(vk);
                }
                lb[b] = s.lbj[b] + m + pen[b];
            }
        }
        let mut first = (f64::INFINITY, 0);
        for (b, &l) in lb.iter().enumerate().take(nb) {
            if l < first.0 {
                first = (l, b);
            }
        }
        self.eval_node_block::<EXACT>(s, v, i, first.1, &mut best);
        let cut = best.0 + PRUNE_SLACK * best.0.abs();
        let mut list = [0u8; MAX_BLOCKS];
        let mut n_list = 0;
        for (b, &l) in lb.iter().enumerate().take(nb) {
            if b != first.1 && l <= cut {
                list[n_list] = b as u8;
                n_list += 1;
            }
        }
        let terminal = s.v_next.is_none();
        self.eval_survivors::<EXACT>(s, v, i, &list[..n_list], terminal, &mut best);
        s.guess.set(best.1 / LANES as u32);
        (best.0.min(BIG), best.1)
    }

    /// The full bound of block `b` at the node whose (node, block) entries start at `q0`.
    #[inline(always)]
    fn lb_block(&self, s: &HessStep, v: &[f64], q0: usize, b: usize) -> f64 {
        let q = q0 + b;
        let (a, z) = (self.blk_fl[q] as usize, self.blk_ll[q] as usize);
        let mut m = interp(v, a, self.blk_fw[q]).min(interp(v, z, self.blk_lw[q]));
        for &vk in &v[z + 1..=a.max(z)] {
            m = m.min(vk);
        }
        s.lbj[b] + m + self.blk_pen[q]
    }

    /// Evaluate the surviving blocks `list` of node `i` and fold them into `best`. The survivors
    /// are evaluated in chunks without re-testing the bound in between, so the evaluations are
    /// independent and overlap in the pipeline.
    #[inline(always)]
    fn eval_survivors<const EXACT: bool>(
        &self,
        s: &HessStep,
        v: &[f64],
        i: usize,
        list: &[u8],
        terminal: bool,
        best: &mut (f64, u32),
    ) {
        const CHUNK: usize = 4;
        let mut vals = [[0.0f64; LANES]; CHUNK];
        for chunk in list.chunks(CHUNK) {
            for (q, &b) in chunk.iter().enumerate() {
                let b = b as usize;
                let o = i * self.m_pad + b * LANES;
                let u = &self.u[b * LANES..(b + 1) * LANES];
                eval_block_tables::<EXACT>(&s.c, &self.tables, o, u, v, terminal, &mut vals[q]);
            }
            for (q, &b) in chunk.iter().enumerate() {
                fold_best(&vals[q], b as usize, best);
            }
        }
    }

    /// [`Self::node_best`] before the last step, scanning outward from the block of the previous
    /// node's best control: each block's own bound is computed only while the bound of all
    /// blocks beyond it (min of their J bounds + min of the cost-to-go over every node they
    /// reach) is still within the incumbent; blocks within are evaluated at once, so the
    /// incumbent improves as the scan goes. Exact: a block is dropped only if a lower bound of
    /// all its values exceeds a value that is attained. `None` without a feasible guess.
    #[inline(always)]
    fn node_best_scan<const EXACT: bool>(
        &self,
        s: &HessStep,
        v: &[f64],
        i: usize,
    ) -> Option<(f64, u32)> {
        let nb = self.n_blocks;
        let g = s.guess.get() as usize;
        if g >= nb {
            return None;
        }
        let mut best = (f64::INFINITY, 0u32);
        self.eval_node_block::<EXACT>(s, v, i, g, &mut best);
        if best.0 >= INFEASIBLE {
            return None;
        }
        let q0 = i * nb;
        let lbv = |b: usize| self.lb_block(s, v, q0, b);
        let range_min = |lo: u32, hi: u32| {
            if lo > hi {
                BIG
            } else {
                self.rmq(s, lo as usize, hi as usize)
            }
        };
        // The survivors are collected against the guess's value and evaluated afterwards, so
        // that their evaluations are independent and overlap in the pipeline.
        let cut = best.0 + PRUNE_SLACK * best.0.abs();
        const MAX_BLOCKS: usize = 64;
        let mut list = [0u8; MAX_BLOCKS];
        let mut n_list = 0;
        for b in g + 1..nb {
            let q = q0 + b;
            if s.sfx_j[b] + range_min(self.sfx_lo[q], self.sfx_hi[q]) > cut {
                break;
            }
            if lbv(b) <= cut && self.tangent_admits(s, v, i, b, cut) {
                list[n_list] = b as u8;
                n_list += 1;
            }
        }
        for b in (0..g).rev() {
            let q = q0 + b;
            if s.pfx_j[b] + range_min(self.pfx_lo[q], self.pfx_hi[q]) > cut {
                break;
            }
            if lbv(b) <= cut && self.tangent_admits(s, v, i, b, cut) {
                list[n_list] = b as u8;
                n_list += 1;
            }
        }
        self.eval_survivors::<EXACT>(s, v, i, &list[..n_list], false, &mut best);
        s.guess.set(best.1 / LANES as u32);
        Some((best.0.min(BIG), best.1))
    }

    /// The values of one block at a continuous state `x` (forward pass).
    #[inline(always)]
    fn eval_block_at(&self, s: &HessStep, x: f64, b: usize, out: &mut [f64; LANES]) {
        // Branch-free restatement of `sc_side_lane` + `Grid::locate` + `interp` per lane (same
        // operations in the same order, so the same bits), so the lanes vectorise.
        let v: &[f64] = s.v_next.as_deref().unwrap_or(&self.zeros);
        let terminal = s.v_next.is_none();
        let sc = &self.sc;
        let (rating, eta, ts) = (
            self.plant.dcdc.rating_w,
            self.plant.dcdc.efficiency,
            self.plant.ts_s,
        );
        let den = sc.capacitance_f * sc.v_max * sc.v_max;
        let (smin2, smax2) = (sc.soc_min * sc.soc_min, sc.soc_max * sc.soc_max);
        let g = self.grid;
        let (n, h) = (g.n, g.step());
        let node = |i: usize| {
            if i + 1 == n {
                g.hi
            } else {
                g.lo + i as f64 * h
            }
        };
        let u: &[f64; LANES] = self.u[b * LANES..(b + 1) * LANES].try_into().unwrap();
        for l in 0..LANES {
            let u = u[l];
            let i_sc = u / (x * sc.v_max);
            let p_sc = u - i_sc * i_sc * sc.r_ohm;
            let bus = if p_sc >= 0.0 { eta * p_sc } else { p_sc / eta };
            let sq = x * x - 2.0 * u * ts / den;
            let ok = (b * LANES + l) < self.m
                && u.abs() <= rating
                && sq >= smin2
                && sq <= smax2
                && i_sc.abs() <= sc.i_max_a;
            let next = sq.max(0.0).sqrt();
            let tail = if terminal {
                if (next - self.soc_final).abs() <= self.soc_final_tol {
                    0.0
                } else {
                    BIG
                }
            } else {
                let pos = (next - g.lo) / h;
                let near = ((pos + 0.5) as usize).min(n - 1);
                let snapped = (next - node(near)).abs() <= super::engine::SNAP;
                let lo_i = (pos as usize).min(n - 2);
                let w = ((next - node(lo_i)) / (node(lo_i + 1) - node(lo_i))).clamp(0.0, 1.0);
                let (lo, w) = if snapped { (near, 0.0) } else { (lo_i, w) };
                interp(v, lo, w)
            };
            let total = (stage_cost(&s.c, s.c.p_d_w - bus, u) + tail).min(BIG);
            out[l] = if ok { total } else { BIG };
        }
    }

    /// Lower bound of block `b`'s cost-to-go part at a continuous state `x`: the exact next
    /// states of the block's controls lie between those of its first and last control.
    fn lbv_at(&self, s: &HessStep, x: f64, b: usize) -> f64 {
        self.lbv_range(s, x, b * LANES, ((b + 1) * LANES).min(self.m) - 1)
    }

    /// The same for the controls j0..=j1.
    fn lbv_range(&self, s: &HessStep, x: f64, j0: usize, j1: usize) -> f64 {
        let ts = self.plant.ts_s;
        let (smin2, smax2) = (self.sc.soc_min.powi(2), self.sc.soc_max.powi(2));
        let sq_hi = self.sc.soc_sq_next(x, self.u[j0], ts);
        let sq_lo = self.sc.soc_sq_next(x, self.u[j1], ts);
        if sq_hi < smin2 || sq_lo > smax2 {
            return BIG;
        }
        let next_lo = sq_lo.max(smin2).sqrt();
        let next_hi = sq_hi.min(smax2).sqrt();
        match &s.v_next {
            None => {
                let ok = next_hi >= self.soc_final - self.soc_final_tol - 1e-12
                    && next_lo <= self.soc_final + self.soc_final_tol + 1e-12;
                if ok {
                    0.0
                } else {
                    BIG
                }
            }
            Some(v) => {
                // V_interp is piecewise linear: its minimum over [next_lo, next_hi] is at an end
                // or at a node inside.
                let (Some((a, wa)), Some((z, wz))) =
                    (self.grid.locate(next_lo), self.grid.locate(next_hi))
                else {
                    return BIG;
                };
                let ends = interp(v, a, wa).min(interp(v, z, wz));
                if a < z {
                    ends.min(self.rmq(s, a + 1, z))
                } else {
                    ends
                }
            }
        }
    }

    #[inline(always)]
    fn best_at_state(&self, s: &HessStep, x: f64, hint: u32) -> (f64, u32) {
        let mut best = (f64::INFINITY, 0u32);
        let mut out = [0.0; LANES];
        let mut eval = |b: usize, best: &mut (f64, u32)| {
            self.eval_block_at(s, x, b, &mut out);
            fold_best(&out, b, best);
        };
        const MAX_GUIDED: usize = 64;
        let g = hint as usize / LANES;
        if self.mode == KernelMode::Pruned && g < self.n_blocks && self.n_blocks <= MAX_GUIDED {
            // The hinted block first; its value prunes blocks on the cheap bound J bound + the
            // bound of the cost-to-go over every control, before their own bound is computed.
            eval(g, &mut best);
            let cut = if best.0 < INFEASIBLE {
                best.0 + PRUNE_SLACK * best.0.abs()
            } else {
                f64::INFINITY
            };
            let vr = self.lbv_range(s, x, 0, self.m - 1);
            let mut lbs = [0.0f64; MAX_GUIDED];
            let mut list = [0u8; MAX_GUIDED];
            let mut n_list = 0;
            let mut first = (f64::INFINITY, usize::MAX);
            for (b, &lj) in s.lbj.iter().enumerate().take(self.n_blocks) {
                if b == g || lj + vr > cut {
                    continue;
                }
                let l = lj + self.lbv_at(s, x, b);
                if l <= cut {
                    lbs[b] = l;
                    list[n_list] = b as u8;
                    n_list += 1;
                    if l < first.0 {
                        first = (l, b);
                    }
                }
            }
            if n_list > 0 {
                eval(first.1, &mut best);
                for &b in &list[..n_list] {
                    let b = b as usize;
                    if b != first.1 && lbs[b] <= best.0 + PRUNE_SLACK * best.0.abs() {
                        eval(b, &mut best);
                    }
                }
            }
            return (best.0.min(BIG), best.1);
        }
        if self.mode == KernelMode::Exhaustive {
            for b in 0..self.n_blocks {
                eval(b, &mut best);
            }
        } else {
            const MAX_BLOCKS: usize = 64;
            if self.n_blocks > MAX_BLOCKS {
                for b in 0..self.n_blocks {
                    eval(b, &mut best);
                }
                return (best.0.min(BIG), best.1);
            }
            let mut lbs = [0.0f64; MAX_BLOCKS];
            let mut first = (f64::INFINITY, 0);
            for (b, l) in lbs.iter_mut().enumerate().take(self.n_blocks) {
                *l = s.lbj[b] + self.lbv_at(s, x, b);
                if *l < first.0 {
                    first = (*l, b);
                }
            }
            let first = first.1;
            eval(first, &mut best);
            for (b, &lb) in lbs.iter().enumerate().take(self.n_blocks) {
                if b != first && lb <= best.0 + PRUNE_SLACK * best.0.abs() {
                    eval(b, &mut best);
                }
            }
        }
        (best.0.min(BIG), best.1)
    }
}

/// Fold the values of block `b` into `best`: smaller value wins, ties to the smaller control.
#[inline(always)]
fn fold_best(out: &[f64; LANES], b: usize, best: &mut (f64, u32)) {
    for (l, &val) in out.iter().enumerate() {
        let j = (b * LANES + l) as u32;
        if val < best.0 || (val == best.0 && j < best.1) {
            *best = (val, j);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
unsafe fn node_best_avx512<const EXACT: bool>(
    p: &HessProblem,
    s: &HessStep,
    i: usize,
) -> (f64, u32) {
    p.node_best::<EXACT>(s, i)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn node_best_avx2<const EXACT: bool>(p: &HessProblem, s: &HessStep, i: usize) -> (f64, u32) {
    p.node_best::<EXACT>(s, i)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn best_at_state_avx2(p: &HessProblem, s: &HessStep, x: f64, hint: u32) -> (f64, u32) {
    p.best_at_state(s, x, hint)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn lb_stages_avx2(p: &HessProblem, c: &StepCoeffs) -> Vec<f64> {
    p.lb_stages(c)
}

impl Problem for HessProblem<'_> {
    type Step = HessStep;

    fn grid(&self) -> Grid {
        self.grid
    }
    fn n_controls(&self) -> usize {
        self.m
    }
    fn n_steps(&self) -> usize {
        self.p_d_w.len()
    }

    /// The scalar plant step at V_oc(k) (MODEL.md §4–§8).
    fn stage(&self, k: usize, x: f64, j: usize) -> Option<(f64, f64)> {
        let state = PlantState {
            soc_bat: self.plant.battery.soc0,
            soc_sc: x,
            q_loss: self.plant.aging.p.q_loss0,
        };
        self.plant
            .step_at(self.voc_v[k], &state, self.u[j], self.p_d_w[k])
            .ok()
            .map(|o| (o.cost_cny(), o.soc_sc_next))
    }

    fn terminal(&self, x: f64) -> Option<f64> {
        ((x - self.soc_final).abs() <= self.soc_final_tol).then_some(0.0)
    }

    fn prepare(&self, k: usize, v_next: Option<&[f64]>) -> HessStep {
        let c = self.coeffs(k);
        let mut s = HessStep {
            k,
            c,
            v_next: v_next.map(|v| v.to_vec()),
            lbj: Vec::new(),
            rmq: Vec::new(),
            sfx_j: Vec::new(),
            pfx_j: Vec::new(),
            guess: Cell::new(u32::MAX),
            tan_p0: Vec::new(),
            tan_g0: Vec::new(),
            tan_g1: Vec::new(),
            tan_scale: Vec::new(),
        };
        if self.mode != KernelMode::Pruned {
            return s;
        }
        let nb = self.n_blocks;
        let all = self.lbj_all.get_or_init(|| {
            let mut all = Vec::with_capacity(self.p_d_w.len() * nb);
            for k in 0..self.p_d_w.len() {
                let c = self.coeffs(k);
                all.extend(match self.isa {
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: Isa::detect() returned Avx2 or better only after checking AVX2.
                    Isa::Avx512 | Isa::Avx2 => unsafe { lb_stages_avx2(self, &c) },
                    _ => self.lb_stages(&c),
                });
            }
            all
        });
        s.lbj = all[k * nb..(k + 1) * nb].to_vec();
        let mut acc = f64::INFINITY;
        let mut sfx: Vec<f64> = (s.lbj.iter().rev())
            .map(|&l| {
                acc = acc.min(l);
                acc
            })
            .collect();
        sfx.reverse();
        acc = f64::INFINITY;
        let pfx: Vec<f64> = (s.lbj.iter())
            .map(|&l| {
                acc = acc.min(l);
                acc
            })
            .collect();
        (s.sfx_j, s.pfx_j) = (sfx, pfx);
        self.tangents(&mut s);
        if let Some(v) = &s.v_next {
            let n = self.grid.n;
            let levels = (usize::BITS - n.leading_zeros()) as usize;
            let mut st = vec![BIG; levels * n];
            st[..n].copy_from_slice(&v[..n]);
            for l in 1..levels {
                let half = 1 << (l - 1);
                for a in 0..n {
                    let r = if a + half < n {
                        st[(l - 1) * n + a + half]
                    } else {
                        BIG
                    };
                    st[l * n + a] = st[(l - 1) * n + a].min(r);
                }
            }
            s.rmq = st;
        }
        s
    }

    fn best_at_node(&self, s: &HessStep, i: usize) -> (f64, u32) {
        if self.mode == KernelMode::Scalar {
            return reference_best(self, s.k, self.grid.node(i), s.v_next.as_deref());
        }
        let exact = s.c.exact_law;
        match self.isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: Isa::detect() returned Avx512 only after checking these features.
            Isa::Avx512 => unsafe {
                if exact {
                    node_best_avx512::<true>(self, s, i)
                } else {
                    node_best_avx512::<false>(self, s, i)
                }
            },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: Isa::detect() returned Avx2 only after checking the feature.
            Isa::Avx2 => unsafe {
                if exact {
                    node_best_avx2::<true>(self, s, i)
                } else {
                    node_best_avx2::<false>(self, s, i)
                }
            },
            _ => {
                if exact {
                    self.node_best::<true>(s, i)
                } else {
                    self.node_best::<false>(s, i)
                }
            }
        }
    }

    fn best_at(&self, s: &HessStep, x: f64) -> (f64, u32) {
        self.best_at_hint(s, x, u32::MAX)
    }

    fn best_at_hint(&self, s: &HessStep, x: f64, hint: u32) -> (f64, u32) {
        if self.mode == KernelMode::Scalar {
            return reference_best(self, s.k, x, s.v_next.as_deref());
        }
        match self.isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: Isa::detect() returned Avx2 or better only after checking AVX2.
            Isa::Avx512 | Isa::Avx2 => unsafe { best_at_state_avx2(self, s, x, hint) },
            _ => self.best_at_state(s, x, hint),
        }
    }
}
