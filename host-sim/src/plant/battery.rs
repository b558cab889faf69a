//! Battery pack: OCV, Rint current, pack limit, SoC (MODEL.md §4).

use crate::config::{CurrentLaw, Era, Preset};

/// A battery pack of Ns×Np cells with the LFP OCV table.
#[derive(Debug, Clone)]
pub struct BatteryPack {
    pub ns: u32,
    pub np: u32,
    /// 1/(3600·Q_bat) [1/As] and 1/Ns, precomputed for the hot path.
    inv_q_as: f64,
    inv_ns: f64,
    /// Pack capacity Q_bat = Q_cell·Np (× the era's capacity factor) \[Ah\].
    pub q_ah: f64,
    /// Pack resistance R_bat = r_cell·Ns/Np \[Ω\].
    pub r_ohm: f64,
    pub v_nom_pack: f64,
    pub v_cell_min: f64,
    pub v_cell_max: f64,
    /// Per-cell OCV table (MODEL.md §4).
    pub ocv: Table1d,
    pub law: CurrentLaw,
    pub mass_kg: f64,
    pub volume_m3: f64,
    pub soc0: f64,
    /// SoC window [soc_min, soc_max] (MODEL.md §4).
    pub soc_min: f64,
    pub soc_max: f64,
}

/// Where a step's current would take SoC_bat relative to its window (MODEL.md §4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WindowLimit {
    /// SoC_bat(k+1) stays inside.
    Inside,
    /// It would fall below soc_min (or above soc_max): the current that ends the step exactly
    /// at that edge instead, \[A\].
    Empty(f64),
    Full(f64),
}

impl BatteryPack {
    /// MODEL.md §4 pack formulas; `era.battery_capacity_factor` scales Q (the 2030+ solid-state
    /// battery of §12 doubles Q_bat in the same mass and volume).
    pub fn from_preset(p: &Preset, era: &Era) -> BatteryPack {
        let b = &p.battery;
        let c = &p.battery_cell;
        let (ns, np) = (b.ns as f64, b.np as f64);
        BatteryPack {
            ns: b.ns,
            np: b.np,
            q_ah: b.cell_ah * np * era.battery_capacity_factor,
            inv_ns: 1.0 / ns,
            inv_q_as: 1.0 / (3600.0 * b.cell_ah * np * era.battery_capacity_factor),
            r_ohm: c.r_cell_ohm * ns / np,
            v_nom_pack: c.v_nom * ns,
            v_cell_min: c.v_min,
            v_cell_max: c.v_max,
            ocv: Table1d::new(&c.ocv_soc, &c.ocv_v),
            law: c.current_law,
            mass_kg: ns * np * b.cell_kg * b.k_m,
            volume_m3: ns * np * b.cell_m3 / c.k_vol,
            soc0: c.soc0,
            soc_min: c.soc_min,
            soc_max: c.soc_max,
        }
    }

    /// Pack voltage limits 2.5·Ns and 3.6·Ns (MODEL.md §4).
    pub fn v_pack_max(&self) -> f64 {
        self.v_cell_max * self.ns as f64
    }
    pub fn v_pack_min(&self) -> f64 {
        self.v_cell_min * self.ns as f64
    }

    /// MODEL.md §4 V_oc = Ns·OCV(SoC), linear interpolation, held constant outside the table.
    pub fn ocv_v(&self, soc: f64) -> f64 {
        self.ns as f64 * self.ocv.eval(soc)
    }

    /// MODEL.md §4 pack limit: the most power the pack can give at any current, V_oc²/(4R).
    pub fn max_power_w(&self, voc: f64) -> f64 {
        voc * voc / (4.0 * self.r_ohm)
    }

    /// MODEL.md §4 current for terminal power `p_w`: the smaller root of R·I² − V_oc·I + P = 0
    /// (written as 2P/(V_oc+√·) to avoid cancellation), or P/V_oc with `current_law = p_over_voc`.
    /// `None` when V_oc² < 4·R·P (beyond the pack limit).
    pub fn current_a(&self, voc: f64, p_w: f64) -> Option<f64> {
        let disc = voc * voc - 4.0 * self.r_ohm * p_w;
        if disc < 0.0 {
            return None;
        }
        Some(match self.law {
            CurrentLaw::Exact => 2.0 * p_w / (voc + disc.sqrt()),
            CurrentLaw::POverVoc => p_w / voc,
        })
    }

    /// MODEL.md §4 chemical power P_int = P_bat + I²·R (= V_oc·I for the exact law).
    pub fn internal_power_w(&self, p_w: f64, i_a: f64) -> f64 {
        p_w + i_a * i_a * self.r_ohm
    }

    /// MODEL.md §4 SoC_bat(k+1) = SoC_bat(k) − I·Ts/(3600·Q_bat).
    pub fn soc_next(&self, soc: f64, i_a: f64, ts_s: f64) -> f64 {
        soc - i_a * ts_s * self.inv_q_as
    }

    /// MODEL.md §4 SoC window: whether current `i_a` for one step keeps SoC_bat(k+1) inside
    /// [soc_min, soc_max], and if not the current that ends the step exactly at the edge it
    /// would cross (0 when SoC_bat is already at that edge: an empty battery gives nothing more,
    /// a full one takes nothing more).
    pub fn window_limit(&self, soc: f64, i_a: f64, ts_s: f64) -> WindowLimit {
        let next = self.soc_next(soc, i_a, ts_s);
        // the current that moves SoC_bat by `soc − edge` in one step
        let to_edge = |edge: f64| (soc - edge) / (ts_s * self.inv_q_as);
        // (a discharge never takes it up, a charge never down: only they are limited)
        if i_a > 0.0 && next < self.soc_min {
            WindowLimit::Empty(to_edge(self.soc_min).clamp(0.0, i_a))
        } else if i_a < 0.0 && next > self.soc_max {
            WindowLimit::Full(to_edge(self.soc_max).clamp(i_a, 0.0))
        } else {
            WindowLimit::Inside
        }
    }

    /// MODEL.md §4 terminal power at current `i_a`, P_bat = V_oc·I − I²·R (the Rint relation
    /// that [`Self::current_a`] inverts).
    pub fn terminal_power_w(&self, voc: f64, i_a: f64) -> f64 {
        voc * i_a - i_a * i_a * self.r_ohm
    }

    /// MODEL.md §4 terminal voltage per cell, V = (V_oc − I·R)/Ns (reported, and flagged outside the cell window).
    pub fn cell_terminal_v(&self, voc: f64, i_a: f64) -> f64 {
        (voc - i_a * self.r_ohm) * self.inv_ns
    }

    /// Stored energy at nominal voltage, Q·V_nom \[kWh\].
    pub fn energy_kwh(&self) -> f64 {
        self.q_ah * self.v_nom_pack / 1000.0
    }
}

/// A piecewise-linear table y(x) on strictly rising x, held constant outside its range.
///
/// The segment is found through a small uniform lookup table plus a short forward scan, which gives
/// exactly the segment a binary search would (the plant step is the hot path of every run).
#[derive(Debug, Clone)]
pub struct Table1d {
    xs: Vec<f64>,
    ys: Vec<f64>,
    /// Segment slopes (y[j] − y[j−1])/(x[j] − x[j−1]), index j.
    slopes: Vec<f64>,
    /// For each of `LUT` equal cells of [x0, xn]: the first index j ≥ 1 with xs[j] > cell start.
    lut: Vec<usize>,
    inv_cell: f64,
}

const LUT: usize = 64;

impl Table1d {
    /// `xs` strictly rising with ≥ 2 points and `ys` of the same length (checked by the presets).
    pub fn new(xs: &[f64], ys: &[f64]) -> Table1d {
        let n = xs.len();
        let (x0, xn) = (xs[0], xs[n - 1]);
        let cell = (xn - x0) / LUT as f64;
        let lut = (0..LUT)
            .map(|c| {
                let start = x0 + c as f64 * cell;
                xs.partition_point(|&v| v <= start).clamp(1, n - 1)
            })
            .collect();
        let mut slopes = vec![0.0; n];
        for j in 1..n {
            slopes[j] = (ys[j] - ys[j - 1]) / (xs[j] - xs[j - 1]);
        }
        Table1d {
            xs: xs.to_vec(),
            ys: ys.to_vec(),
            slopes,
            lut,
            inv_cell: 1.0 / cell,
        }
    }

    /// Linear interpolation, clamped at the ends.
    pub fn eval(&self, x: f64) -> f64 {
        let (xs, ys) = (&self.xs, &self.ys);
        let n = xs.len();
        if x.is_nan() || x <= xs[0] {
            return ys[0];
        }
        if x >= xs[n - 1] {
            return ys[n - 1];
        }
        let c = (((x - xs[0]) * self.inv_cell) as usize).min(LUT - 1);
        let mut j = self.lut[c];
        // the cell start may round past x by an ulp: step back, then forward to the segment
        while j > 1 && xs[j - 1] > x {
            j -= 1;
        }
        while xs[j] <= x {
            j += 1;
        }
        ys[j - 1] + self.slopes[j] * (x - xs[j - 1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pack() -> BatteryPack {
        let p = Preset::load("sedan").unwrap();
        BatteryPack::from_preset(&p, p.default_era())
    }

    #[test]
    fn exact_current_solves_rint() {
        let b = pack();
        let voc = b.ocv_v(0.8);
        for p in [-80e3, -1e3, 0.0, 1e3, 35e3, 0.9 * b.max_power_w(voc)] {
            let i = b.current_a(voc, p).unwrap();
            let p_back = (voc - i * b.r_ohm) * i;
            assert!(
                (p_back - p).abs() <= 1e-9 * p.abs().max(1.0),
                "{p} {p_back}"
            );
            assert!((b.internal_power_w(p, i) - voc * i).abs() <= 1e-9 * (voc * i).abs().max(1.0));
        }
        assert!(b.current_a(voc, 1.0001 * b.max_power_w(voc)).is_none());
    }

    /// The lookup-table search gives exactly what a binary search gives.
    #[test]
    fn table_matches_binary_search() {
        let b = pack();
        let xs = [
            0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0,
        ];
        for i in 0..=200_000 {
            let x = -0.1 + 1.2 * i as f64 / 200_000.0;
            let j = xs.partition_point(|&v| v <= x).clamp(1, xs.len() - 1);
            let y = if x <= 0.0 {
                b.ocv.ys[0]
            } else if x >= 1.0 {
                b.ocv.ys[13]
            } else {
                let (x0, x1, y0, y1) = (xs[j - 1], xs[j], b.ocv.ys[j - 1], b.ocv.ys[j]);
                y0 + (y1 - y0) * (x - x0) / (x1 - x0)
            };
            // same segment; the precomputed slope moves the result by at most a few ulp
            assert!(
                (b.ocv.eval(x) - y).abs() <= 4.0 * f64::EPSILON * y.abs(),
                "x = {x}"
            );
        }
        assert_eq!(b.ocv.eval(f64::NAN), b.ocv.ys[0]);
    }

    /// MODEL.md §4 SoC window: a step never takes SoC_bat past an edge; at the edge the battery
    /// gives (or takes) nothing more in that direction, and the other direction stays free.
    #[test]
    fn window_limit_ends_the_step_at_the_edge() {
        let b = pack();
        let voc = b.ocv_v(0.5);
        let i = b.current_a(voc, 30e3).unwrap();
        assert_eq!(b.window_limit(0.5, i, 1.0), WindowLimit::Inside);
        assert_eq!(b.window_limit(0.5, -i, 1.0), WindowLimit::Inside);
        // a little charge left: the current that empties it exactly
        let soc = 0.2 * i / (3600.0 * b.q_ah);
        let WindowLimit::Empty(i_w) = b.window_limit(soc, i, 1.0) else {
            panic!("not empty");
        };
        assert!(i_w > 0.0 && i_w < i);
        assert!(b.soc_next(soc, i_w, 1.0).abs() <= 1e-15);
        assert_eq!(b.window_limit(0.0, i, 1.0), WindowLimit::Empty(0.0));
        assert_eq!(b.window_limit(0.0, -i, 1.0), WindowLimit::Inside);
        // a little room left: the current that fills it exactly
        let soc = 1.0 - 0.3 * i / (3600.0 * b.q_ah);
        let WindowLimit::Full(i_w) = b.window_limit(soc, -i, 1.0) else {
            panic!("not full");
        };
        assert!(i_w < 0.0 && i_w > -i);
        assert!((b.soc_next(soc, i_w, 1.0) - 1.0).abs() <= 1e-15);
        assert_eq!(b.window_limit(1.0, -i, 1.0), WindowLimit::Full(0.0));
        assert_eq!(b.window_limit(1.0, i, 1.0), WindowLimit::Inside);
        // no current, or a NaN one, is never limited
        assert_eq!(b.window_limit(0.0, 0.0, 1.0), WindowLimit::Inside);
        assert_eq!(b.window_limit(0.0, f64::NAN, 1.0), WindowLimit::Inside);
    }

    /// P_bat = V_oc·I − I²·R inverts the Rint current.
    #[test]
    fn terminal_power_inverts_the_current() {
        let b = pack();
        let voc = b.ocv_v(0.8);
        for p in [-60e3, -1e3, 0.0, 2e3, 40e3] {
            let i = b.current_a(voc, p).unwrap();
            let back = b.terminal_power_w(voc, i);
            assert!((back - p).abs() <= 1e-9 * p.abs().max(1.0), "{p} {back}");
        }
    }

    #[test]
    fn ocv_table_points() {
        let b = pack();
        assert!((b.ocv_v(0.5) - 3.300 * 118.0).abs() < 1e-9);
        assert!((b.ocv_v(0.55) - 3.302 * 118.0).abs() < 1e-9);
        assert_eq!(b.ocv_v(-1.0), 2.5 * 118.0);
    }
}
