//! Supercapacitor pack (MODEL.md §5): configuration, physicals, exact energy update and limits.

use crate::config::ScCell;
use serde::Serialize;
use std::fmt;
use std::str::FromStr;

/// A series × parallel configuration such as `109s1p`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct ScConfig {
    pub ns: u32,
    pub np: u32,
}

impl ScConfig {
    pub fn cells(&self) -> u32 {
        self.ns * self.np
    }
}

impl fmt::Display for ScConfig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}s{}p", self.ns, self.np)
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
#[error("bad SC configuration `{input}`: {why} (expected NsXp with Ns, Np ≥ 1, e.g. 109s1p)")]
pub struct ScConfigError {
    pub input: String,
    pub why: &'static str,
}

impl FromStr for ScConfig {
    type Err = ScConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |why| ScConfigError {
            input: s.to_string(),
            why,
        };
        let lower = s.trim().to_ascii_lowercase();
        let body = lower
            .strip_suffix('p')
            .ok_or_else(|| err("missing the trailing `p`"))?;
        let (ns, np) = body.split_once('s').ok_or_else(|| err("missing the `s`"))?;
        let parse = |t: &str| -> Result<u32, ScConfigError> {
            if t.is_empty() || !t.bytes().all(|b| b.is_ascii_digit()) {
                return Err(err("Ns and Np must be plain positive integers"));
            }
            t.parse::<u32>().map_err(|_| err("number too large"))
        };
        let (ns, np) = (parse(ns)?, parse(np)?);
        if ns == 0 || np == 0 {
            return Err(err("Ns and Np must be at least 1"));
        }
        if ns > 100_000 || np > 100_000 {
            return Err(err("Ns and Np must be at most 100000"));
        }
        Ok(ScConfig { ns, np })
    }
}

/// Why a supercapacitor command cannot be applied this step (MODEL.md §5 limits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ScLimit {
    Rating,
    SocWindow,
    Current,
    /// A NaN or infinite command.
    NonFinite,
}

/// A supercapacitor pack of Ns×Np cells.
#[derive(Debug, Clone)]
pub struct ScPack {
    pub config: ScConfig,
    /// V_sc,max = V_cell,max·Ns \[V\].
    pub v_max: f64,
    /// C_sc = C_cell·Np/Ns \[F\].
    pub capacitance_f: f64,
    /// R_sc = r_cell·Ns/Np \[Ω\].
    pub r_ohm: f64,
    pub mass_kg: f64,
    pub volume_m3: f64,
    /// Current limit of the pack, I_max per string × Np \[A\].
    pub i_max_a: f64,
    pub soc_min: f64,
    pub soc_max: f64,
    /// Reported stored energy, cells × `sc_cell.stored_energy_wh` \[kWh\].
    pub stored_energy_kwh: f64,
    /// Cost basis, cells × `sc_cell.cost_basis_wh` \[kWh\].
    pub cost_basis_kwh: f64,
    pub v_min: f64,
}

impl ScPack {
    /// MODEL.md §5 pack formulas.
    pub fn new(cell: &ScCell, config: ScConfig) -> ScPack {
        let (ns, np) = (config.ns as f64, config.np as f64);
        let cells = ns * np;
        ScPack {
            config,
            v_max: cell.v_max * ns,
            v_min: cell.v_min * ns,
            capacitance_f: cell.capacitance_f * np / ns,
            r_ohm: cell.r_ohm * ns / np,
            mass_kg: cells * cell.mass_kg * cell.k_m,
            volume_m3: cells * cell.volume_m3 * cell.k_vol,
            i_max_a: cell.i_max_a * np,
            soc_min: cell.soc_min,
            soc_max: cell.soc_max,
            stored_energy_kwh: cells * cell.stored_energy_wh / 1000.0,
            cost_basis_kwh: cells * cell.cost_basis_wh / 1000.0,
        }
    }

    /// MODEL.md §5 I_sc = u/V with V = SoC·V_max at the start of the step.
    pub fn current_a(&self, soc: f64, u_w: f64) -> f64 {
        u_w / (soc * self.v_max)
    }

    /// MODEL.md §5 terminal power P_sc = u − I²·R_sc.
    pub fn terminal_power_w(&self, i_a: f64, u_w: f64) -> f64 {
        u_w - i_a * i_a * self.r_ohm
    }

    /// MODEL.md §5 exact energy balance: SoC(k+1)² = SoC² − 2·u·Ts/(C·V_max²).
    pub fn soc_sq_next(&self, soc: f64, u_w: f64, ts_s: f64) -> f64 {
        soc * soc - 2.0 * u_w * ts_s / (self.capacitance_f * self.v_max * self.v_max)
    }

    /// MODEL.md §5 energy stored in the capacitance at `soc`, ½·C·(SoC·V_max)² \[J\].
    pub fn energy_j(&self, soc: f64) -> f64 {
        let v = soc * self.v_max;
        0.5 * self.capacitance_f * v * v
    }

    /// MODEL.md §5 limits: |u| ≤ rating, next SoC² in [SoC_min², SoC_max²] (edges included),
    /// |I_sc| ≤ I_max. Returns the next SoC.
    pub fn check(&self, soc: f64, u_w: f64, rating_w: f64, ts_s: f64) -> Result<f64, ScLimit> {
        if u_w.abs() > rating_w {
            return Err(ScLimit::Rating);
        }
        let sq = self.soc_sq_next(soc, u_w, ts_s);
        if !(sq >= self.soc_min * self.soc_min && sq <= self.soc_max * self.soc_max) {
            return Err(ScLimit::SocWindow);
        }
        if self.current_a(soc, u_w).abs() > self.i_max_a {
            return Err(ScLimit::Current);
        }
        Ok(sq.sqrt())
    }

    /// The interval of commands that pass [`ScPack::check`] at `soc` (empty only outside the window).
    pub fn u_range_w(&self, soc: f64, rating_w: f64, ts_s: f64) -> (f64, f64) {
        let k = self.capacitance_f * self.v_max * self.v_max / (2.0 * ts_s);
        let i_lim = self.i_max_a * soc * self.v_max;
        let lo = ((soc * soc - self.soc_max * self.soc_max) * k)
            .max(-rating_w)
            .max(-i_lim);
        let hi = ((soc * soc - self.soc_min * self.soc_min) * k)
            .min(rating_w)
            .min(i_lim);
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Preset;

    fn pack(s: &str) -> ScPack {
        ScPack::new(&Preset::load("sedan").unwrap().sc_cell, s.parse().unwrap())
    }

    #[test]
    fn parse_configs() {
        assert_eq!(
            "109s1p".parse::<ScConfig>().unwrap(),
            ScConfig { ns: 109, np: 1 }
        );
        assert_eq!(
            "200S5P".parse::<ScConfig>().unwrap(),
            ScConfig { ns: 200, np: 5 }
        );
        for bad in [
            "",
            "109",
            "109s",
            "s1p",
            "0s1p",
            "109s0p",
            "-1s1p",
            "1.5s1p",
            "10s1px",
            "999999999999s1p",
            "1s1p1p",
        ] {
            assert!(bad.parse::<ScConfig>().is_err(), "{bad}");
        }
    }

    /// The exact update conserves energy: ½C(V₀² − V₁²) = u·Ts, independent of R_sc.
    #[test]
    fn exact_energy_update() {
        let sc = pack("109s1p");
        for &(soc, u) in &[(0.75, 20e3), (0.9, -35e3), (0.6, 49e3), (0.99, 0.0)] {
            let next = sc.soc_sq_next(soc, u, 1.0).sqrt();
            let de = sc.energy_j(soc) - sc.energy_j(next);
            assert!((de - u).abs() <= 1e-9 * u.abs().max(1.0), "{de} vs {u}");
        }
    }

    #[test]
    fn u_range_matches_check() {
        let sc = pack("109s1p");
        for &soc in &[0.5, 0.52, 0.75, 0.99, 1.0] {
            let (lo, hi) = sc.u_range_w(soc, 50e3, 1.0);
            assert!(sc.check(soc, lo, 50e3, 1.0).is_ok() || (lo - hi).abs() < 1e-6);
            assert!(sc.check(soc, hi * (1.0 - 1e-12), 50e3, 1.0).is_ok());
            assert!(sc.check(soc, hi + 1.0, 50e3, 1.0).is_err());
            assert!(sc.check(soc, lo - 1.0, 50e3, 1.0).is_err());
        }
        // u = 0 at the window edges is feasible
        assert!(sc.check(0.5, 0.0, 50e3, 1.0).is_ok());
        assert!(sc.check(1.0, 0.0, 50e3, 1.0).is_ok());
    }
}
