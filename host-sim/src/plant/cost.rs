//! Operation cost: degradation and electricity (MODEL.md §8).

/// Prices applied to one pack in one era.
#[derive(Debug, Clone, Copy)]
pub struct CostModel {
    /// V_bat,asset = Q_bat·V_nom·price_bat/1000 \[CNY\].
    pub battery_asset_cny: f64,
    pub electricity_cny_kwh: f64,
    pub eol_loss: f64,
}

impl CostModel {
    /// MODEL.md §8 battery asset value.
    pub fn new(
        q_bat_ah: f64,
        v_nom_pack: f64,
        battery_cny_kwh: f64,
        electricity_cny_kwh: f64,
        eol_loss: f64,
    ) -> Self {
        CostModel {
            battery_asset_cny: q_bat_ah * v_nom_pack * battery_cny_kwh / 1000.0,
            electricity_cny_kwh,
            eol_loss,
        }
    }

    /// MODEL.md §8 C_deg = V_asset·ΔQ/EoL, with the end-of-life loss EoL = `aging.eol_loss`.
    pub fn degradation_cny(&self, dq_loss: f64) -> f64 {
        self.battery_asset_cny / self.eol_loss * dq_loss
    }

    /// MODEL.md §8 C_ele = price·(P_bat,int + u)·Ts/3.6e6 (both storages' internal power).
    pub fn electricity_cny(&self, internal_power_w: f64, ts_s: f64) -> f64 {
        self.electricity_cny_kwh / 3.6e6 * (internal_power_w * ts_s)
    }
}

/// MODEL.md §8 SC initial cost = cost-basis energy × SC price.
pub fn sc_initial_cost_cny(cost_basis_kwh: f64, sc_cny_kwh: f64) -> f64 {
    cost_basis_kwh * sc_cny_kwh
}
