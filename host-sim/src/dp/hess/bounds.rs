//! The stage-cost bounds of the HESS DP's branch and bound: per step and control, a lower
//! bound of J_k over every node and its first-order version at a node. They do not depend on
//! the cost-to-go, so they are computed once per candidate and shared by the backward and
//! forward passes, with the pool that recycles their buffers between candidates; on long
//! horizons (where that would take ~9 KB per step) each prepared step computes its own.

use super::super::engine::BIG;
use super::super::kernel::{exp_poly, StepCoeffs, LANES};
#[cfg(target_arch = "x86_64")]
use super::isa::bounds_row_avx2;
use super::prices::StepPrice;
use super::{HessProblem, HessStep, Isa};
use std::cell::RefCell;
use std::sync::OnceLock;

impl HessProblem<'_> {
    /// The stage-cost bounds of every step ([`Bounds`]), computed on first use.
    pub(super) fn bounds(&self) -> &Bounds {
        self.bounds
            .get_or_init(|| self.compute_bounds(0..self.p_d_w.len(), true))
    }

    /// The [`Bounds`] of steps `ks`, in buffers from [`BOUNDS_POOL`] if `pool`.
    pub(super) fn compute_bounds(&self, ks: std::ops::Range<usize>, pool: bool) -> Bounds {
        let (steps, mp, nb) = (ks.len(), self.ctl.m_pad, self.ctl.n_blocks);
        debug_assert_eq!(nb * LANES, mp);
        let buf = |len| if pool { pooled(len) } else { vec![0.0; len] };
        let mut lj = buf(steps * mp);
        let mut ln0 = buf(steps * mp);
        let mut ln1 = buf(steps * mp);
        let mut lbj = buf(steps * nb);
        let mut slack_abs = vec![0.0; steps];
        for (r, k) in ks.clone().enumerate() {
            let rows = r * mp..(r + 1) * mp;
            let (lj, ln0) = (&mut lj[rows.clone()], &mut ln0[rows.clone()]);
            let (ln1, lbj) = (&mut ln1[rows], &mut lbj[r * nb..(r + 1) * nb]);
            slack_abs[r] = match self.isa {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: Isa::detect() returned Avx2 or better only after checking AVX2.
                Isa::Avx512 | Isa::Avx2 => unsafe { bounds_row_avx2(self, k, lj, ln0, ln1, lbj) },
                _ => self.bounds_row(k, lj, ln0, ln1, lbj),
            };
        }
        Bounds {
            first: ks.start,
            pooled: pool,
            lj,
            ln0,
            ln1,
            lbj,
            slack_abs,
            price: (0..steps).map(|_| OnceLock::new()).collect(),
        }
    }

    /// Step `s`'s bounds: its own (long horizons) or the candidate's (`None` outside the pruned
    /// mode).
    #[inline(always)]
    pub(super) fn step_bounds<'s>(&'s self, s: &'s HessStep) -> Option<&'s Bounds> {
        s.own.as_deref().or_else(|| self.bounds.get())
    }

    /// Step k's row of [`Bounds`]: the per-control J bounds, their minimum per block, and the
    /// absolute pruning slack (returned). Branch-free folds, so they vectorise.
    #[inline(always)]
    pub(super) fn bounds_row(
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
    pub(super) fn lj_node<'s>(&'s self, s: &'s HessStep) -> (&'s [f64], &'s [f64]) {
        self.step_bounds(s)
            .map_or((&[], &[]), |b| (&b.ln0[s.lj.clone()], &b.ln1[s.lj.clone()]))
    }

    /// Step `s`'s per-block J bounds (empty outside the pruned mode).
    #[inline(always)]
    pub(super) fn lbj<'s>(&'s self, s: &'s HessStep) -> &'s [f64] {
        self.step_bounds(s).map_or(&[], |b| &b.lbj[s.lbj.clone()])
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
        let mp = self.ctl.m_pad;
        let (lj, ln0, ln1, u) = (
            &mut lj[..mp],
            &mut ln0[..mp],
            &mut ln1[..mp],
            &self.ctl.u[..mp],
        );
        let (bmin, bmax) = (&self.ctl.bus_min[..mp], &self.ctl.bus_max[..mp]);
        let inv_w = &self.ctl.inv_width[..mp];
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
        for j in self.ctl.m..mp {
            (lj[j], ln0[j], ln1[j]) = (BIG, BIG, 0.0);
        }
    }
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
        if !self.pooled {
            return;
        }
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

/// The stage-cost bounds of steps `first..`, computed once per candidate (they do not depend on
/// the cost-to-go) or once per prepared step, and a slot per step for its energy price.
#[derive(Debug)]
pub(super) struct Bounds {
    /// The step of the first row.
    pub first: usize,
    /// The buffers go back to [`BOUNDS_POOL`] when dropped.
    pooled: bool,
    /// Per (step, control): [`HessProblem::lb_controls`], and its first-order version at a
    /// node, ln0 + ln1·(the control's bus power there).
    pub lj: Vec<f64>,
    pub ln0: Vec<f64>,
    pub ln1: Vec<f64>,
    /// Per (step, block): the minimum of `lj` over the block.
    pub lbj: Vec<f64>,
    /// Per step: the magnitude of the stage costs (absolute part of the pruning slack).
    pub slack_abs: Vec<f64>,
    pub price: Vec<OnceLock<StepPrice>>,
}

impl Bounds {
    pub(super) fn lj_at(&self, k: usize, m_pad: usize) -> std::ops::Range<usize> {
        let r = k - self.first;
        r * m_pad..(r + 1) * m_pad
    }
    pub(super) fn lbj_at(&self, k: usize, n_blocks: usize) -> std::ops::Range<usize> {
        let r = k - self.first;
        r * n_blocks..(r + 1) * n_blocks
    }
    pub(super) fn slack_abs_at(&self, k: usize) -> f64 {
        self.slack_abs[k - self.first]
    }
    pub(super) fn price_at(&self, k: usize) -> &OnceLock<StepPrice> {
        &self.price[k - self.first]
    }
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
