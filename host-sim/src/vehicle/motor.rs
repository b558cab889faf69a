//! Traction motor: torque envelope and loss model (MODEL.md §2).

use crate::config::Preset;

/// Motor map of MODEL.md §2: constant torque to n_base, constant power above, McDonald loss model.
#[derive(Debug, Clone)]
pub struct Motor {
    pub t_max_nm: f64,
    pub n_max_rpm: f64,
    pub n_base_rpm: f64,
    /// Loss-model coefficients C0..C3 of P_loss = C0 + C1·ω + C2·ω³ + C3·T².
    pub c: [f64; 4],
    pub eta_min: f64,
    pub eta_max: f64,
}

impl Motor {
    /// Builds the map; the coefficients follow MODEL.md §2 (McDonald, AIAA 2014-0536) with the
    /// peak-efficiency point at ω_h = ω_max/2, T_h = T_max/2.
    pub fn from_preset(p: &Preset) -> Motor {
        let t_max = p.motor.t_max_nm;
        let n_max = p.motor.n_max_rpm;
        let pt = &p.powertrain;
        let w_h = rpm_to_rad_s(n_max) / 2.0;
        let t_h = t_max / 2.0;
        let eta_h = pt.eta_h;
        let k = (1.0 - eta_h) / eta_h;
        let c0 = pt.k0 * w_h * t_h / 6.0 * k;
        let c1 = -3.0 * c0 / (2.0 * w_h) + t_h * k / 4.0;
        let c2 = c0 / (2.0 * w_h.powi(3)) + t_h * k / (4.0 * w_h * w_h);
        let c3 = w_h * k / (2.0 * t_h);
        Motor {
            t_max_nm: t_max,
            n_max_rpm: n_max,
            n_base_rpm: n_max / pt.k_fw,
            c: [c0, c1, c2, c3],
            eta_min: pt.eta_min,
            eta_max: pt.eta_max,
        }
    }

    /// MODEL.md §2 torque envelope: T_max up to n_base, T_max·n_base/n above.
    pub fn torque_limit_nm(&self, n_rpm: f64) -> f64 {
        if n_rpm <= self.n_base_rpm {
            self.t_max_nm
        } else {
            self.t_max_nm * self.n_base_rpm / n_rpm
        }
    }

    /// MODEL.md §2 loss model P_loss(ω, T) = C0 + C1·ω + C2·ω³ + C3·T² (ω in rad/s, T ≥ 0).
    pub fn loss_w(&self, omega_rad_s: f64, torque_abs_nm: f64) -> f64 {
        let [c0, c1, c2, c3] = self.c;
        c0 + c1 * omega_rad_s + c2 * omega_rad_s.powi(3) + c3 * torque_abs_nm * torque_abs_nm
    }

    /// MODEL.md §2 efficiency η = |T|ω / (|T|ω + P_loss), clamped to [eta_min, eta_max].
    pub fn efficiency(&self, torque_nm: f64, omega_rad_s: f64) -> f64 {
        let t = torque_nm.abs();
        let p_mech = t * omega_rad_s;
        let eta = p_mech / (p_mech + self.loss_w(omega_rad_s, t));
        if eta.is_nan() {
            self.eta_min
        } else {
            eta.clamp(self.eta_min, self.eta_max)
        }
    }
}

/// rpm → rad/s, ω = 2π·n/60 (MODEL.md §2).
pub fn rpm_to_rad_s(n_rpm: f64) -> f64 {
    2.0 * std::f64::consts::PI * n_rpm / 60.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The efficiency map peaks at (ω_h, T_h) with η_h (the point the coefficients are built on).
    #[test]
    fn efficiency_peaks_at_design_point() {
        for name in crate::config::builtin_names() {
            let p = Preset::load(name).unwrap();
            let m = Motor::from_preset(&p);
            let w_h = rpm_to_rad_s(m.n_max_rpm) / 2.0;
            let t_h = m.t_max_nm / 2.0;
            let eta_h = m.efficiency(t_h, w_h);
            assert!(
                (eta_h - p.powertrain.eta_h).abs() < 1e-12,
                "{name}: {eta_h}"
            );
            // a fine grid around the point never beats it
            let mut best = (0.0, 0.0, 0.0);
            for i in 1..400 {
                for j in 1..400 {
                    let w = w_h * 2.0 * i as f64 / 400.0;
                    let t = m.t_max_nm * j as f64 / 400.0;
                    let e = m.efficiency(t, w);
                    if e > best.0 {
                        best = (e, w, t);
                    }
                }
            }
            assert!(best.0 <= eta_h + 1e-12, "{name}: {best:?}");
            assert!((best.1 - w_h).abs() / w_h < 0.01 && (best.2 - t_h).abs() / t_h < 0.01);
        }
    }

    #[test]
    fn envelope_is_constant_power_above_base() {
        let m = Motor::from_preset(&Preset::load("sedan").unwrap());
        let p_base = m.torque_limit_nm(m.n_base_rpm) * m.n_base_rpm;
        let p_top = m.torque_limit_nm(m.n_max_rpm) * m.n_max_rpm;
        assert!((p_base - p_top).abs() / p_base < 1e-12);
        assert_eq!(m.torque_limit_nm(10.0), m.t_max_nm);
    }
}
