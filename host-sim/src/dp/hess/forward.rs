//! The forward pass's search of the HESS DP: at the exact continuous state of each step, min
//! over the controls of J_k + interpolated V_{k+1} (MODEL.md §10), the SC side computed
//! lane-wise at that state, blocks admitted by the energy-price and lane bounds (exact).

use super::super::engine::{BIG, INFEASIBLE, SNAP};
use super::super::kernel::{stage_cost_law, LANES};
use super::{fold_best, HessProblem, HessStep, KernelMode, MAX_BLOCKS, PRUNE_SLACK};

/// One block of controls at a continuous state ([`HessProblem::state_block`]).
struct BlockLanes {
    bus: [f64; LANES],
    pen: [f64; LANES],
    tail: [f64; LANES],
    lb: [f64; LANES],
}

impl HessProblem<'_> {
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
        let u_b: &[f64; LANES] = self.ctl.u[r.clone()].try_into().unwrap();
        // the per-node J bounds ln0 + ln1·bus (0 where none are computed)
        let (ln0, ln1) = if s.lj.len() == self.ctl.m_pad {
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
        let dsq: &[f64; LANES] = self.ctl.dsq[b * LANES..(b + 1) * LANES].try_into().unwrap();
        for l in 0..LANES {
            let u = u_b[l];
            let i_sc = u / (x * sc.v_max);
            let p_sc = u - i_sc * i_sc * sc.r_ohm;
            let bus = if p_sc >= 0.0 { eta * p_sc } else { p_sc / eta };
            let sq = x * x - dsq[l];
            let ok = (b * LANES + l < self.ctl.m)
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
                let snapped = (next - node(near)).abs() <= SNAP;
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
        let u: &[f64; LANES] = self.ctl.u[b * LANES..(b + 1) * LANES].try_into().unwrap();
        let mut out = [0.0; LANES];
        for l in 0..LANES {
            let j = stage_cost_law::<EXACT>(&s.c, s.c.p_d_w - lanes.bus[l], u[l]);
            let total = (j + lanes.tail[l]).min(BIG);
            out[l] = if lanes.pen[l] == 0.0 { total } else { BIG };
        }
        out
    }

    /// min over the controls of J_k + cost-to-go at a continuous state `x` (forward pass): the
    /// hinted block first, then every block the energy-price bound and the lane bounds admit
    /// (exact).
    #[inline(always)]
    pub(super) fn best_at_state<const EXACT: bool>(
        &self,
        s: &HessStep,
        x: f64,
        hint: u32,
    ) -> (f64, u32) {
        let nb = self.ctl.n_blocks;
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
            (Some(v), KernelMode::Pruned) if nb <= MAX_BLOCKS => Some((v, self.step_price(s, v))),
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
