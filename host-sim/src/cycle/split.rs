//! The held-out protocol of the general policies (docs/TRAINING.md): per vehicle class, the
//! built-in cycles split into training, validation and test (`cycles/split.toml`, embedded).
//!
//! Why a file and one checker: a learned policy's reported figure must come from drives that its
//! training and its checkpoint selection never saw, so the split is data that every policy's
//! JSON records, and [`Split::check_trainable`] is the one gate the trainer passes every cycle
//! it reads through.

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};

const BUILTIN: &str = include_str!("../../../cycles/split.toml");

/// What a cycle is for, for one vehicle class.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Role {
    /// May be trained on (and synthetic cycles may be fitted to it).
    Train,
    /// Only ranks checkpoints.
    Validation,
    /// Only reports figures; the trainer never reads it.
    Test,
    /// Not in the class's split (a user's CSV, or a cycle of another class).
    Unlisted,
}

/// One vehicle class's split.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Class {
    pub name: String,
    pub vehicles: Vec<String>,
    pub train: Vec<String>,
    pub validation: Vec<String>,
    pub test: Vec<String>,
    /// The training cycles synthetic drives of this class are fitted to (`hess cycle synth
    /// --like`); only training cycles may be listed.
    #[serde(default)]
    pub synth_like: Vec<String>,
}

impl Class {
    /// Every cycle of the class with its role: training, then validation, then test.
    pub fn drives(&self) -> impl Iterator<Item = (&str, Role)> {
        [
            (&self.train, Role::Train),
            (&self.validation, Role::Validation),
            (&self.test, Role::Test),
        ]
        .into_iter()
        .flat_map(|(v, r)| v.iter().map(move |c| (c.as_str(), r)))
    }

    /// The role of `cycle` (a built-in name) in this class.
    pub fn role(&self, cycle: &str) -> Role {
        let has = |v: &[String]| v.iter().any(|c| c == cycle);
        if has(&self.test) {
            Role::Test
        } else if has(&self.validation) {
            Role::Validation
        } else if has(&self.train) {
            Role::Train
        } else {
            Role::Unlisted
        }
    }
}

/// The whole split.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Split {
    pub class: Vec<Class>,
}

impl Split {
    /// The shipped split (`cycles/split.toml`), validated.
    pub fn builtin() -> Result<Split> {
        Self::from_toml("cycles/split.toml", BUILTIN)
    }

    /// Parse and validate a split: every cycle a built-in one, no cycle in two roles of one
    /// class, no vehicle in two classes, every class with a training and a test cycle.
    pub fn from_toml(label: &str, text: &str) -> Result<Split> {
        let s: Split = toml::from_str(text).with_context(|| format!("{label}: not a split"))?;
        let builtin = crate::cycle::Cycle::builtin_names();
        let mut vehicles: Vec<&str> = Vec::new();
        for c in &s.class {
            if c.train.is_empty() || c.test.is_empty() {
                bail!(
                    "{label}: class `{}` needs at least one training and one test cycle",
                    c.name
                );
            }
            let all: Vec<&String> = c.train.iter().chain(&c.validation).chain(&c.test).collect();
            for (i, cy) in all.iter().enumerate() {
                if !builtin.contains(&cy.as_str()) {
                    bail!(
                        "{label}: class `{}`: `{cy}` is not a built-in cycle",
                        c.name
                    );
                }
                if all[..i].contains(cy) {
                    bail!(
                        "{label}: class `{}`: `{cy}` is listed twice (one role per cycle)",
                        c.name
                    );
                }
            }
            if let Some(x) = c.synth_like.iter().find(|x| !c.train.contains(x)) {
                bail!(
                    "{label}: class `{}`: synth_like `{x}` is not one of its training cycles",
                    c.name
                );
            }
            for v in &c.vehicles {
                if vehicles.contains(&v.as_str()) {
                    bail!("{label}: vehicle `{v}` is in two classes");
                }
                vehicles.push(v);
            }
        }
        Ok(s)
    }

    /// The class of `vehicle` (a built-in preset name), if it has one.
    pub fn class_of(&self, vehicle: &str) -> Option<&Class> {
        self.class
            .iter()
            .find(|c| c.vehicles.iter().any(|v| v == vehicle))
    }

    /// The role of `cycle` for `vehicle` ([`Role::Unlisted`] for a vehicle without a class).
    pub fn role(&self, vehicle: &str, cycle: &str) -> Role {
        self.class_of(vehicle)
            .map_or(Role::Unlisted, |c| c.role(cycle))
    }

    /// The trainer's gate: refuse to read `cycle` when it is a test cycle of `vehicle`'s class.
    /// `purpose` says what the trainer wanted it for (in the error).
    pub fn check_trainable(&self, vehicle: &str, cycle: &str, purpose: &str) -> Result<()> {
        if self.role(vehicle, cycle) == Role::Test {
            let class = self.class_of(vehicle).map_or("", |c| c.name.as_str());
            bail!(
                "`{cycle}` is a test cycle of the `{class}` class (cycles/split.toml, \
                 docs/TRAINING.md): the trainer does not read it ({purpose}); \
                 test cycles only report a trained policy's figures"
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_split_is_valid() {
        // (That every paper scenario's cycle is a training cycle is checked where the paper's
        // table is in reach: the trainer's `general` tests.)
        let s = Split::builtin().unwrap();
        assert_eq!(s.role("sedan", "cltc_p"), Role::Train);
        let bus: Vec<(&str, Role)> = s.class_of("bus").unwrap().drives().collect();
        assert_eq!(
            bus,
            [
                ("china_city_bus", Role::Train),
                ("ny_bus", Role::Validation),
                ("manhattan", Role::Test)
            ]
        );
        assert_eq!(s.role("sedan", "wltc_3b"), Role::Test);
        assert_eq!(s.role("bus", "ny_bus"), Role::Validation);
        assert_eq!(s.role("sedan", "manhattan"), Role::Unlisted);
        assert_eq!(s.role("my_car", "wltc_3b"), Role::Unlisted);
    }

    #[test]
    fn a_test_cycle_is_refused_by_name() {
        let s = Split::builtin().unwrap();
        let e = s
            .check_trainable("suv", "hwfet", "validation")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`hwfet` is a test cycle of the `car` class"),
            "{e}"
        );
        assert!(s.check_trainable("bus", "hwfet", "training").is_ok());
    }

    #[test]
    fn bad_splits_are_refused_naming_the_problem() {
        let cases = [
            ("[[class]]\nname='a'\nvehicles=['x']\ntrain=['cltc_p']\nvalidation=[]\ntest=[]", "at least one training and one test"),
            ("[[class]]\nname='a'\nvehicles=['x']\ntrain=['nope']\nvalidation=[]\ntest=['udds']", "`nope` is not a built-in cycle"),
            ("[[class]]\nname='a'\nvehicles=['x']\ntrain=['udds']\nvalidation=[]\ntest=['udds']", "listed twice"),
            ("[[class]]\nname='a'\nvehicles=['x']\ntrain=['udds']\nvalidation=[]\ntest=['nedc']\n[[class]]\nname='b'\nvehicles=['x']\ntrain=['udds']\nvalidation=[]\ntest=['nedc']", "two classes"),
            ("[[class]]\nname='a'\nvehicle=['x']", "not a split"),
            ("[[class]]\nname='a'\nvehicles=['x']\ntrain=['udds']\nvalidation=[]\ntest=['nedc']\nsynth_like=['nedc']", "not one of its training cycles"),
        ];
        for (text, want) in cases {
            let e = format!("{:#}", Split::from_toml("t.toml", text).unwrap_err());
            assert!(e.contains(want), "{e}");
        }
    }
}
