//! A reusable finite-horizon dynamic-programming engine over a one-dimensional state grid
//! (MODEL.md §10): the problem supplies the control set, stage cost, transition, infeasibility and
//! terminal set; the engine owns the cost-to-go and policy tables, linear interpolation of the
//! cost-to-go and the forward pass.
//!
//! Memory: the forward pass needs V_{k+1} at every step. A problem keeps every row
//! ([`Problem::keep_every`] = 1), or on long horizons only every `every`-th row: the forward
//! pass then recomputes each segment's rows from the kept row at its end, with the same
//! arithmetic (so the same bits), at the cost of a second backward pass.
//!
//! Infeasible means a value ≥ [`INFEASIBLE`]; the engine stores [`BIG`] (finite, so that a
//! neighbour with zero interpolation weight contributes exactly 0, never NaN).

pub use super::kernel::{BIG, INFEASIBLE};

/// Positions within this distance of a node snap to it (MODEL.md §10).
pub const SNAP: f64 = 1e-9;

/// A uniform grid of `n ≥ 2` nodes over [lo, hi].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
}

impl Grid {
    pub fn new(lo: f64, hi: f64, n: usize) -> Grid {
        assert!(n >= 2 && hi > lo, "a grid needs n ≥ 2 nodes and hi > lo");
        Grid { lo, hi, n }
    }

    pub fn step(&self) -> f64 {
        (self.hi - self.lo) / (self.n - 1) as f64
    }

    /// Node `i` (the last node is exactly `hi`).
    pub fn node(&self, i: usize) -> f64 {
        if i + 1 == self.n {
            self.hi
        } else {
            self.lo + i as f64 * self.step()
        }
    }

    /// The interpolation of `x`: lower node and the weight of the node above it (0 when `x`
    /// snaps to a node). `None` outside [lo − SNAP, hi + SNAP].
    pub fn locate(&self, x: f64) -> Option<(usize, f64)> {
        if !(x >= self.lo - SNAP && x <= self.hi + SNAP) {
            return None;
        }
        let pos = (x - self.lo) / self.step();
        // `as usize` saturates at 0 and truncates, i.e. floor for pos ≥ 0 (no libm call, so this
        // inlines into the vectorised kernels); pos + 0.5 truncated is round-half-up.
        let near = ((pos + 0.5) as usize).min(self.n - 1);
        if (x - self.node(near)).abs() <= SNAP {
            return Some((near, 0.0));
        }
        let lo = (pos as usize).min(self.n - 2);
        let w = ((x - self.node(lo)) / (self.node(lo + 1) - self.node(lo))).clamp(0.0, 1.0);
        Some((lo, w))
    }
}

/// Interpolated value of the padded table `v` (length n + 1) at (lo, w).
#[inline(always)]
pub fn interp(v: &[f64], lo: usize, w: f64) -> f64 {
    (1.0 - w) * v[lo] + w * v[lo + 1]
}

/// A finite-horizon problem with a 1-D state on [`Problem::grid`] and a finite control set.
pub trait Problem: Sync {
    /// Whatever the problem prepares once per time step (e.g. step coefficients, bounds).
    type Step;
    fn grid(&self) -> Grid;
    fn n_controls(&self) -> usize;
    fn n_steps(&self) -> usize;
    /// Stage cost and exact next state of control `j` from state `x` at step `k`; `None` if infeasible.
    fn stage(&self, k: usize, x: f64, j: usize) -> Option<(f64, f64)>;
    /// Terminal cost of the exact final state; `None` outside the terminal set.
    fn terminal(&self, x: f64) -> Option<f64>;
    /// Prepare step `k`; `v_next` is the padded cost-to-go of step k + 1 (`None` at the last step,
    /// where the terminal rule applies to the exact next state).
    fn prepare(&self, k: usize, v_next: Option<&[f64]>) -> Self::Step;
    /// min over controls of J_k + V_{k+1} at grid node `i`: (value, control index); ties to the
    /// smallest index; value ≥ INFEASIBLE if no control is feasible.
    fn best_at_node(&self, step: &Self::Step, i: usize) -> (f64, u32);
    /// [`Self::best_at_node`] at every node of the step (`out` has one entry per node); a
    /// problem may search the nodes together.
    fn best_at_nodes(&self, step: &Self::Step, out: &mut [(f64, u32)]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.best_at_node(step, i);
        }
    }
    /// The same at an arbitrary (continuous) state `x`.
    fn best_at(&self, step: &Self::Step, x: f64) -> (f64, u32);
    /// [`Problem::best_at`] with a likely optimal control `hint` (the backward policy at the
    /// nearest node) that a problem may try first; the result must not depend on it.
    fn best_at_hint(&self, step: &Self::Step, x: f64, hint: u32) -> (f64, u32) {
        let _ = hint;
        self.best_at(step, x)
    }
    /// Steps between the cost-to-go rows the backward pass keeps for the forward pass: 1 keeps
    /// them all; `e` > 1 keeps those of steps 0, e, 2e, … (see the module doc).
    fn keep_every(&self) -> usize {
        1
    }
}

/// The reference minimisation (every control through [`Problem::stage`]); problems without a fast
/// path call it from `best_at_node` / `best_at`, and tests compare fast paths against it.
pub fn reference_best<P: Problem + ?Sized>(
    p: &P,
    k: usize,
    x: f64,
    v_next: Option<&[f64]>,
) -> (f64, u32) {
    let g = p.grid();
    let mut best = (BIG, 0u32);
    for j in 0..p.n_controls() {
        let Some((cost, next)) = p.stage(k, x, j) else {
            continue;
        };
        let tail = match v_next {
            None => match p.terminal(next) {
                Some(t) => t,
                None => continue,
            },
            Some(v) => match g.locate(next) {
                Some((lo, w)) => interp(v, lo, w),
                None => continue,
            },
        };
        let total = (cost + tail).min(BIG);
        if total < best.0 {
            best = (total, j as u32);
        }
    }
    best
}

/// Cost-to-go and policy tables of a backward pass at the kept steps k = r·`every`:
/// `value[r]` has n + 1 entries (the last is padding), `policy[r][i]` the chosen control index
/// (BIG and 0 where no control is feasible).
#[derive(Debug, Clone, PartialEq)]
pub struct Tables {
    pub grid: Grid,
    /// Steps between kept rows ([`Problem::keep_every`]).
    pub every: usize,
    pub value: Vec<Vec<f64>>,
    pub policy: Vec<Vec<u32>>,
}

impl Tables {
    /// Interpolated cost-to-go at a kept step k (a multiple of `every`), state x (BIG outside
    /// the grid).
    pub fn value_at(&self, k: usize, x: f64) -> f64 {
        assert_eq!(k % self.every, 0, "step {k} is not kept");
        match self.grid.locate(x) {
            Some((lo, w)) => interp(&self.value[k / self.every], lo, w),
            None => BIG,
        }
    }

    /// The row of step k if it is kept.
    pub fn row(&self, k: usize) -> Option<&[f64]> {
        if k.is_multiple_of(self.every) {
            self.value.get(k / self.every).map(|v| v.as_slice())
        } else {
            None
        }
    }
}

/// One step of the backward pass: prepare step k on `v_next` and search every node; the row
/// (padded) and policy, infeasible nodes stored canonically.
fn backward_step<P: Problem>(
    p: &P,
    k: usize,
    v_next: Option<&[f64]>,
    best: &mut [(f64, u32)],
) -> (P::Step, Vec<f64>, Vec<u32>) {
    let step = p.prepare(k, v_next);
    p.best_at_nodes(&step, best);
    let mut row = Vec::with_capacity(best.len() + 1);
    let mut pol = Vec::with_capacity(best.len());
    for &(v, j) in best.iter() {
        // Infeasible nodes are stored canonically (BIG, control 0): which infeasible value a
        // search meets first is no part of the result.
        let (v, j) = if v < INFEASIBLE { (v, j) } else { (BIG, 0) };
        row.push(v);
        pol.push(j);
    }
    row.push(0.0);
    (step, row, pol)
}

/// The backward pass: V_k(x_i) = min_j J_k(x_i, u_j) + V_{k+1}(next), from the terminal rule at
/// the last step down to k = 0, keeping the rows of every [`Problem::keep_every`]-th step.
pub fn backward<P: Problem>(p: &P) -> Tables {
    let g = p.grid();
    let steps = p.n_steps();
    let every = p.keep_every().max(1);
    // rows are built from the last step down (each written once, so never zero-filled first)
    let mut value: Vec<Vec<f64>> = Vec::with_capacity(steps.div_ceil(every));
    let mut policy: Vec<Vec<u32>> = Vec::with_capacity(steps.div_ceil(every));
    // V_{k+1} when step k + 1 is not kept (else it is `value.last()`)
    let mut next: Option<Vec<f64>> = None;
    let mut best = vec![(0.0, 0u32); g.n];
    for k in (0..steps).rev() {
        let v_next = next.as_deref().or(value.last().map(|v| v.as_slice()));
        let (_, row, pol) = backward_step(p, k, v_next, &mut best);
        if k.is_multiple_of(every) {
            value.push(row);
            policy.push(pol);
            next = None;
        } else {
            next = Some(row);
        }
    }
    value.reverse();
    policy.reverse();
    Tables {
        grid: g,
        every,
        value,
        policy,
    }
}

/// Steps k0..k1 of a backward pass recomputed from the kept row of step k1 (the terminal rule
/// if k1 is the end): each step as prepared, and its policy.
fn segment<P: Problem>(p: &P, t: &Tables, k0: usize, k1: usize) -> Vec<(P::Step, Vec<u32>)> {
    let mut best = vec![(0.0, 0u32); t.grid.n];
    let mut next: Option<Vec<f64>> = None;
    let mut out = Vec::with_capacity(k1 - k0);
    for k in (k0..k1).rev() {
        let v_next = next.as_deref().or_else(|| t.row(k + 1));
        let (step, row, pol) = backward_step(p, k, v_next, &mut best);
        out.push((step, pol));
        next = Some(row);
    }
    out.reverse();
    out
}

/// One forward pass from `x0`: at each step re-minimise J_k + V_{k+1} over all controls at the
/// exact continuous state (ties to the smallest control).
#[derive(Debug, Clone)]
pub struct Forward {
    pub controls: Vec<u32>,
    pub states: Vec<f64>,
    /// Σ J_k along the trajectory (+ terminal cost); ≥ INFEASIBLE if infeasible.
    pub cost: f64,
    /// The cost-to-go at x0 (what the backward pass promised).
    pub value0: f64,
    pub feasible: bool,
}

pub fn forward<P: Problem>(p: &P, t: &Tables, x0: f64) -> Forward {
    forward_many(p, t, &[x0]).remove(0)
}

/// Forward passes from several initial states in lockstep, preparing each step once.
pub fn forward_many<P: Problem>(p: &P, t: &Tables, x0: &[f64]) -> Vec<Forward> {
    let steps = p.n_steps();
    let mut runs: Vec<Forward> = x0
        .iter()
        .map(|&x| Forward {
            controls: Vec::with_capacity(steps),
            states: vec![x],
            cost: 0.0,
            value0: t.value_at(0, x),
            feasible: true,
        })
        .collect();
    // every row kept: step by step; else segment by segment between kept rows
    let seg_len = if t.every == 1 { 1 } else { t.every };
    for k0 in (0..steps).step_by(seg_len) {
        let k1 = (k0 + seg_len).min(steps);
        let seg = if t.every == 1 {
            vec![(p.prepare(k0, t.row(k0 + 1)), Vec::new())]
        } else {
            segment(p, t, k0, k1)
        };
        for (k, (step, pol)) in (k0..k1).zip(&seg) {
            let pol = if t.every == 1 { &t.policy[k] } else { pol };
            forward_step(p, step, k, pol, &mut runs);
        }
    }
    for f in runs.iter_mut() {
        let x = *f.states.last().unwrap_or(&0.0);
        match p.terminal(x) {
            Some(tc) => f.cost += tc,
            None => f.feasible = false,
        }
        if !f.feasible {
            f.cost = BIG;
        }
    }
    runs
}

/// Step k of the forward passes `runs`: re-minimise at each run's exact state, hinted by the
/// policy `pol` of step k at the nearest node, and step the problem.
fn forward_step<P: Problem>(p: &P, step: &P::Step, k: usize, pol: &[u32], runs: &mut [Forward]) {
    let g = p.grid();
    for f in runs.iter_mut() {
        let x = *f.states.last().unwrap_or(&0.0);
        let hint = g
            .locate(x)
            .map_or(u32::MAX, |(lo, w)| pol[if w > 0.5 { lo + 1 } else { lo }]);
        let (v, j) = p.best_at_hint(step, x, hint);
        if v >= INFEASIBLE {
            f.feasible = false;
        }
        f.controls.push(j);
        match p.stage(k, x, j as usize) {
            Some((c, next)) => {
                f.cost += c;
                f.states.push(next);
            }
            None => {
                f.feasible = false;
                f.states.push(x);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_snaps_and_interpolates() {
        let g = Grid::new(0.5, 1.0, 101);
        assert_eq!(g.locate(0.75 + 5e-10), Some((50, 0.0)));
        assert_eq!(g.locate(1.0), Some((100, 0.0)));
        assert_eq!(g.locate(0.5 - 5e-10), Some((0, 0.0)));
        assert_eq!(g.locate(0.4), None);
        let (lo, w) = g.locate(0.7525).unwrap();
        assert_eq!(lo, 50);
        assert!((w - 0.5).abs() < 1e-9);
        let mut v = vec![0.0; 102];
        v[100] = 3.0;
        v[101] = BIG; // padding is never weighted
        assert_eq!(interp(&v, 100, 0.0), 3.0);
        v[51] = BIG;
        assert!(interp(&v, 50, 1e-9) >= INFEASIBLE);
        assert_eq!(interp(&v, 50, 0.0), 0.0);
    }
}
