//! The study file (TOML): which scenarios to sweep, expanded into [`SweepCase`]s. Validated like a
//! preset: every problem is reported at once, each with the file and its key path
//! (`scenario[2].grid.aging.temp_k[1]`), and a preset override is checked by the preset schema
//! itself (its range, unit and reason).
//!
//! ```toml
//! [study]
//! name = "my-fleet"                  # required: letters, digits, `_ - .`
//! description = "…"                  # optional
//! rule = "fewest-cells-within=5"     # optional: the selection rule of `hess size --rule`
//!
//! [[scenario]]
//! vehicle = "sedan"                  # required: built-in name or preset file (relative to this file)
//! cycle = "cltc_p"                   # optional: built-in name or CSV file; default the vehicle's
//! label = "Sedan CLTC-P"             # optional: default "<vehicle> <cycle>"
//! name = "sedan_city"                # optional: the directory stem; default <vehicle>_<cycle>_<era>
//! sc = "all"                         # optional: "all" §9 candidates (default) or ["109s1p", …]
//! eras = ["2026", "2030"]            # optional: default the preset's default era; "all" its every era
//! paper_sc = "109s1p"                # optional: a size to report beside the selected one
//! [scenario.overrides]               # optional: preset keys merged over the vehicle
//! aging.rate_multiplier = 1.1
//! [scenario.grid]                    # optional: a sensitivity grid, key path → values
//! "aging.temp_k" = [278.15, 298.15, 318.15]
//! ```
//!
//! A scenario expands to one case per era and grid point (several grid keys: every combination,
//! keys in alphabetical order, the last one varying fastest). A case's directory is
//! `<name>` (default `<vehicle>_<cycle>_<era>`) with `__<key>=<value>` per grid key appended; two
//! cases of one study must not share a directory.

use crate::config::{KeyProblem, Preset, PresetError, Problem};
use crate::cycle::Cycle;
use crate::plant::supercap::ScConfig;
use crate::sizing::candidate_configs;
use crate::sizing::store::scenario_name;
use crate::sizing::sweep::{Rule, SweepCase, DEFAULT_RULE};
use std::path::{Path, PathBuf};

/// Largest study file read (a study of a thousand scenarios is about 200 KB).
pub const MAX_FILE_BYTES: u64 = 4 * 1024 * 1024;

/// The most cases (scenario × era × grid point) a study may expand to. Each case carries its
/// preset and cycle and is checked on its own (~9 ms); a plan of 1,000 cases takes seconds and
/// tens of MB, while a 100 × 100 grid was 87 s and 577 MB. Counted before anything is expanded
/// (the product of the grid's lengths and the eras), so a larger study is refused at once.
pub const MAX_CASES: usize = 1_000;

/// The keys of each table of a study file.
const TOP_KEYS: &[&str] = &["study", "scenario"];
const STUDY_KEYS: &[&str] = &["name", "description", "rule"];
const SCENARIO_KEYS: &[&str] = &[
    "vehicle",
    "cycle",
    "label",
    "name",
    "sc",
    "eras",
    "paper_sc",
    "overrides",
    "grid",
];

#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error(transparent)]
    Read(#[from] crate::io::ReadError),
    #[error("{file}: {message}")]
    Syntax { file: String, message: String },
    /// Every problem of the file, each with its key path.
    #[error("{file}: {}", render(.problems))]
    Keys {
        file: String,
        problems: Vec<KeyProblem>,
    },
}

/// One line per problem (the style of the preset errors).
fn render(problems: &[KeyProblem]) -> String {
    let lines: Vec<String> = problems
        .iter()
        .map(|p| {
            let what = match &p.problem {
                Problem::Missing => "missing".to_string(),
                Problem::Unknown { allowed } => {
                    format!("unknown key (this table has: {})", allowed.join(", "))
                }
                Problem::Removed { reason } => reason.to_string(),
                Problem::Invalid(m) => m.clone(),
            };
            format!("key `{}`: {what}", p.key)
        })
        .collect();
    match lines.len() {
        1 => lines[0].clone(),
        n => format!("{n} problems:\n  {}", lines.join("\n  ")),
    }
}

/// A loaded, validated and expanded study.
#[derive(Debug, Clone)]
pub struct Study {
    pub name: String,
    pub description: String,
    /// Where it came from (the file, or "built-in study `paper-sizing`").
    pub source: String,
    pub rule: Rule,
    /// Every case (scenario × era × grid point), in file order; each with its era set.
    pub cases: Vec<SweepCase>,
}

/// Collects the problems of one file.
struct Problems(Vec<KeyProblem>);

impl Problems {
    fn invalid(&mut self, key: impl Into<String>, message: impl Into<String>) {
        self.0.push(KeyProblem {
            key: key.into(),
            problem: Problem::Invalid(message.into()),
        });
    }

    fn missing(&mut self, key: impl Into<String>) {
        self.0.push(KeyProblem {
            key: key.into(),
            problem: Problem::Missing,
        });
    }

    fn unknown(&mut self, t: &toml::Table, path: &str, allowed: &'static [&'static str]) {
        for k in t.keys().filter(|k| !allowed.contains(&k.as_str())) {
            self.0.push(KeyProblem {
                key: join(path, k),
                problem: Problem::Unknown { allowed },
            });
        }
    }

    /// An optional string key.
    fn string(&mut self, t: &toml::Table, path: &str, key: &str) -> Option<String> {
        match t.get(key)? {
            toml::Value::String(s) => Some(s.clone()),
            v => {
                self.invalid(
                    join(path, key),
                    format!("must be a string, not {}", v.type_str()),
                );
                None
            }
        }
    }

    /// A preset error as problems of the study, under `prefix` (`scenario[0].overrides`).
    fn preset(&mut self, prefix: &str, fallback_key: &str, e: PresetError) {
        match e {
            PresetError::Keys { problems, .. } => {
                for p in problems {
                    self.0.push(KeyProblem {
                        key: join(prefix, &p.key),
                        problem: p.problem,
                    });
                }
            }
            other => self.invalid(fallback_key, other.to_string()),
        }
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// A name usable as a file name: letters, digits and `_ - .`, not starting with a dot.
fn is_file_safe(s: &str) -> bool {
    !s.is_empty()
        && !s.starts_with('.')
        && s.len() <= 100
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
}

/// A value as a file-name part (`278.15`, `exact`): quotes dropped, other characters `_`.
fn file_part(v: &toml::Value) -> String {
    let text = match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    text.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "_-.+".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// A value as shown in labels and manifests (`278.15`, `"exact"`).
fn shown(v: &toml::Value) -> String {
    v.to_string()
}

/// Set `path` (`aging.temp_k`, `prices.era[1].sc_cny_kwh`) in `t` to `v`; the path must name an
/// existing key of the resolved preset (so a misspelt key is an error, not a new key).
fn set_path(t: &mut toml::Table, path: &str, v: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = path.split('.').collect();
    let mut cur: &mut toml::Value = t
        .get_mut(parts[0].split('[').next().unwrap_or(""))
        .ok_or_else(|| format!("the preset has no key `{}`", parts[0]))?;
    let mut walked = String::new();
    for (i, part) in parts.iter().enumerate() {
        let (name, index) = match part.split_once('[') {
            Some((n, rest)) => {
                let idx: usize = rest
                    .strip_suffix(']')
                    .and_then(|x| x.parse().ok())
                    .ok_or_else(|| format!("`{part}`: an index is written `name[N]`"))?;
                (n, Some(idx))
            }
            None => (*part, None),
        };
        if i > 0 {
            cur = cur
                .as_table_mut()
                .and_then(|tt| tt.get_mut(name))
                .ok_or_else(|| format!("the preset has no key `{}`", join(&walked, name)))?;
        }
        walked = join(&walked, name);
        if let Some(idx) = index {
            let arr = cur
                .as_array_mut()
                .ok_or_else(|| format!("`{walked}` is not a list"))?;
            let len = arr.len();
            cur = arr
                .get_mut(idx)
                .ok_or_else(|| format!("`{walked}` has {len} elements, no [{idx}]"))?;
            walked = format!("{walked}[{idx}]");
        }
    }
    if cur.is_table() {
        return Err(format!("`{path}` is a table, not a value"));
    }
    *cur = v;
    Ok(())
}

/// Deep-merge `over` into `base`: tables key by key, everything else replaced.
fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// `a.b=1, c="x"` for a table of overrides, flattened to key paths.
fn flatten(t: &toml::Table, path: &str, out: &mut Vec<String>) {
    for (k, v) in t {
        let key = join(path, k);
        match v {
            toml::Value::Table(sub) => flatten(sub, &key, out),
            other => out.push(format!("{key}={}", shown(other))),
        }
    }
}

/// `preset` with `set` applied (overrides table, then the grid point's key paths), validated
/// by the preset schema; `label` names it in errors.
fn derived_preset(
    preset: &Preset,
    overrides: Option<&toml::Table>,
    point: &[(String, toml::Value)],
    label: &str,
) -> Result<Preset, Result<PresetError, String>> {
    if overrides.is_none() && point.is_empty() {
        return Ok(preset.clone());
    }
    let mut t = toml::Table::try_from(preset).map_err(|e| Err(e.to_string()))?;
    if let Some(o) = overrides {
        merge(&mut t, o);
    }
    for (k, v) in point {
        set_path(&mut t, k, v.clone()).map_err(Err)?;
    }
    Preset::from_toml_str(label, &toml::to_string(&t).map_err(|e| Err(e.to_string()))?).map_err(Ok)
}

/// A name or path of a study's input: a built-in name as is, a relative path against the
/// study file's directory.
fn resolve(name: &str, builtin: bool, base: Option<&Path>) -> String {
    if builtin {
        return name.to_string();
    }
    match base {
        Some(dir) if Path::new(name).is_relative() => dir.join(name).display().to_string(),
        _ => name.to_string(),
    }
}

impl Study {
    /// Read, validate and expand the study file at `path`.
    pub fn load(path: &Path) -> Result<Study, StudyError> {
        let text = crate::io::read_capped_text(path, MAX_FILE_BYTES, "study file")?;
        let base: PathBuf = path.parent().map_or_else(PathBuf::new, Path::to_path_buf);
        Study::from_toml_str(&path.display().to_string(), &text, Some(&base))
    }

    /// Validate and expand a study given as text (`file` names it in errors); relative input
    /// paths are taken against `base` (the working directory if `None`).
    pub fn from_toml_str(file: &str, text: &str, base: Option<&Path>) -> Result<Study, StudyError> {
        let top: toml::Table = toml::from_str(text).map_err(|e| StudyError::Syntax {
            file: file.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let mut p = Problems(Vec::new());
        p.unknown(&top, "", TOP_KEYS);
        let (mut name, mut description, mut rule) = (None, String::new(), None);
        match top.get("study") {
            None => p.missing("study"),
            Some(toml::Value::Table(s)) => {
                p.unknown(s, "study", STUDY_KEYS);
                match p.string(s, "study", "name") {
                    None if !s.contains_key("name") => p.missing("study.name"),
                    None => {}
                    Some(n) if !is_file_safe(&n) => p.invalid(
                        "study.name",
                        format!("`{n}`: use letters, digits and `_ - .` (at most 100, not starting with a dot)"),
                    ),
                    Some(n) => name = Some(n),
                }
                description = p.string(s, "study", "description").unwrap_or_default();
                let r = p
                    .string(s, "study", "rule")
                    .unwrap_or_else(|| DEFAULT_RULE.to_string());
                match r.parse::<Rule>() {
                    Ok(r) => rule = Some(r),
                    Err(e) => p.invalid("study.rule", format!("{e:#}")),
                }
            }
            Some(v) => p.invalid("study", format!("must be a table, not {}", v.type_str())),
        }
        let mut cases = Vec::new();
        match top.get("scenario") {
            None => p.invalid("scenario", "a study needs at least one [[scenario]]"),
            Some(toml::Value::Array(list)) if list.is_empty() => {
                p.invalid("scenario", "a study needs at least one [[scenario]]")
            }
            Some(toml::Value::Array(list)) => {
                for (i, s) in list.iter().enumerate() {
                    let path = format!("scenario[{i}]");
                    match s.as_table() {
                        Some(t) => {
                            let left = MAX_CASES.saturating_sub(cases.len());
                            cases.extend(scenario(t, &path, base, left, &mut p))
                        }
                        None => p.invalid(
                            path,
                            format!("must be a table ([[scenario]]), not {}", s.type_str()),
                        ),
                    }
                }
            }
            Some(v) => p.invalid(
                "scenario",
                format!(
                    "must be a list of tables ([[scenario]]), not {}",
                    v.type_str()
                ),
            ),
        }
        // two cases in one directory would mix their results
        let mut seen: std::collections::HashMap<&str, &str> = Default::default();
        for (c, from) in &cases {
            if let Some(first) = seen.get(c.dir.as_str()) {
                p.invalid(
                    from.as_str(),
                    format!("its case `{}` is also a case of {first}: give one of them its own `name`, or drop the repeat", c.dir),
                );
            } else {
                seen.insert(&c.dir, from);
            }
        }
        if !p.0.is_empty() {
            return Err(StudyError::Keys {
                file: file.to_string(),
                problems: p.0,
            });
        }
        Ok(Study {
            name: name.unwrap_or_default(),
            description,
            source: file.to_string(),
            rule: rule.unwrap_or(Rule::MinLoss),
            cases: cases.into_iter().map(|(c, _)| c).collect(),
        })
    }
}

/// The cases of one `[[scenario]]` at `path`, each with the key path it came from; none (and a
/// problem) if they would be more than `left` (what [`MAX_CASES`] leaves after the scenarios
/// before).
fn scenario(
    t: &toml::Table,
    path: &str,
    base: Option<&Path>,
    left: usize,
    p: &mut Problems,
) -> Vec<(SweepCase, String)> {
    p.unknown(t, path, SCENARIO_KEYS);
    let before = p.0.len();
    let key = |k: &str| join(path, k);
    let vehicle = match p.string(t, path, "vehicle") {
        Some(v) => {
            let builtin = crate::config::builtin_names().any(|n| n == v);
            match Preset::load(&resolve(&v, builtin, base)) {
                Ok(preset) => Some(preset),
                Err(e) => {
                    p.invalid(key("vehicle"), e.to_string());
                    None
                }
            }
        }
        None => {
            if !t.contains_key("vehicle") {
                p.missing(key("vehicle"));
            }
            None
        }
    };
    let cycle_name = p.string(t, path, "cycle");
    let cycle = vehicle.as_ref().and_then(|v| {
        let name = cycle_name
            .clone()
            .unwrap_or_else(|| v.default_cycle.clone());
        let builtin = Cycle::builtin_names().contains(&name.as_str());
        Cycle::load(&resolve(&name, builtin, base))
            .map_err(|e| p.invalid(key("cycle"), e.to_string()))
            .ok()
    });
    let label = p.string(t, path, "label");
    let name = p.string(t, path, "name");
    if let Some(n) = &name {
        if !is_file_safe(n) {
            p.invalid(
                key("name"),
                format!(
                    "`{n}`: use letters, digits and `_ - .` (at most 100, not starting with a dot)"
                ),
            );
        }
    }
    let paper_sc = p.string(t, path, "paper_sc");
    if let Some(s) = &paper_sc {
        if let Err(e) = s.parse::<ScConfig>() {
            p.invalid(key("paper_sc"), e.to_string());
        }
    }
    // the candidates: "all" (of each case's preset) or a list of sizes
    let sc: Option<Option<Vec<ScConfig>>> = match t.get("sc") {
        None => Some(None),
        Some(toml::Value::String(s)) if s == "all" => Some(None),
        Some(toml::Value::Array(list)) if !list.is_empty() => {
            let mut out = Vec::new();
            for (j, v) in list.iter().enumerate() {
                let k = format!("{}[{j}]", key("sc"));
                match v.as_str().map(str::parse::<ScConfig>) {
                    Some(Ok(c)) if out.contains(&c) => p.invalid(k, format!("{c} is listed twice")),
                    Some(Ok(c)) => out.push(c),
                    Some(Err(e)) => p.invalid(k, e.to_string()),
                    None => p.invalid(
                        k,
                        format!("must be a size such as \"109s1p\", not {}", v.type_str()),
                    ),
                }
            }
            Some(Some(out))
        }
        Some(v) => {
            p.invalid(
                key("sc"),
                format!(
                    "must be \"all\" or a non-empty list of sizes such as [\"109s1p\"], not {}",
                    shown(v)
                ),
            );
            None
        }
    };
    let overrides = match t.get("overrides") {
        None => None,
        Some(toml::Value::Table(o)) => Some(o),
        Some(v) => {
            p.invalid(
                key("overrides"),
                format!("must be a table of preset keys, not {}", v.type_str()),
            );
            None
        }
    };
    // the grid: key path → values
    let mut grid: Vec<(String, Vec<toml::Value>)> = Vec::new();
    match t.get("grid") {
        None => {}
        Some(toml::Value::Table(g)) => {
            for (k, v) in g {
                match v {
                    toml::Value::Array(vals) if !vals.is_empty() => {
                        grid.push((k.clone(), vals.clone()))
                    }
                    other => p.invalid(
                        format!("{}.{k}", key("grid")),
                        format!("must be a non-empty list of values, not {}", shown(other)),
                    ),
                }
            }
        }
        Some(v) => p.invalid(
            key("grid"),
            format!(
                "must be a table `key path = [values]`, not {}",
                v.type_str()
            ),
        ),
    }
    let Some(preset) = vehicle else {
        return Vec::new();
    };
    // the overrides alone, checked once (their problems are not repeated per grid point)
    let file_label = format!("{path} ({} with its overrides)", preset.name);
    let with_overrides = match derived_preset(&preset, overrides, &[], &file_label) {
        Ok(x) => x,
        Err(Ok(e)) => {
            p.preset(&key("overrides"), &key("overrides"), e);
            return Vec::new();
        }
        Err(Err(m)) => {
            p.invalid(key("overrides"), m);
            return Vec::new();
        }
    };
    // the eras
    let eras: Vec<String> = match t.get("eras") {
        None => vec![with_overrides.default_era().name.clone()],
        Some(toml::Value::String(s)) if s == "all" => with_overrides
            .prices
            .era
            .iter()
            .map(|e| e.name.clone())
            .collect(),
        Some(toml::Value::Array(list)) if !list.is_empty() => {
            let mut out: Vec<String> = Vec::new();
            for (j, v) in list.iter().enumerate() {
                let k = format!("{}[{j}]", key("eras"));
                match v.as_str() {
                    Some(e) if out.iter().any(|o| o == e) => {
                        p.invalid(k, format!("`{e}` is listed twice"))
                    }
                    Some(e) if with_overrides.era(e).is_some() => out.push(e.to_string()),
                    Some(e) => p.invalid(
                        k,
                        format!(
                            "unknown era `{e}` (the preset has: {})",
                            with_overrides
                                .prices
                                .era
                                .iter()
                                .map(|x| x.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    ),
                    None => p.invalid(k, format!("must be an era name, not {}", v.type_str())),
                }
            }
            out
        }
        Some(v) => {
            p.invalid(
                key("eras"),
                format!(
                    "must be \"all\" or a non-empty list of era names, not {}",
                    shown(v)
                ),
            );
            Vec::new()
        }
    };
    // every grid key must name a value of the preset
    let table = toml::Table::try_from(&with_overrides).unwrap_or_default();
    grid.retain(|(k, vals)| {
        let mut t = table.clone();
        match set_path(&mut t, k, vals[0].clone()) {
            Ok(()) => true,
            Err(m) => {
                p.invalid(format!("{}.{k}", key("grid")), m);
                false
            }
        }
    });
    // counted before anything is built
    let lengths: Vec<String> = grid.iter().map(|(_, v)| v.len().to_string()).collect();
    let count = grid
        .iter()
        .try_fold(eras.len(), |n, (_, v)| n.checked_mul(v.len()));
    if count.is_none_or(|n| n > left) {
        p.invalid(
            path.to_string(),
            format!(
                "expands to {} cases ({} era(s) × {} grid values), more than the {} a study may have{}: coarsen the grid or split the study",
                count.map_or_else(|| "over 2^64".to_string(), |n| n.to_string()),
                eras.len(),
                if lengths.is_empty() { "1".to_string() } else { lengths.join(" × ") },
                MAX_CASES,
                if left < MAX_CASES {
                    format!(" ({left} left after the scenarios before)")
                } else {
                    String::new()
                }
            ),
        );
        return Vec::new();
    }
    // every grid point, each value checked on its own
    let mut points: Vec<Vec<(String, usize, toml::Value)>> = vec![Vec::new()];
    for (k, vals) in &grid {
        points = points
            .into_iter()
            .flat_map(|pt| {
                vals.iter().enumerate().map(move |(j, v)| {
                    let mut q = pt.clone();
                    q.push((k.clone(), j, v.clone()));
                    q
                })
            })
            .collect();
    }
    let mut checked: Vec<Option<Preset>> = Vec::new();
    for pt in &points {
        let set: Vec<(String, toml::Value)> =
            pt.iter().map(|(k, _, v)| (k.clone(), v.clone())).collect();
        match derived_preset(&with_overrides, None, &set, &format!("{path} grid point")) {
            Ok(x) => checked.push(Some(x)),
            Err(e) => {
                // a preset problem of a grid value, named by the grid key and the value's index
                // (once, however many points share the value)
                let problems: Vec<(String, String)> = match e {
                    Ok(PresetError::Keys { problems, .. }) => problems
                        .into_iter()
                        .map(|q| {
                            let at = pt.iter().find(|(k, _, _)| *k == q.key).map_or_else(
                                || {
                                    pt.iter()
                                        .map(|(k, j, _)| format!("{}.{k}[{j}]", key("grid")))
                                        .collect::<Vec<_>>()
                                        .join(", ")
                                },
                                |(k, j, _)| format!("{}.{k}[{j}]", key("grid")),
                            );
                            (at, format!("key `{}`: {}", q.key, render_one(&q.problem)))
                        })
                        .collect(),
                    Ok(other) => vec![(key("grid"), other.to_string())],
                    Err(m) => vec![(key("grid"), m)],
                };
                for (at, m) in problems {
                    let problem = Problem::Invalid(m);
                    if !p.0.iter().any(|x| x.key == at && x.problem == problem) {
                        p.0.push(KeyProblem { key: at, problem });
                    }
                }
                checked.push(None);
            }
        }
    }
    // the candidates of each grid point (its preset may change the §9 bounds)
    let lists: Vec<Vec<ScConfig>> = checked
        .iter()
        .map(|x| match (x, &sc) {
            (Some(pr), Some(None)) => candidate_configs(pr),
            (_, Some(Some(list))) => list.clone(),
            _ => Vec::new(),
        })
        .collect();
    let empty = checked
        .iter()
        .zip(&lists)
        .find_map(|(x, l)| x.as_ref().filter(|_| l.is_empty()));
    if let (Some(pr), Some(None)) = (empty, &sc) {
        let who = &pr.name;
        p.invalid(
            key("sc"),
            format!("`{who}` has no SC candidate (MODEL.md §9): its Ns range or Np,max is empty"),
        );
    }
    let (Some(cycle), Some(_)) = (cycle, &sc) else {
        return Vec::new();
    };
    if p.0.len() > before {
        return Vec::new();
    }
    let mut variant_base = Vec::new();
    if let Some(o) = overrides {
        flatten(o, "", &mut variant_base);
    }
    let base_label = label.unwrap_or_else(|| format!("{} {}", preset.name, cycle.name));
    let mut out = Vec::new();
    for era in &eras {
        for ((pt, preset), candidates) in points.iter().zip(&checked).zip(&lists) {
            let Some(preset) = preset else { continue };
            let mut label = base_label.clone();
            if eras.len() > 1 {
                label.push_str(&format!(" {era}"));
            }
            let mut dir = name
                .clone()
                .unwrap_or_else(|| scenario_name(&preset.name, &cycle.name, era));
            let mut variant = variant_base.clone();
            for (k, _, v) in pt {
                label.push_str(&format!(" {k}={}", shown(v)));
                dir.push_str(&format!("__{k}={}", file_part(v)));
                variant.push(format!("{k}={}", shown(v)));
            }
            // the case's results go to `OUT/<dir>`: a preset or cycle name must not lead out
            if let Err(e) = crate::io::check_component(&dir, "case directory") {
                p.invalid(path.to_string(), e.to_string());
                return Vec::new();
            }
            out.push((
                SweepCase {
                    label,
                    dir,
                    variant: (!variant.is_empty()).then(|| variant.join(", ")),
                    preset: preset.clone(),
                    cycle: cycle.clone(),
                    era: Some(era.clone()),
                    paper_sc: paper_sc.clone(),
                    candidates: candidates.clone(),
                },
                path.to_string(),
            ));
        }
    }
    out
}

fn render_one(p: &Problem) -> String {
    match p {
        Problem::Missing => "missing".into(),
        Problem::Unknown { allowed } => {
            format!("unknown key (this table has: {})", allowed.join(", "))
        }
        Problem::Removed { reason } => reason.to_string(),
        Problem::Invalid(m) => m.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<Study, String> {
        Study::from_toml_str("s.toml", text, None).map_err(|e| e.to_string())
    }

    const HEAD: &str = "[study]\nname = \"t\"\n";

    #[test]
    fn a_plain_scenario_is_the_sweep_of_hess_size() {
        let s = load(&format!("{HEAD}[[scenario]]\nvehicle = \"sedan\"\n")).unwrap();
        assert_eq!(s.cases.len(), 1);
        let c = &s.cases[0];
        assert_eq!(
            (c.label.as_str(), c.dir.as_str(), c.era.as_deref()),
            ("sedan cltc_p", "sedan_cltc_p_2026", Some("2026"))
        );
        assert_eq!(c.candidates.len(), 62);
        let plain = crate::sizing::sweep::manifest(&c.preset, &c.cycle, None).unwrap();
        assert_eq!(c.manifest().unwrap().fingerprint, plain.fingerprint);
        assert_eq!(s.rule.to_string(), DEFAULT_RULE);
    }

    #[test]
    fn eras_and_grid_expand_in_order_and_a_default_value_changes_nothing() {
        let s = load(&format!(
            "{HEAD}[[scenario]]\nvehicle = \"bus\"\nsc = [\"166s1p\"]\neras = [\"2026\", \"2030\"]\n\
             [scenario.grid]\n\"aging.temp_k\" = [298.0, 308.0]\n\"aging.rate_multiplier\" = [1.0, 1.2]\n"
        ))
        .unwrap();
        let dirs: Vec<&str> = s.cases.iter().map(|c| c.dir.as_str()).collect();
        assert_eq!(dirs.len(), 8);
        assert_eq!(
            dirs[..2],
            [
                "bus_china_city_bus_2026__aging.rate_multiplier=1.0__aging.temp_k=298.0",
                "bus_china_city_bus_2026__aging.rate_multiplier=1.0__aging.temp_k=308.0",
            ]
        );
        assert_eq!(s.cases[2].preset.aging.rate_multiplier, 1.2);
        assert_eq!(s.cases[1].preset.aging.temp_k, 308.0);
        assert_eq!(
            s.cases[4].label,
            "bus china_city_bus 2030 aging.rate_multiplier=1.0 aging.temp_k=298.0"
        );
        // the preset's own values: the very inputs (and fingerprint) of the plain case
        let plain =
            crate::sizing::sweep::manifest(&s.cases[0].preset, &s.cases[0].cycle, Some("2026"))
                .unwrap();
        let bus = Preset::load("bus").unwrap();
        let c = Cycle::builtin("china_city_bus").unwrap();
        assert_eq!(
            plain.fingerprint,
            crate::sizing::sweep::manifest(&bus, &c, Some("2026"))
                .unwrap()
                .fingerprint
        );
        assert_ne!(
            s.cases[1].manifest().unwrap().fingerprint,
            plain.fingerprint
        );
    }

    #[test]
    fn every_problem_is_named_by_its_key_path() {
        let e = load(
            "[study]\nname = \"a b\"\nrule = \"best\"\nextra = 1\n\
             [[scenario]]\nvehicle = \"lorry\"\n\
             [[scenario]]\nvehicle = \"sedan\"\nsc = [\"109s1p\", \"x\", \"109s1p\"]\neras = [\"2099\"]\ncolour = 1\n\
             [[scenario]]\nvehicle = \"sedan\"\n[scenario.overrides]\naging.temp_k = 1000.0\nvehicle.wings = 2\n\
             [[scenario]]\nvehicle = \"sedan\"\n[scenario.grid]\n\"aging.temp_k\" = [298.0, 5000.0]\n\"aging.nope\" = [1]\n",
        )
        .unwrap_err();
        for needle in [
            "s.toml: ",
            "key `study.extra`: unknown key",
            "key `study.name`: `a b`",
            "key `study.rule`: unknown selection rule `best`",
            "key `scenario[0].vehicle`: unknown vehicle preset `lorry`",
            "key `scenario[1].colour`: unknown key",
            "key `scenario[1].sc[1]`: ",
            "key `scenario[1].sc[2]`: 109s1p is listed twice",
            "key `scenario[1].eras[0]`: unknown era `2099` (the preset has: 2026, 2030, 2030+)",
            "key `scenario[2].overrides.aging.temp_k`: 1000 is outside",
            "key `scenario[2].overrides.vehicle.wings`: unknown key",
            "key `scenario[3].grid.aging.nope`: the preset has no key `aging.nope`",
            "key `scenario[3].grid.aging.temp_k[1]`: key `aging.temp_k`: 5000 is outside",
        ] {
            assert!(e.contains(needle), "missing `{needle}` in:\n{e}");
        }
    }

    #[test]
    fn two_cases_in_one_directory_are_refused() {
        let e = load(&format!(
            "{HEAD}[[scenario]]\nvehicle = \"sedan\"\n[[scenario]]\nvehicle = \"sedan\"\nsc = [\"109s1p\"]\n"
        ))
        .unwrap_err();
        assert!(
            e.contains(
                "key `scenario[1]`: its case `sedan_cltc_p_2026` is also a case of scenario[0]"
            ),
            "{e}"
        );
    }

    #[test]
    fn set_path_reaches_list_elements_and_refuses_new_keys() {
        let p = Preset::load("sedan").unwrap();
        let mut t = toml::Table::try_from(&p).unwrap();
        set_path(&mut t, "prices.era[1].sc_cny_kwh", toml::Value::Float(1.0)).unwrap();
        assert_eq!(t["prices"]["era"][1]["sc_cny_kwh"].as_float(), Some(1.0));
        assert!(set_path(&mut t, "prices.era[9].sc_cny_kwh", 1.0.into())
            .unwrap_err()
            .contains("has 3 elements"));
        assert!(set_path(&mut t, "aging", 1.0.into())
            .unwrap_err()
            .contains("is a table"));
        assert!(set_path(&mut t, "aging.tempk", 1.0.into())
            .unwrap_err()
            .contains("no key `aging.tempk`"));
    }
}
