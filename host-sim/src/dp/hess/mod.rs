//! The HESS problem of MODEL.md §10 on the generic engine: state SoC_sc on `dp.soc_points` nodes
//! over the SC window, control u on `dp.control_points` points over ±rating, stage cost J_k from
//! the plant step at V_oc(k) of the battery-only run of the same vehicle (SC mass included),
//! terminal set |SoC_sc,N − soc_final| ≤ soc_final_tol on the exact next state.
//!
//! Fast path: everything independent of k (SC side, next-state interpolation, feasibility) is
//! precomputed once per candidate (`tables`); per step only the battery side runs, in blocks of
//! [`LANES`] controls with run-time selected AVX-512 / AVX2 / portable code (`isa`), and blocks
//! whose lower bound exceeds the best value found are skipped (exact branch and bound, cheapest
//! bound first: the energy-price bound of `HessProblem::step_price` per block (`prices`), then
//! per lane the first-order J bound of `HessProblem::lb_controls` at the node (`bounds`) plus
//! the exact interpolated cost-to-go). Nodes whose every reachable next state is infeasible skip
//! the search. The searches themselves: at the grid nodes (`backward`) and at the continuous
//! states of the forward pass (`forward`).

mod backward;
mod bounds;
mod forward;
mod isa;
mod prices;
mod tables;

use super::engine::{reference_best, Grid, Problem, INFEASIBLE};
use super::kernel::{stage_cost, BlockTables, StepCoeffs, LANES};
use crate::config::{AgingMode, CurrentLaw, DpConfig};
use crate::plant::supercap::ScPack;
use crate::plant::{Plant, PlantState};
use anyhow::{bail, Result};
use bounds::Bounds;
pub use isa::Isa;
use isa::{
    best_at_state_avx2, law_isa_call, node_best_avx2, node_best_avx512, nodes_best_avx2,
    nodes_best_avx512,
};
use prices::PriceTables;
use serde::Serialize;
use std::cell::OnceCell;
use std::sync::OnceLock;
use tables::{Controls, NodeBlocks, Nodes};

/// How each minimisation over the controls is done. All give the same optimum; `Scalar` steps
/// [`Plant::step_at`] for every transition (the reference), `Exhaustive` evaluates every control
/// with the fast kernel, `Pruned` adds exact branch and bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum KernelMode {
    Pruned,
    Exhaustive,
    Scalar,
}

/// Relative slack of the pruning test, covering rounding in the bounds (far above it, far below
/// any cost difference that matters).
const PRUNE_SLACK: f64 = 1e-9;

/// The most blocks of controls the pruned searches handle (their block sets are `u64` bit sets);
/// more fall back to the exhaustive search.
const MAX_BLOCKS: usize = 64;

/// The most memory one problem keeps across its passes to make them fast: every row of the
/// cost-to-go and policy, and the bounds and energy prices of every step for the forward pass
/// (~10 KB per step, so ~6,500 steps; the paper's cycles have ≤ 1,800). A longer horizon keeps
/// only every √steps-th row and recomputes the rest in the forward pass ([`Problem::keep_every`]),
/// a few hundred bytes per step in all, at the price of a second backward pass.
const FULL_TABLES_MAX_BYTES: usize = 64 << 20;

/// The HESS DP problem of one vehicle + SC pack on one cycle.
pub struct HessProblem<'a> {
    pub plant: &'a Plant,
    sc: ScPack,
    grid: Grid,
    /// The control set and its per-control tables.
    ctl: Controls,
    p_d_w: Vec<f64>,
    voc_v: Vec<f64>,
    base: StepCoeffs,
    /// Per (node, control): the SC side, precomputed.
    tables: BlockTables,
    /// Per (node, block): feasibility and the terminal rule.
    blocks: NodeBlocks,
    /// Per node: SoC² and the reach of its SC-feasible controls.
    nodes: Nodes,
    soc_final: f64,
    soc_final_tol: f64,
    pub mode: KernelMode,
    isa: Isa,
    zeros: Vec<f64>,
    /// m_pad zeros: the J bounds where none are computed (non-pruned modes).
    zeros_ctl: Vec<f64>,
    /// [`Self::lb_controls`] of every step (steps × padded controls): J_k's bounds do not depend on the
    /// cost-to-go, so the backward pass and the forward passes share one computation (unless
    /// `keep_every` > 1: then each prepared step computes its own).
    bounds: OnceLock<Bounds>,
    /// [`Problem::keep_every`].
    keep_every: usize,
    /// The shortfall mode's price of unserved energy \[CNY/kWh\] (MODEL.md §10, ours), `None`
    /// in the ordinary DP: see [`Self::set_shortfall`].
    unserved_cny_per_kwh: Option<f64>,
}

/// What one step prepares: coefficients, the next cost-to-go, this step's ranges of the
/// stage-cost bounds, and (built on first use) the backward pass's price thresholds.
pub struct HessStep {
    k: usize,
    c: StepCoeffs,
    v_next: Option<Vec<f64>>,
    /// This step's own bounds when the candidate keeps none for every step.
    own: Option<Box<Bounds>>,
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
        let t = tables::build(plant, &sc, grid, dp);
        let (n, m_pad) = (grid.n, t.ctl.m_pad);
        let steps = p_d_w.len();
        let keep_every = if steps * full_bytes_per_step(n, &t.ctl) <= FULL_TABLES_MAX_BYTES {
            1
        } else {
            steps.isqrt().max(2)
        };
        Ok(HessProblem {
            plant,
            sc,
            grid,
            ctl: t.ctl,
            p_d_w,
            voc_v,
            base,
            tables: t.sc,
            blocks: t.blocks,
            nodes: t.nodes,
            soc_final: dp.soc_final,
            soc_final_tol: dp.soc_final_tol,
            mode,
            isa: Isa::detect(),
            zeros: vec![0.0; n + 1],
            zeros_ctl: vec![0.0; m_pad],
            bounds: OnceLock::new(),
            keep_every,
            unserved_cny_per_kwh: None,
        })
    }

    /// Switch to the shortfall mode (MODEL.md §10, ours): a transition whose battery power is
    /// beyond the pack limit is no longer infeasible; the battery gives its maximum and the
    /// unserved rest costs `price_cny_per_kwh` per kWh on top of J_k
    /// ([`Plant::step_at_saturating`], [`Self::unserved_penalty_cny`]). The SC limits and the
    /// terminal set stay hard. The fast kernel and its bounds assume the pack limit is a
    /// feasibility limit, so this mode runs every transition through the scalar plant
    /// ([`KernelMode::Scalar`]): correct first, about 10× slower than the pruned kernel.
    pub fn set_shortfall(&mut self, price_cny_per_kwh: f64) {
        self.unserved_cny_per_kwh = Some(price_cny_per_kwh);
        self.mode = KernelMode::Scalar;
    }

    /// Every transition through [`Problem::stage`]: the scalar mode, and the shortfall mode
    /// whatever `mode` says (the kernel cannot price a shortfall).
    fn scalar(&self) -> bool {
        self.mode == KernelMode::Scalar || self.shortfall_mode()
    }

    /// Whether [`Self::set_shortfall`] is on.
    pub fn shortfall_mode(&self) -> bool {
        self.unserved_cny_per_kwh.is_some()
    }

    /// The penalty of a step that leaves `shortfall_w` of the demand unserved for one time step
    /// (MODEL.md §10, ours): price_unserved·shortfall·Ts/3.6e6 \[CNY\]; 0 in the ordinary DP.
    pub fn unserved_penalty_cny(&self, shortfall_w: f64) -> f64 {
        self.unserved_cny_per_kwh
            .map_or(0.0, |price| price * shortfall_w * self.plant.ts_s / 3.6e6)
    }

    /// The plant step of the DP's model at step `k` from SoC_sc `x` with command `u_w`: the
    /// scalar plant at V_oc(k) (MODEL.md §10), battery saturated in the shortfall mode.
    pub fn model_step(
        &self,
        k: usize,
        x: f64,
        u_w: f64,
    ) -> Result<crate::plant::StepOutcome, crate::plant::Infeasible> {
        let state = PlantState {
            soc_bat: self.plant.battery.soc0,
            soc_sc: x,
            q_loss: self.plant.aging.p.q_loss0,
        };
        let (voc, p_d) = (self.voc_v[k], self.p_d_w[k]);
        if self.shortfall_mode() {
            self.plant.step_at_saturating(voc, &state, u_w, p_d)
        } else {
            self.plant.step_at(voc, &state, u_w, p_d)
        }
    }

    /// Keep every `e`-th cost-to-go row ([`Problem::keep_every`]; 1: all) instead of the choice
    /// by `FULL_TABLES_MAX_BYTES`. The results are the same bit for bit.
    pub fn set_keep_every(&mut self, e: usize) {
        self.keep_every = e.max(1);
    }

    /// The memory the DP of this problem holds at its peak \[bytes\], an estimate from the sizes
    /// of its tables: the per-candidate tables, and the cost-to-go rows, policy, bounds and
    /// energy prices kept across the passes (every step's, or the kept rows' plus one segment's
    /// steps, see [`Problem::keep_every`]).
    pub fn memory_estimate_bytes(&self) -> usize {
        let (n, steps) = (self.grid.n, self.p_d_w.len());
        let candidate = self.tables.bus_w.len() * (4 * 8 + 4) + steps * 2 * 8;
        let row = row_bytes(n);
        if self.keep_every == 1 {
            candidate + steps * full_bytes_per_step(n, &self.ctl)
        } else {
            let e = self.keep_every;
            // a prepared step: its own bounds and price, its copy of V_{k+1}, the price
            // thresholds, and its policy row
            let step = bounds_bytes(&self.ctl) + 2 * row;
            candidate + steps.div_ceil(e) * row + e * step
        }
    }

    /// Use instruction set `isa`, capped at what the CPU supports (so never unsafe).
    pub fn set_isa(&mut self, isa: Isa) {
        self.isa = isa.capped();
    }

    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// The control values (W) (without padding).
    pub fn controls_w(&self) -> &[f64] {
        &self.ctl.u[..self.ctl.m]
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
}

/// Bytes of one cost-to-go row (n + 1 entries) or policy row, with their allocation.
fn row_bytes(n: usize) -> usize {
    (n + 1) * 8 + 2 * std::mem::size_of::<Vec<f64>>()
}

/// Bytes of one step's [`Bounds`] and energy price ([`prices::StepPrice`]).
fn bounds_bytes(ctl: &Controls) -> usize {
    (3 * ctl.m_pad + ctl.n_blocks + 1) * 8 + prices::step_price_bytes(ctl.n_blocks)
}

/// Bytes per step when every row and every step's bounds are kept: the bounds and price, the
/// cost-to-go row and the policy row.
fn full_bytes_per_step(n: usize, ctl: &Controls) -> usize {
    bounds_bytes(ctl) + row_bytes(n) + n * 4 + std::mem::size_of::<Vec<u32>>()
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

impl Problem for HessProblem<'_> {
    type Step = HessStep;

    fn grid(&self) -> Grid {
        self.grid
    }
    fn n_controls(&self) -> usize {
        self.ctl.m
    }
    fn n_steps(&self) -> usize {
        self.p_d_w.len()
    }

    /// The scalar plant step at V_oc(k) (MODEL.md §4–§8); in the shortfall mode J_k carries the
    /// penalty of the power left unserved.
    fn stage(&self, k: usize, x: f64, j: usize) -> Option<(f64, f64)> {
        if self.shortfall_mode() {
            return self.model_step(k, x, self.ctl.u[j]).ok().map(|o| {
                let j_k = o.cost_cny() + self.unserved_penalty_cny(o.shortfall_w);
                (j_k, o.soc_sc_next)
            });
        }
        let state = PlantState {
            soc_bat: self.plant.battery.soc0,
            soc_sc: x,
            q_loss: self.plant.aging.p.q_loss0,
        };
        self.plant
            .step_at(self.voc_v[k], &state, self.ctl.u[j], self.p_d_w[k])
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
            own: None,
            lbj: 0..0,
            price: OnceCell::new(),
            lj: 0..0,
            slack_abs: 0.0,
        };
        if self.mode != KernelMode::Pruned || self.shortfall_mode() {
            return s;
        }
        if self.keep_every > 1 {
            s.own = Some(Box::new(self.compute_bounds(k..k + 1, false)));
        }
        let b = self.step_bounds(&s).unwrap_or_else(|| self.bounds());
        let (lj, lbj) = (b.lj_at(k, self.ctl.m_pad), b.lbj_at(k, self.ctl.n_blocks));
        s.slack_abs = b.slack_abs_at(k);
        (s.lj, s.lbj) = (lj, lbj);
        s
    }

    fn keep_every(&self) -> usize {
        self.keep_every
    }

    fn best_at_node(&self, s: &HessStep, i: usize) -> (f64, u32) {
        if self.scalar() {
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
            && !self.shortfall_mode()
            && self.ctl.n_blocks <= MAX_BLOCKS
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
        if self.scalar() {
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
