//! Observation → policy state, MODEL.md §11: `s = [P̃_d, SoC_bat, SoC_sc, τ̂]`.
//!
//! This is the single definition of the mapping; SIL and the firmware call it (and the trainer is
//! to, once it exists).

use crate::policy::INPUT_ABS_MAX;
use serde::{Deserialize, Serialize};

/// What the converter MCU measures (or is told) at the start of each control step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// DC-bus power demand P_d in W (positive = traction), MODEL.md §2.
    pub p_d_w: f32,
    /// Battery state of charge in [0, 1] (from the BMS).
    pub soc_bat: f32,
    /// Supercapacitor pack voltage in V.
    pub v_sc_v: f32,
    /// Distance travelled since the trip started, m.
    pub distance_m: f32,
    /// Expected trip distance, m (≤ 0 or unknown: trip progress reads 0).
    pub expected_trip_m: f32,
}

/// Normalisation of P_d from the training cycle (MODEL.md §11), carried in the weights blob.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normalisation {
    /// μ of P_d over the training cycle, W.
    pub p_d_mean_w: f32,
    /// σ of P_d over the training cycle, W (> 0).
    pub p_d_std_w: f32,
}

/// Number of state components.
pub const STATE_LEN: usize = 4;

/// SoC_sc = V_sc / V_sc,max (MODEL.md §5).
#[inline]
pub fn soc_sc_from_voltage(v_sc_v: f32, v_sc_max_v: f32) -> f32 {
    v_sc_v / v_sc_max_v
}

/// τ̂ = distance so far / expected trip distance, clamped to [0, 1] (MODEL.md §11).
/// An unknown (≤ 0 or NaN) expected distance, or a NaN distance, gives 0.
#[inline]
pub fn trip_progress(distance_m: f32, expected_trip_m: f32) -> f32 {
    if expected_trip_m.is_nan() || expected_trip_m <= 0.0 {
        return 0.0;
    }
    let t = distance_m / expected_trip_m;
    if t.is_nan() {
        0.0
    } else {
        t.clamp(0.0, 1.0)
    }
}

/// P̃_d = (P_d − μ)/σ (MODEL.md §11), saturated at ±[`INPUT_ABS_MAX`] so both policy paths see
/// the same bounded input (the integer path's Q11 range); NaN stays NaN for the fault path.
#[inline]
pub fn normalised_demand(p_d_w: f32, norm: &Normalisation) -> f32 {
    let z = (p_d_w - norm.p_d_mean_w) / norm.p_d_std_w;
    if z.is_nan() {
        z
    } else {
        z.clamp(-INPUT_ABS_MAX, INPUT_ABS_MAX)
    }
}

/// The policy state `[P̃_d, SoC_bat, SoC_sc, τ̂]` (MODEL.md §11).
pub fn state(m: &Measurement, norm: &Normalisation, v_sc_max_v: f32) -> [f32; STATE_LEN] {
    [
        normalised_demand(m.p_d_w, norm),
        m.soc_bat,
        soc_sc_from_voltage(m.v_sc_v, v_sc_max_v),
        trip_progress(m.distance_m, m.expected_trip_m),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trip_progress_is_clamped() {
        assert_eq!(trip_progress(0.0, 1000.0), 0.0);
        assert_eq!(trip_progress(500.0, 1000.0), 0.5);
        assert_eq!(trip_progress(2000.0, 1000.0), 1.0);
        assert_eq!(trip_progress(-5.0, 1000.0), 0.0);
        assert_eq!(trip_progress(5.0, 0.0), 0.0);
        assert_eq!(trip_progress(5.0, f32::NAN), 0.0);
        assert_eq!(trip_progress(f32::NAN, 10.0), 0.0);
        assert_eq!(trip_progress(f32::INFINITY, 10.0), 1.0);
    }

    #[test]
    fn state_maps_each_component() {
        let norm = Normalisation {
            p_d_mean_w: 1000.0,
            p_d_std_w: 2000.0,
        };
        let m = Measurement {
            p_d_w: 5000.0,
            soc_bat: 0.8,
            v_sc_v: 0.75 * 48.6,
            distance_m: 250.0,
            expected_trip_m: 1000.0,
        };
        let s = state(&m, &norm, 48.6);
        assert_eq!(s[0], 2.0);
        assert_eq!(s[1], 0.8);
        assert!((s[2] - 0.75).abs() < 1e-6);
        assert_eq!(s[3], 0.25);
        let big = Measurement { p_d_w: 1.0e9, ..m };
        assert_eq!(state(&big, &norm, 48.6)[0], INPUT_ABS_MAX);
    }
}
