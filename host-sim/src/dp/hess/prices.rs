//! The energy-price bounds of the HESS DP's branch and bound: with a price λ of SC energy, the
//! cost-to-go V = λ·SoC² + W splits every value of a block into a node-independent part (its
//! controls' J bounds minus λ·Δ) and W's minimum over the next states a state reaches, so one
//! comparison per block tests it. A price per region of nodes, least-squares fitted; per-node
//! thresholds from a sparse range-minimum table of W.

use super::super::engine::{interp, BIG, INFEASIBLE};
use super::super::kernel::LANES;
#[cfg(target_arch = "x86_64")]
use super::isa::{new_step_price_avx2, price_tables_avx2};
use super::tables::{sparse_min_table, ReachEnd};
use super::{HessProblem, HessStep, Isa};

/// Regions of nodes with a price of their own in the backward pass, and the most nodes a
/// region's next states may span for it to get one (see `price_tables`).
const REGIONS: usize = 8;
const MAX_REACH: usize = 48;

impl HessProblem<'_> {
    /// Step `s`'s [`PriceTables`], built on first use.
    #[inline(always)]
    pub(super) fn price_tables_of<'s>(
        &self,
        s: &'s HessStep,
        pb: &StepPrice,
        v: &[f64],
    ) -> &'s PriceTables {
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
    pub(super) fn step_price<'s>(&'s self, s: &'s HessStep, v: &[f64]) -> &'s StepPrice {
        let b = match &s.own {
            Some(b) => b,
            None => self.bounds(),
        };
        b.price_at(s.k).get_or_init(|| match self.isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: Isa::detect() returned Avx2 or better only after checking AVX2.
            Isa::Avx512 | Isa::Avx2 => unsafe { new_step_price_avx2(self, &b.lj[s.lj.clone()], v) },
            _ => self.new_step_price(&b.lj[s.lj.clone()], v),
        })
    }

    /// The body of [`Self::step_price`], given the step's J bounds `lj`.
    #[inline(always)]
    pub(super) fn new_step_price(&self, lj: &[f64], v: &[f64]) -> StepPrice {
        let n = self.grid.n;
        let h = self.grid.step();
        let lam = self.price_fit(v, 0..n);
        let nb = self.ctl.n_blocks;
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
            let reach = &self.nodes.reach;
            let reach = reach[first].low.lo as usize..(reach[last].high.lo as usize + 2).min(n);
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
        for (&vi, &e) in v[nodes.clone()].iter().zip(&self.nodes.x2[nodes]) {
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
            return unsafe { block_parts_avx2(lj, &self.ctl.dsq, lam, out) };
        }
        for ((o, l), d) in out
            .iter_mut()
            .zip(lj.chunks_exact(LANES))
            .zip(self.ctl.dsq.chunks_exact(LANES))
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
    pub(super) fn price_tables(&self, sp: &StepPrice, v: &[f64]) -> PriceTables {
        let n = self.grid.n;
        let (lam, margin) = (sp.lam, sp.margin);
        let mut thr = vec![-BIG; n];
        // the step's price, where a region has none of its own (wide reaches: a sparse table
        // for W's range minima)
        if sp.lam_r.iter().any(|l| l.is_nan()) {
            let w: Vec<f64> = (0..n)
                .map(|i| {
                    if v[i] < INFEASIBLE {
                        v[i] - lam * self.nodes.x2[i]
                    } else {
                        BIG
                    }
                })
                .collect();
            let st = sparse_min_table(&w, n);
            let interp_w = |e: ReachEnd| w_of(interp(v, e.lo as usize, e.w), e.s2, lam);
            for (i, t) in thr.iter_mut().enumerate() {
                let nd = &self.nodes.reach[i];
                if !nd.ok || !sp.lam_r[(i / sp.per).min(REGIONS - 1)].is_nan() {
                    continue;
                }
                let ends = interp_w(nd.high).min(interp_w(nd.low));
                let wmin = ends.min(st[nd.o1 as usize]).min(st[nd.o2 as usize]);
                *t = price_threshold(lam, self.nodes.x2[i], wmin, margin);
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
            let reach = &self.nodes.reach;
            let r0 = reach[nodes.start].low.lo as usize;
            let r1 = (reach[nodes.end - 1].high.lo as usize + 2).min(n);
            let mut w = [BIG; MAX_REACH];
            for (wk, k) in w.iter_mut().zip(r0..r1) {
                *wk = w_of(v[k], self.nodes.x2[k], lam);
            }
            for (i, t) in thr.iter_mut().enumerate().take(nodes.end).skip(nodes.start) {
                let nd = &reach[i];
                if !nd.ok {
                    continue;
                }
                let (low, high) = (nd.low, nd.high);
                let (z, a) = (low.lo as usize, high.lo as usize);
                let wmin = if z >= r0 && a < r1 {
                    // the ends, and the nodes strictly between from the table
                    let ends = w_of(interp(v, z, low.w), low.s2, lam).min(w_of(
                        interp(v, a, high.w),
                        high.s2,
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
                *t = price_threshold(lam, self.nodes.x2[i], wmin, margin);
            }
        }
        PriceTables { thr }
    }

    /// min of W = V − λ·s² over the next states from `low` to `high`: at the two ends or at a
    /// node between (the chord margin of W's convex pieces is the caller's).
    #[inline(always)]
    fn w_min(&self, v: &[f64], lam: f64, low: ReachEnd, high: ReachEnd) -> f64 {
        let (z, wz, s2z) = (low.lo as usize, low.w, low.s2);
        let (a, wa, s2a) = (high.lo as usize, high.w, high.s2);
        let mut m = w_of(interp(v, z, wz), s2z, lam).min(w_of(interp(v, a, wa), s2a, lam));
        for (&vk, &e) in v[z + 1..=a.max(z)].iter().zip(&self.nodes.x2[z + 1..]) {
            m = m.min(w_of(vk, e, lam));
        }
        m
    }

    /// Threshold of the energy-price bound at a continuous state `x`: −λ·x² − (min of W over
    /// every next state of the SC window that x can reach), see [`Self::step_price`].
    pub(super) fn state_threshold(&self, v: &[f64], lam: f64, x: f64) -> f64 {
        let sc = &self.sc;
        let (smin2, smax2) = (sc.soc_min * sc.soc_min, sc.soc_max * sc.soc_max);
        let (de_lo, de_hi) = (self.ctl.dsq[0], self.ctl.dsq[self.ctl.m - 1]);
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
        let end = |lo: usize, w: f64, s2: f64| ReachEnd {
            lo: lo as u32,
            w,
            s2,
        };
        let wmin = self.w_min(v, lam, end(a, wa, s2_lo), end(z, wz, s2_hi));
        price_threshold(lam, x * x, wmin, chord_margin(lam, self.grid.step()))
    }
}

/// The energy-price bound of one step ([`HessProblem::step_price`]), shared by the backward and
/// forward passes.
#[derive(Debug)]
pub(super) struct StepPrice {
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

/// Bytes of one step's [`StepPrice`] with `nb` blocks (its slot and block parts).
pub(super) fn step_price_bytes(nb: usize) -> usize {
    std::mem::size_of::<std::sync::OnceLock<StepPrice>>() + (1 + REGIONS) * nb * 8
}

impl StepPrice {
    /// The price and block parts for states near node `i`.
    #[inline(always)]
    pub(super) fn at_node(&self, i: usize, nb: usize) -> (f64, &[f64]) {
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
pub(super) struct PriceTables {
    /// Per node: its threshold at its region's price ([`StepPrice::at_node`]).
    pub thr: Vec<f64>,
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
