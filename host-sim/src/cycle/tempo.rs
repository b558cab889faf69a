//! A faster driver on the same roads (MODEL.md §14): a cycle's speed trace scaled by a factor
//! f ≥ 1 and stretched in time by the same factor, v′(t) = f·v(t/f).
//!
//! Why this transform: the general policies' training drives (a class's training cycles and
//! the Markov drives fitted to them) never go faster than the fastest training cycle, so a
//! policy has never seen the demand of a faster motorway phase. Scaling speed alone would
//! also scale every acceleration by f; stretching time by f keeps the accelerations (the
//! driver's and the vehicle's limits) and the shape of each manoeuvre, while speeds, stop
//! spacing and distance (by f²) grow. Grade and payload are carried to the stretched time of
//! their row (the row at or before t/f), so a hill stays under the same stretch of road time.
//!
//! Resampled at 1 Hz by linear interpolation and rounded to the built-in CSVs' thousandths of
//! a km/h, so the result is the same bytes on every machine for the same (cycle, factor).

use crate::cycle::{Cycle, CycleError};

/// The largest factor [`Cycle::tempo_scaled`] accepts: 1.5 takes a 120 km/h cycle to
/// 180 km/h, beyond every vehicle preset's top speed; anything more is a mistake.
pub const MAX_TEMPO_FACTOR: f64 = 1.5;

impl Cycle {
    /// This cycle driven `factor` times as fast (module doc): v′(t) = f·v(t/f), over
    /// ⌈f·T⌉ s. Named `<name>_x<100·f>` (e.g. `cltc_p_x115`). `factor` must lie in
    /// [1, [`MAX_TEMPO_FACTOR`]].
    pub fn tempo_scaled(&self, factor: f64) -> Result<Cycle, CycleError> {
        if !(factor.is_finite() && (1.0..=MAX_TEMPO_FACTOR).contains(&factor)) {
            return Err(CycleError::Syntax {
                label: self.name.clone(),
                line: 1,
                message: format!(
                    "tempo factor {factor} is not in [1, {MAX_TEMPO_FACTOR}] (a faster driver on the same roads)"
                ),
            });
        }
        let last = self.steps();
        let rows = ((last as f64) * factor).ceil() as usize + 1;
        let mut speed = Vec::with_capacity(rows);
        let mut grade = Vec::with_capacity(rows);
        let mut payload = Vec::with_capacity(rows);
        for k in 0..rows {
            // source time of row k, clamped so the last row is the source's last
            let u = (k as f64 / factor).min(last as f64);
            let i = (u.floor() as usize).min(last);
            let j = (i + 1).min(last);
            let w = u - i as f64;
            let v = factor * (self.speed_kmh[i] * (1.0 - w) + self.speed_kmh[j] * w);
            speed.push((v * 1000.0).round() / 1000.0);
            grade.push(self.grade_pct[i]);
            payload.push(self.payload_kg[i].unwrap_or(f64::NAN));
        }
        let flat = self.grade_pct.iter().all(|&g| g == 0.0);
        let default_load = self.payload_kg.iter().all(Option::is_none);
        let name = format!("{}_x{}", self.name, (factor * 100.0).round() as u32);
        Cycle::from_arrays(
            &name,
            &speed,
            (!flat).then_some(grade.as_slice()),
            (!default_load).then_some(payload.as_slice()),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factor_one_is_the_cycle_itself() {
        let c = Cycle::builtin("udds").unwrap();
        let s = c.tempo_scaled(1.0).unwrap();
        assert_eq!(s.speed_kmh, c.speed_kmh);
        assert_eq!(s.name, "udds_x100");
    }

    #[test]
    fn speeds_scale_accelerations_hold_and_the_stretch_is_exact() {
        // a 10 s ramp 0 → 36 km/h (1 m/s²) then 10 s back: at f = 1.2 the peak is 43.2 km/h,
        // reached at 12 s, the ramp still 1 m/s², the cycle 24 s long
        let mut v: Vec<f64> = (0..=10).map(|k| 3.6 * k as f64).collect();
        v.extend((0..10).rev().map(|k| 3.6 * k as f64));
        let c = Cycle::from_arrays("ramp", &v, None, None).unwrap();
        let s = c.tempo_scaled(1.2).unwrap();
        assert_eq!(s.steps(), 24);
        assert_eq!(s.speed_kmh[12], 43.2);
        assert_eq!(*s.speed_kmh.last().unwrap(), 0.0);
        for k in 0..12 {
            let a = (s.speed_kmh[k + 1] - s.speed_kmh[k]) / 3.6;
            assert!((a - 1.0).abs() < 1e-3, "step {k}: {a} m/s²");
        }
        let d = |c: &Cycle| c.stats().distance_km;
        assert!((d(&s) / d(&c) - 1.44).abs() < 1e-9);
    }

    #[test]
    fn grade_and_payload_follow_their_rows() {
        let c = Cycle::builtin("mine_uphill").unwrap();
        let s = c.tempo_scaled(1.1).unwrap();
        assert!(s.grade_pct.iter().any(|&g| g != 0.0));
        let k = 500;
        let i = (k as f64 / 1.1).floor() as usize;
        assert_eq!(s.grade_pct[k], c.grade_pct[i]);
        assert_eq!(s.payload_kg[k], c.payload_kg[i]);
    }

    #[test]
    fn factors_off_the_range_are_refused() {
        let c = Cycle::builtin("udds").unwrap();
        for f in [0.9, 1.51, f64::NAN, f64::INFINITY] {
            let e = c.tempo_scaled(f).unwrap_err().to_string();
            assert!(e.contains("tempo factor"), "{e}");
        }
    }
}
