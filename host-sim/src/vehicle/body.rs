//! Vehicle body: mass and road load (MODEL.md §2).

use crate::config::{Preset, VehicleBody};

/// The vehicle body with its driveline constants.
#[derive(Debug, Clone)]
pub struct Vehicle {
    pub body: VehicleBody,
    pub g_ms2: f64,
}

impl Vehicle {
    pub fn from_preset(p: &Preset) -> Vehicle {
        Vehicle {
            body: p.vehicle.clone(),
            g_ms2: p.constants.g_ms2,
        }
    }

    /// MODEL.md §2 mass m = m_veh + m_load + m_sc; a cycle's payload column overrides m_load.
    pub fn mass_kg(&self, payload_kg: Option<f64>, m_sc_kg: f64) -> f64 {
        self.body.m_veh_kg + payload_kg.unwrap_or(self.body.m_load_kg) + m_sc_kg
    }

    /// MODEL.md §2 tractive force F = m·g·sinθ + m·g·Cr·cosθ·[v̄>0] + ½ρ·Af·Cd·v̄² + m·a.
    pub fn tractive_force_n(
        &self,
        mass_kg: f64,
        v_mean_ms: f64,
        accel_ms2: f64,
        grade_rad: f64,
    ) -> f64 {
        let b = &self.body;
        let rolling = if v_mean_ms > 0.0 {
            mass_kg * self.g_ms2 * b.cr * grade_rad.cos()
        } else {
            0.0
        };
        mass_kg * self.g_ms2 * grade_rad.sin()
            + rolling
            + 0.5 * b.rho_kg_m3 * b.af_m2 * b.cd * v_mean_ms * v_mean_ms
            + mass_kg * accel_ms2
    }

    /// MODEL.md §2 overall ratios i0·i1 per gear (a single entry i0 without an AMT), gear 1 first.
    pub fn overall_ratios(&self) -> Vec<f64> {
        if self.body.amt_ratios.is_empty() {
            vec![self.body.i0]
        } else {
            self.body
                .amt_ratios
                .iter()
                .map(|r| r * self.body.i0)
                .collect()
        }
    }
}
