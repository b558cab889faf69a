//! The synthetic mine cycles of MODEL.md §14: two legs of standstill, ramp up, cruise, ramp
//! down, standstill; leg 1 climbs, leg 2 descends; the payload rides on one of them.

use crate::cycle::{Cycle, CycleError, CycleSource, MAX_GRADE_PCT, MAX_PAYLOAD_KG, MAX_ROWS};
use crate::cycle::{MAX_SPEED_KMH, STEP_S};
use std::fmt::Write;

/// Which leg carries the payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MineKind {
    /// Loaded on the climbing leg 1, empty on the descending leg 2.
    Uphill,
    /// Empty on the climbing leg 1, loaded on the descending leg 2.
    Downhill,
}

impl MineKind {
    /// The built-in cycle name this kind reproduces with the default parameters.
    pub fn cycle_name(self) -> &'static str {
        match self {
            MineKind::Uphill => "mine_uphill",
            MineKind::Downhill => "mine_downhill",
        }
    }
}

/// Generator parameters; [`MineParams::defaults`] gives MODEL.md §14.
#[derive(Debug, Clone, PartialEq)]
pub struct MineParams {
    pub kind: MineKind,
    /// Magnitude of the grade: leg 1 at +grade_pct, leg 2 at −grade_pct.
    pub grade_pct: f64,
    /// Distance of each leg, ramps included.
    pub leg_km: f64,
    /// Cruise speed.
    pub speed_kmh: f64,
    /// Payload on the loaded leg (the other leg carries 0 kg).
    pub payload_kg: f64,
    /// Acceleration and deceleration magnitude of the ramps.
    pub accel_ms2: f64,
    /// Standstill at the start and at the end of each leg.
    pub standstill_s: f64,
}

impl MineParams {
    /// MODEL.md §14 defaults: 6 %, 5 km legs, 30 km/h, 18000 kg, 0.5 m/s², 20 s standstills.
    pub fn defaults(kind: MineKind) -> Self {
        MineParams {
            kind,
            grade_pct: 6.0,
            leg_km: 5.0,
            speed_kmh: 30.0,
            payload_kg: 18000.0,
            accel_ms2: 0.5,
            standstill_s: 20.0,
        }
    }

    fn validate(&self) -> Result<(), CycleError> {
        let bad = |field: &'static str, value: f64, reason: String| {
            Err(CycleError::MineParam {
                field,
                value,
                reason,
            })
        };
        let checks: [(&'static str, f64, f64, f64, bool); 6] = [
            // (field, value, low, high, low bound exclusive)
            ("grade_pct", self.grade_pct, 0.0, MAX_GRADE_PCT, false),
            ("leg_km", self.leg_km, 0.0, 1000.0, true),
            ("speed_kmh", self.speed_kmh, 0.0, MAX_SPEED_KMH, true),
            ("payload_kg", self.payload_kg, 0.0, MAX_PAYLOAD_KG, false),
            ("accel_ms2", self.accel_ms2, 0.0, 10.0, true),
            ("standstill_s", self.standstill_s, 0.0, 86_400.0, false),
        ];
        for (field, value, low, high, exclusive) in checks {
            let below = if exclusive { value <= low } else { value < low };
            if !value.is_finite() || below || value > high {
                let open = if exclusive { "(" } else { "[" };
                return bad(
                    field,
                    value,
                    format!("must be a finite number in {open}{low}, {high}]"),
                );
            }
        }
        let v_ms = self.speed_kmh / 3.6;
        let ramps_m = v_ms * v_ms / self.accel_ms2;
        if self.leg_km * 1000.0 < ramps_m {
            return bad(
                "leg_km",
                self.leg_km,
                format!(
                    "shorter than the two ramps to {} km/h and back at {} m/s² ({:.4} km)",
                    self.speed_kmh,
                    self.accel_ms2,
                    ramps_m / 1000.0
                ),
            );
        }
        Ok(())
    }
}

/// Speed of one leg at leg-local time `tau_s` (MODEL.md §14): standstill, ramp up at `a`,
/// cruise at `v`, ramp down at `a`, standstill. Returns m/s.
fn leg_speed_ms(p: &MineParams, tau_s: f64) -> f64 {
    let v = p.speed_kmh / 3.6;
    let a = p.accel_ms2;
    let ramp_s = v / a;
    // Cruise lasts until the leg's distance (ramps included, v²/a in all) is leg_km.
    let cruise_s = (p.leg_km * 1000.0 - v * v / a) / v;
    let up_start = p.standstill_s;
    let cruise_start = up_start + ramp_s;
    let down_start = cruise_start + cruise_s;
    let down_end = down_start + ramp_s;
    let speed = if tau_s < up_start {
        0.0
    } else if tau_s < cruise_start {
        a * (tau_s - up_start)
    } else if tau_s < down_start {
        v
    } else if tau_s < down_end {
        v - a * (tau_s - down_start)
    } else {
        0.0
    };
    speed.clamp(0.0, v)
}

/// Generates the mine cycle of MODEL.md §14. Leg 2 starts at the exact (non-integer) end of
/// leg 1; samples are taken at integer seconds from 0 to the last whole second of the profile;
/// a row belongs to leg 2 if its time is ≥ the leg-1 duration. Speeds are rounded to 3 decimals,
/// as written to the CSV, so the returned cycle equals the one read back from [`to_csv`].
pub fn generate(p: &MineParams) -> Result<Cycle, CycleError> {
    p.validate()?;
    let v = p.speed_kmh / 3.6;
    let leg_s = 2.0 * p.standstill_s + v / p.accel_ms2 + p.leg_km * 1000.0 / v;
    // The small allowance keeps a mathematically whole end time whole despite rounding.
    let last_row = (2.0 * leg_s / STEP_S + 1e-9).floor();
    if last_row + 1.0 > MAX_ROWS as f64 {
        return Err(CycleError::MineParam {
            field: "leg_km",
            value: p.leg_km,
            reason: format!("the cycle would have more than {MAX_ROWS} rows"),
        });
    }
    let rows = last_row as usize + 1;
    let (payload_leg1, payload_leg2) = match p.kind {
        MineKind::Uphill => (p.payload_kg, 0.0),
        MineKind::Downhill => (0.0, p.payload_kg),
    };
    let grade = p.grade_pct + 0.0;
    let mut c = Cycle {
        name: p.kind.cycle_name().to_string(),
        source: CycleSource::Generated,
        time_s: Vec::with_capacity(rows),
        speed_kmh: Vec::with_capacity(rows),
        grade_pct: Vec::with_capacity(rows),
        payload_kg: Vec::with_capacity(rows),
    };
    for row in 0..rows {
        let t = row as f64 * STEP_S;
        let second_leg = t >= leg_s;
        let tau = if second_leg { t - leg_s } else { t };
        let speed_kmh = round3(leg_speed_ms(p, tau) * 3.6);
        c.time_s.push(t);
        c.speed_kmh.push(speed_kmh);
        // `0.0 - 0.0` is +0, so a flat cycle never prints "-0".
        c.grade_pct
            .push(if second_leg { 0.0 - grade } else { grade });
        c.payload_kg.push(Some(if second_leg {
            payload_leg2
        } else {
            payload_leg1
        }));
    }
    Ok(c)
}

/// Rounds to the 3 decimals the CSV carries (via the same decimal formatting, so the cycle in
/// memory and the file agree exactly).
fn round3(x: f64) -> f64 {
    format!("{x:.3}").parse::<f64>().unwrap_or(x) + 0.0
}

/// CSV in the format of `cycles/mine_*.csv`: header `time_s,speed_kmh,grade_pct,payload_kg`,
/// speed with 3 decimals, grade and payload in shortest form (`6`, `-6`, `18000`); a `None`
/// payload is an empty cell.
pub fn to_csv(c: &Cycle) -> String {
    let mut out = String::with_capacity(24 * c.time_s.len() + 40);
    out.push_str("time_s,speed_kmh,grade_pct,payload_kg\n");
    for i in 0..c.time_s.len() {
        let _ = write!(
            out,
            "{},{:.3},{},",
            c.time_s[i], c.speed_kmh[i], c.grade_pct[i]
        );
        if let Some(p) = c.payload_kg[i] {
            let _ = write!(out, "{p}");
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_reproduce_the_embedded_csvs_byte_for_byte() {
        for (kind, file) in [
            (
                MineKind::Uphill,
                include_str!("../../../cycles/mine_uphill.csv"),
            ),
            (
                MineKind::Downhill,
                include_str!("../../../cycles/mine_downhill.csv"),
            ),
        ] {
            let c = generate(&MineParams::defaults(kind)).unwrap();
            let csv = to_csv(&c);
            if csv != file {
                let first = csv
                    .lines()
                    .zip(file.lines())
                    .position(|(a, b)| a != b)
                    .unwrap_or(0);
                panic!(
                    "{kind:?}: first difference at line {}: {:?} vs {:?}",
                    first + 1,
                    csv.lines().nth(first),
                    file.lines().nth(first)
                );
            }
            // The generated cycle equals the embedded built-in, value for value.
            let builtin = Cycle::builtin(kind.cycle_name()).unwrap();
            assert_eq!(c.speed_kmh, builtin.speed_kmh);
            assert_eq!(c.grade_pct, builtin.grade_pct);
            assert_eq!(c.payload_kg, builtin.payload_kg);
        }
    }

    #[test]
    fn other_parameters_keep_the_leg_distance_and_shape() {
        let p = MineParams {
            grade_pct: 8.5,
            leg_km: 3.0,
            speed_kmh: 24.0,
            payload_kg: 25000.0,
            ..MineParams::defaults(MineKind::Downhill)
        };
        let c = generate(&p).unwrap();
        let s = c.stats();
        // 2 × 3 km; sampling at whole seconds plus 3-decimal rounding moves it by < 1 m.
        assert!((s.distance_km - 6.0).abs() < 1e-3, "{}", s.distance_km);
        assert_eq!(s.max_speed_kmh, 24.0);
        assert_eq!(c.grade_pct[0], 8.5);
        assert_eq!(*c.grade_pct.last().unwrap(), -8.5);
        assert_eq!(c.payload_kg[0], Some(0.0));
        assert_eq!(*c.payload_kg.last().unwrap(), Some(25000.0));
        // Round trip through the file format.
        let again = Cycle::from_csv_str("g.csv", &to_csv(&c), CycleSource::Generated).unwrap();
        assert_eq!(again.speed_kmh, c.speed_kmh);
        assert_eq!(again.grade_pct, c.grade_pct);
        assert_eq!(again.payload_kg, c.payload_kg);
    }

    #[test]
    fn flat_grade_never_prints_negative_zero() {
        let p = MineParams {
            grade_pct: 0.0,
            ..MineParams::defaults(MineKind::Uphill)
        };
        assert!(!to_csv(&generate(&p).unwrap()).contains("-0,"));
    }

    #[test]
    fn bad_parameters_are_clear_errors() {
        let d = MineParams::defaults(MineKind::Uphill);
        let cases = [
            (
                MineParams {
                    grade_pct: 41.0,
                    ..d.clone()
                },
                "grade_pct = 41",
            ),
            (
                MineParams {
                    grade_pct: -6.0,
                    ..d.clone()
                },
                "grade_pct = -6",
            ),
            (
                MineParams {
                    leg_km: 0.0,
                    ..d.clone()
                },
                "leg_km = 0",
            ),
            (
                MineParams {
                    leg_km: f64::NAN,
                    ..d.clone()
                },
                "leg_km = NaN",
            ),
            (
                MineParams {
                    speed_kmh: f64::INFINITY,
                    ..d.clone()
                },
                "speed_kmh = inf",
            ),
            (
                MineParams {
                    payload_kg: -1.0,
                    ..d.clone()
                },
                "payload_kg = -1",
            ),
            (
                MineParams {
                    accel_ms2: 0.0,
                    ..d.clone()
                },
                "accel_ms2 = 0",
            ),
            (
                MineParams {
                    standstill_s: -1.0,
                    ..d.clone()
                },
                "standstill_s = -1",
            ),
            (
                MineParams {
                    leg_km: 0.1,
                    ..d.clone()
                },
                "shorter than the two ramps",
            ),
            (
                MineParams {
                    leg_km: 1000.0,
                    speed_kmh: 1.0,
                    ..d.clone()
                },
                "more than 1000000 rows",
            ),
        ];
        for (p, want) in cases {
            let e = generate(&p).unwrap_err().to_string();
            assert!(
                e.starts_with("mine generator: ") && e.contains(want),
                "{e} / {want}"
            );
        }
    }
}
