//! The five feasibility scores (MODEL.md §12): each dimension's raw ratio mapped linearly between
//! its 0-point and 100-point values and clamped to [0, 100].

use crate::config::Feasibility;
use serde::Serialize;

/// The five dimensions of MODEL.md §12, in the paper's order (Fig. 12's axes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Dimension {
    /// Battery degradation reduction against battery-only.
    Degradation,
    /// Operation-cost reduction against battery-only.
    Cost,
    /// SC cost efficiency: SC initial cost / battery asset value.
    ScCost,
    /// Mass efficiency: m_sc / m_bat.
    Mass,
    /// Placement feasibility: Vol_sc / Vol_bat.
    Placement,
}

impl Dimension {
    pub const ALL: [Dimension; 5] = [
        Dimension::Degradation,
        Dimension::Cost,
        Dimension::ScCost,
        Dimension::Mass,
        Dimension::Placement,
    ];

    /// The paper's name of the dimension.
    pub fn label(self) -> &'static str {
        match self {
            Dimension::Degradation => "degradation reduction",
            Dimension::Cost => "operation-cost reduction",
            Dimension::ScCost => "SC cost efficiency",
            Dimension::Mass => "mass efficiency",
            Dimension::Placement => "placement feasibility",
        }
    }

    /// The dimension's (0-point, 100-point) pair of the preset.
    pub fn endpoints(self, f: &Feasibility) -> [f64; 2] {
        match self {
            Dimension::Degradation => f.degradation_reduction_pct,
            Dimension::Cost => f.cost_reduction_pct,
            Dimension::ScCost => f.sc_cost_ratio_pct,
            Dimension::Mass => f.mass_ratio_pct,
            Dimension::Placement => f.volume_ratio_pct,
        }
    }
}

impl std::fmt::Display for Dimension {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}

/// MODEL.md §12 score of a raw value `x`: linear from `endpoints[0]` (0 points) to
/// `endpoints[1]` (100 points), clamped to [0, 100]. The pair may fall (a ratio where less is
/// better); validation guarantees the two ends differ.
pub fn linear_score(x: f64, endpoints: [f64; 2]) -> f64 {
    let [zero, hundred] = endpoints;
    (100.0 * (x - zero) / (hundred - zero)).clamp(0.0, 100.0)
}

/// The raw ratios of one scenario and era (MODEL.md §12) [%].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Ratios {
    pub degradation_reduction_pct: f64,
    pub cost_reduction_pct: f64,
    pub sc_cost_ratio_pct: f64,
    pub mass_ratio_pct: f64,
    pub volume_ratio_pct: f64,
}

impl Ratios {
    /// The raw value of one dimension [%].
    pub fn get(&self, d: Dimension) -> f64 {
        match d {
            Dimension::Degradation => self.degradation_reduction_pct,
            Dimension::Cost => self.cost_reduction_pct,
            Dimension::ScCost => self.sc_cost_ratio_pct,
            Dimension::Mass => self.mass_ratio_pct,
            Dimension::Placement => self.volume_ratio_pct,
        }
    }
}

/// The five scores of MODEL.md §12 [points, 0–100].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Scores {
    pub degradation: f64,
    pub cost: f64,
    pub sc_cost: f64,
    pub mass: f64,
    pub placement: f64,
}

impl Scores {
    /// MODEL.md §12: every dimension's [`linear_score`] with the preset's endpoints.
    pub fn new(r: &Ratios, f: &Feasibility) -> Scores {
        let s = |d: Dimension| linear_score(r.get(d), d.endpoints(f));
        Scores {
            degradation: s(Dimension::Degradation),
            cost: s(Dimension::Cost),
            sc_cost: s(Dimension::ScCost),
            mass: s(Dimension::Mass),
            placement: s(Dimension::Placement),
        }
    }

    /// The score of one dimension [points].
    pub fn get(&self, d: Dimension) -> f64 {
        match d {
            Dimension::Degradation => self.degradation,
            Dimension::Cost => self.cost,
            Dimension::ScCost => self.sc_cost,
            Dimension::Mass => self.mass,
            Dimension::Placement => self.placement,
        }
    }

    /// The mean of the five scores [points] (a summary for ranking, not a §12 quantity).
    pub fn mean(&self) -> f64 {
        Dimension::ALL.iter().map(|&d| self.get(d)).sum::<f64>() / Dimension::ALL.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Preset;

    fn feas() -> Feasibility {
        Preset::load("sedan").unwrap().feasibility
    }

    #[test]
    fn endpoints_score_0_and_100_and_the_middle_50() {
        let f = feas();
        for d in Dimension::ALL {
            let [zero, hundred] = d.endpoints(&f);
            assert_eq!(linear_score(zero, d.endpoints(&f)), 0.0, "{d}");
            assert_eq!(linear_score(hundred, d.endpoints(&f)), 100.0, "{d}");
            assert_eq!(
                linear_score(0.5 * (zero + hundred), d.endpoints(&f)),
                50.0,
                "{d}"
            );
        }
    }

    #[test]
    fn scores_from_the_section_12_endpoints() {
        // the built-in endpoints are MODEL.md §12's: 0–80, 0–70, 40–0, 20–0, 45–0 %
        let r = Ratios {
            degradation_reduction_pct: 40.0,
            cost_reduction_pct: 14.0,
            sc_cost_ratio_pct: 10.0,
            mass_ratio_pct: 5.0,
            volume_ratio_pct: 9.0,
        };
        let s = Scores::new(&r, &feas());
        assert_eq!(s.degradation, 50.0);
        assert_eq!(s.cost, 20.0);
        assert_eq!(s.sc_cost, 75.0);
        assert_eq!(s.mass, 75.0);
        assert_eq!(s.placement, 80.0);
        assert_eq!(s.mean(), 60.0);
    }

    #[test]
    fn scores_clamp_outside_the_endpoints() {
        let r = Ratios {
            degradation_reduction_pct: 95.0,
            cost_reduction_pct: -3.0,
            sc_cost_ratio_pct: 55.0,
            mass_ratio_pct: 0.0,
            volume_ratio_pct: 45.0,
        };
        let s = Scores::new(&r, &feas());
        assert_eq!(
            (s.degradation, s.cost, s.sc_cost, s.mass, s.placement),
            (100.0, 0.0, 0.0, 100.0, 0.0)
        );
    }

    #[test]
    fn the_papers_table_4_placement_scores() {
        // Table 4's volume ratios: Sedan 32.7 %, SUV 41.5 %, Bus 9.4 %, Truck 26.5 %
        let f = feas();
        let p = |v: f64| linear_score(v, f.volume_ratio_pct);
        assert!((p(32.7) - 27.333_333_333_333_336).abs() < 1e-12);
        assert!((p(41.5) - 7.777_777_777_777_778).abs() < 1e-12);
        assert!((p(9.4) - 79.111_111_111_111_11).abs() < 1e-12);
        assert!((p(26.5) - 41.111_111_111_111_11).abs() < 1e-12);
    }
}
