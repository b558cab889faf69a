//! The backward pass's search of the HESS DP: at every grid node of a step, min over the
//! controls of J_k + interpolated V_{k+1} by exact branch and bound over blocks of controls
//! (the energy-price bound per block, then the first-order J bound + exact cost-to-go per lane;
//! surviving blocks through the fast kernel).

use super::super::engine::{BIG, INFEASIBLE};
use super::super::kernel::{eval_block_tables, LANES};
use super::prices::{PriceTables, StepPrice};
use super::{fold_best, HessProblem, HessStep, KernelMode, MAX_BLOCKS, PRUNE_SLACK};

impl HessProblem<'_> {
    /// Whether block `b` at node `i` may hold a value ≤ `cut`: the per-control J bound of
    /// [`Self::lb_controls`] plus the exact interpolated cost-to-go of each control.
    #[inline(always)]
    fn lanes_admit(&self, s: &HessStep, v: &[f64], i: usize, b: usize, cut: f64) -> bool {
        self.lanes_min(s, v, i, b) <= cut
    }

    /// The smallest lane bound of block `b` at node `i` (see [`Self::lanes_admit`]).
    #[inline(always)]
    fn lanes_min(&self, s: &HessStep, v: &[f64], i: usize, b: usize) -> f64 {
        let o = i * self.ctl.m_pad + b * LANES;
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
        if self.blocks.term[i * self.ctl.n_blocks + b] {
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
        let o = i * self.ctl.m_pad + b * LANES;
        let u = &self.ctl.u[b * LANES..(b + 1) * LANES];
        eval_block_tables::<EXACT>(&s.c, &self.tables, o, u, v, s.v_next.is_none(), &mut out);
        fold_best(&out, b, best);
    }

    #[inline(always)]
    pub(super) fn node_best<const EXACT: bool>(&self, s: &HessStep, i: usize) -> (f64, u32) {
        let v: &[f64] = s.v_next.as_deref().unwrap_or(&self.zeros);
        let mut best = (f64::INFINITY, 0u32);
        let nb = self.ctl.n_blocks;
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
    pub(super) fn nodes_best<const EXACT: bool>(&self, s: &HessStep, out: &mut [(f64, u32)]) {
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
        if pt.thr[i] <= -BIG {
            return (BIG, 0);
        }
        let nb = self.ctl.n_blocks;
        let q0 = i * nb;
        // the guessed block if it has a feasible control, else the feasible block with the
        // smallest price bound
        let first = if guess < nb && self.blocks.pen[q0 + guess] == 0.0 {
            guess
        } else {
            let a_lam = pb.at_node(i, nb).1;
            let mut first = (f64::INFINITY, 0);
            for (b, &a) in a_lam.iter().enumerate() {
                let l = a + self.blocks.pen[q0 + b];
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
                let o = i * self.ctl.m_pad + b * LANES;
                let u = &self.ctl.u[b * LANES..(b + 1) * LANES];
                eval_block_tables::<EXACT>(&s.c, &self.tables, o, u, v, terminal, &mut vals[q]);
            }
            for (q, &b) in chunk.iter().enumerate() {
                fold_best(&vals[q], b as usize, best);
            }
        }
    }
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
