//! Battery capacity loss (MODEL.md §7).

use crate::config::{Aging, AgingMode};

/// The capacity-loss model with its parameters and gas constant.
#[derive(Debug, Clone)]
pub struct AgingModel {
    pub p: Aging,
    pub gas_constant: f64,
    /// 1/(z·R·T), the Arrhenius denominator, precomputed (the plant step is the hot path).
    inv_zrt: f64,
    /// coeff·Q_ref^exponent·multiplier, constant in the frozen mode.
    frozen_factor: f64,
}

impl AgingModel {
    pub fn new(p: &Aging, gas_constant: f64) -> AgingModel {
        AgingModel {
            p: p.clone(),
            gas_constant,
            inv_zrt: 1.0 / (p.z * gas_constant * p.temp_k),
            frozen_factor: p.coeff * p.q_ref.powf(p.q_ref_exponent) * p.rate_multiplier,
        }
    }

    /// MODEL.md §7 Arrhenius factor exp((−Ea + k·C_rate)/(z·R·T)).
    pub fn arrhenius(&self, c_rate: f64) -> f64 {
        let p = &self.p;
        ((-p.activation_j_mol + p.c_rate_j_mol * c_rate) * self.inv_zrt).exp()
    }

    /// MODEL.md §7 Ah throughput per cell in one step, ΔAh = (|I|/Np)·Ts/3600.
    pub fn cell_ah(i_abs_a: f64, np: u32, ts_s: f64) -> f64 {
        i_abs_a / np as f64 * ts_s / 3600.0
    }

    /// MODEL.md §7 frozen increment ΔQ = coeff·ΔAh·exp(...)·Q_ref^exponent·multiplier, with
    /// C_rate = |I|/Q_bat. Markov: the same in DP, strategies, training and reports.
    pub fn delta_q_frozen(&self, i_a: f64, q_bat_ah: f64, np: u32, ts_s: f64) -> f64 {
        let i = i_a.abs();
        self.frozen_factor * Self::cell_ah(i, np, ts_s) * self.arrhenius(i / q_bat_ah)
    }

    /// MODEL.md §7 exact increment from the loss `q_now` via D = Q^(1/z), ΔD = d_coeff·exp(...)·ΔAh.
    pub fn delta_q_exact(&self, i_a: f64, q_bat_ah: f64, np: u32, ts_s: f64, q_now: f64) -> f64 {
        let i = i_a.abs();
        let p = &self.p;
        let d_now = q_now.max(0.0).powf(1.0 / p.z);
        let dd = p.d_coeff
            * self.arrhenius(i / q_bat_ah)
            * Self::cell_ah(i, np, ts_s)
            * p.rate_multiplier;
        (d_now + dd).powf(p.z) - q_now.max(0.0)
    }

    /// The increment in the configured mode.
    pub fn delta_q(&self, i_a: f64, q_bat_ah: f64, np: u32, ts_s: f64, q_now: f64) -> f64 {
        match self.p.mode {
            AgingMode::Frozen => self.delta_q_frozen(i_a, q_bat_ah, np, ts_s),
            AgingMode::Exact => self.delta_q_exact(i_a, q_bat_ah, np, ts_s, q_now),
        }
    }

    /// Closed-form law Q = b·exp(−(Ea − k·C)/(R·T))·Ah^z: the cell Ah to reach end of life at a
    /// constant C-rate (used to check that Q_ref makes ΔQ/EoL the life fraction).
    pub fn life_ah(&self, c_rate: f64) -> f64 {
        let p = &self.p;
        let rate = p.closed_form_b
            * ((-p.activation_j_mol + p.c_rate_j_mol * c_rate) / (self.gas_constant * p.temp_k))
                .exp();
        (p.eol_loss / rate).powf(1.0 / p.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Preset;

    fn model() -> AgingModel {
        let p = Preset::load("bus").unwrap();
        AgingModel::new(&p.aging, p.constants.gas_constant)
    }

    /// At Q_ref the frozen increment divided by EoL equals ΔAh / (life Ah) of the closed-form law,
    /// up to the rounding of the spec's literals (9.78e-4, −0.1779, 0.0797: ~1e-3 relative).
    #[test]
    fn frozen_increment_is_life_fraction() {
        let m = model();
        for c_rate in [0.1, 0.5, 1.0, 2.0, 4.0] {
            let q_bat = 525.0;
            let i = c_rate * q_bat;
            let dq = m.delta_q_frozen(i, q_bat, 5, 1.0);
            let life_fraction = AgingModel::cell_ah(i, 5, 1.0) / m.life_ah(c_rate);
            let rel = (dq / m.p.eol_loss - life_fraction).abs() / life_fraction;
            assert!(rel < 2e-3, "C = {c_rate}: rel {rel}");
        }
    }

    /// Integrating the exact D-state from zero to end of life takes the closed-form life Ah.
    #[test]
    fn exact_state_reaches_eol_at_life_ah() {
        let m = model();
        let c_rate = 1.0;
        let life = m.life_ah(c_rate);
        // one big step of life Ah (per cell): Np = 1, I = 3600·life A for 1 s, Q_bat so that C = 1
        let i = life * 3600.0;
        let q = m.delta_q_exact(i, i / c_rate, 1, 1.0, 0.0);
        assert!((q - m.p.eol_loss).abs() / m.p.eol_loss < 2e-3, "{q}");
    }
}

#[cfg(test)]
mod exact_mode_tests {
    use super::*;
    use crate::config::Preset;

    /// At Q = Q_ref the exact D-state increment equals the frozen one (that is what Q_ref means),
    /// up to the rounding of the spec's literals.
    #[test]
    fn exact_matches_frozen_at_q_ref() {
        let p = Preset::load("truck").unwrap();
        let m = AgingModel::new(&p.aging, p.constants.gas_constant);
        for i in [10.0, 300.0, 1500.0] {
            let f = m.delta_q_frozen(i, 840.0, 8, 1.0);
            let e = m.delta_q_exact(i, 840.0, 8, 1.0, m.p.q_ref);
            assert!((f - e).abs() / f < 2e-3, "I = {i}: {f} vs {e}");
        }
    }
}
