//! Payback and the break-even map (MODEL.md §12, ours): when the SC pack's purchase cost is repaid
//! by the operation-cost saving, and the cost reduction net of that investment over battery and SC
//! prices.

use serde::Serialize;

/// Where the payback falls against the vehicle's service life (`feasibility.vehicle_life_years`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LifeFit {
    /// Repaid within the shorter life.
    Inside,
    /// Repaid only between the shorter and the longer life.
    WithinRange,
    /// Repaid only after the longer life.
    Outside,
    /// No saving: never repaid.
    Never,
}

impl LifeFit {
    pub fn label(self) -> &'static str {
        match self {
            LifeFit::Inside => "inside",
            LifeFit::WithinRange => "within range",
            LifeFit::Outside => "outside",
            LifeFit::Never => "never",
        }
    }
}

/// The payback of one scenario and era.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Payback {
    /// Battery-only cost − HESS cost [CNY/100 km].
    pub saving_cny_per_100km: f64,
    /// Distance after which the saving has repaid the SC pack [km]; None without a saving.
    pub payback_km: Option<f64>,
    /// The same in years at the vehicle's annual mileage; None without a saving.
    pub payback_years: Option<f64>,
    pub life_fit: LifeFit,
}

/// MODEL.md §12 payback: the SC initial cost over the saving per km, in km and (at `annual_km`)
/// years, judged against `life_years` (min, max).
pub fn payback(
    sc_cost_cny: f64,
    battery_only_cost_per_100km: f64,
    hess_cost_per_100km: f64,
    annual_km: f64,
    life_years: [f64; 2],
) -> Payback {
    let saving = battery_only_cost_per_100km - hess_cost_per_100km;
    if saving <= 0.0 || !saving.is_finite() {
        return Payback {
            saving_cny_per_100km: saving,
            payback_km: None,
            payback_years: None,
            life_fit: LifeFit::Never,
        };
    }
    let km = sc_cost_cny / (saving / 100.0);
    let years = km / annual_km;
    let life_fit = if years <= life_years[0] {
        LifeFit::Inside
    } else if years <= life_years[1] {
        LifeFit::WithinRange
    } else {
        LifeFit::Outside
    };
    Payback {
        saving_cny_per_100km: saving,
        payback_km: Some(km),
        payback_years: Some(years),
        life_fit,
    }
}

/// MODEL.md §12 break-even map: the operation-cost reduction net of the SC investment [%], the SC
/// initial cost spread over the life distance `life_km`:
/// 100·(C_bo − C_hess − 100·sc_cost/life_km)/C_bo, costs in CNY/100 km.
pub fn net_reduction_pct(
    battery_only_cost_per_100km: f64,
    hess_cost_per_100km: f64,
    sc_cost_cny: f64,
    life_km: f64,
) -> f64 {
    let investment = 100.0 * sc_cost_cny / life_km;
    100.0 * (battery_only_cost_per_100km - hess_cost_per_100km - investment)
        / battery_only_cost_per_100km
}

/// The SC price at which [`net_reduction_pct`] equals `threshold_pct` (the break-even contour)
/// [CNY/kWh]: net reduction is linear in the SC price, so this is exact. None if even a free SC
/// pack stays below the threshold.
pub fn threshold_sc_price(
    battery_only_cost_per_100km: f64,
    hess_cost_per_100km: f64,
    cost_basis_kwh: f64,
    life_km: f64,
    threshold_pct: f64,
) -> Option<f64> {
    let room = battery_only_cost_per_100km
        - hess_cost_per_100km
        - threshold_pct / 100.0 * battery_only_cost_per_100km;
    (room >= 0.0).then(|| room / 100.0 * life_km / cost_basis_kwh)
}

/// `n` log-spaced values from `lo` to `hi` (both included; `lo`, `hi` > 0, n ≥ 2).
pub fn log_space(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let (a, b) = (lo.ln(), hi.ln());
    (0..n)
        .map(|i| match i {
            0 => lo,
            i if i + 1 == n => hi,
            i => (a + (b - a) * i as f64 / (n - 1) as f64).exp(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payback_arithmetic() {
        // 10 000 CNY repaid at 20 CNY/100 km = 0.2 CNY/km: 50 000 km, 5 years at 10 000 km/a
        let p = payback(10_000.0, 50.0, 30.0, 10_000.0, [12.0, 15.0]);
        assert_eq!(p.saving_cny_per_100km, 20.0);
        assert_eq!(p.payback_km, Some(50_000.0));
        assert_eq!(p.payback_years, Some(5.0));
        assert_eq!(p.life_fit, LifeFit::Inside);
        // 13 years: only inside the longer life; 20 years: outside; exactly 12 is inside
        let at = |years: f64| payback(years * 2_000.0, 50.0, 30.0, 10_000.0, [12.0, 15.0]);
        assert_eq!(at(13.0).life_fit, LifeFit::WithinRange);
        assert_eq!(at(20.0).life_fit, LifeFit::Outside);
        assert_eq!(at(12.0).life_fit, LifeFit::Inside);
        assert_eq!(at(15.0).life_fit, LifeFit::WithinRange);
    }

    #[test]
    fn no_saving_never_pays_back() {
        for hess in [50.0, 51.0] {
            let p = payback(1.0, 50.0, hess, 10_000.0, [12.0, 15.0]);
            assert_eq!((p.payback_km, p.life_fit), (None, LifeFit::Never));
        }
    }

    #[test]
    fn net_reduction_and_its_contour_agree() {
        let (bo, hess, basis, life_km) = (100.0, 60.0, 0.5, 1.2e6);
        // a free SC: the gross 40 %; 1000 CNY over 1.2e6 km costs 1/12 CNY/100 km
        assert_eq!(net_reduction_pct(bo, hess, 0.0, life_km), 40.0);
        let net = net_reduction_pct(bo, hess, 1000.0, life_km);
        assert!((net - (40.0 - 1.0 / 12.0)).abs() < 1e-12, "{net}");
        let s = threshold_sc_price(bo, hess, basis, life_km, 15.0).unwrap();
        // 25 CNY/100 km of room over 1.2e6 km is 300 000 CNY, over 0.5 kWh 600 000 CNY/kWh
        assert!((s - 600_000.0).abs() < 1e-6, "{s}");
        let at = net_reduction_pct(bo, hess, s * basis, life_km);
        assert!((at - 15.0).abs() < 1e-9, "{at}");
        assert_eq!(threshold_sc_price(bo, 90.0, basis, life_km, 15.0), None);
    }

    #[test]
    fn log_space_ends_exactly() {
        let v = log_space(300.0, 30_000.0, 3);
        assert_eq!(v[0], 300.0);
        assert_eq!(v[2], 30_000.0);
        assert!((v[1] - 3_000.0).abs() < 1e-9);
    }
}
