//! The last line of defence before the DC/DC converter: whatever the policy says, the command
//! leaving this module is finite, within the converter rating, within the SC current limit and keeps
//! the SC inside its SoC window after the step (MODEL.md §5). Bad measurements give a safe command
//! (0 W: converter idle, SC state unchanged, the battery carries the demand) and a fault flag.

use crate::observation::{soc_sc_from_voltage, Measurement};
use core::fmt;
use serde::{Deserialize, Serialize};

/// SoC² margin kept inside the window so that f32 rounding (≈1e-7 in SoC²) can never push the
/// exactly computed next SoC outside [SoC_min, SoC_max]: the limiter aims at
/// SoC² ∈ [SoC_min² + m, SoC_max² − m].
pub const SOC_SQ_MARGIN: f32 = 1.0e-6;
/// Relative margin on the current limit for the same reason.
const CURRENT_MARGIN: f32 = 1.0e-6;
/// Relative band around the SoC window in which a measured V_sc is still accepted (not a fault).
/// An SC exactly at a window edge reads up to ~3e-7 outside the f32 window once the edge and the
/// voltage are rounded to f32 (the edge, V_max and V_sc each ≤ 6e-8 relative, plus the
/// product); 1 ppm covers that. Inside the band the limiter only lets the SoC move back toward the
/// window (u ≤ 0 below it, u ≥ 0 above it), so an SC at its edge is never stuck in the fault path.
pub const V_SC_EDGE_TOLERANCE: f32 = 1.0e-6;

/// Converter and SC-pack parameters the limiter enforces. The host fills it from a preset and a
/// pack size (`hess::sim::strategy::sil::limiter_config`, `hess limiter-config`); the firmware
/// takes it from the file that command writes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimiterConfig {
    /// DC/DC rating, W: |u| ≤ rating (MODEL.md §5).
    pub rating_w: f32,
    /// Pack capacitance C_sc = C_cell·Np/Ns, F.
    pub capacitance_f: f32,
    /// Pack maximum voltage V_sc,max = V_cell,max·Ns, V.
    pub v_sc_max_v: f32,
    /// Pack current limit (I_max per parallel string × Np), A.
    pub i_sc_max_a: f32,
    /// Lower end of the SC SoC window, SoC_sc = V_sc/V_sc,max (preset `sc_cell.soc_min`, MODEL.md §5).
    pub soc_sc_min: f32,
    /// Upper end of the SC SoC window (preset `sc_cell.soc_max`, MODEL.md §5).
    pub soc_sc_max: f32,
    /// Control period Ts, s.
    pub ts_s: f32,
    /// Optional slew-rate limit on u, W/s.
    #[serde(default)]
    pub slew_w_per_s: Option<f32>,
    /// Largest plausible |P_d| measurement, W; beyond it the measurement is a fault.
    pub p_d_abs_max_w: f32,
}

/// Why a configuration was refused; each variant names the field and its value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConfigError {
    /// A parameter is not finite and strictly positive.
    NotPositive { field: &'static str, value: f32 },
    /// The SoC window is not 0 < soc_sc_min ≤ soc_sc_max ≤ 1.
    SocWindow { soc_sc_min: f32, soc_sc_max: f32 },
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotPositive { field, value } => {
                write!(f, "limiter `{field}` = {value:e} must be finite and > 0")
            }
            Self::SocWindow {
                soc_sc_min,
                soc_sc_max,
            } => write!(
                f,
                "limiter SoC window [{soc_sc_min}, {soc_sc_max}] must satisfy 0 < soc_sc_min ≤ soc_sc_max ≤ 1"
            ),
        }
    }
}

impl core::error::Error for ConfigError {}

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

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Demand => "demand P_d",
            Self::SocBat => "battery SoC",
            Self::ScVoltage => "SC voltage",
            Self::Distance => "trip distance",
            Self::ExpectedDistance => "expected trip distance",
            Self::Command => "policy command",
        })
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFinite(field) => write!(f, "{field} is not finite"),
            Self::OutOfRange(field) => write!(f, "{field} is out of range"),
        }
    }
}

impl core::error::Error for Fault {}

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
    /// SoC_min² and SoC_max²: the exact energy update works in SoC².
    soc_sq_min: f32,
    soc_sq_max: f32,
    /// Accepted SC voltages: [SoC_min, SoC_max]·V_max widened by [`V_SC_EDGE_TOLERANCE`].
    v_sc_lo_v: f32,
    v_sc_hi_v: f32,
    prev_u_w: f32,
}

fn positive(value: f32, field: &'static str) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::NotPositive { field, value })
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
    /// Validate the configuration: every parameter finite and > 0, and
    /// 0 < soc_sc_min ≤ soc_sc_max ≤ 1 (SoC_sc = V/V_max cannot exceed 1: V_max is the rated voltage).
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
        let (lo, hi) = (cfg.soc_sc_min, cfg.soc_sc_max);
        if !(lo > 0.0 && lo <= hi && hi <= 1.0) {
            return Err(ConfigError::SocWindow {
                soc_sc_min: lo,
                soc_sc_max: hi,
            });
        }
        let k_w = cfg.capacitance_f * cfg.v_sc_max_v * cfg.v_sc_max_v / (2.0 * cfg.ts_s);
        positive(k_w, "capacitance_f·v_sc_max_v²/(2·ts_s)")?;
        Ok(Self {
            cfg,
            k_w,
            soc_sq_min: lo * lo,
            soc_sq_max: hi * hi,
            v_sc_lo_v: lo * cfg.v_sc_max_v * (1.0 - V_SC_EDGE_TOLERANCE),
            v_sc_hi_v: hi * cfg.v_sc_max_v * (1.0 + V_SC_EDGE_TOLERANCE),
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
    /// [SoC_min, SoC_max]·V_sc,max (± [`V_SC_EDGE_TOLERANCE`]), |P_d| ≤ p_d_abs_max_w,
    /// distance ≥ 0, expected distance not NaN/inf.
    pub fn validate(&self, m: &Measurement) -> Result<(), Fault> {
        check(
            m.p_d_w,
            Field::Demand,
            -self.cfg.p_d_abs_max_w,
            self.cfg.p_d_abs_max_w,
        )?;
        check(m.soc_bat, Field::SocBat, 0.0, 1.0)?;
        check(m.v_sc_v, Field::ScVoltage, self.v_sc_lo_v, self.v_sc_hi_v)?;
        check(m.distance_m, Field::Distance, 0.0, f32::MAX)?;
        check(
            m.expected_trip_m,
            Field::ExpectedDistance,
            f32::MIN,
            f32::MAX,
        )?;
        Ok(())
    }

    /// The safe command for a fault (0 W, converter idle) and its flag.
    pub(crate) fn safe(&mut self, fault: Fault) -> LimitedCommand {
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
    /// [SoC_min² + m, SoC_max² − m] ⇔ u ∈ [(SoC² − SoC_max² + m)·k, (SoC² − SoC_min² − m)·k],
    /// widened to include 0 at the window edges (u = 0 keeps the SoC where it is). So the next SoC
    /// stays in the window, and from the tolerance band just outside it only moves back inwards.
    pub fn limit(&mut self, u_raw_w: f32, m: &Measurement) -> LimitedCommand {
        if let Err(f) = self.validate(m) {
            return self.safe(f);
        }
        self.limit_validated(u_raw_w, m)
    }

    /// [`Self::limit`] for a measurement that already passed [`Self::validate`] (the control step
    /// validates before evaluating the actor and does not repeat it).
    #[inline(always)]
    pub(crate) fn limit_validated(&mut self, u_raw_w: f32, m: &Measurement) -> LimitedCommand {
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
        let u_hi = ((soc_sq - self.soc_sq_min - SOC_SQ_MARGIN) * self.k_w).max(0.0);
        let u_lo = ((soc_sq - self.soc_sq_max + SOC_SQ_MARGIN) * self.k_w).min(0.0);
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
        // A test pack (not a preset): Ns = 18, Np = 10 → C = 1666.7 F, Vmax = 48.6 V, I_max = 19 kA.
        LimiterConfig {
            rating_w: 50_000.0,
            capacitance_f: 3000.0 * 10.0 / 18.0,
            v_sc_max_v: 2.7 * 18.0,
            i_sc_max_a: 1900.0 * 10.0,
            soc_sc_min: 0.5,
            soc_sc_max: 1.0,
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
            Err(ConfigError::NotPositive {
                field: "capacitance_f",
                value: 0.0
            })
        );
        let mut c = cfg();
        c.slew_w_per_s = Some(f32::NAN);
        assert!(Limiter::new(c).is_err());
        for (lo, hi) in [
            (0.0, 1.0),
            (0.6, 0.5),
            (0.5, 1.01),
            (f32::NAN, 1.0),
            (0.5, f32::NAN),
            (-0.1, 0.5),
        ] {
            let c = LimiterConfig {
                soc_sc_min: lo,
                soc_sc_max: hi,
                ..cfg()
            };
            let e = Limiter::new(c).unwrap_err();
            assert!(matches!(e, ConfigError::SocWindow { .. }), "{lo} {hi}");
            let msg = std::format!("{e}");
            assert!(msg.contains("soc_sc_min"), "{msg}");
        }
    }

    extern crate std;

    #[test]
    fn errors_display_the_field_and_value() {
        let e = ConfigError::NotPositive {
            field: "ts_s",
            value: -1.0,
        };
        assert_eq!(
            std::format!("{e}"),
            "limiter `ts_s` = -1e0 must be finite and > 0"
        );
        let f: &dyn core::error::Error = &Fault::OutOfRange(Field::ScVoltage);
        assert_eq!(std::format!("{f}"), "SC voltage is out of range");
    }

    /// The window is the configured one, not 0.5/1: with [0.6, 0.9] the limiter blocks discharge
    /// at 0.6 and charge at 0.9, and the voltage check refuses 0.55·V_max and 0.95·V_max.
    #[test]
    fn soc_window_comes_from_the_config() {
        let c = LimiterConfig {
            soc_sc_min: 0.6,
            soc_sc_max: 0.9,
            ..cfg()
        };
        let mut l = Limiter::new(c).unwrap();
        let vmax = c.v_sc_max_v;
        let at = |soc: f32| Measurement {
            v_sc_v: soc * vmax,
            ..meas(0.75)
        };
        let r = l.limit(40_000.0, &at(0.6));
        assert_eq!((r.u_w, r.active.soc_window, r.fault), (0.0, true, None));
        let r = l.limit(-40_000.0, &at(0.9));
        assert_eq!((r.u_w, r.active.soc_window, r.fault), (0.0, true, None));
        // Just above the bottom: discharge only down to SoC 0.6 (exact f64 update).
        let m = at(0.61);
        let r = l.limit(40_000.0, &m);
        assert!(r.active.soc_window && r.u_w > 0.0);
        let s = f64::from(m.v_sc_v) / f64::from(vmax);
        let next = s * s
            - 2.0 * f64::from(r.u_w) * f64::from(c.ts_s)
                / (f64::from(c.capacitance_f) * f64::from(vmax) * f64::from(vmax));
        assert!((0.36..0.3601).contains(&next), "{next}");
        for soc in [0.55, 0.95] {
            let r = l.limit(0.0, &meas(soc));
            assert_eq!(r.fault, Some(Fault::OutOfRange(Field::ScVoltage)), "{soc}");
        }
    }

    /// An SC a hair below (above) the window is accepted, and may only charge (discharge).
    #[test]
    fn edge_band_only_moves_back_inwards() {
        let c = LimiterConfig {
            soc_sc_min: 0.6,
            soc_sc_max: 0.9,
            ..cfg()
        };
        let mut l = Limiter::new(c).unwrap();
        let vmax = c.v_sc_max_v;
        let below = Measurement {
            v_sc_v: 0.6 * vmax * (1.0 - 5.0e-7),
            ..meas(0.75)
        };
        let r = l.limit(10_000.0, &below);
        assert_eq!((r.u_w, r.fault), (0.0, None));
        assert_eq!(l.limit(-10_000.0, &below).u_w, -10_000.0);
        let above = Measurement {
            v_sc_v: 0.9 * vmax * (1.0 + 5.0e-7),
            ..meas(0.75)
        };
        let r = l.limit(-10_000.0, &above);
        assert_eq!((r.u_w, r.fault), (0.0, None));
        assert_eq!(l.limit(10_000.0, &above).u_w, 10_000.0);
        let far = Measurement {
            v_sc_v: 0.6 * vmax * (1.0 - 3.0e-6),
            ..meas(0.75)
        };
        assert_eq!(
            l.limit(0.0, &far).fault,
            Some(Fault::OutOfRange(Field::ScVoltage))
        );
    }
}
