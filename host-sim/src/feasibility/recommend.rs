//! Verdicts and the check of the paper's conclusions (MODEL.md §12, ours): feasible / marginal /
//! infeasible per scenario and era with the deciding dimension, generated from the scores and the
//! preset's thresholds; and, for each of the paper's conclusions ([`paper::CLAIMS`]), whether our
//! rows agree, with the numbers that decide it. No conclusion here is written by hand: every
//! sentence is assembled from the rows.

use super::scores::{Dimension, Ratios, Scores};
use super::Row;
use crate::config::Feasibility;
use crate::paper;
use serde::Serialize;
use std::fmt::Write as _;

/// A verdict, worst first (so `min` is the worst).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Infeasible,
    Marginal,
    Feasible,
}

impl Verdict {
    pub fn label(self) -> &'static str {
        match self {
            Verdict::Infeasible => "infeasible",
            Verdict::Marginal => "marginal",
            Verdict::Feasible => "feasible",
        }
    }
}

/// The verdict of one scenario and era and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Decision {
    pub verdict: Verdict,
    /// The dimension that decides it: among those at the verdict's level, the one furthest below
    /// the next level's boundary (for a feasible verdict: the one closest to its boundary, the
    /// weakest).
    pub deciding: Dimension,
    /// Every dimension at the verdict's level (for "feasible": none is below it).
    pub limiting: Vec<Dimension>,
    /// One line: the deciding value against its boundary.
    pub reason: String,
}

/// One judged dimension: its level, and its margin above the boundary of the level above
/// (negative = below it) in score points.
struct Judged {
    dim: Dimension,
    level: Verdict,
    margin: f64,
    text: String,
}

/// Score points of `x` without the clamp (a margin may lie outside [0, 100]).
fn points(x: f64, endpoints: [f64; 2]) -> f64 {
    100.0 * (x - endpoints[0]) / (endpoints[1] - endpoints[0])
}

/// MODEL.md §12 verdict (ours). The operation-cost reduction r is judged against the commercial
/// threshold T with the marginal band b: r < T − b infeasible, r < T + b marginal, else feasible.
/// The SC cost, mass and placement scores s are judged against the veto and marginal scores:
/// s < veto infeasible, s < marginal marginal, else feasible. The degradation reduction is not
/// judged on its own: its value is priced inside the operation cost (C_deg, §8), so judging it
/// again would count it twice. The verdict is the worst level; see [`Decision::deciding`].
pub fn decide(r: &Ratios, s: &Scores, f: &Feasibility) -> Decision {
    let (t, b) = (f.commercial_threshold_pct, f.marginal_band_pct);
    let cost = r.cost_reduction_pct;
    let cost_ends = Dimension::Cost.endpoints(f);
    let (level, boundary) = if cost < t - b {
        (Verdict::Infeasible, t - b)
    } else if cost < t + b {
        (Verdict::Marginal, t + b)
    } else {
        (Verdict::Feasible, t + b)
    };
    let mut judged = vec![Judged {
        dim: Dimension::Cost,
        level,
        margin: points(cost, cost_ends) - points(boundary, cost_ends),
        text: format!(
            "{} {cost:.1} % against {:.0} ± {:.0} %",
            Dimension::Cost,
            t,
            b
        ),
    }];
    for (dim, raw) in [
        (Dimension::ScCost, "SC cost / battery value"),
        (Dimension::Mass, "m_sc/m_bat"),
        (Dimension::Placement, "Vol_sc/Vol_bat"),
    ] {
        let score = s.get(dim);
        let (level, boundary) = if score < f.veto_score {
            (Verdict::Infeasible, f.veto_score)
        } else if score < f.marginal_score {
            (Verdict::Marginal, f.marginal_score)
        } else {
            (Verdict::Feasible, f.marginal_score)
        };
        judged.push(Judged {
            dim,
            level,
            margin: score - boundary,
            text: format!(
                "{dim} {score:.0} points ({raw} {:.1} %) against veto {:.0} / marginal {:.0}",
                r.get(dim),
                f.veto_score,
                f.marginal_score
            ),
        });
    }
    let verdict = judged
        .iter()
        .map(|j| j.level)
        .min()
        .unwrap_or(Verdict::Feasible);
    let at_level: Vec<&Judged> = judged.iter().filter(|j| j.level == verdict).collect();
    let decider = at_level
        .iter()
        .min_by(|a, b| a.margin.total_cmp(&b.margin))
        .copied()
        .unwrap_or(&judged[0]);
    Decision {
        verdict,
        deciding: decider.dim,
        limiting: if verdict == Verdict::Feasible {
            Vec::new()
        } else {
            at_level.iter().map(|j| j.dim).collect()
        },
        reason: decider.text.clone(),
    }
}

/// How one of the paper's conclusions stands against our rows, decided by the rule of its check
/// from the numbers (never by hand): `agrees` where every row it speaks of bears it out, `partly`
/// where some do or where it holds in direction but not in the paper's magnitude, `disagrees`
/// where none do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Agreement {
    Agrees,
    Partly,
    Disagrees,
}

impl Agreement {
    pub fn label(self) -> &'static str {
        match self {
            Agreement::Agrees => "agrees",
            Agreement::Partly => "partly",
            Agreement::Disagrees => "disagrees",
        }
    }

    /// `failing` of `total` rows contradict it: none agrees, some partly, all disagrees.
    fn of(failing: usize, total: usize) -> Agreement {
        if failing == 0 {
            Agreement::Agrees
        } else if failing < total {
            Agreement::Partly
        } else {
            Agreement::Disagrees
        }
    }
}

/// The check of one of the paper's conclusions against our rows.
#[derive(Debug, Clone, Serialize)]
pub struct ClaimCheck {
    pub id: String,
    /// What the paper says.
    pub paper_says: String,
    /// What our rows say, with the numbers.
    pub ours: String,
    /// None: not evaluated (the rows it needs are not in this analysis).
    pub agreement: Option<Agreement>,
    /// `agreement == agrees` (None: not evaluated).
    pub agrees: Option<bool>,
    /// Why not (the rows that contradict it and known differences of their inputs); empty when
    /// it agrees.
    pub reason: String,
}

/// The paper's three eras by name, as its conclusions use them.
const ERA_NOW: &str = "2026";
const ERA_2030: &str = "2030";
const ERA_SSB: &str = "2030+";

fn short(r: &Row) -> String {
    format!("{} {} {}", r.vehicle, r.cycle, r.era)
}

/// What an input difference may explain: a stand-in cycle, a different size.
fn input_notes(rows: &[&Row]) -> String {
    let mut notes = Vec::new();
    for r in rows {
        let n = if r.stand_in {
            format!(
                "{} runs on {}, a stand-in for the paper's {} (MODEL.md §14)",
                r.vehicle, r.cycle, r.paper_cycle
            )
        } else {
            continue;
        };
        if !notes.contains(&n) {
            notes.push(n);
        }
    }
    notes.join("; ")
}

fn with_notes(mut reason: String, rows: &[&Row]) -> String {
    let notes = input_notes(rows);
    if !notes.is_empty() {
        let _ = write!(reason, " Inputs that differ from the paper's: {notes}.");
    }
    reason
}

/// Evaluate every conclusion of [`paper::CLAIMS`] on `rows` (thresholds of `f`).
pub fn check_claims(rows: &[Row], f: &Feasibility) -> Vec<ClaimCheck> {
    paper::CLAIMS
        .iter()
        .map(|c| {
            let (ours, agreement, reason) = match c.id {
                "bus-most-favourable" => bus_most_favourable(rows),
                "cars-packaging-limited" => cars_packaging_limited(rows),
                "mine-below-threshold" => mine_below_threshold(rows, f),
                "truck-chtc-crosses-2030plus" => truck_chtc_crosses(rows, f),
                other => (
                    format!("no check is written for `{other}`"),
                    None,
                    String::new(),
                ),
            };
            ClaimCheck {
                id: c.id.to_string(),
                paper_says: c.says.to_string(),
                ours,
                agreement,
                agrees: agreement.map(|a| a == Agreement::Agrees),
                reason,
            }
        })
        .collect()
}

type Outcome = (String, Option<Agreement>, String);

fn not_evaluated(what: &str) -> Outcome {
    (
        format!("not evaluated: this analysis has no {what}"),
        None,
        String::new(),
    )
}

/// Each vehicle's first scenario (its main cycle) in `era`.
fn main_rows<'r>(rows: &'r [Row], era: &str) -> Vec<&'r Row> {
    let mut seen: Vec<&str> = Vec::new();
    let mut out = Vec::new();
    for r in rows.iter().filter(|r| r.era == era) {
        if !seen.contains(&r.vehicle.as_str()) {
            seen.push(&r.vehicle);
            out.push(r);
        }
    }
    out
}

fn bus_most_favourable(rows: &[Row]) -> Outcome {
    let main = main_rows(rows, ERA_NOW);
    let Some(bus) = main.iter().find(|r| r.vehicle == "bus") else {
        return not_evaluated("Bus row in 2026");
    };
    if main.len() < 2 {
        return not_evaluated("second vehicle in 2026 to compare the Bus with");
    }
    let key = |r: &Row| (r.verdict, r.score_mean);
    let mut ranked = main.clone();
    ranked.sort_by(|a, b| key(b).0.cmp(&key(a).0).then(key(b).1.total_cmp(&key(a).1)));
    let ours = ranked
        .iter()
        .map(|r| {
            format!(
                "{} {} (mean score {:.0})",
                r.vehicle,
                r.verdict.label(),
                r.score_mean
            )
        })
        .collect::<Vec<_>>()
        .join(", ");
    let ours = format!("2026, ranked by verdict then mean score: {ours}");
    // "the only highly feasible candidate": first, and no other vehicle feasible beside it
    let others_feasible: Vec<&Row> = main
        .iter()
        .copied()
        .filter(|r| r.vehicle != "bus" && r.verdict == Verdict::Feasible)
        .collect();
    let first = ranked[0].vehicle == "bus";
    // the paper also has the Bus's operation-cost reduction the highest
    let top_cost = main
        .iter()
        .copied()
        .max_by(|a, b| a.cost_reduction_pct.total_cmp(&b.cost_reduction_pct))
        .unwrap_or(bus);
    let agreement = if !first {
        Agreement::Disagrees
    } else if others_feasible.is_empty() && top_cost.vehicle == "bus" {
        Agreement::Agrees
    } else {
        Agreement::Partly
    };
    let reason = if agreement == Agreement::Agrees {
        String::new()
    } else if first && others_feasible.is_empty() {
        with_notes(
            format!(
                "the Bus ranks first by verdict and mean score, but the {}'s operation-cost reduction is higher ({:.1} % vs the Bus's {:.1} %), where the paper has the Bus's the highest.",
                top_cost.vehicle, top_cost.cost_reduction_pct, bus.cost_reduction_pct
            ),
            &[top_cost, bus],
        )
    } else if !first {
        let top = ranked[0];
        with_notes(
            format!(
                "{} ranks above the Bus ({} vs {}; mean score {:.0} vs {:.0}; cost reduction {:.1} % vs {:.1} %).",
                top.vehicle,
                top.verdict.label(),
                bus.verdict.label(),
                top.score_mean,
                bus.score_mean,
                top.cost_reduction_pct,
                bus.cost_reduction_pct
            ),
            &[top, bus],
        )
    } else {
        let names: Vec<&str> = others_feasible.iter().map(|r| r.vehicle.as_str()).collect();
        with_notes(
            format!(
                "the Bus ranks first, but {} {} feasible too.",
                names.join(" and "),
                if names.len() == 1 { "is" } else { "are" }
            ),
            &others_feasible,
        )
    };
    (ours, Some(agreement), reason)
}

fn cars_packaging_limited(rows: &[Row]) -> Outcome {
    let cars: Vec<&Row> = rows
        .iter()
        .filter(|r| r.vehicle == "sedan" || r.vehicle == "suv")
        .collect();
    if cars.is_empty() {
        return not_evaluated("Sedan or SUV row");
    }
    let packaging = |r: &Row| {
        r.limiting
            .iter()
            .any(|d| matches!(d, Dimension::Placement | Dimension::Mass))
    };
    let ours = cars
        .iter()
        .map(|r| {
            format!(
                "{}: {} ({}; placement {:.0}, mass {:.0})",
                short(r),
                r.verdict.label(),
                r.deciding_dimension,
                r.score_placement,
                r.score_mass
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    let failing: Vec<&Row> = cars
        .iter()
        .copied()
        .filter(|r| r.verdict == Verdict::Feasible || !packaging(r))
        .collect();
    let reason = if failing.is_empty() {
        String::new()
    } else {
        let list = failing
            .iter()
            .map(|r| {
                format!(
                    "{} is {} and held back by {} ({}), not by packaging",
                    short(r),
                    r.verdict.label(),
                    r.deciding_dimension,
                    r.decision_reason
                )
            })
            .collect::<Vec<_>>()
            .join("; ");
        with_notes(format!("{list}."), &failing)
    };
    (ours, Some(Agreement::of(failing.len(), cars.len())), reason)
}

fn mine_below_threshold(rows: &[Row], f: &Feasibility) -> Outcome {
    let mine: Vec<&Row> = rows
        .iter()
        .filter(|r| r.vehicle == "truck" && r.cycle.starts_with("mine"))
        .collect();
    if mine.is_empty() {
        return not_evaluated("Truck mine-cycle row");
    }
    let t = f.commercial_threshold_pct;
    let ours = mine
        .iter()
        .map(|r| {
            format!(
                "{}: {:.1} % ({})",
                short(r),
                r.cost_reduction_pct,
                r.verdict.label()
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    let ours = format!("operation-cost reduction against the {t:.0} % threshold: {ours}");
    let failing: Vec<&Row> = mine
        .iter()
        .copied()
        .filter(|r| match r.era.as_str() {
            ERA_SSB => r.verdict == Verdict::Feasible,
            _ => r.cost_reduction_pct >= t,
        })
        .collect();
    let reason = if failing.is_empty() {
        String::new()
    } else {
        let list = failing
            .iter()
            .map(|r| format!("{} reaches {:.1} %", short(r), r.cost_reduction_pct))
            .collect::<Vec<_>>()
            .join("; ");
        with_notes(format!("{list}."), &failing)
    };
    (ours, Some(Agreement::of(failing.len(), mine.len())), reason)
}

fn truck_chtc_crosses(rows: &[Row], f: &Feasibility) -> Outcome {
    // the Truck's main (first) scenario: the paper's CHTC-D, our stand-in
    let pick = |era: &str| {
        main_rows(rows, era)
            .into_iter()
            .find(|r| r.vehicle == "truck" && !r.cycle.starts_with("mine"))
    };
    let (Some(now), Some(ssb)) = (pick(ERA_NOW), pick(ERA_SSB)) else {
        return not_evaluated("Truck (CHTC) row in both 2026 and 2030+");
    };
    let t = f.commercial_threshold_pct;
    let upper = t + f.marginal_band_pct;
    let mid = pick(ERA_2030)
        .map(|r| format!(", 2030 {:.1} %", r.cost_reduction_pct))
        .unwrap_or_default();
    let ours = format!(
        "{} {}: operation-cost reduction 2026 {:.1} %{mid}, 2030+ {:.1} % ({}; paper: over {:.0} %)",
        ssb.vehicle,
        ssb.cycle,
        now.cost_reduction_pct,
        ssb.cost_reduction_pct,
        ssb.verdict.label(),
        paper::TRUCK_CHTC_2030PLUS_COST_REDUCTION_MIN_PCT
    );
    let crosses = ssb.cost_reduction_pct >= t;
    let improves = ssb.cost_reduction_pct > now.cost_reduction_pct;
    let paper_min = paper::TRUCK_CHTC_2030PLUS_COST_REDUCTION_MIN_PCT;
    // the crossing in direction, the paper's "over 20 %" in magnitude
    let agreement = if !(crosses && improves) {
        Agreement::Disagrees
    } else if ssb.cost_reduction_pct > paper_min {
        Agreement::Agrees
    } else {
        Agreement::Partly
    };
    let mut reason = String::new();
    if !crosses {
        let _ = write!(
            reason,
            "in 2030+ it stays at {:.1} % < {t:.0} %.",
            ssb.cost_reduction_pct
        );
    } else if !improves {
        let _ = write!(
            reason,
            "it is above {t:.0} % in 2030+ but no higher than in 2026 ({:.1} % ≤ {:.1} %).",
            ssb.cost_reduction_pct, now.cost_reduction_pct
        );
    }
    if agreement == Agreement::Partly {
        // agrees on the crossing, not on the magnitude: say so with the numbers
        let band = if ssb.cost_reduction_pct < upper {
            format!(" and stays inside the marginal band (below {upper:.0} %)")
        } else {
            String::new()
        };
        let _ = write!(
            reason,
            "It crosses {t:.0} %{band}, but at {:.1} % it is not over the paper's {paper_min:.0} %.",
            ssb.cost_reduction_pct
        );
    }
    let reason = if reason.is_empty() {
        reason
    } else {
        with_notes(reason, &[now, ssb])
    };
    (ours, Some(agreement), reason)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Preset;

    fn feas() -> Feasibility {
        Preset::load("bus").unwrap().feasibility
    }

    fn judge(cost: f64, sc: f64, mass: f64, vol: f64) -> Decision {
        let r = Ratios {
            degradation_reduction_pct: 50.0,
            cost_reduction_pct: cost,
            sc_cost_ratio_pct: sc,
            mass_ratio_pct: mass,
            volume_ratio_pct: vol,
        };
        let f = feas();
        decide(&r, &Scores::new(&r, &f), &f)
    }

    #[test]
    fn verdict_levels_follow_the_thresholds() {
        // built-in: threshold 15 ± 5 %, veto 30, marginal 50 points
        let d = judge(40.0, 5.0, 3.0, 9.0);
        assert_eq!(d.verdict, Verdict::Feasible);
        assert!(d.limiting.is_empty());
        // cost 12 % inside the band: marginal, decided by cost
        let d = judge(12.0, 5.0, 3.0, 9.0);
        assert_eq!(
            (d.verdict, d.deciding),
            (Verdict::Marginal, Dimension::Cost)
        );
        // cost 8 %: infeasible
        assert_eq!(judge(8.0, 5.0, 3.0, 9.0).verdict, Verdict::Infeasible);
        // exactly at T + b = 20 % is feasible, just below marginal
        assert_eq!(judge(20.0, 5.0, 3.0, 9.0).verdict, Verdict::Feasible);
        assert_eq!(judge(19.99, 5.0, 3.0, 9.0).verdict, Verdict::Marginal);
        // placement 32.7 % (27 points < 30): infeasible by placement despite a 40 % saving
        let d = judge(40.0, 5.0, 3.0, 32.7);
        assert_eq!(
            (d.verdict, d.deciding, d.limiting.clone()),
            (
                Verdict::Infeasible,
                Dimension::Placement,
                vec![Dimension::Placement]
            )
        );
        assert!(d.reason.contains("32.7"), "{}", d.reason);
    }

    #[test]
    fn the_deciding_dimension_is_the_furthest_below() {
        // SC cost 18 % (55 points, feasible); marginal: mass 12 % (40 points: 10 below 50),
        // placement 25 % (44.4 points: 5.6 below), cost 16 % (4 % of 70: 5.7 points below 20 %)
        let d = judge(16.0, 18.0, 12.0, 25.0);
        assert_eq!(d.verdict, Verdict::Marginal);
        assert_eq!(
            d.limiting,
            vec![Dimension::Cost, Dimension::Mass, Dimension::Placement]
        );
        assert_eq!(d.deciding, Dimension::Mass);
        // the weakest of a feasible verdict: SC cost 19 % is 2.5 points above 50
        let d = judge(40.0, 19.0, 3.0, 9.0);
        assert_eq!(
            (d.verdict, d.deciding),
            (Verdict::Feasible, Dimension::ScCost)
        );
    }

    /// A row with the fields the claims read; the rest zero.
    fn row(
        vehicle: &str,
        cycle: &str,
        era: &str,
        verdict: Verdict,
        cost: f64,
        lim: &[Dimension],
    ) -> Row {
        Row {
            label: format!("{vehicle} {cycle}"),
            vehicle: vehicle.into(),
            cycle: cycle.into(),
            paper_cycle: String::new(),
            stand_in: cycle == "chtc_ht",
            sc: "1s1p".into(),
            sizes: String::new(),
            era: era.into(),
            battery_capacity_factor: 1.0,
            ems: "dp".into(),
            ems_note: String::new(),
            policy: None,
            policy_fingerprint: None,
            ems_flagged: false,
            soc_sc0: 0.75,
            battery_only_cost_per_100km: 100.0,
            battery_only_capacity_loss_pct: 1.0,
            ems_cost_per_100km: 100.0 - cost,
            ems_capacity_loss_pct: 0.5,
            dp_cost_per_100km: 100.0 - cost,
            dp_degradation_reduction_pct: 50.0,
            dp_cost_reduction_pct: cost,
            degradation_reduction_pct: 50.0,
            cost_reduction_pct: cost,
            sc_cost_ratio_pct: 1.0,
            mass_ratio_pct: 1.0,
            volume_ratio_pct: 1.0,
            score_degradation: 50.0,
            score_cost: cost / 0.7,
            score_sc_cost: 90.0,
            score_mass: 90.0,
            score_placement: 90.0,
            score_mean: 50.0 + cost,
            sc_cost_cny: 1.0,
            battery_asset_cny: 1.0,
            sc_mass_kg: 1.0,
            sc_volume_m3: 1.0,
            installed_mass_kg: 1.0,
            installed_volume_m3: 1.0,
            cargo_share_pct: None,
            cargo_share_best_pct: None,
            f_c_mhz: 10.0,
            annual_km: 1.0,
            saving_cny_per_100km: cost,
            payback_km: None,
            payback_years: None,
            payback_life_fit: super::super::payback::LifeFit::Never,
            verdict,
            deciding_dimension: lim.first().copied().unwrap_or(Dimension::Cost),
            limiting_dimensions: String::new(),
            decision_reason: "r".into(),
            limiting: lim.to_vec(),
        }
    }

    fn agrees(rows: &[Row], id: &str) -> Option<bool> {
        let c = check_claims(rows, &feas())
            .into_iter()
            .find(|c| c.id == id)
            .unwrap();
        assert_eq!(c.agrees, c.agreement.map(|a| a == Agreement::Agrees));
        c.agrees
    }

    fn agreement(rows: &[Row], id: &str) -> Option<Agreement> {
        check_claims(rows, &feas())
            .into_iter()
            .find(|c| c.id == id)
            .unwrap()
            .agreement
    }

    #[test]
    fn claims_agree_and_differ_on_the_rows() {
        use Dimension::*;
        use Verdict::*;
        let bus = row("bus", "china_city_bus", "2026", Feasible, 40.0, &[]);
        let car = row("sedan", "cltc_p", "2026", Infeasible, 35.0, &[Placement]);
        let truck = row("truck", "chtc_ht", "2026", Marginal, 14.0, &[Cost]);
        assert_eq!(
            agrees(&[bus.clone(), car.clone()], "bus-most-favourable"),
            Some(true)
        );
        // the Bus first by verdict, but a car's cost reduction higher: partly, named
        let rich_car = row("sedan", "cltc_p", "2026", Infeasible, 45.0, &[Placement]);
        let checks = check_claims(&[bus.clone(), rich_car], &feas());
        let c = checks
            .iter()
            .find(|c| c.id == "bus-most-favourable")
            .unwrap();
        assert_eq!(c.agreement, Some(Agreement::Partly));
        assert!(
            c.reason.contains("45.0 % vs the Bus's 40.0 %"),
            "{}",
            c.reason
        );
        // another feasible vehicle (ranked under the Bus): no longer "the only" candidate
        let good_car = row("sedan", "cltc_p", "2026", Feasible, 35.0, &[]);
        assert_eq!(
            agreement(&[bus.clone(), good_car.clone()], "bus-most-favourable"),
            Some(Agreement::Partly)
        );
        // another vehicle ranked first: disagrees
        let mut worse_bus = bus.clone();
        worse_bus.verdict = Marginal;
        assert_eq!(
            agreement(&[worse_bus, good_car.clone()], "bus-most-favourable"),
            Some(Agreement::Disagrees)
        );
        assert_eq!(
            agrees(std::slice::from_ref(&car), "bus-most-favourable"),
            None
        );
        assert_eq!(
            agrees(std::slice::from_ref(&car), "cars-packaging-limited"),
            Some(true)
        );
        // a car held back by cost, not packaging, contradicts it
        let cost_car = row("suv", "cltc_p", "2030", Marginal, 12.0, &[Cost]);
        let checks = check_claims(&[car.clone(), cost_car], &feas());
        let c = checks
            .iter()
            .find(|c| c.id == "cars-packaging-limited")
            .unwrap();
        assert_eq!(c.agreement, Some(Agreement::Partly));
        assert!(c.reason.contains("suv cltc_p 2030"), "{}", c.reason);
        // mine cycles: below 15 % agrees, 16 % in 2030 does not
        let mine = row("truck", "mine_uphill", "2026", Infeasible, 1.5, &[Cost]);
        assert_eq!(
            agrees(std::slice::from_ref(&mine), "mine-below-threshold"),
            Some(true)
        );
        let rich = row("truck", "mine_uphill", "2030", Marginal, 16.0, &[Cost]);
        assert_eq!(
            agreement(&[mine.clone(), rich.clone()], "mine-below-threshold"),
            Some(Agreement::Partly)
        );
        assert_eq!(
            agreement(std::slice::from_ref(&rich), "mine-below-threshold"),
            Some(Agreement::Disagrees)
        );
        // the Truck (CHTC) crossing 15 % in 2030+, with the marginal band noted
        let ssb = row("truck", "chtc_ht", "2030+", Marginal, 19.0, &[Cost]);
        let checks = check_claims(&[truck.clone(), ssb], &feas());
        let c = checks
            .iter()
            .find(|c| c.id == "truck-chtc-crosses-2030plus")
            .unwrap();
        // crosses 15 % but not over the paper's 20 %: partly
        assert_eq!(c.agreement, Some(Agreement::Partly));
        assert!(
            c.reason.contains("marginal band")
                && c.reason.contains("not over the paper's 20 %")
                && c.reason.contains("stand-in"),
            "{}",
            c.reason
        );
        let high = row("truck", "chtc_ht", "2030+", Feasible, 22.0, &[]);
        assert_eq!(
            agrees(&[truck.clone(), high], "truck-chtc-crosses-2030plus"),
            Some(true)
        );
        let flat = row("truck", "chtc_ht", "2030+", Infeasible, 9.0, &[Cost]);
        assert_eq!(
            agrees(&[truck, flat], "truck-chtc-crosses-2030plus"),
            Some(false)
        );
    }
}
