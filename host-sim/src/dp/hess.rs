//! The HESS problem of MODEL.md §10 on the generic engine: state SoC_sc on `dp.soc_points` nodes
//! over the SC window, control u on `dp.control_points` points over ±rating, stage cost J_k from
//! the plant step at V_oc(k) of the battery-only run of the same vehicle (SC mass included),
//! terminal set |SoC_sc,N − soc_final| ≤ soc_final_tol on the exact next state.
//!
//! Fast path: everything independent of k (SC side, next-state interpolation, feasibility) is
//! precomputed once per candidate; per step only the battery side runs, in blocks of
//! [`LANES`] controls with run-time selected AVX-512 / AVX2 / portable code, and blocks whose
//! lower bound exceeds the best value found are skipped (exact branch and bound, cheapest bound
//! first: the energy-price bound of `HessProblem::step_price` per block, then per lane the
//! first-order J bound of `HessProblem::lb_controls` at the node plus the exact interpolated
//! cost-to-go). Nodes whose every reachable next state is infeasible skip the search.

use super::engine::{interp, reference_best, Grid, Problem, BIG, INFEASIBLE};
use super::kernel::{
    eval_block_tables, exp_poly, stage_cost, stage_cost_law, BlockTables, StepCoeffs, LANES,
};
use crate::config::{AgingMode, CurrentLaw, DpConfig};
use crate::plant::supercap::ScPack;
use crate::plant::{Plant, PlantState};
use anyhow::{bail, Result};
use serde::Serialize;
use std::cell::{OnceCell, RefCell};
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

/// Regions of nodes with a price of their own in the backward pass, and the most nodes a
/// region's next states may span for it to get one (see `price_tables`).
const REGIONS: usize = 8;
const MAX_REACH: usize = 48;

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
    /// Per control: range of the bus power over every node (padding: ±∞).
    ctl_bus_min: Vec<f64>,
    ctl_bus_max: Vec<f64>,
    /// Per control: 1 / (bus_max − bus_min), 0 where the range is empty.
    ctl_inv_width: Vec<f64>,
    /// Per (node, block): 0 if some control is SC-feasible, else BIG.
    blk_pen: Vec<f64>,
    /// Per node: interpolation data and squared next state of its first (`f`, highest next
    /// state) and last (`l`) SC-feasible control, the sparse-table offsets of the nodes strictly
    /// between them (or the table's BIG sentinel), SoC², and whether any control is feasible.
    node_fl: Vec<u32>,
    node_fw: Vec<f64>,
    node_ll: Vec<u32>,
    node_lw: Vec<f64>,
    node_nf2: Vec<f64>,
    node_nl2: Vec<f64>,
    node_o1: Vec<u32>,
    node_o2: Vec<u32>,
    node_x2: Vec<f64>,
    node_ok: Vec<bool>,
    /// Per control: Δ = SoC² − SoC_next² = 2·u·Ts/(C·V_max²) (MODEL.md §5), the same at every
    /// node, rounded as in [`ScPack::soc_sq_next`] (the forward pass subtracts it from SoC², bit
    /// for bit that function; the energy-price bounds use it as Δ).
    ctl_dsq: Vec<f64>,
    /// Per (node, block): some control is feasible and ends in the terminal set.
    blk_term: Vec<bool>,
    soc_final: f64,
    soc_final_tol: f64,
    pub mode: KernelMode,
    isa: Isa,
    zeros: Vec<f64>,
    /// m_pad zeros: the J bounds where none are computed (non-pruned modes).
    zeros_ctl: Vec<f64>,
    /// [`Self::lb_controls`] of every step (steps × padded controls): J_k's bounds do not depend on the
    /// cost-to-go, so the backward pass and the forward passes share one computation.
    bounds: OnceLock<Bounds>,
}

/// What one step prepares: coefficients, the next cost-to-go, this step's ranges of the
/// stage-cost bounds, and (built on first use) the backward pass's price thresholds.
pub struct HessStep {
    k: usize,
    c: StepCoeffs,
    v_next: Option<Vec<f64>>,
    /// This step's range of [`Bounds::lbj`].
    lbj: std::ops::Range<usize>,
    /// The backward pass's tables of the energy-price bound ([`HessProblem::price_tables`]),
    /// built on the first node search.
    price: OnceCell<PriceTables>,
    /// This step's range of [`Bounds::lj`].
    lj: std::ops::Range<usize>,
    /// Absolute part of the pruning slack: the magnitude of the stage costs, so that rounding in
    /// the bounds never prunes a control whose value ties the incumbent.
    slack_abs: f64,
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
        let mut ctl_bus_min = vec![f64::INFINITY; m_pad];
        let mut ctl_bus_max = vec![f64::NEG_INFINITY; m_pad];
        let mut blk_first = vec![u32::MAX; n * n_blocks];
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
                ctl_bus_min[j] = ctl_bus_min[j].min(bus);
                ctl_bus_max[j] = ctl_bus_max[j].max(bus);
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
                if (next - dp.soc_final).abs() <= dp.soc_final_tol {
                    t.pen_term[o] = 0.0;
                    blk_term[nb] = true;
                }
            }
        }
        let q = n * n_blocks;
        let blk_pen: Vec<f64> = (0..q)
            .map(|k| if blk_first[k] != u32::MAX { 0.0 } else { BIG })
            .collect();
        let sentinel = (rmq_levels(n) * n) as u32;
        let mut node_fl = vec![0u32; n];
        let mut node_fw = vec![0.0; n];
        let mut node_ll = vec![0u32; n];
        let mut node_lw = vec![0.0; n];
        let mut node_nf2 = vec![0.0; n];
        let mut node_nl2 = vec![0.0; n];
        let mut node_o1 = vec![sentinel; n];
        let mut node_o2 = vec![sentinel; n];
        let mut node_ok = vec![false; n];
        let node_x2: Vec<f64> = (0..n).map(|i| grid.node(i) * grid.node(i)).collect();
        let ts = plant.ts_s;
        for i in 0..n {
            let row = i * m_pad..i * m_pad + m;
            let feasible = |j: &usize| t.pen[i * m_pad + j] == 0.0;
            let (Some(f), Some(l)) = (row.clone().map(|o| o - i * m_pad).find(feasible), {
                row.clone().map(|o| o - i * m_pad).rev().find(feasible)
            }) else {
                continue;
            };
            let (of, ol) = (i * m_pad + f, i * m_pad + l);
            node_ok[i] = true;
            (node_fl[i], node_fw[i]) = (t.lo[of], t.w1[of]);
            (node_ll[i], node_lw[i]) = (t.lo[ol], t.w1[ol]);
            let x = grid.node(i);
            node_nf2[i] = sc.soc_sq_next(x, u[f], ts);
            node_nl2[i] = sc.soc_sq_next(x, u[l], ts);
            let (a, z) = (t.lo[of] as usize, t.lo[ol] as usize);
            if z < a {
                let len = a - z;
                let lv = (usize::BITS - 1 - len.leading_zeros()) as usize;
                node_o1[i] = (lv * n + z + 1) as u32;
                node_o2[i] = (lv * n + a + 1 - (1 << lv)) as u32;
            }
        }
        let den = sc.capacitance_f * sc.v_max * sc.v_max;
        let ctl_dsq: Vec<f64> = u.iter().map(|&uj| 2.0 * uj * ts / den).collect();
        Ok(HessProblem {
            node_fl,
            node_fw,
            node_ll,
            node_lw,
            node_nf2,
            node_nl2,
            node_o1,
            node_o2,
            node_x2,
            node_ok,
            ctl_dsq,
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
            ctl_inv_width: (ctl_bus_min.iter().zip(&ctl_bus_max))
                .map(|(&a, &b)| {
                    let w = b - a;
                    if w > 0.0 && w.is_finite() {
                        1.0 / w
                    } else {
                        0.0
                    }
                })
                .collect(),
            ctl_bus_min,
            ctl_bus_max,
            blk_pen,
            blk_term,
            soc_final: dp.soc_final,
            soc_final_tol: dp.soc_final_tol,
            mode,
            isa: Isa::detect(),
            zeros: vec![0.0; n + 1],
            zeros_ctl: vec![0.0; m_pad],
            bounds: OnceLock::new(),
        })
    }

    /// The stage-cost bounds of every step ([`Bounds`]), computed on first use.
    fn bounds(&self) -> &Bounds {
        self.bounds.get_or_init(|| {
            let (steps, mp, nb) = (self.p_d_w.len(), self.m_pad, self.n_blocks);
            debug_assert_eq!(nb * LANES, mp);
            let mut lj = pooled(steps * mp);
            let mut ln0 = pooled(steps * mp);
            let mut ln1 = pooled(steps * mp);
            let mut lbj = pooled(steps * nb);
            let mut slack_abs = vec![0.0; steps];
            for k in 0..steps {
                let r = k * mp..(k + 1) * mp;
                let (lj, ln0, ln1) = (&mut lj[r.clone()], &mut ln0[r.clone()], &mut ln1[r]);
                let lbj = &mut lbj[k * nb..(k + 1) * nb];
                slack_abs[k] = match self.isa {
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: Isa::detect() returned Avx2 or better only after checking AVX2.
                    Isa::Avx512 | Isa::Avx2 => unsafe {
                        bounds_row_avx2(self, k, lj, ln0, ln1, lbj)
                    },
                    _ => self.bounds_row(k, lj, ln0, ln1, lbj),
                };
            }
            Bounds {
                lj,
                ln0,
                ln1,
                lbj,
                slack_abs,
                price: (0..steps).map(|_| OnceLock::new()).collect(),
            }
        })
    }

    /// Step k's row of [`Bounds`]: the per-control J bounds, their minimum per block, and the
    /// absolute pruning slack (returned). Branch-free folds, so they vectorise.
    #[inline(always)]
    fn bounds_row(
        &self,
        k: usize,
        lj: &mut [f64],
        ln0: &mut [f64],
        ln1: &mut [f64],
        lbj: &mut [f64],
    ) -> f64 {
        let c = self.coeffs(k);
        self.lb_controls(&c, lj, ln0, ln1);
        for (o, b) in lbj.iter_mut().zip(lj.chunks_exact(LANES)) {
            *o = b.iter().fold(BIG, |a, &x| if x < a { x } else { a });
        }
        let mut mag = [0.0f64; LANES];
        for b in lj.chunks_exact(LANES) {
            for (m, &x) in mag.iter_mut().zip(b) {
                let a = if x < BIG { x.abs() } else { 0.0 };
                *m = if a > *m { a } else { *m };
            }
        }
        mag.iter().fold(0.0f64, |a, &m| a.max(m)) + c.ce * self.plant.dcdc.rating_w
    }

    /// Step `s`'s per-node J bounds ln0 + ln1·bus (see [`Self::lb_controls`]; empty outside
    /// the pruned mode).
    #[inline(always)]
    fn lj_node(&self, s: &HessStep) -> (&[f64], &[f64]) {
        self.bounds
            .get()
            .map_or((&[], &[]), |b| (&b.ln0[s.lj.clone()], &b.ln1[s.lj.clone()]))
    }

    /// Step `s`'s per-block J bounds (empty outside the pruned mode).
    #[inline(always)]
    fn lbj(&self, s: &HessStep) -> &[f64] {
        self.bounds.get().map_or(&[], |b| &b.lbj[s.lbj.clone()])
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

    /// The control values (W) (without padding).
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

    /// Lower bound of J_k of each control over every node: its battery power lies in
    /// [lo, hi] = P_d − (the range of its bus power over the nodes), capped at the pack limit.
    /// J = C_deg(P) + ce·(P_int(P) + u) (MODEL.md §4, §7, §8); C_deg is smallest at the P closest
    /// to 0 (|I| grows with |P|, and C_deg with |I| since `c_rate_j_mol` ≥ 0), and P_int is
    /// increasing (dP_int/dP = V_oc/√D > 0), so J ≥ C_deg(clamp(0, lo, hi)) + ce·(P_int(lo) + u)
    /// (`lj`). BIG for padding and for controls beyond the pack limit at every node.
    ///
    /// First-order terms make it exact to first order at every node: J(P) ≥ lj + ga·(P − lo) +
    /// gb·(hi − P), with P − lo = bus_max − bus and hi − P = bus − bus_min. P_int = V_oc·I is
    /// convex in P (I is, and dI/dP = 1/√D), so it lies above its tangent at lo; C_deg is convex
    /// in P ≥ 0 (convex increasing in |I|, and I convex increasing), so above its tangent at
    /// lo when lo > 0; for P ≤ hi < 0, |I| = −I is concave, so above its chord over [lo, hi],
    /// and C_deg above its tangent in |I| at hi. `ga`, `gb` are 0 where a slope is not finite
    /// (the bound without them holds). Branch-free, so it vectorises.
    #[inline(always)]
    fn lb_controls(&self, c: &StepCoeffs, lj: &mut [f64], ln0: &mut [f64], ln1: &mut [f64]) {
        if c.exact_law {
            self.lb_controls_law::<true>(c, lj, ln0, ln1)
        } else {
            self.lb_controls_law::<false>(c, lj, ln0, ln1)
        }
    }

    #[inline(always)]
    fn lb_controls_law<const EXACT: bool>(
        &self,
        c: &StepCoeffs,
        lj: &mut [f64],
        ln0: &mut [f64],
        ln1: &mut [f64],
    ) {
        let p_max = c.voc2 / c.four_r;
        let mp = self.m_pad;
        let (lj, ln0, ln1, u) = (&mut lj[..mp], &mut ln0[..mp], &mut ln1[..mp], &self.u[..mp]);
        let (bmin, bmax) = (&self.ctl_bus_min[..mp], &self.ctl_bus_max[..mp]);
        let inv_w = &self.ctl_inv_width[..mp];
        let (inv_2r, inv_v) = (1.0 / (2.0 * c.r_ohm), 1.0 / c.voc_v);
        for j in 0..mp {
            let lo = c.p_d_w - bmax[j];
            let hi = (c.p_d_w - bmin[j]).min(p_max);
            let ok = lo <= hi;
            let p0 = if 0.0 < lo {
                lo
            } else if 0.0 > hi {
                hi
            } else {
                0.0
            };
            let (p0, lo_e) = if ok { (p0, lo) } else { (0.0, 0.0) };
            let at0 = bound_lane::<EXACT>(c, p0, inv_2r, inv_v);
            let at_lo = bound_lane::<EXACT>(c, lo_e, inv_2r, inv_v);
            let bound = at0.deg + c.ce * (at_lo.p_int + u[j]);
            lj[j] = if ok { bound } else { BIG };
            // dP_int/dP = V_oc·dI/dP at lo; dC_deg/dP = dC_deg/d|I|·dI/dP at lo (= p0, so
            // from at0, whose exp is computed anyway) when lo > 0; one division for both
            let deg_di = if 0.0 < lo { at0.ddeg_di } else { 0.0 };
            let a = if EXACT {
                (c.ce * c.voc_v + deg_di) / at_lo.s
            } else {
                c.ce * (1.0 + 2.0 * at_lo.i * c.r_ohm * inv_v) + deg_di * inv_v
            };
            // hi < 0: p0 = hi, chord of |I| over [lo, hi] (hi is not capped there, so
            // hi − lo = bus_max − bus_min)
            let b = if hi < 0.0 {
                at0.ddeg_di * (at_lo.abs_i - at0.abs_i) * inv_w[j]
            } else {
                0.0
            };
            let a = if ok && a.is_finite() { a } else { 0.0 };
            let b = if ok && b.is_finite() && b >= 0.0 {
                b
            } else {
                0.0
            };
            // lj + a·(bus_max − bus) + b·(bus − bus_min) = ln0 + ln1·bus (the range is finite
            // wherever `ok`; padding and controls beyond the pack limit are not)
            ln0[j] = if ok {
                bound + (a * bmax[j] - b * bmin[j])
            } else {
                BIG
            };
            ln1[j] = b - a;
        }
        for j in self.m..mp {
            (lj[j], ln0[j], ln1[j]) = (BIG, BIG, 0.0);
        }
    }

    /// Whether block `b` at node `i` may hold a value ≤ `cut`: the per-control J bound of
    /// [`Self::lb_controls`] plus the exact interpolated cost-to-go of each control.
    #[inline(always)]
    fn lanes_admit(&self, s: &HessStep, v: &[f64], i: usize, b: usize, cut: f64) -> bool {
        self.lanes_min(s, v, i, b) <= cut
    }

    /// The smallest lane bound of block `b` at node `i` (see [`Self::lanes_admit`]).
    #[inline(always)]
    fn lanes_min(&self, s: &HessStep, v: &[f64], i: usize, b: usize) -> f64 {
        let o = i * self.m_pad + b * LANES;
        let t = &self.tables;
        let pen: &[f64; LANES] = t.pen[o..o + LANES].try_into().unwrap();
        let lo: &[u32; LANES] = t.lo[o..o + LANES].try_into().unwrap();
        let w1: &[f64; LANES] = t.w1[o..o + LANES].try_into().unwrap();
        let bus: &[f64; LANES] = t.bus_w[o..o + LANES].try_into().unwrap();
        let r = b * LANES..(b + 1) * LANES;
        let (ln0, ln1) = self.lj_node(s);
        let ln0: &[f64; LANES] = ln0[r.clone()].try_into().unwrap();
        let ln1: &[f64; LANES] = ln1[r].try_into().unwrap();
        // the J part lane-wise (vectorises), then the interpolated cost-to-go (the clamp, a
        // no-op since every `lo` ≤ n − 1 = v.len() − 2, lets the compiler drop bounds checks)
        let base: [f64; LANES] = std::array::from_fn(|l| ln0[l] + ln1[l] * bus[l] + pen[l]);
        assert!(v.len() >= 2);
        let top = v.len() - 2;
        let vals: [f64; LANES] = std::array::from_fn(|l| {
            let k = (lo[l] as usize).min(top);
            base[l] + ((1.0 - w1[l]) * v[k] + w1[l] * v[k + 1])
        });
        min_lanes(&vals)
    }

    /// Lower bound of the terminal rule's part of block `b` at node `i` (last step).
    #[inline(always)]
    fn terminal_lb(&self, i: usize, b: usize) -> f64 {
        if self.blk_term[i * self.n_blocks + b] {
            0.0
        } else {
            BIG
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
            return self.node_best_priced::<EXACT>(s, v, i);
        }
        // The last step: block bounds from the J bounds and the terminal rule.
        let mut lb = [0.0f64; MAX_BLOCKS];
        for (b, l) in lb.iter_mut().enumerate().take(nb) {
            *l = self.lbj(s)[b] + self.terminal_lb(i, b);
        }
        let mut first = (f64::INFINITY, 0);
        for (b, &l) in lb.iter().enumerate().take(nb) {
            if l < first.0 {
                first = (l, b);
            }
        }
        let first = first.1;
        self.eval_node_block::<EXACT>(s, v, i, first, &mut best);
        let cut = best.0 + PRUNE_SLACK * (best.0.abs() + s.slack_abs);
        let mut list = [0u8; MAX_BLOCKS];
        let mut n_list = 0;
        for (b, &l) in lb.iter().enumerate().take(nb) {
            list[n_list] = b as u8;
            n_list += (b != first && l <= cut) as usize;
        }
        self.eval_survivors::<EXACT>(s, v, i, &list[..n_list], true, &mut best);
        (best.0.min(BIG), best.1)
    }

    /// [`Self::nodes_best_priced`] (a step before the last, pruned mode).
    #[inline(always)]
    fn nodes_best<const EXACT: bool>(&self, s: &HessStep, out: &mut [(f64, u32)]) {
        let v: &[f64] = s.v_next.as_deref().unwrap_or(&self.zeros);
        self.nodes_best_priced::<EXACT>(s, v, out)
    }

    /// [`Self::node_best`] before the last step, one node on its own (no guess: the first block
    /// is the one with the smallest price bound). Exact.
    #[inline(always)]
    fn node_best_priced<const EXACT: bool>(&self, s: &HessStep, v: &[f64], i: usize) -> (f64, u32) {
        let pb = self.step_price(s, v);
        let pt = self.price_tables_of(s, pb, v);
        self.node_search::<EXACT>(s, v, pb, pt, i, usize::MAX)
    }

    /// Every node of a step before the last in one call, each node starting from the block of
    /// the previous node's best control (right ~95 % of the time).
    #[inline(always)]
    fn nodes_best_priced<const EXACT: bool>(
        &self,
        s: &HessStep,
        v: &[f64],
        out: &mut [(f64, u32)],
    ) {
        let pb = self.step_price(s, v);
        let pt = self.price_tables_of(s, pb, v);
        let mut guess = usize::MAX;
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.node_search::<EXACT>(s, v, pb, pt, i, guess);
            if o.0 < BIG {
                guess = o.1 as usize / LANES;
            }
        }
    }

    /// One node's search before the last step, from block `guess`: that block is evaluated
    /// first; every other block is tested by the energy-price bound of [`Self::step_price`]
    /// (one comparison per block), then lane by lane by [`Self::lanes_admit`], and evaluated
    /// only if both admit it. A node whose every reachable next state is infeasible (its price
    /// threshold is −BIG) is infeasible without a search. Exact.
    #[inline(always)]
    fn node_search<const EXACT: bool>(
        &self,
        s: &HessStep,
        v: &[f64],
        pb: &StepPrice,
        pt: &PriceTables,
        i: usize,
        guess: usize,
    ) -> (f64, u32) {
        const MAX_BLOCKS: usize = 64;
        if pt.thr[i] <= -BIG {
            return (BIG, 0);
        }
        let nb = self.n_blocks;
        let q0 = i * nb;
        // the guessed block if it has a feasible control, else the feasible block with the
        // smallest price bound
        let first = if guess < nb && self.blk_pen[q0 + guess] == 0.0 {
            guess
        } else {
            let a_lam = pb.at_node(i, nb).1;
            let mut first = (f64::INFINITY, 0);
            for (b, &a) in a_lam.iter().enumerate() {
                let l = a + self.blk_pen[q0 + b];
                if l < first.0 {
                    first = (l, b);
                }
            }
            first.1
        };
        let mut best = (f64::INFINITY, 0u32);
        self.eval_node_block::<EXACT>(s, v, i, first, &mut best);
        let mut second = first;
        if best.0 >= INFEASIBLE {
            // The first block reaches only infeasible cost-to-go (e.g. states that cannot reach
            // the terminal set in time): restart from the block with the smallest lane bound.
            let mut lowest = (f64::INFINITY, first);
            for b in (0..nb).filter(|&b| b != first) {
                let l = self.lanes_min(s, v, i, b);
                if l < lowest.0 {
                    lowest = (l, b);
                }
            }
            if lowest.0 >= INFEASIBLE {
                return (best.0.min(BIG), best.1);
            }
            second = lowest.1;
            self.eval_node_block::<EXACT>(s, v, i, second, &mut best);
        }
        let cut = best.0 + PRUNE_SLACK * (best.0.abs() + s.slack_abs);
        let (lam, a_lam) = pb.at_node(i, nb);
        let thr = if best.0 < INFEASIBLE {
            cut + PRUNE_SLACK * lam.abs() + pt.thr[i]
        } else {
            f64::INFINITY
        };
        // The blocks within the price bound as a bit set (branch-free: the outcomes are
        // data-dependent, so branches would mispredict), then by their lane bounds.
        let mut near = 0u64;
        for (b, &a) in a_lam.iter().enumerate() {
            near |= ((a <= thr) as u64) << b;
        }
        near &= !((1u64 << first) | (1u64 << second));
        let mut list = [0u8; MAX_BLOCKS];
        let mut n_list = 0;
        while near != 0 {
            let b = near.trailing_zeros() as usize;
            near &= near - 1;
            list[n_list] = b as u8;
            n_list += self.lanes_admit(s, v, i, b, cut) as usize;
        }
        self.eval_survivors::<EXACT>(s, v, i, &list[..n_list], false, &mut best);
        (best.0.min(BIG), best.1)
    }

    /// Step `s`'s [`PriceTables`], built on first use.
    #[inline(always)]
    fn price_tables_of<'s>(&self, s: &'s HessStep, pb: &StepPrice, v: &[f64]) -> &'s PriceTables {
        s.price.get_or_init(|| match self.isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: Isa::detect() returned Avx2 or better only after checking AVX2.
            Isa::Avx512 | Isa::Avx2 => unsafe { price_tables_avx2(self, pb, v) },
            _ => self.price_tables(pb, v),
        })
    }

    /// Energy-price bounds of one step: with a price λ of SC energy (any λ is valid; the
    /// least-squares slope of V_{k+1} against SoC² makes them tight) write
    /// V(s) = λ·s² + W(s). The next state's s² = SoC² − Δ_j (MODEL.md §5), so every value of
    /// control j at node i is J + V ≥ [lj_j − λ·Δ_j] + λ·SoC_i² + W(next), where lj_j is the
    /// control's J bound over every node ([`Self::lb_controls`]). The bracket is node-independent
    /// (`a_lam`, its minimum per block); W's minimum over the next states node i can reach is
    /// attained at their ends or at a node between (V is linear between nodes, so W is concave
    /// there for λ ≥ 0, and for λ < 0 convex and at most |λ|·h²/4 below its chords).
    /// [`Self::price_tables`]: −λ·SoC_i² − min W, so a block can hold a value ≤ cut only if
    /// `a_lam[b] ≤ cut + threshold`. Where V is close to linear in the stored energy the
    /// bound is tight, and a single comparison per block replaces a bound over its lanes.
    fn step_price(&self, s: &HessStep, v: &[f64]) -> &StepPrice {
        let b = self.bounds();
        b.price[s.k].get_or_init(|| match self.isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: Isa::detect() returned Avx2 or better only after checking AVX2.
            Isa::Avx512 | Isa::Avx2 => unsafe { new_step_price_avx2(self, &b.lj[s.lj.clone()], v) },
            _ => self.new_step_price(&b.lj[s.lj.clone()], v),
        })
    }

    /// The body of [`Self::step_price`], given the step's J bounds `lj`.
    #[inline(always)]
    fn new_step_price(&self, lj: &[f64], v: &[f64]) -> StepPrice {
        let n = self.grid.n;
        let h = self.grid.step();
        let lam = self.price_fit(v, 0..n);
        let nb = self.n_blocks;
        let mut a_lam = vec![0.0; nb];
        // One price per region of nodes that reach at most MAX_REACH nodes (all but the
        // smallest packs), fitted over the next states the region reaches: V is closer to
        // linear in SoC² there than over the whole grid, so W is flatter and the bound
        // tighter (any price is valid). Regions reaching most of the grid keep the step's
        // price, which fits them as well.
        let per = n.div_ceil(REGIONS);
        let mut lam_r = [f64::NAN; REGIONS];
        let mut a_r = vec![0.0; REGIONS * nb];
        for (r, lr) in lam_r.iter_mut().enumerate() {
            let nodes = r * per..((r + 1) * per).min(n);
            if nodes.is_empty() {
                continue;
            }
            let (first, last) = (nodes.start, nodes.end - 1);
            let reach = self.node_ll[first] as usize..(self.node_fl[last] as usize + 2).min(n);
            if reach.len() > MAX_REACH || reach.len() < 2 {
                continue;
            }
            *lr = self.price_fit(v, reach);
            self.block_parts(lj, *lr, &mut a_r[r * nb..(r + 1) * nb]);
        }
        if lam_r.iter().any(|l| l.is_nan()) {
            // the step's price is used where a region has none of its own
            self.block_parts(lj, lam, &mut a_lam);
        }
        StepPrice {
            lam,
            margin: chord_margin(lam, h),
            a_lam,
            per,
            lam_r,
            a_r,
        }
    }

    /// The least-squares slope of V against SoC² over the feasible nodes in `nodes` (0 if
    /// fewer than two).
    #[inline(always)]
    fn price_fit(&self, v: &[f64], nodes: std::ops::Range<usize>) -> f64 {
        let (mut k, mut se, mut sv, mut see, mut sev) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (&vi, &e) in v[nodes.clone()].iter().zip(&self.node_x2[nodes]) {
            if vi < INFEASIBLE {
                k += 1.0;
                se += e;
                sv += vi;
                see += e * e;
                sev += e * vi;
            }
        }
        let den = k * see - se * se;
        let lam = if k >= 2.0 && den > 0.0 {
            (k * sev - se * sv) / den
        } else {
            0.0
        };
        if lam.is_finite() {
            lam
        } else {
            0.0
        }
    }

    /// Per block: min over its controls of lj_j − λ·Δ_j (BIG − λ·Δ stays ≥ INFEASIBLE for the
    /// infeasible ones: |λ·Δ| is a cost, far below BIG).
    #[inline(always)]
    fn block_parts(&self, lj: &[f64], lam: f64, out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if LANES == 8 && matches!(self.isa, Isa::Avx2 | Isa::Avx512) {
            // SAFETY: Isa::detect() returned Avx2 or better only after checking AVX2.
            return unsafe { block_parts_avx2(lj, &self.ctl_dsq, lam, out) };
        }
        for ((o, l), d) in out
            .iter_mut()
            .zip(lj.chunks_exact(LANES))
            .zip(self.ctl_dsq.chunks_exact(LANES))
        {
            // the two halves side by side, then across the half (one vector min + a short
            // horizontal one)
            const H: usize = LANES / 2;
            let t: [f64; H] = std::array::from_fn(|k| {
                let (a, b) = (l[k] - lam * d[k], l[k + H] - lam * d[k + H]);
                if b < a {
                    b
                } else {
                    a
                }
            });
            *o = t.iter().fold(BIG, |a, &x| if x < a { x } else { a });
        }
    }

    /// The backward pass's part of [`Self::step_price`]: the per-node thresholds (−λ·SoC_i² −
    /// min of W over the next states node i reaches, −BIG if none is feasible), from a sparse
    /// range-minimum table of W at the nodes.
    #[inline(always)]
    fn price_tables(&self, sp: &StepPrice, v: &[f64]) -> PriceTables {
        let n = self.grid.n;
        let (lam, margin) = (sp.lam, sp.margin);
        let mut thr = vec![-BIG; n];
        // the step's price, where a region has none of its own (wide reaches: a sparse table
        // for W's range minima)
        if sp.lam_r.iter().any(|l| l.is_nan()) {
            let w: Vec<f64> = (0..n)
                .map(|i| {
                    if v[i] < INFEASIBLE {
                        v[i] - lam * self.node_x2[i]
                    } else {
                        BIG
                    }
                })
                .collect();
            let st = sparse_min_table(&w, n);
            let interp_w = |lo: u32, wt: f64, s2: f64| w_of(interp(v, lo as usize, wt), s2, lam);
            for (i, t) in thr.iter_mut().enumerate() {
                if !self.node_ok[i] || !sp.lam_r[(i / sp.per).min(REGIONS - 1)].is_nan() {
                    continue;
                }
                let ends = interp_w(self.node_fl[i], self.node_fw[i], self.node_nf2[i])
                    .min(interp_w(self.node_ll[i], self.node_lw[i], self.node_nl2[i]));
                let wmin = ends
                    .min(st[self.node_o1[i] as usize])
                    .min(st[self.node_o2[i] as usize]);
                *t = price_threshold(lam, self.node_x2[i], wmin, margin);
            }
        }
        // the regions with a price of their own (see `step_price`)
        let h = self.grid.step();
        for (r, &lam) in sp.lam_r.iter().enumerate() {
            if lam.is_nan() {
                continue;
            }
            let margin = chord_margin(lam, h);
            let nodes = r * sp.per..((r + 1) * sp.per).min(n);
            // W at the nodes the region reaches (at most MAX_REACH, see `step_price`), once:
            // the nodes' reaches overlap.
            let r0 = self.node_ll[nodes.start] as usize;
            let r1 = (self.node_fl[nodes.end - 1] as usize + 2).min(n);
            let mut w = [BIG; MAX_REACH];
            for (wk, k) in w.iter_mut().zip(r0..r1) {
                *wk = w_of(v[k], self.node_x2[k], lam);
            }
            for (i, t) in thr.iter_mut().enumerate().take(nodes.end).skip(nodes.start) {
                if !self.node_ok[i] {
                    continue;
                }
                let low = (self.node_ll[i] as usize, self.node_lw[i], self.node_nl2[i]);
                let high = (self.node_fl[i] as usize, self.node_fw[i], self.node_nf2[i]);
                let (z, a) = (low.0, high.0);
                let wmin = if z >= r0 && a < r1 {
                    // the ends, and the nodes strictly between from the table
                    let ends = w_of(interp(v, z, low.1), low.2, lam).min(w_of(
                        interp(v, a, high.1),
                        high.2,
                        lam,
                    ));
                    let mid = if a > z {
                        slice_min(&w[z + 1 - r0..=a - r0])
                    } else {
                        BIG
                    };
                    ends.min(mid)
                } else {
                    self.w_min(v, lam, low, high)
                };
                *t = price_threshold(lam, self.node_x2[i], wmin, margin);
            }
        }
        PriceTables { thr }
    }

    /// min of W = V − λ·s² over the next states from `low` to `high`, each given as (lower
    /// interpolation node, weight, s²): at the two ends or at a node between (the chord margin
    /// of W's convex pieces is the caller's).
    #[inline(always)]
    fn w_min(&self, v: &[f64], lam: f64, low: (usize, f64, f64), high: (usize, f64, f64)) -> f64 {
        let ((z, wz, s2z), (a, wa, s2a)) = (low, high);
        let mut m = w_of(interp(v, z, wz), s2z, lam).min(w_of(interp(v, a, wa), s2a, lam));
        for (&vk, &e) in v[z + 1..=a.max(z)].iter().zip(&self.node_x2[z + 1..]) {
            m = m.min(w_of(vk, e, lam));
        }
        m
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

    /// The SC side of block `b`'s controls at a continuous state `x` (forward pass), lane-wise:
    /// bus power, 0 or BIG for SC feasibility, the cost-to-go part (interpolated, or the
    /// terminal rule at the last step) and a lower bound of each control's value (the J bound
    /// of [`Self::lb_controls`] + the cost-to-go part). Branch-free restatement of
    /// `sc_side_lane` + `Grid::locate` + `interp` (same operations in the same order, so the
    /// same bits), so the lanes vectorise.
    // The lane loops index several arrays by lane, which is what lets them vectorise.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn state_block(&self, s: &HessStep, x: f64, b: usize) -> BlockLanes {
        let v: &[f64] = s.v_next.as_deref().unwrap_or(&self.zeros);
        let terminal = s.v_next.is_none();
        let sc = &self.sc;
        let (rating, eta) = (self.plant.dcdc.rating_w, self.plant.dcdc.efficiency);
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
        let r = b * LANES..(b + 1) * LANES;
        let u_b: &[f64; LANES] = self.u[r.clone()].try_into().unwrap();
        // the per-node J bounds ln0 + ln1·bus (0 where none are computed)
        let (ln0, ln1) = if s.lj.len() == self.m_pad {
            self.lj_node(s)
        } else {
            (&self.zeros_ctl[..], &self.zeros_ctl[..])
        };
        let ln0: &[f64; LANES] = ln0[r.clone()].try_into().unwrap();
        let ln1: &[f64; LANES] = ln1[r].try_into().unwrap();
        // every interpolation index below is ≤ n − 1, and v has n + 1 entries
        assert!(v.len() > n && n >= 2);
        let top = (n - 1) as f64;
        let mut o = BlockLanes {
            bus: [0.0; LANES],
            pen: [BIG; LANES],
            tail: [BIG; LANES],
            lb: [BIG; LANES],
        };
        // Pass 1, pure arithmetic (vectorises): the SC side and the grid position of the next
        // state; `tail` holds the next state and `lb` its position meanwhile.
        let dsq: &[f64; LANES] = self.ctl_dsq[b * LANES..(b + 1) * LANES].try_into().unwrap();
        for l in 0..LANES {
            let u = u_b[l];
            let i_sc = u / (x * sc.v_max);
            let p_sc = u - i_sc * i_sc * sc.r_ohm;
            let bus = if p_sc >= 0.0 { eta * p_sc } else { p_sc / eta };
            let sq = x * x - dsq[l];
            let ok = (b * LANES + l < self.m)
                & (u.abs() <= rating)
                & (sq >= smin2)
                & (sq <= smax2)
                & (i_sc.abs() <= sc.i_max_a);
            let next = sq.max(0.0).sqrt();
            o.bus[l] = bus;
            o.pen[l] = if ok { 0.0 } else { BIG };
            o.tail[l] = next;
            o.lb[l] = ((next - g.lo) / h).max(0.0).min(top);
        }
        // Pass 2: the cost-to-go part (`Grid::locate` + `interp`, or the terminal rule) and the
        // lane bound.
        for l in 0..LANES {
            let next = o.tail[l];
            let tail = if terminal {
                if (next - self.soc_final).abs() <= self.soc_final_tol {
                    0.0
                } else {
                    BIG
                }
            } else {
                // Clamping the position to [0, n − 1] (pass 1) gives `Grid::locate`'s indices
                // for every state on the grid (`as usize` saturates at 0) and keeps the others
                // in bounds.
                let pos = o.lb[l];
                // SAFETY: 0 ≤ pos + 0.5 ≤ n − 0.5 fits an i32 (n is a grid size).
                let near = unsafe { (pos + 0.5).to_int_unchecked::<i32>() }.min(n as i32 - 1);
                let near = near as usize;
                let snapped = (next - node(near)).abs() <= super::engine::SNAP;
                // SAFETY: as above.
                let lo_i = unsafe { pos.to_int_unchecked::<i32>() }.min(n as i32 - 2) as usize;
                let w = ((next - node(lo_i)) / (node(lo_i + 1) - node(lo_i))).clamp(0.0, 1.0);
                let (lo, w) = if snapped { (near, 0.0) } else { (lo_i, w) };
                // SAFETY: lo ≤ n − 1 < v.len() − 1 (asserted above).
                unsafe { (1.0 - w) * *v.get_unchecked(lo) + w * *v.get_unchecked(lo + 1) }
            };
            o.tail[l] = tail;
            o.lb[l] = (ln0[l] + ln1[l] * o.bus[l]) + o.pen[l] + tail;
        }
        o
    }

    /// The values of one block from [`Self::state_block`].
    #[inline(always)]
    fn eval_state_block<const EXACT: bool>(
        &self,
        s: &HessStep,
        lanes: &BlockLanes,
        b: usize,
    ) -> [f64; LANES] {
        let u: &[f64; LANES] = self.u[b * LANES..(b + 1) * LANES].try_into().unwrap();
        let mut out = [0.0; LANES];
        for l in 0..LANES {
            let j = stage_cost_law::<EXACT>(&s.c, s.c.p_d_w - lanes.bus[l], u[l]);
            let total = (j + lanes.tail[l]).min(BIG);
            out[l] = if lanes.pen[l] == 0.0 { total } else { BIG };
        }
        out
    }

    /// Threshold of the energy-price bound at a continuous state `x`: −λ·x² − (min of W over
    /// every next state of the SC window that x can reach), see [`Self::step_price`].
    fn state_threshold(&self, v: &[f64], lam: f64, x: f64) -> f64 {
        let sc = &self.sc;
        let (smin2, smax2) = (sc.soc_min * sc.soc_min, sc.soc_max * sc.soc_max);
        let (de_lo, de_hi) = (self.ctl_dsq[0], self.ctl_dsq[self.m - 1]);
        let s2_hi = (x * x - de_lo).min(smax2);
        let s2_lo = (x * x - de_hi).max(smin2);
        if s2_lo.is_nan() || s2_hi.is_nan() || s2_lo > s2_hi {
            return -BIG;
        }
        let (Some((a, wa)), Some((z, wz))) = (
            self.grid.locate(s2_lo.sqrt()),
            self.grid.locate(s2_hi.sqrt()),
        ) else {
            return -BIG;
        };
        let wmin = self.w_min(v, lam, (a, wa, s2_lo), (z, wz, s2_hi));
        price_threshold(lam, x * x, wmin, chord_margin(lam, self.grid.step()))
    }

    /// min over the controls of J_k + cost-to-go at a continuous state `x` (forward pass): the
    /// hinted block first, then every block the energy-price bound and the lane bounds admit
    /// (exact).
    #[inline(always)]
    fn best_at_state<const EXACT: bool>(&self, s: &HessStep, x: f64, hint: u32) -> (f64, u32) {
        let nb = self.n_blocks;
        let mut best = (f64::INFINITY, 0u32);
        let try_block = |b: usize, best: &mut (f64, u32), cut: f64| {
            let lanes = self.state_block(s, x, b);
            let lb = lanes.lb.iter().fold(BIG, |a, &l| a.min(l));
            if lb > cut {
                return;
            }
            if lb >= BIG {
                // every lane's value is at least its bound, so exactly BIG after the cap of
                // `eval_state_block` (infeasible states, whose search has no cut)
                fold_best(&[BIG; LANES], b, best);
            } else {
                fold_best(&self.eval_state_block::<EXACT>(s, &lanes, b), b, best);
            }
        };
        let priced = match (&s.v_next, self.mode) {
            (Some(v), KernelMode::Pruned) if nb <= 64 => Some((v, self.step_price(s, v))),
            _ => None,
        };
        let Some((v, pb)) = priced else {
            // exhaustive, or the last step: lane bounds only
            for b in 0..nb {
                let cut = if self.mode == KernelMode::Pruned && best.0 < INFEASIBLE {
                    best.0 + PRUNE_SLACK * (best.0.abs() + s.slack_abs)
                } else {
                    f64::INFINITY
                };
                try_block(b, &mut best, cut);
            }
            return (best.0.min(BIG), best.1);
        };
        // the price of the region of the nearest node
        let grid = self.grid;
        let near_node = (((x - grid.lo) / grid.step()).round().max(0.0) as usize).min(grid.n - 1);
        let (lam, a_lam) = pb.at_node(near_node, nb);
        let g = hint as usize / LANES;
        let first = if g < nb {
            g
        } else {
            (0..nb).fold(0, |a, b| if a_lam[b] < a_lam[a] { b } else { a })
        };
        try_block(first, &mut best, f64::INFINITY);
        let (cut, mut near) = if best.0 < INFEASIBLE {
            let cut = best.0 + PRUNE_SLACK * (best.0.abs() + s.slack_abs);
            let thr = cut + PRUNE_SLACK * lam.abs() + self.state_threshold(v, lam, x);
            let mut near = 0u64;
            for (b, &a) in a_lam.iter().enumerate() {
                near |= ((a <= thr) as u64) << b;
            }
            (cut, near)
        } else {
            (f64::INFINITY, u64::MAX >> (64 - nb))
        };
        near &= !(1u64 << first);
        while near != 0 {
            let b = near.trailing_zeros() as usize;
            near &= near - 1;
            // the incumbent only improves, so the first block's cut stays valid
            try_block(b, &mut best, cut);
        }
        (best.0.min(BIG), best.1)
    }
}

/// The energy-price bound of one step ([`HessProblem::step_price`]), shared by the backward and
/// forward passes.
#[derive(Debug)]
struct StepPrice {
    /// The price λ and the chord margin of W's convex pieces.
    lam: f64,
    margin: f64,
    /// Per block: min over its controls of lj_j − λ·Δ_j (only filled if some region uses it).
    a_lam: Vec<f64>,
    /// Nodes per region, the regions' own prices (NaN: the step's) and their block parts
    /// (regions × blocks).
    per: usize,
    lam_r: [f64; REGIONS],
    a_r: Vec<f64>,
}

impl StepPrice {
    /// The price and block parts for states near node `i`.
    #[inline(always)]
    fn at_node(&self, i: usize, nb: usize) -> (f64, &[f64]) {
        let r = (i / self.per).min(REGIONS - 1);
        if self.lam_r[r].is_nan() {
            (self.lam, &self.a_lam)
        } else {
            (self.lam_r[r], &self.a_r[r * nb..(r + 1) * nb])
        }
    }
}

/// W = V − λ·s² at a next state whose interpolated cost-to-go is `v` (BIG where V is
/// infeasible).
#[inline(always)]
fn w_of(v: f64, s2: f64, lam: f64) -> f64 {
    if v < INFEASIBLE {
        v - lam * s2
    } else {
        BIG
    }
}

/// The energy-price threshold −λ·SoC² − (min W − chord margin) of a state with SoC² = `x2`
/// (−BIG, admitting nothing, where W is infeasible throughout).
#[inline(always)]
fn price_threshold(lam: f64, x2: f64, wmin: f64, margin: f64) -> f64 {
    if wmin >= INFEASIBLE {
        -BIG
    } else {
        -lam * x2 - (wmin - margin)
    }
}

/// The chord margin of W's convex pieces for price λ (|λ|·h²/4 when λ < 0, see
/// `HessProblem::step_price`), a little generous for the last interval.
fn chord_margin(lam: f64, h: f64) -> f64 {
    (-lam).max(0.0) * h * h * 0.25 * (1.0 + 1e-6)
}

/// The backward pass's per-node thresholds of the energy-price bound
/// ([`HessProblem::price_tables`]).
#[derive(Debug)]
struct PriceTables {
    /// Per node: its threshold at its region's price ([`StepPrice::at_node`]).
    thr: Vec<f64>,
}

thread_local! {
    /// The buffers of dropped [`Bounds`], reused by the next candidate on this thread: a sweep
    /// needs ~10 MB of bounds per candidate, and fresh pages each time cost ~10 % in faults.
    static BOUNDS_POOL: RefCell<Vec<Vec<f64>>> = const { RefCell::new(Vec::new()) };
}

/// A buffer of `len` entries from [`BOUNDS_POOL`] (or a new one). Its contents are arbitrary:
/// the caller writes every entry.
fn pooled(len: usize) -> Vec<f64> {
    let mut v = BOUNDS_POOL
        .try_with(|p| {
            let mut p = p.borrow_mut();
            // the smallest that fits
            let (k, _) = (p.iter().enumerate())
                .filter(|(_, v)| v.capacity() >= len)
                .min_by_key(|(_, v)| v.capacity())?;
            Some(p.swap_remove(k))
        })
        .ok()
        .flatten()
        .unwrap_or_default();
    v.resize(len, 0.0);
    v
}

impl Drop for Bounds {
    fn drop(&mut self) {
        let bufs = [
            std::mem::take(&mut self.lj),
            std::mem::take(&mut self.ln0),
            std::mem::take(&mut self.ln1),
            std::mem::take(&mut self.lbj),
        ];
        // at thread exit the pool may be gone: then the buffers are simply freed
        let _ = BOUNDS_POOL.try_with(|p| {
            let mut p = p.borrow_mut();
            for b in bufs {
                if p.len() < 8 {
                    p.push(b);
                }
            }
        });
    }
}

/// The stage-cost bounds of every step, computed once per candidate (they do not depend on the
/// cost-to-go), and a slot per step for its energy price.
#[derive(Debug)]
struct Bounds {
    /// Per (step, control): [`HessProblem::lb_controls`], and its first-order version at a
    /// node, ln0 + ln1·(the control's bus power there).
    lj: Vec<f64>,
    ln0: Vec<f64>,
    ln1: Vec<f64>,
    /// Per (step, block): the minimum of `lj` over the block.
    lbj: Vec<f64>,
    /// Per step: the magnitude of the stage costs (absolute part of the pruning slack).
    slack_abs: Vec<f64>,
    price: Vec<OnceLock<StepPrice>>,
}

impl Bounds {
    fn lj_at(&self, k: usize, m_pad: usize) -> std::ops::Range<usize> {
        k * m_pad..(k + 1) * m_pad
    }
    fn lbj_at(&self, k: usize, n_blocks: usize) -> std::ops::Range<usize> {
        k * n_blocks..(k + 1) * n_blocks
    }
}

/// One block of controls at a continuous state ([`HessProblem::state_block`]).
struct BlockLanes {
    bus: [f64; LANES],
    pen: [f64; LANES],
    tail: [f64; LANES],
    lb: [f64; LANES],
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

/// The AVX-512 and AVX2 builds of a node-search method (`target_feature` wrappers that
/// [`law_isa_call!`] selects among).
macro_rules! isa_wrappers {
    ($avx512:ident, $avx2:ident, $method:ident, ($($arg:ident: $ty:ty),*) -> $ret:ty) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
        unsafe fn $avx512<const EXACT: bool>(p: &HessProblem, $($arg: $ty),*) -> $ret {
            p.$method::<EXACT>($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn $avx2<const EXACT: bool>(p: &HessProblem, $($arg: $ty),*) -> $ret {
            p.$method::<EXACT>($($arg),*)
        }
    };
}

isa_wrappers!(node_best_avx512, node_best_avx2, node_best, (s: &HessStep, i: usize) -> (f64, u32));
isa_wrappers!(nodes_best_avx512, nodes_best_avx2, nodes_best, (s: &HessStep, out: &mut [(f64, u32)]) -> ());

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn best_at_state_avx2<const EXACT: bool>(
    p: &HessProblem,
    s: &HessStep,
    x: f64,
    hint: u32,
) -> (f64, u32) {
    p.best_at_state::<EXACT>(s, x, hint)
}

/// The minimum of one block's lanes by a tree (depth log2(LANES) instead of a serial chain).
#[inline(always)]
fn min_lanes(x: &[f64; LANES]) -> f64 {
    let mut t = *x;
    let mut w = LANES;
    while w > 1 {
        w /= 2;
        for l in 0..w {
            t[l] = if t[l + w] < t[l] { t[l + w] } else { t[l] };
        }
    }
    t[0]
}

/// The minimum of `x` (BIG if empty; the values are never NaN), in lanes so it vectorises.
#[inline(always)]
fn slice_min(x: &[f64]) -> f64 {
    let mut acc = [BIG; 4];
    let mut chunks = x.chunks_exact(4);
    for c in &mut chunks {
        for (a, &x) in acc.iter_mut().zip(c) {
            *a = if x < *a { x } else { *a };
        }
    }
    let m = acc[0].min(acc[1]).min(acc[2].min(acc[3]));
    chunks
        .remainder()
        .iter()
        .fold(m, |m, &x| if x < m { x } else { m })
}

/// The battery side at power `p` for the J bounds of [`HessProblem::lb_controls`]: the
/// kernel's quantities without its divisions (I = (V_oc − √D)/(2R) for the exact law, the same
/// current as 2P/(V_oc + √D) up to rounding — the bounds are a lower envelope, far from the
/// rounding, and the pruning slack covers it). The divider is the bottleneck of these loops.
#[inline(always)]
fn bound_lane<const EXACT: bool>(c: &StepCoeffs, p: f64, inv_2r: f64, inv_v: f64) -> BoundLane {
    let s = (c.voc2 - c.four_r * p).max(0.0).sqrt();
    let i = if EXACT {
        (c.voc_v - s) * inv_2r
    } else {
        p * inv_v
    };
    let ai = i.abs();
    let e = exp_poly(c.e0 + c.e1 * ai);
    BoundLane {
        deg: c.a_deg * ai * e,
        p_int: p + i * i * c.r_ohm,
        i,
        abs_i: ai,
        s,
        ddeg_di: c.a_deg * e * (1.0 + c.e1 * ai),
    }
}

/// [`bound_lane`]'s result: C_deg, P_int, I, |I|, √D and dC_deg/d|I|.
#[derive(Clone, Copy)]
struct BoundLane {
    deg: f64,
    p_int: f64,
    i: f64,
    abs_i: f64,
    s: f64,
    ddeg_di: f64,
}

/// Levels of the sparse range-minimum table over `n` nodes (ranges up to `n` long).
fn rmq_levels(n: usize) -> usize {
    (usize::BITS - n.leading_zeros()) as usize
}

/// The sparse range-minimum table of the first `n` entries of `v`: level l holds the minimum of
/// the 2^l entries from each node on; the min over nodes a..=b is that of the entries
/// (l, a) and (l, b + 1 − 2^l) with 2^l ≤ b − a + 1. One more entry, BIG, is the sentinel of
/// `node_o1` / `node_o2`.
fn sparse_min_table(v: &[f64], n: usize) -> Vec<f64> {
    let levels = rmq_levels(n);
    let mut st = vec![BIG; levels * n + 1];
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
    st
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn bounds_row_avx2(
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
unsafe fn new_step_price_avx2(p: &HessProblem, lj: &[f64], v: &[f64]) -> StepPrice {
    p.new_step_price(lj, v)
}

/// [`HessProblem::block_parts`] for 8 lanes in AVX2: the auto-vectoriser turns the portable
/// loop into strided loads across blocks; this reduces each block in registers (one vector
/// min of its halves, then two horizontal steps). Same operations (a product, a difference, and
/// exact minima), so the same values.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn block_parts_avx2(lj: &[f64], de: &[f64], lam: f64, out: &mut [f64]) {
    use std::arch::x86_64::*;
    assert!(LANES == 8 && lj.len() >= out.len() * 8 && de.len() >= out.len() * 8);
    let vl = _mm256_set1_pd(lam);
    for (b, o) in out.iter_mut().enumerate() {
        // SAFETY: the assert above keeps every load of block b in bounds.
        let (p, q) = (lj.as_ptr().add(b * 8), de.as_ptr().add(b * 8));
        let t0 = _mm256_sub_pd(_mm256_loadu_pd(p), _mm256_mul_pd(vl, _mm256_loadu_pd(q)));
        let t1 = _mm256_sub_pd(
            _mm256_loadu_pd(p.add(4)),
            _mm256_mul_pd(vl, _mm256_loadu_pd(q.add(4))),
        );
        let m = _mm256_min_pd(t0, t1);
        let h = _mm_min_pd(_mm256_castpd256_pd128(m), _mm256_extractf128_pd(m, 1));
        *o = _mm_cvtsd_f64(_mm_min_sd(h, _mm_unpackhi_pd(h, h)));
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn price_tables_avx2(p: &HessProblem, sp: &StepPrice, v: &[f64]) -> PriceTables {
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
            lbj: 0..0,
            price: OnceCell::new(),
            lj: 0..0,
            slack_abs: 0.0,
        };
        if self.mode != KernelMode::Pruned {
            return s;
        }
        let b = self.bounds();
        (s.lj, s.lbj) = (b.lj_at(k, self.m_pad), b.lbj_at(k, self.n_blocks));
        s.slack_abs = b.slack_abs[k];
        s
    }

    fn best_at_node(&self, s: &HessStep, i: usize) -> (f64, u32) {
        if self.mode == KernelMode::Scalar {
            return reference_best(self, s.k, self.grid.node(i), s.v_next.as_deref());
        }
        law_isa_call!(
            self,
            s.c.exact_law,
            node_best_avx512,
            node_best_avx2,
            node_best,
            (s, i)
        )
    }

    fn best_at_nodes(&self, s: &HessStep, out: &mut [(f64, u32)]) {
        let priced = self.mode == KernelMode::Pruned
            && self.n_blocks <= 64
            && s.v_next.is_some()
            && out.len() == self.grid.n;
        if !priced {
            for (i, o) in out.iter_mut().enumerate() {
                *o = self.best_at_node(s, i);
            }
            return;
        }
        law_isa_call!(
            self,
            s.c.exact_law,
            nodes_best_avx512,
            nodes_best_avx2,
            nodes_best,
            (s, out)
        )
    }

    fn best_at(&self, s: &HessStep, x: f64) -> (f64, u32) {
        self.best_at_hint(s, x, u32::MAX)
    }

    fn best_at_hint(&self, s: &HessStep, x: f64, hint: u32) -> (f64, u32) {
        if self.mode == KernelMode::Scalar {
            return reference_best(self, s.k, x, s.v_next.as_deref());
        }
        // (AVX-512 gains nothing in the forward lanes: the AVX2 build serves both)
        law_isa_call!(
            self,
            s.c.exact_law,
            best_at_state_avx2,
            best_at_state_avx2,
            best_at_state,
            (s, x, hint)
        )
    }
}
