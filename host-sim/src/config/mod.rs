//! Presets (MODEL.md §2–§10, §12): every model default is a key of a TOML file, never a literal in code.
//!
//! A preset is the built-in `common.toml`, then (with `base = "sedan"`) a built-in vehicle file,
//! then the user's file, deep-merged table by table: a file needs only the keys that differ, so a
//! Sedan with 5 % more mass is `base = "sedan"`, `[vehicle]`, `m_veh_kg = 1890`. Without `base`
//! the file supplies every vehicle key itself (usually `[vehicle]`, `[motor]`, `[battery]`,
//! `[dcdc]`) and may override any common key.
//!
//! Loading reports every problem at once, each with the file and the key path: all missing and
//! unknown keys, then (after a type error, which stops serde) every key outside its range and
//! every inconsistency across keys. The schema (`schema.rs`) declares each key with its unit,
//! MODEL.md section, range and the reason for the range; the key paths come from the field names.
//!
//! | file | holds |
//! |---|---|
//! | `schema.rs` | the tables and keys, with units, ranges and reasons; the list of reserved keys |
//! | `check.rs` | the `section!` macro, range checks, the missing/unknown-key walk |
//! | `validate.rs` | the checks across keys (OCV table, gears, eras, DP SoC lists, score directions, (min, max) pairs) |
//! | `merge.rs` | common → base → file merge |

#[macro_use]
mod check;
mod merge;
mod schema;
mod validate;

pub use check::{KeyInfo, KeyProblem, Problem};
pub use schema::{
    Aging, AgingMode, BatteryCell, BatteryPackCfg, Constants, CurrentLaw, Dcdc, DpConfig, Era,
    Feasibility, Motor, MpcConfig, Powertrain, Preset, Prices, RulesConfig, ScCell, Sizing,
    VehicleBody, RESERVED_KEYS,
};

use check::{Entry, KeyReport};
use std::path::Path;

/// Largest preset file read: presets are a few KB (common.toml, the biggest, is 3.3 KB), so
/// 1 MiB is ~300× that and anything larger is not a preset (`--vehicle /dev/zero`).
pub const MAX_FILE_BYTES: u64 = 1024 * 1024;

/// Built-in preset files, embedded so the binary runs from any directory.
const COMMON_TOML: &str = include_str!("../../presets/common.toml");
const BUILTIN_VEHICLES: [(&str, &str); 4] = [
    ("sedan", include_str!("../../presets/sedan.toml")),
    ("suv", include_str!("../../presets/suv.toml")),
    ("bus", include_str!("../../presets/bus.toml")),
    ("truck", include_str!("../../presets/truck.toml")),
];

#[derive(Debug, thiserror::Error)]
pub enum PresetError {
    #[error("unknown vehicle preset `{0}` (built-in: {list}; or give a path to a .toml file)", list = builtin_list())]
    UnknownName(String),
    #[error(transparent)]
    Read(#[from] crate::io::ReadError),
    #[error("{file}: key `base`: {message}")]
    Base { file: String, message: String },
    #[error("{file}: {message}")]
    Syntax { file: String, message: String },
    /// Missing, unknown, mistyped or out-of-range keys: all of them (a type error alone).
    #[error("{file}: {}", render(.problems))]
    Keys {
        file: String,
        problems: Vec<KeyProblem>,
    },
}

/// One line per problem; the missing keys together on one line.
fn render(problems: &[KeyProblem]) -> String {
    let missing: Vec<String> = problems
        .iter()
        .filter(|p| p.problem == Problem::Missing)
        .map(|p| format!("`{}`", p.key))
        .collect();
    let mut lines = Vec::new();
    if !missing.is_empty() {
        lines.push(format!(
            "{} missing key{}: {} (a file may start from a built-in vehicle with `base = \"sedan\"` and give only the keys that differ; built-in: {})",
            missing.len(),
            if missing.len() == 1 { "" } else { "s" },
            missing.join(", "),
            builtin_list()
        ));
    }
    for p in problems {
        let what = match &p.problem {
            Problem::Missing => continue,
            Problem::Unknown { allowed } => {
                // the top level also takes `base`, which the merge consumes
                let base = if p.key.contains('.') { "" } else { ", base" };
                format!("unknown key (this table has: {}{base})", allowed.join(", "))
            }
            Problem::Removed { reason } => reason.to_string(),
            Problem::Invalid(m) => m.clone(),
        };
        lines.push(format!("key `{}`: {what}", p.key));
    }
    match lines.len() {
        1 => lines.remove(0),
        _ => format!("{} problems:\n  {}", problems.len(), lines.join("\n  ")),
    }
}

/// Names of the built-in vehicle presets.
pub fn builtin_names() -> impl Iterator<Item = &'static str> {
    BUILTIN_VEHICLES.iter().map(|(n, _)| *n)
}

/// "sedan, suv, bus, truck".
fn builtin_list() -> String {
    builtin_names().collect::<Vec<_>>().join(", ")
}

/// The TOML text of a built-in vehicle file (without the common defaults).
pub fn builtin_text(name: &str) -> Option<&'static str> {
    BUILTIN_VEHICLES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
}

/// The built-in common defaults every vehicle file is merged over.
pub fn common_text() -> &'static str {
    COMMON_TOML
}

impl Preset {
    /// A built-in name (`sedan`, `suv`, `bus`, `truck`) or a path to a TOML file.
    pub fn load(name_or_path: &str) -> Result<Preset, PresetError> {
        if let Some(text) = builtin_text(name_or_path) {
            return Preset::from_toml_str(&format!("built-in preset `{name_or_path}`"), text);
        }
        let looks_like_path = name_or_path.ends_with(".toml") || name_or_path.contains('/');
        if !looks_like_path && !Path::new(name_or_path).exists() {
            return Err(PresetError::UnknownName(name_or_path.to_string()));
        }
        let text =
            crate::io::read_capped_text(Path::new(name_or_path), MAX_FILE_BYTES, "preset file")?;
        Preset::from_toml_str(name_or_path, &text)
    }

    /// [`Preset::load`] with `overrides` (tables of preset keys, as in a file) deep-merged over
    /// the named preset's own keys before validation, so an override is checked and reported
    /// exactly as the same key in a file would be. A built-in name becomes `base = "<name>"`
    /// (named `<name>-custom` unless the overrides give a `name`); the Python API's
    /// `Vehicle.preset(name, vehicle={...})` is this call.
    pub fn load_with_overrides(
        name_or_path: &str,
        overrides: &toml::Table,
    ) -> Result<Preset, PresetError> {
        if overrides.is_empty() {
            return Preset::load(name_or_path);
        }
        let (label, mut user) = if builtin_text(name_or_path).is_some() {
            let mut t = toml::Table::new();
            t.insert("base".into(), name_or_path.into());
            if !overrides.contains_key("name") {
                t.insert("name".into(), format!("{name_or_path}-custom").into());
            }
            (
                format!("built-in preset `{name_or_path}` with overrides"),
                t,
            )
        } else {
            // the same checks as `load` for what is not a built-in name
            let looks_like_path = name_or_path.ends_with(".toml") || name_or_path.contains('/');
            if !looks_like_path && !Path::new(name_or_path).exists() {
                return Err(PresetError::UnknownName(name_or_path.to_string()));
            }
            let text = crate::io::read_capped_text(
                Path::new(name_or_path),
                MAX_FILE_BYTES,
                "preset file",
            )?;
            let t: toml::Table = toml::from_str(&text).map_err(|e| PresetError::Syntax {
                file: name_or_path.to_string(),
                message: e.to_string().trim_end().to_string(),
            })?;
            (name_or_path.to_string(), t)
        };
        merge::merge_tables(&mut user, overrides.clone());
        let text = toml::to_string(&user).map_err(|e| PresetError::Syntax {
            file: label.clone(),
            message: e.to_string(),
        })?;
        Preset::from_toml_str(&label, &text)
    }

    /// [`Preset::from_toml_str`] with `overrides` deep-merged over the text's own keys before
    /// validation (the Python API's `Vehicle.from_toml_str(text, vehicle={...})`).
    pub fn from_toml_str_with_overrides(
        label: &str,
        text: &str,
        overrides: &toml::Table,
    ) -> Result<Preset, PresetError> {
        if overrides.is_empty() {
            return Preset::from_toml_str(label, text);
        }
        let mut user: toml::Table = toml::from_str(text).map_err(|e| PresetError::Syntax {
            file: label.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        merge::merge_tables(&mut user, overrides.clone());
        let merged = toml::to_string(&user).map_err(|e| PresetError::Syntax {
            file: label.to_string(),
            message: e.to_string(),
        })?;
        Preset::from_toml_str(label, &merged)
    }

    /// Parse a vehicle file's text (named `label` in errors), merge it (common → base → file),
    /// validate; every problem is reported in one error.
    pub fn from_toml_str(label: &str, text: &str) -> Result<Preset, PresetError> {
        let keys_error = |problems| PresetError::Keys {
            file: label.to_string(),
            problems,
        };
        let mut merged = toml::Value::Table(merge::resolve(label, text)?);
        // missing and unknown keys; the unknown ones are dropped so the rest is checked too
        let mut report = KeyReport::default();
        Preset::walk(&mut merged, "", &mut report);
        let mut problems = report.problems;
        if problems.iter().any(|p| p.problem == Problem::Missing) {
            return Err(keys_error(problems));
        }
        let preset: Preset = match serde_path_to_error::deserialize(merged) {
            Ok(p) => p,
            // a type error stops serde: it is the last problem that can be found
            Err(e) => {
                problems.push(KeyProblem {
                    key: e.path().to_string(),
                    problem: Problem::Invalid(e.inner().to_string().trim_end().to_string()),
                });
                return Err(keys_error(problems));
            }
        };
        problems.extend(preset.problems());
        if !problems.is_empty() {
            return Err(keys_error(problems));
        }
        Ok(preset)
    }

    /// Every key of the schema with its doc, unit, range and the reason for the range, in file
    /// order (`prices.era[].name` stands for each era).
    pub fn reference() -> Vec<KeyInfo> {
        let mut out = Vec::new();
        Preset::describe("", &mut out);
        out
    }

    /// The era named `name` (e.g. "2026", "2030", "2030+").
    pub fn era(&self, name: &str) -> Option<&Era> {
        self.prices.era.iter().find(|e| e.name == name)
    }

    /// The default era of the price table.
    pub fn default_era(&self) -> &Era {
        // validation guarantees the default era exists and the list is non-empty.
        self.era(&self.prices.default_era)
            .unwrap_or(&self.prices.era[0])
    }

    /// Serialise back to TOML (for `hess presets show`).
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot serialise: {e}\n"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_are_checked_as_the_same_keys_in_a_file() {
        let t: toml::Table = toml::from_str("[vehicle]\nm_veh_kg = 1890").unwrap();
        let p = Preset::load_with_overrides("sedan", &t).unwrap();
        let f = Preset::from_toml_str(
            "f.toml",
            "base = \"sedan\"\nname = \"sedan-custom\"\n[vehicle]\nm_veh_kg = 1890",
        )
        .unwrap();
        assert_eq!(p.name, "sedan-custom");
        assert_eq!(
            p.to_toml_string().lines().skip(2).collect::<Vec<_>>(),
            f.to_toml_string().lines().skip(2).collect::<Vec<_>>()
        );
        let bad: toml::Table = toml::from_str("[vehicle]\nm_veh_kg = -1").unwrap();
        let e = Preset::load_with_overrides("sedan", &bad)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("built-in preset `sedan` with overrides: key `vehicle.m_veh_kg`"),
            "{e}"
        );
        assert!(matches!(
            Preset::load_with_overrides("sedna", &t),
            Err(PresetError::UnknownName(_))
        ));
    }

    /// `hess presets show` output loads back to the same preset, bit for bit (the Python
    /// API pickles a vehicle as this text).
    #[test]
    fn resolved_toml_round_trips_exactly() {
        for name in builtin_names() {
            let p = Preset::load(name).unwrap();
            let back = Preset::from_toml_str("shown.toml", &p.to_toml_string()).unwrap();
            // Rust prints an f64 in its shortest round-trip form: equal text is equal bits
            assert_eq!(back.to_toml_string(), p.to_toml_string(), "{name}");
            assert_eq!(
                serde_json::to_string(&back).unwrap(),
                serde_json::to_string(&p).unwrap(),
                "{name}"
            );
        }
        let t: toml::Table = toml::from_str("[vehicle]\nm_veh_kg = 1890").unwrap();
        let text = builtin_text("sedan").unwrap();
        let p = Preset::from_toml_str_with_overrides("s.toml", text, &t).unwrap();
        assert_eq!(p.vehicle.m_veh_kg, 1890.0);
        let bad: toml::Table = toml::from_str("[vehicle]\nm_veh_kg = -1").unwrap();
        let e = Preset::from_toml_str_with_overrides("s.toml", text, &bad)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.toml") && e.contains("vehicle.m_veh_kg"),
            "{e}"
        );
    }

    #[test]
    fn all_builtins_load() {
        for n in builtin_names() {
            let p = Preset::load(n).unwrap();
            assert_eq!(p.name, n);
        }
    }

    #[test]
    fn unknown_key_is_named() {
        let text = builtin_text("sedan")
            .unwrap()
            .replace("[motor]", "[motor]\nfoo = 1");
        let e = Preset::from_toml_str("my.toml", &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("my.toml") && e.contains("foo"), "{e}");
    }

    #[test]
    fn out_of_range_is_named() {
        let text = builtin_text("sedan")
            .unwrap()
            .replace("cd = 0.26", "cd = -1.0");
        let e = Preset::from_toml_str("bad.toml", &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.toml") && e.contains("vehicle.cd"), "{e}");
    }

    #[test]
    fn override_of_common_key() {
        let text = format!(
            "{}\n[battery_cell]\nr_cell_ohm = 0.004\n",
            builtin_text("sedan").unwrap()
        );
        let p = Preset::from_toml_str("x.toml", &text).unwrap();
        assert_eq!(p.battery_cell.r_cell_ohm, 0.004);
        assert_eq!(p.battery_cell.v_nom, 3.2);
    }

    #[test]
    fn unknown_name() {
        let e = Preset::load("lorry").unwrap_err().to_string();
        assert!(e.contains("lorry") && e.contains("sedan"), "{e}");
    }
}
