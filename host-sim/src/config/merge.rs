//! The merge of a preset: `common.toml`, then the built-in vehicle named by `base` (if any), then
//! the file itself, table by table, so a file holds only the keys that differ.

use super::{builtin_list, builtin_text, PresetError, COMMON_TOML};
use std::path::Path;

/// The key naming the built-in vehicle a file starts from.
pub const BASE_KEY: &str = "base";

fn parse(file: &str, text: &str) -> Result<toml::Table, PresetError> {
    toml::from_str(text).map_err(|e| PresetError::Syntax {
        file: file.to_string(),
        message: e.to_string().trim_end().to_string(),
    })
}

/// The merged table of the file `label` with text `text`.
///
/// With `base = "<built-in>"` and no `name`, the name is the file's stem (a built-in's name gets
/// `-custom`), so a changed vehicle never passes for the built-in in results (the sweep's
/// directory, the paper comparison); without `description` it says what it was built from.
pub fn resolve(label: &str, text: &str) -> Result<toml::Table, PresetError> {
    let mut merged = parse("built-in common.toml", COMMON_TOML)?;
    let mut user = parse(label, text)?;
    if let Some(base) = user.remove(BASE_KEY) {
        let base_error = |message: String| PresetError::Base {
            file: label.to_string(),
            message,
        };
        let name = base.as_str().ok_or_else(|| {
            base_error(format!(
                "must be the name of a built-in vehicle ({}), not {}",
                builtin_list(),
                base.type_str()
            ))
        })?;
        let text = builtin_text(name).ok_or_else(|| {
            base_error(format!(
                "unknown built-in vehicle `{name}` (built-in: {})",
                builtin_list()
            ))
        })?;
        let base_table = parse(&format!("built-in preset `{name}`"), text)?;
        let base_description = base_table
            .get("description")
            .and_then(toml::Value::as_str)
            .unwrap_or(name)
            .to_string();
        merge_tables(&mut merged, base_table);
        let file_name = Path::new(label)
            .file_name()
            .map_or(label.into(), |f| f.to_string_lossy());
        user.entry("name")
            .or_insert_with(|| derived_name(label, name).into());
        user.entry("description").or_insert_with(|| {
            format!("built-in `{name}` ({base_description}) with the keys of {file_name}").into()
        });
    }
    merge_tables(&mut merged, user);
    Ok(merged)
}

/// The file's stem as a preset name: other characters than letters, digits and `_ - .` become
/// `_`; a built-in's name gets `-custom`.
fn derived_name(label: &str, base: &str) -> String {
    let stem = Path::new(label)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut name: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "_-.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .take(48)
        .collect();
    if name.is_empty() {
        name = base.to_string();
    }
    if builtin_text(&name).is_some() {
        name.push_str("-custom");
    }
    name
}

/// Deep-merge `over` into `base`: tables merge key by key, everything else is replaced.
pub fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deep_merge_replaces_values_and_merges_tables() {
        let mut a: toml::Table = toml::from_str("x = 1\n[t]\na = 1\nb = [1, 2]\n").unwrap();
        let b: toml::Table = toml::from_str("[t]\nb = [3]\nc = 4\n").unwrap();
        merge_tables(&mut a, b);
        let want: toml::Table = toml::from_str("x = 1\n[t]\na = 1\nb = [3]\nc = 4\n").unwrap();
        assert_eq!(a, want);
    }

    #[test]
    fn base_names_and_describes_the_result() {
        let t = resolve("dir/heavy sedan.toml", "base = \"sedan\"\n").unwrap();
        assert_eq!(t["name"].as_str(), Some("heavy_sedan"));
        assert_eq!(
            t["description"].as_str(),
            Some("built-in `sedan` (Sedan, LFP 118s1p, 50 kW DC/DC) with the keys of heavy sedan.toml")
        );
        assert_eq!(t["battery"]["ns"].as_integer(), Some(118));
        assert!(!t.contains_key(BASE_KEY));
        let t = resolve("x/bus.toml", "base = \"sedan\"\nname = \"mine\"\n").unwrap();
        assert_eq!(t["name"].as_str(), Some("mine"));
        assert_eq!(derived_name("x/bus.toml", "sedan"), "bus-custom");
    }

    #[test]
    fn base_must_be_a_builtin_name() {
        for (text, needle) in [
            (
                "base = \"lorry\"",
                "unknown built-in vehicle `lorry` (built-in: sedan, suv, bus, truck)",
            ),
            (
                "base = 3",
                "must be the name of a built-in vehicle (sedan, suv, bus, truck), not integer",
            ),
        ] {
            let e = resolve("my.toml", text).unwrap_err().to_string();
            assert!(
                e.starts_with("my.toml: key `base`: ") && e.contains(needle),
                "{e}"
            );
        }
    }
}
