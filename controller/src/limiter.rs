//! The last line of defence before the DC/DC converter: whatever the policy says, the command
//! leaving this module is finite, within the converter rating, within the SC current limit and keeps
//! the SC inside its SoC window after the step (MODEL.md §5). Bad measurements give a safe command
//! (0 W: converter idle, SC state unchanged, the battery carries the demand) and a fault flag.

use crate::observation::{soc_sc_from_voltage, Measurement};
use serde::{Deserialize, Serialize};

/// SoC² margin kept inside the window so that f32 rounding (≈1e-7 in SoC²) can never push the
/// exactly computed next SoC outside [0.5, 1]: the limiter aims at SoC² ∈ [0.25 + m, 1 − m].
pub const SOC_SQ_MARGIN: f32 = 1.0e-6;
/// Relative margin on the current limit for the same reason.
const CURRENT_MARGIN: f32 = 1.0e-6;

/// Lower and upper SoC_sc window (MODEL.md §5), squared: the exact energy update works in SoC².
const SOC_SQ_MIN: f32 = 0.25;
const SOC_SQ_MAX: f32 = 1.0;

/// Converter and SC-pack parameters the limiter enforces.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LimiterConfig {
    /// DC/DC rating, W: |u| ≤ rating (MODEL.md §5).
    pub rating_w: f32,
    /// Pack capacitance C_sc = 3000·Np/Ns, F.
    pub capacitance_f: f32,
    /// Pack maximum voltage V_sc,max = 2.7·Ns, V.
    pub v_sc_max_v: f32,
    /// Pack current limit (1900 A per parallel string × Np), A.
    pub i_sc_max_a: f32,
    /// Control period Ts, s.
    pub ts_s: f32,
    /// Optional slew-rate limit on u, W/s.
    pub slew_w_per_s: Option<f32>,
    /// Largest plausible |P_d| measurement, W; beyond it the measurement is a fault.
    pub p_d_abs_max_w: f32,
}

/// Why a configuration was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConfigError {
    /// A parameter is not finite and strictly positive (named by field).
    NotPositive(&'static str),
}

/// Which measurement (or the command itself) tripped the fault path.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Field {
    Demand,
    SocBat,
    ScVoltage,
    Distance,
    ExpectedDistance,
    Command,
}

/// A fault: a non-finite or out-of-range value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Fault {
    NonFinite(Field),
    OutOfRange(Field),
}

/// Which limits changed the command this step (several can be active at once).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ActiveLimits {
    pub rating: bool,
    pub slew: bool,
    pub sc_current: bool,
    pub soc_window: bool,
}

impl ActiveLimits {
    /// True if any limit changed the command.
    pub fn any(&self) -> bool {
        self.rating || self.slew || self.sc_current || self.soc_window
    }
}

/// The limiter's verdict.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LimitedCommand {
    /// Command u = P_sc,total in W (positive = SC discharge), MODEL.md §5.
    pub u_w: f32,
    pub active: ActiveLimits,
    /// Set when the measurements (or the raw command) were unusable; then `u_w` is the safe 0 W.
    pub fault: Option<Fault>,
}

impl Field {
    fn code(self) -> u32 {
        match self {
            Self::Demand => 1,
            Self::SocBat => 2,
            Self::ScVoltage => 3,
            Self::Distance => 4,
            Self::ExpectedDistance => 5,
            Self::Command => 6,
        }
    }
}

impl LimitedCommand {
    /// Compact status word for telemetry (CAN, PIL files): bit 0 rating, 1 slew, 2 SC current,
    /// 3 SoC window; bits 8–15 fault: 0 none, 0x10 + field non-finite, 0x20 + field out of range
    /// (field: 1 demand, 2 SoC_bat, 3 V_sc, 4 distance, 5 expected distance, 6 command).
    pub fn status_word(&self) -> u32 {
        let a = &self.active;
        let bits = u32::from(a.rating)
            | u32::from(a.slew) << 1
            | u32::from(a.sc_current) << 2
            | u32::from(a.soc_window) << 3;
        let fault = match self.fault {
            None => 0,
            Some(Fault::NonFinite(f)) => 0x10 + f.code(),
            Some(Fault::OutOfRange(f)) => 0x20 + f.code(),
        };
        bits | fault << 8
    }
}

/// SoC_sc(k+1)² = SoC_sc² − 2·u·Ts/(C_sc·V_sc,max²) (MODEL.md §5, exact energy balance), written
/// as `soc² − u/k` with `k = C_sc·V_sc,max²/(2·Ts)` (W per unit of SoC²).
#[inline]
pub fn soc_sq_next(soc_sc: f32, u_w: f32, k_w: f32) -> f32 {
    soc_sc * soc_sc - u_w / k_w
}

/// The DC/DC command limiter (holds the previous command for the slew limit).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limiter {
    cfg: LimiterConfig,
    /// `C_sc·V_sc,max²/(2·Ts)`, see [`soc_sq_next`].
    k_w: f32,
    prev_u_w: f32,
}

fn positive(v: f32, name: &'static str) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::NotPositive(name))
    }
}

fn check(v: f32, field: Field, lo: f32, hi: f32) -> Result<(), Fault> {
    if !v.is_finite() {
        Err(Fault::NonFinite(field))
    } else if v < lo || v > hi {
        Err(Fault::OutOfRange(field))
    } else {
        Ok(())
    }
}

impl Limiter {
    /// Validate the configuration (every parameter finite and > 0).
    pub fn new(cfg: LimiterConfig) -> Result<Self, ConfigError> {
        positive(cfg.rating_w, "rating_w")?;
        positive(cfg.capacitance_f, "capacitance_f")?;
        positive(cfg.v_sc_max_v, "v_sc_max_v")?;
        positive(cfg.i_sc_max_a, "i_sc_max_a")?;
        positive(cfg.ts_s, "ts_s")?;
        positive(cfg.p_d_abs_max_w, "p_d_abs_max_w")?;
        if let Some(s) = cfg.slew_w_per_s {
            positive(s, "slew_w_per_s")?;
        }
        let k_w = cfg.capacitance_f * cfg.v_sc_max_v * cfg.v_sc_max_v / (2.0 * cfg.ts_s);
        positive(k_w, "capacitance_f·v_sc_max_v²/(2·ts_s)")?;
        Ok(Self {
            cfg,
            k_w,
            prev_u_w: 0.0,
        })
    }

    /// The configuration in force.
    pub fn config(&self) -> &LimiterConfig {
        &self.cfg
    }

    /// `C_sc·V_sc,max²/(2·Ts)` in W per unit SoC².
    pub fn k_w(&self) -> f32 {
        self.k_w
    }

    /// Forget the previous command (start of a trip).
    pub fn reset(&mut self) {
        self.prev_u_w = 0.0;
    }

    /// Fault check of one measurement: all finite, SoC_bat in [0, 1], V_sc in
    /// [0.5, 1]·V_sc,max, |P_d| ≤ p_d_abs_max_w, distance ≥ 0, expected distance not NaN/inf.
    pub fn validate(&self, m: &Measurement) -> Result<(), Fault> {
        let vmax = self.cfg.v_sc_max_v;
        check(
            m.p_d_w,
            Field::Demand,
            -self.cfg.p_d_abs_max_w,
            self.cfg.p_d_abs_max_w,
        )?;
        check(m.soc_bat, Field::SocBat, 0.0, 1.0)?;
        check(m.v_sc_v, Field::ScVoltage, 0.5 * vmax, vmax)?;
        check(m.distance_m, Field::Distance, 0.0, f32::MAX)?;
        check(
            m.expected_trip_m,
            Field::ExpectedDistance,
            f32::MIN,
            f32::MAX,
        )?;
        Ok(())
    }

    fn safe(&mut self, fault: Fault) -> LimitedCommand {
        // Safety beats the slew limit: the converter goes idle at once.
        self.prev_u_w = 0.0;
        LimitedCommand {
            u_w: 0.0,
            active: ActiveLimits::default(),
            fault: Some(fault),
        }
    }

    /// Limit the raw policy command `u_raw_w` for measurement `m`.
    ///
    /// Order: rating, then slew (soft: relative to the previous command), then the hard limits
    /// again — rating, SC current |u/V| ≤ I_max and the SoC window — so the hard envelope always
    /// wins. The SoC window is the exact energy update solved for u: next SoC² in
    /// [0.25 + m, 1 − m] ⇔ u ∈ [(SoC² − 1 + m)·k, (SoC² − 0.25 − m)·k], widened to include 0 at the
    /// window edges (u = 0 keeps the SoC where it is, which is inside).
    pub fn limit(&mut self, u_raw_w: f32, m: &Measurement) -> LimitedCommand {
        if let Err(f) = self.validate(m) {
            return self.safe(f);
        }
        if !u_raw_w.is_finite() {
            return self.safe(Fault::NonFinite(Field::Command));
        }
        let mut active = ActiveLimits::default();
        let rating = self.cfg.rating_w;
        let mut u = u_raw_w;
        if u > rating || u < -rating {
            u = u.clamp(-rating, rating);
            active.rating = true;
        }
        if let Some(slew) = self.cfg.slew_w_per_s {
            let step = slew * self.cfg.ts_s;
            let lo = self.prev_u_w - step;
            let hi = self.prev_u_w + step;
            if u < lo || u > hi {
                u = u.clamp(lo, hi);
                active.slew = true;
            }
            if u > rating || u < -rating {
                u = u.clamp(-rating, rating);
                active.rating = true;
            }
        }
        let i_lim = self.cfg.i_sc_max_a * m.v_sc_v * (1.0 - CURRENT_MARGIN);
        if u > i_lim || u < -i_lim {
            u = u.clamp(-i_lim, i_lim);
            active.sc_current = true;
        }
        let soc = soc_sc_from_voltage(m.v_sc_v, self.cfg.v_sc_max_v);
        let soc_sq = soc * soc;
        let u_hi = ((soc_sq - SOC_SQ_MIN - SOC_SQ_MARGIN) * self.k_w).max(0.0);
        let u_lo = ((soc_sq - SOC_SQ_MAX + SOC_SQ_MARGIN) * self.k_w).min(0.0);
        if u > u_hi || u < u_lo {
            u = u.clamp(u_lo, u_hi);
            active.soc_window = true;
        }
        self.prev_u_w = u;
        LimitedCommand {
            u_w: u,
            active,
            fault: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> LimiterConfig {
        // Sedan-like pack: Ns = 18, Np = 10 → C = 1666.7 F, Vmax = 48.6 V, I_max = 19 kA.
        LimiterConfig {
            rating_w: 50_000.0,
            capacitance_f: 3000.0 * 10.0 / 18.0,
            v_sc_max_v: 2.7 * 18.0,
            i_sc_max_a: 1900.0 * 10.0,
            ts_s: 1.0,
            slew_w_per_s: None,
            p_d_abs_max_w: 1.0e6,
        }
    }

    fn meas(soc_sc: f32) -> Measurement {
        Measurement {
            p_d_w: 10_000.0,
            soc_bat: 0.8,
            v_sc_v: soc_sc * 2.7 * 18.0,
            distance_m: 0.0,
            expected_trip_m: 10_000.0,
        }
    }

    #[test]
    fn rating_clamps() {
        let mut l = Limiter::new(cfg()).unwrap();
        let c = l.limit(1.0e6, &meas(0.75));
        assert!(c.u_w <= 50_000.0 && c.active.any() && c.fault.is_none());
    }

    #[test]
    fn soc_window_blocks_discharge_at_bottom_and_charge_at_top() {
        let mut l = Limiter::new(cfg()).unwrap();
        let c = l.limit(40_000.0, &meas(0.5));
        assert_eq!(c.u_w, 0.0);
        assert!(c.active.soc_window);
        let c = l.limit(-40_000.0, &meas(1.0));
        assert_eq!(c.u_w, 0.0);
        assert!(c.active.soc_window);
        // Charging at the bottom is allowed.
        let c = l.limit(-1000.0, &meas(0.5));
        assert_eq!(c.u_w, -1000.0);
        assert!(!c.active.any());
    }

    #[test]
    fn sc_current_limit_binds_for_a_small_pack() {
        let mut c = cfg();
        c.i_sc_max_a = 100.0;
        let mut l = Limiter::new(c).unwrap();
        let r = l.limit(20_000.0, &meas(0.9));
        assert!(r.active.sc_current);
        assert!(r.u_w <= 100.0 * 0.9 * 48.6);
    }

    #[test]
    fn slew_limits_steps() {
        let mut c = cfg();
        c.slew_w_per_s = Some(1000.0);
        let mut l = Limiter::new(c).unwrap();
        let r = l.limit(20_000.0, &meas(0.8));
        assert_eq!(r.u_w, 1000.0);
        assert!(r.active.slew);
        let r = l.limit(20_000.0, &meas(0.8));
        assert_eq!(r.u_w, 2000.0);
    }

    #[test]
    fn faults_give_safe_zero() {
        let mut l = Limiter::new(cfg()).unwrap();
        let mut m = meas(0.8);
        m.v_sc_v = f32::NAN;
        let r = l.limit(1000.0, &m);
        assert_eq!(r.u_w, 0.0);
        assert_eq!(r.fault, Some(Fault::NonFinite(Field::ScVoltage)));
        let r = l.limit(f32::INFINITY, &meas(0.8));
        assert_eq!(r.fault, Some(Fault::NonFinite(Field::Command)));
        let r = l.limit(1000.0, &meas(0.3));
        assert_eq!(r.fault, Some(Fault::OutOfRange(Field::ScVoltage)));
        let mut m = meas(0.8);
        m.soc_bat = 1.5;
        assert_eq!(
            l.limit(0.0, &m).fault,
            Some(Fault::OutOfRange(Field::SocBat))
        );
    }

    #[test]
    fn config_is_validated() {
        let mut c = cfg();
        c.capacitance_f = 0.0;
        assert_eq!(
            Limiter::new(c),
            Err(ConfigError::NotPositive("capacitance_f"))
        );
        let mut c = cfg();
        c.slew_w_per_s = Some(f32::NAN);
        assert!(Limiter::new(c).is_err());
    }
}
