//! Whether a policy flies the scenario it was trained for (issue 22 item 6).
//!
//! A trained blob is only meaningful on the vehicle, SC pack and DC/DC converter it was trained
//! on: its action scale is that converter's rating (the actor commands `scale · tanh`), its
//! normalisation that vehicle's demand, its SoC feedback that pack's energy. Flown elsewhere it
//! still runs — the controller's limiter keeps every command feasible — and so it produced
//! plausible-looking numbers (a truck policy on the sedan came out 79 % above the DP) with no
//! word that they mean nothing. So every run that flies a blob compares what the blob says it was
//! trained for with the scenario, and a mismatch is an error unless the caller allows it
//! (`--allow-foreign-policy`, Python `allow_foreign_policy=True`); then the run's output carries
//! the mismatch as a warning.
//!
//! What is compared:
//! - the action scale (blob header) with the scenario's DC/DC rating (`dcdc.rating_w`), within
//!   f32 rounding: the trainer writes the rating as the scale;
//! - the vehicle and SC pack the blob names, read from its provenance
//!   (`hess-train <method> <vehicle>/<cycle>/<NsXpY> …`, what the trainer writes) or, when the
//!   provenance is free text, from `config.vehicle` / `config.sc` of the `.json` summary beside it,
//!   with the preset's name and the scenario's pack. A blob that names neither (free-text
//!   provenance, no readable summary with those keys) is checked on its scale alone.
//!
//! Not compared: the cycle (flying a policy frozen on unseen cycles is the generalisation check,
//! `hess policies`) and the era (the general policies of an era run on the preset of that era by
//! design; prices do not change what the controller sees). The placeholder policy
//! ("PLACEHOLDER" in its provenance, a hand-made fit for exercising the controller on any
//! vehicle) is exempt.

use crate::io::policies::PolicyRef;
use crate::plant::supercap::ScConfig;
use anyhow::Result;

/// How a run treats a policy trained for another vehicle, pack or converter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ForeignPolicy {
    /// A mismatch is an error ([`ForeignPolicyError`]): the safe default.
    #[default]
    Refuse,
    /// The run goes ahead and its output carries the mismatch as a warning.
    Allow,
}

impl ForeignPolicy {
    /// `--allow-foreign-policy` / `allow_foreign_policy=True`.
    pub fn from_flag(allow: bool) -> ForeignPolicy {
        if allow {
            ForeignPolicy::Allow
        } else {
            ForeignPolicy::Refuse
        }
    }
}

/// A policy refused because it was trained for another scenario (bad input: the caller named the
/// wrong blob, or must say it means it).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ForeignPolicyError(pub String);

/// The scenario a policy is flown on: the preset's name, the SC pack and the DC/DC rating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flight<'a> {
    pub vehicle: &'a str,
    pub sc: Option<ScConfig>,
    pub rating_w: f64,
}

impl<'a> Flight<'a> {
    /// `preset` with pack `sc`: its name and its converter's rating (the plant's, which is the
    /// preset's `dcdc.rating_w`), for a caller that checks before it builds a scenario.
    pub fn on(preset: &'a crate::config::Preset, sc: Option<ScConfig>) -> Flight<'a> {
        Flight {
            vehicle: &preset.name,
            sc,
            rating_w: preset.dcdc.rating_w,
        }
    }

    /// The scenario's preset, pack and converter.
    pub fn of(scen: &'a crate::sim::scenario::Scenario) -> Flight<'a> {
        Flight::on(&scen.preset, scen.plant.sc.as_ref().map(|p| p.config))
    }
}

/// Add `warning` to `warnings` unless it is there already: a blob flown several times in one
/// run (both actor paths, every era, every sensitivity point) is reported once.
pub fn note_once(warnings: &mut Vec<String>, warning: Option<String>) {
    if let Some(w) = warning.filter(|w| !warnings.contains(w)) {
        warnings.push(w);
    }
}

/// What a blob says it was trained for.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainedFor {
    /// None: the blob does not say.
    pub vehicle: Option<String>,
    /// As the blob spells it (`200s5p`); None: the blob does not say.
    pub sc: Option<String>,
    pub action_scale_w: f32,
    /// The hand-made placeholder fit, exempt from the check.
    pub placeholder: bool,
}

/// Relative difference of action scale and rating still taken as equal: the scale is the rating
/// rounded to f32 (relative error ≤ 6e-8), so anything beyond 1e-6 is another converter.
const SCALE_REL_TOL: f64 = 1e-6;

/// (vehicle, pack) from a trainer's provenance, `hess-train <method> <vehicle>/<cycle>/<sc> …`;
/// None for any other text.
pub fn parse_provenance(provenance: &str) -> Option<(String, String)> {
    let mut words = provenance.split_whitespace();
    if words.next()? != "hess-train" {
        return None;
    }
    let _method = words.next()?;
    let mut parts = words.next()?.split('/');
    let (vehicle, _cycle, sc) = (parts.next()?, parts.next()?, parts.next()?);
    if parts.next().is_some() || vehicle.is_empty() || sc.is_empty() {
        return None;
    }
    Some((vehicle.to_owned(), sc.to_owned()))
}

impl TrainedFor {
    /// Read from the blob (header, provenance) and, if the provenance says nothing, its summary.
    pub fn of(blob: &PolicyRef) -> Result<TrainedFor> {
        let p = blob.read()?;
        let provenance = p.meta.provenance.as_str();
        let (vehicle, sc) = match parse_provenance(provenance) {
            Some((v, s)) => (Some(v), Some(s)),
            // a `.json` beside the blob that is no trainer summary (a `weights to-json` dump, a
            // broken file) says nothing: the check then rests on the scale alone
            None => match blob.summary().ok().flatten() {
                Some(v) => {
                    let field = |k: &str| v["config"][k].as_str().map(str::to_owned);
                    (field("vehicle"), field("sc"))
                }
                None => (None, None),
            },
        };
        Ok(TrainedFor {
            vehicle,
            sc,
            action_scale_w: p.meta.action_scale_w,
            placeholder: provenance.contains("PLACEHOLDER"),
        })
    }

    /// Every way `flight` differs from what the blob was trained for, as phrases ("vehicle
    /// truck (this run: sedan)"); empty when it flies its own scenario (or is the placeholder).
    pub fn mismatches(&self, flight: &Flight) -> Vec<String> {
        if self.placeholder {
            return Vec::new();
        }
        let mut out = Vec::new();
        if let Some(v) = self.vehicle.as_deref().filter(|v| *v != flight.vehicle) {
            out.push(format!("vehicle {v} (this run: {})", flight.vehicle));
        }
        if let Some(trained) = &self.sc {
            // compared as configurations, so `200S5P` is `200s5p`; a pack the blob names that
            // does not parse cannot be this run's
            let same = match (trained.parse::<ScConfig>().ok(), flight.sc) {
                (Some(t), Some(f)) => t == f,
                _ => false,
            };
            if !same {
                let run = flight.sc.map_or("no SC pack".to_owned(), |s| s.to_string());
                out.push(format!("SC pack {trained} (this run: {run})"));
            }
        }
        let scale = f64::from(self.action_scale_w);
        if (scale - flight.rating_w).abs() > SCALE_REL_TOL * flight.rating_w.abs() {
            out.push(format!(
                "action scale {scale} W (this run's DC/DC rating: {} W)",
                flight.rating_w
            ));
        }
        out
    }
}

/// The check of one blob on one flight: Ok(None) when it is its own scenario, Ok(Some(warning))
/// for a mismatch the caller allowed, else the error naming every mismatch and the way out.
pub fn check(blob: &PolicyRef, flight: &Flight, foreign: ForeignPolicy) -> Result<Option<String>> {
    let m = TrainedFor::of(blob)?.mismatches(flight);
    if m.is_empty() {
        return Ok(None);
    }
    let what = m.join(", ");
    match foreign {
        ForeignPolicy::Refuse => Err(ForeignPolicyError(format!(
            "policy {blob} was trained for another scenario: {what}; its commands are scaled and \
             shaped for that one and its results would mean nothing here. Fly the policy of this \
             vehicle and pack, or pass --allow-foreign-policy (Python: allow_foreign_policy=True) \
             to run it anyway"
        ))
        .into()),
        ForeignPolicy::Allow => Ok(Some(format!(
            "foreign policy {blob} flown anyway (allowed): trained for {what}"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sedan() -> Flight<'static> {
        Flight {
            vehicle: "sedan",
            sc: Some("109s1p".parse().unwrap()),
            rating_w: 50_000.0,
        }
    }

    #[test]
    fn provenance_names_vehicle_and_pack() {
        assert_eq!(
            parse_provenance("hess-train drl-bc truck/chtc_ht/200s5p seed 42 steps 45000"),
            Some(("truck".into(), "200s5p".into()))
        );
        assert_eq!(
            parse_provenance("hess-train bc-general-2030 sedan/general/109s1p seed 42"),
            Some(("sedan".into(), "109s1p".into()))
        );
        for free in [
            "",
            "my own fit",
            "hess-train drl-bc truck",
            "hess-train drl-bc truck/chtc_ht",
            "hess-train drl-bc truck/chtc_ht/200s5p/x",
            "PLACEHOLDER, not trained: LSQ fit",
        ] {
            assert_eq!(parse_provenance(free), None, "{free}");
        }
    }

    #[test]
    fn mismatches_name_what_differs() {
        let own = TrainedFor {
            vehicle: Some("sedan".into()),
            sc: Some("109S1P".into()),
            action_scale_w: 50_000.0,
            placeholder: false,
        };
        assert!(own.mismatches(&sedan()).is_empty());
        let truck = TrainedFor {
            vehicle: Some("truck".into()),
            sc: Some("200s5p".into()),
            action_scale_w: 300_000.0,
            placeholder: false,
        };
        assert_eq!(
            truck.mismatches(&sedan()),
            [
                "vehicle truck (this run: sedan)",
                "SC pack 200s5p (this run: 109s1p)",
                "action scale 300000 W (this run's DC/DC rating: 50000 W)"
            ]
        );
        // each dimension on its own
        let other_pack = TrainedFor {
            sc: Some("120s1p".into()),
            ..own.clone()
        };
        assert_eq!(other_pack.mismatches(&sedan()).len(), 1);
        let other_scale = TrainedFor {
            action_scale_w: 50_100.0,
            ..own.clone()
        };
        assert_eq!(other_scale.mismatches(&sedan()).len(), 1);
        // a blob that says nothing is checked on its scale alone
        let anonymous = TrainedFor {
            vehicle: None,
            sc: None,
            ..truck.clone()
        };
        assert_eq!(anonymous.mismatches(&sedan()).len(), 1);
        // the placeholder flies anything
        let placeholder = TrainedFor {
            placeholder: true,
            ..truck
        };
        assert!(placeholder.mismatches(&sedan()).is_empty());
    }

    #[test]
    fn shipped_blobs_are_checked_from_their_headers() {
        let truck = PolicyRef::parse("builtin:drl-bc/truck-chtc_ht-200s5p").unwrap();
        let e = check(&truck, &sedan(), ForeignPolicy::Refuse).unwrap_err();
        assert!(e.is::<ForeignPolicyError>());
        let e = e.to_string();
        assert!(
            e.contains("builtin:drl-bc/truck-chtc_ht-200s5p")
                && e.contains("vehicle truck (this run: sedan)")
                && e.contains("--allow-foreign-policy"),
            "{e}"
        );
        let w = check(&truck, &sedan(), ForeignPolicy::Allow)
            .unwrap()
            .unwrap();
        assert!(w.contains("action scale 300000 W"), "{w}");
        let own = PolicyRef::parse("builtin:drl-bc/sedan-cltc_p-109s1p").unwrap();
        assert_eq!(check(&own, &sedan(), ForeignPolicy::Refuse).unwrap(), None);
        // a general policy of another era is not foreign on the same vehicle and pack
        let era = PolicyRef::parse("builtin:general/sedan-2030+").unwrap();
        assert_eq!(check(&era, &sedan(), ForeignPolicy::Refuse).unwrap(), None);
    }

    /// Every shipped blob flies the scenario its name says (`<vehicle>-<cycle>-<NsXpY>`, or a
    /// general `<vehicle>[-<era>]` on the pack of its summary) without the flag, and is foreign
    /// on every other built-in vehicle.
    #[test]
    fn every_shipped_blob_flies_its_own_scenario() {
        let vehicles = ["sedan", "suv", "bus", "truck"];
        let mut checked = 0;
        for name in crate::io::policies::builtin_names() {
            let blob = PolicyRef::parse(&name).unwrap();
            let stem = blob.stem();
            let vehicle = stem.split('-').next().unwrap();
            let sc = if name.starts_with("builtin:general/") {
                blob.summary().unwrap().unwrap()["config"]["sc"]
                    .as_str()
                    .unwrap()
                    .to_owned()
            } else {
                stem.rsplit('-').next().unwrap().to_owned()
            };
            let sc: ScConfig = sc.parse().unwrap();
            let on = |v: &str| -> Result<Option<String>> {
                let preset = crate::config::Preset::load(v).unwrap();
                check(&blob, &Flight::on(&preset, Some(sc)), ForeignPolicy::Refuse)
            };
            assert_eq!(on(vehicle).unwrap(), None, "{name}");
            for other in vehicles.into_iter().filter(|v| *v != vehicle) {
                assert!(on(other).is_err(), "{name} on {other}");
            }
            checked += 1;
        }
        assert!(checked > 20, "{checked}");
    }
}
