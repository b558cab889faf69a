//! The per-candidate tables of the HESS DP: everything that does not depend on the time step
//! (the control set, the SC side of every (node, control) pair from the plant's own functions,
//! feasibility, the next-state interpolation and each node's reach), computed once per
//! candidate.

use super::super::engine::{Grid, BIG};
use super::super::kernel::{BlockTables, LANES};
use crate::config::DpConfig;
use crate::plant::supercap::ScPack;
use crate::plant::Plant;

/// The control set, padded with zeros to a whole number of blocks, and its per-control tables.
#[derive(Debug)]
pub(super) struct Controls {
    /// The controls u_j [W], padded with zeros to `m_pad`.
    pub u: Vec<f64>,
    /// Controls, padded controls (a multiple of [`LANES`]) and blocks.
    pub m: usize,
    pub m_pad: usize,
    pub n_blocks: usize,
    /// Range of the bus power over every node (padding: ±∞).
    pub bus_min: Vec<f64>,
    pub bus_max: Vec<f64>,
    /// 1 / (bus_max − bus_min), 0 where the range is empty.
    pub inv_width: Vec<f64>,
    /// Δ = SoC² − SoC_next² = 2·u·Ts/(C·V_max²) (MODEL.md §5), the same at every node, rounded
    /// as in [`ScPack::soc_sq_next`] (the forward pass subtracts it from SoC², bit for bit that
    /// function; the energy-price bounds use it as Δ).
    pub dsq: Vec<f64>,
}

/// Per (node, block) of controls.
#[derive(Debug)]
pub(super) struct NodeBlocks {
    /// 0 if some control is SC-feasible, else BIG.
    pub pen: Vec<f64>,
    /// Some control is feasible and ends in the terminal set.
    pub term: Vec<bool>,
}

/// One end of a node's reach: the interpolation of a next state (lower node, weight of the
/// node above) and its SoC².
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct ReachEnd {
    pub lo: u32,
    pub w: f64,
    pub s2: f64,
}

/// The next states a node reaches through its SC-feasible controls.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Reach {
    /// Whether any control is SC-feasible (the rest is meaningless if not).
    pub ok: bool,
    /// The next state of the first feasible control (the highest next state) and of the last.
    pub high: ReachEnd,
    pub low: ReachEnd,
    /// The sparse-table offsets ([`sparse_min_table`]) covering the nodes strictly between the
    /// two ends, or the table's BIG sentinel if there are none.
    pub o1: u32,
    pub o2: u32,
}

/// Per node.
#[derive(Debug)]
pub(super) struct Nodes {
    /// SoC².
    pub x2: Vec<f64>,
    pub reach: Vec<Reach>,
}

/// Everything [`build`] computes.
pub(super) struct CandidateTables {
    pub ctl: Controls,
    pub sc: BlockTables,
    pub blocks: NodeBlocks,
    pub nodes: Nodes,
}

/// The tables of one candidate: `dp.control_points` controls evenly over ±rating, the SC side
/// of each at every node of `grid` (MODEL.md §5, §6), and what the searches derive from it.
pub(super) fn build(plant: &Plant, sc: &ScPack, grid: Grid, dp: &DpConfig) -> CandidateTables {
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
    let size = n * m_pad;
    let mut t = BlockTables {
        bus_w: vec![0.0; size],
        pen: vec![BIG; size],
        pen_term: vec![BIG; size],
        lo: vec![0; size],
        w1: vec![0.0; size],
    };
    let mut bus_min = vec![f64::INFINITY; m_pad];
    let mut bus_max = vec![f64::NEG_INFINITY; m_pad];
    let mut blk_first = vec![u32::MAX; n * n_blocks];
    let mut term = vec![false; n * n_blocks];
    for i in 0..n {
        let soc = grid.node(i);
        for (j, &uj) in u.iter().enumerate().take(m) {
            let o = i * m_pad + j;
            let bb = j / LANES;
            // The SC side from the plant's own functions (MODEL.md §5, §6).
            let i_sc = sc.current_a(soc, uj);
            let bus = plant.dcdc.bus_power_w(sc.terminal_power_w(i_sc, uj));
            t.bus_w[o] = bus;
            bus_min[j] = bus_min[j].min(bus);
            bus_max[j] = bus_max[j].max(bus);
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
                term[nb] = true;
            }
        }
    }
    let pen: Vec<f64> = (blk_first.iter())
        .map(|&f| if f != u32::MAX { 0.0 } else { BIG })
        .collect();
    let sentinel = (rmq_levels(n) * n) as u32;
    let mut reach = vec![
        Reach {
            o1: sentinel,
            o2: sentinel,
            ..Reach::default()
        };
        n
    ];
    let x2: Vec<f64> = (0..n).map(|i| grid.node(i) * grid.node(i)).collect();
    let ts = plant.ts_s;
    for (i, r) in reach.iter_mut().enumerate() {
        let row = i * m_pad..i * m_pad + m;
        let feasible = |j: &usize| t.pen[i * m_pad + j] == 0.0;
        let (Some(f), Some(l)) = (row.clone().map(|o| o - i * m_pad).find(feasible), {
            row.clone().map(|o| o - i * m_pad).rev().find(feasible)
        }) else {
            continue;
        };
        let (of, ol) = (i * m_pad + f, i * m_pad + l);
        let x = grid.node(i);
        r.ok = true;
        r.high = ReachEnd {
            lo: t.lo[of],
            w: t.w1[of],
            s2: sc.soc_sq_next(x, u[f], ts),
        };
        r.low = ReachEnd {
            lo: t.lo[ol],
            w: t.w1[ol],
            s2: sc.soc_sq_next(x, u[l], ts),
        };
        let (a, z) = (t.lo[of] as usize, t.lo[ol] as usize);
        if z < a {
            let len = a - z;
            let lv = (usize::BITS - 1 - len.leading_zeros()) as usize;
            r.o1 = (lv * n + z + 1) as u32;
            r.o2 = (lv * n + a + 1 - (1 << lv)) as u32;
        }
    }
    let den = sc.capacitance_f * sc.v_max * sc.v_max;
    let dsq: Vec<f64> = u.iter().map(|&uj| 2.0 * uj * ts / den).collect();
    let inv_width = (bus_min.iter().zip(&bus_max))
        .map(|(&a, &b)| {
            let w = b - a;
            if w > 0.0 && w.is_finite() {
                1.0 / w
            } else {
                0.0
            }
        })
        .collect();
    CandidateTables {
        ctl: Controls {
            u,
            m,
            m_pad,
            n_blocks,
            bus_min,
            bus_max,
            inv_width,
            dsq,
        },
        sc: t,
        blocks: NodeBlocks { pen, term },
        nodes: Nodes { x2, reach },
    }
}

/// Levels of the sparse range-minimum table over `n` nodes (ranges up to `n` long).
fn rmq_levels(n: usize) -> usize {
    (usize::BITS - n.leading_zeros()) as usize
}

/// The sparse range-minimum table of the first `n` entries of `v`: level l holds the minimum of
/// the 2^l entries from each node on; the min over nodes a..=b is that of the entries
/// (l, a) and (l, b + 1 − 2^l) with 2^l ≤ b − a + 1. One more entry, BIG, is the sentinel of
/// [`Reach::o1`] / [`Reach::o2`].
pub(super) fn sparse_min_table(v: &[f64], n: usize) -> Vec<f64> {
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
