//! DC-side power demand P_d per step (MODEL.md §2): AMT gear choice, trace-miss and friction braking.
//!
//! Computed once per (vehicle, cycle, added SC mass) and shared by every strategy, the DP and SIL.

use crate::config::Preset;
use crate::cycle::Cycle;
use crate::vehicle::body::Vehicle;
use crate::vehicle::motor::{rpm_to_rad_s, Motor};
use serde::Serialize;

#[derive(Debug, thiserror::Error)]
pub enum DemandError {
    #[error("cycle `{cycle}` step {step} (t = {time_s} s): motor speed {n_rpm:.0} rpm exceeds n_max {n_max:.0} rpm in every gear; the preset/cycle pair is inconsistent")]
    OverSpeed {
        cycle: String,
        step: usize,
        time_s: f64,
        n_rpm: f64,
        n_max: f64,
    },
}

/// One step of demand.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct DemandStep {
    /// DC-side power demand including auxiliaries \[W\] (positive = traction).
    pub p_d_w: f64,
    /// Gear index, 1-based (1 for single-speed vehicles).
    pub gear: u8,
    /// Motor torque after clipping to the envelope [N·m].
    pub torque_nm: f64,
    pub n_rpm: f64,
    /// Traction torque beyond the envelope (trace miss) as shaft power \[W\].
    pub trace_miss_w: f64,
    /// Braking power sent to the friction brakes \[W\].
    pub friction_w: f64,
    pub v_mean_ms: f64,
}

/// The demand series of one vehicle on one cycle.
#[derive(Debug, Clone)]
pub struct Demand {
    pub cycle_name: String,
    pub steps: Vec<DemandStep>,
    pub ts_s: f64,
    pub added_mass_kg: f64,
}

impl Demand {
    pub fn p_d_w(&self) -> Vec<f64> {
        self.steps.iter().map(|s| s.p_d_w).collect()
    }
    /// MODEL.md §1 distance Σ v̄_k·Ts in km, the divisor of every cost per 100 km.
    pub fn distance_km(&self) -> f64 {
        self.steps
            .iter()
            .map(|s| s.v_mean_ms * self.ts_s)
            .sum::<f64>()
            / 1000.0
    }
}

/// Result of evaluating one gear at one step.
#[derive(Debug, Clone, Copy)]
struct GearEval {
    p_d_w: f64,
    torque_nm: f64,
    n_rpm: f64,
    trace_miss_w: f64,
    friction_w: f64,
    /// n ≤ n_max and |T| ≤ T_lim(n)
    within_envelope: bool,
    within_speed: bool,
}

/// Powertrain constants needed to turn wheel torque into DC power.
struct Driveline<'a> {
    motor: &'a Motor,
    eta_dcac: f64,
    p_aux_w: f64,
    r_w_m: f64,
}

impl Driveline<'_> {
    /// MODEL.md §2: T_m = T_w/(i0·i1), n_m = 60·i0·i1·v̄/(2π·r_w), P_m = T·ω·η^tag, P_d = P_m·η_dcac^tag.
    fn evaluate(&self, wheel_torque_nm: f64, v_mean_ms: f64, ratio: f64) -> GearEval {
        let t_req = wheel_torque_nm / ratio;
        let n_rpm = 60.0 * ratio * v_mean_ms / (2.0 * std::f64::consts::PI * self.r_w_m);
        let omega = rpm_to_rad_s(n_rpm);
        let t_lim = self.motor.torque_limit_nm(n_rpm);
        let within_speed = n_rpm <= self.motor.n_max_rpm;
        let within_envelope = within_speed && t_req.abs() <= t_lim;
        let torque = t_req.clamp(-t_lim, t_lim);
        let (trace_miss_w, friction_w) = if t_req > t_lim {
            ((t_req - t_lim) * omega, 0.0)
        } else if t_req < -t_lim {
            (0.0, (-t_lim - t_req) * omega)
        } else {
            (0.0, 0.0)
        };
        let p_d_w = if omega == 0.0 || torque == 0.0 {
            self.p_aux_w
        } else {
            let eta = self.motor.efficiency(torque, omega);
            let p_shaft = torque * omega;
            let p_m = if torque > 0.0 {
                p_shaft / eta
            } else {
                p_shaft * eta
            };
            let p_d = if torque > 0.0 {
                p_m / self.eta_dcac
            } else {
                p_m * self.eta_dcac
            };
            p_d + self.p_aux_w
        };
        GearEval {
            p_d_w,
            torque_nm: torque,
            n_rpm,
            trace_miss_w,
            friction_w,
            within_envelope,
            within_speed,
        }
    }
}

/// MODEL.md §2: the demand of `preset`'s vehicle carrying `added_mass_kg` (the SC pack) on `cycle`.
/// With an AMT the gear minimising P_d among envelope-feasible gears is chosen each step (ties to the
/// lower gear); if none is feasible, the largest ratio within n_max with the torque clipped.
pub fn compute(preset: &Preset, cycle: &Cycle, added_mass_kg: f64) -> Result<Demand, DemandError> {
    let vehicle = Vehicle::from_preset(preset);
    let motor = Motor::from_preset(preset);
    let drive = Driveline {
        motor: &motor,
        eta_dcac: preset.powertrain.eta_dcac,
        p_aux_w: preset.powertrain.p_aux_w,
        r_w_m: preset.vehicle.r_w_m,
    };
    let ratios = vehicle.overall_ratios();
    let mut steps = Vec::with_capacity(cycle.steps());
    for k in 0..cycle.steps() {
        let kin = cycle.step_kinematics(k);
        let mass = vehicle.mass_kg(kin.payload_kg, added_mass_kg);
        let force = vehicle.tractive_force_n(mass, kin.v_mean_ms, kin.accel_ms2, kin.grade_rad);
        let wheel_torque = force * preset.vehicle.r_w_m;
        let mut best: Option<(usize, GearEval)> = None;
        let mut fallback: Option<(usize, GearEval)> = None;
        for (g, &ratio) in ratios.iter().enumerate() {
            let e = drive.evaluate(wheel_torque, kin.v_mean_ms, ratio);
            if e.within_envelope && best.is_none_or(|(_, b)| e.p_d_w < b.p_d_w) {
                best = Some((g, e));
            }
            // fallback: the largest ratio within n_max
            if e.within_speed && fallback.is_none_or(|(f, _)| ratio > ratios[f]) {
                fallback = Some((g, e));
            }
        }
        let (g, e) = match best.or(fallback) {
            Some(x) => x,
            None => {
                let e = drive.evaluate(wheel_torque, kin.v_mean_ms, ratios[ratios.len() - 1]);
                return Err(DemandError::OverSpeed {
                    cycle: cycle.name.clone(),
                    step: k,
                    time_s: cycle.time_s[k],
                    n_rpm: e.n_rpm,
                    n_max: motor.n_max_rpm,
                });
            }
        };
        steps.push(DemandStep {
            p_d_w: e.p_d_w,
            gear: (g + 1) as u8,
            torque_nm: e.torque_nm,
            n_rpm: e.n_rpm,
            trace_miss_w: e.trace_miss_w,
            friction_w: e.friction_w,
            v_mean_ms: kin.v_mean_ms,
        });
    }
    Ok(Demand {
        cycle_name: cycle.name.clone(),
        steps,
        ts_s: preset.constants.ts_s,
        added_mass_kg,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cycle::CycleSource;

    fn cycle(rows: &str) -> Cycle {
        Cycle::from_csv_str("t.csv", rows, CycleSource::Generated).unwrap()
    }

    /// The AMT picks, among envelope-feasible gears, the one with the smallest P_d, brute-forced here
    /// against every gear's own evaluation.
    #[test]
    fn amt_gear_minimises_demand() {
        let p = Preset::load("truck").unwrap();
        let c = Cycle::builtin("chtc_ht").unwrap();
        let d = compute(&p, &c, 0.0).unwrap();
        let motor = Motor::from_preset(&p);
        let drive = Driveline {
            motor: &motor,
            eta_dcac: p.powertrain.eta_dcac,
            p_aux_w: 0.0,
            r_w_m: p.vehicle.r_w_m,
        };
        let veh = Vehicle::from_preset(&p);
        let ratios = veh.overall_ratios();
        let mut shifts = 0;
        for (k, s) in d.steps.iter().enumerate() {
            let kin = c.step_kinematics(k);
            let f = veh.tractive_force_n(
                veh.mass_kg(kin.payload_kg, 0.0),
                kin.v_mean_ms,
                kin.accel_ms2,
                kin.grade_rad,
            );
            let evals: Vec<GearEval> = ratios
                .iter()
                .map(|&r| drive.evaluate(f * p.vehicle.r_w_m, kin.v_mean_ms, r))
                .collect();
            if let Some(best) = evals
                .iter()
                .filter(|e| e.within_envelope)
                .map(|e| e.p_d_w)
                .reduce(f64::min)
            {
                assert_eq!(s.p_d_w, best, "step {k}");
                let first = evals
                    .iter()
                    .position(|e| e.within_envelope && e.p_d_w == best)
                    .unwrap();
                assert_eq!(
                    s.gear as usize,
                    first + 1,
                    "ties go to the lower gear, step {k}"
                );
            }
            if k > 0 && s.gear != d.steps[k - 1].gear {
                shifts += 1;
            }
        }
        assert!(shifts > 10, "the AMT shifts on CHTC-HT ({shifts})");
    }

    /// Traction beyond the envelope is a trace miss, braking beyond it goes to the friction brakes.
    #[test]
    fn envelope_accounting() {
        let p = Preset::load("sedan").unwrap();
        // 0 → 40 km/h in 1 s (11 m/s²) and back
        let d = compute(&p, &cycle("time_s,speed_kmh\n0,0\n1,40\n2,0\n"), 0.0).unwrap();
        assert!(d.steps[0].trace_miss_w > 0.0 && d.steps[0].friction_w == 0.0);
        assert!(d.steps[1].friction_w > 0.0 && d.steps[1].trace_miss_w == 0.0);
        assert!(
            d.steps[1].p_d_w < 0.0,
            "the envelope's share is still regenerated"
        );
        // at standstill the motor is off: P_d = P_aux = 0
        let d = compute(&p, &cycle("time_s,speed_kmh\n0,0\n1,0\n"), 0.0).unwrap();
        assert_eq!(d.steps[0].p_d_w, 0.0);
    }

    /// The SC mass enters the demand (MODEL.md §9): heavier vehicle, more traction power.
    #[test]
    fn added_mass_raises_demand() {
        let p = Preset::load("bus").unwrap();
        let c = Cycle::builtin("china_city_bus").unwrap();
        let e = |m| {
            compute(&p, &c, m)
                .unwrap()
                .steps
                .iter()
                .map(|s| s.p_d_w.max(0.0))
                .sum::<f64>()
        };
        assert!(e(90.0) > e(0.0));
    }
}
