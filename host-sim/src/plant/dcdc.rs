//! Bidirectional DC/DC converter between the SC and the DC bus (MODEL.md §6).

/// The converter: constant efficiency in both directions, rating applied to u (MODEL.md §5–§6).
#[derive(Debug, Clone, Copy)]
pub struct Dcdc {
    pub efficiency: f64,
    pub rating_w: f64,
}

impl Dcdc {
    /// MODEL.md §6 power balance: P_bat = P_d − η·P_sc (P_sc ≥ 0), P_d − P_sc/η (P_sc < 0).
    pub fn battery_power_w(&self, p_d_w: f64, p_sc_w: f64) -> f64 {
        p_d_w - self.bus_power_w(p_sc_w)
    }

    /// MODEL.md §6: power the converter delivers to the bus for SC terminal power `p_sc_w`
    /// (negative = drawn).
    pub fn bus_power_w(&self, p_sc_w: f64) -> f64 {
        if p_sc_w >= 0.0 {
            self.efficiency * p_sc_w
        } else {
            p_sc_w / self.efficiency
        }
    }

    /// MODEL.md §6 converter loss: SC-side power minus bus-side power, ≥ 0 in both directions.
    pub fn loss_w(&self, p_sc_w: f64) -> f64 {
        p_sc_w - self.bus_power_w(p_sc_w)
    }
}
