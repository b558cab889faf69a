//! The rules file: a rule table of the SC command over (P_d, SoC_sc) as TOML (MODEL.md §11).
//!
//! Written by `hess rules extract` ([`super::rule::extract`]), read by `--strategy rules=FILE`.
//! Loading validates the file like a preset: unknown keys are rejected and every error names the
//! file and the key (`rules.toml: key `table.slope[2]`: ...`), never a panic.
//!
//! The rule the table encodes, for an observed demand P_d [kW] and SC state of charge SoC_sc:
//!
//! ```text
//! i = the P_d band with p_d_edges_kw[i] ≤ P_d < p_d_edges_kw[i+1] (outer bands open-ended)
//! j = the SoC band with soc_edges[j] ≤ SoC_sc < soc_edges[j+1]   (outer bands open-ended)
//! P = P_d clamped to [p_d_min_kw[i][j], p_d_max_kw[i][j]]          (no extrapolation)
//! u = offset_kw[i][j] + slope[i][j]·P                              [kW], then projected by the plant
//! ```

use crate::io::atomic::write_atomic;
use serde::{Deserialize, Serialize};
use std::io::Read as _;
use std::path::Path;

/// The version of the format this code reads and writes.
pub const FORMAT: u32 = 1;

/// Rules files above this size are refused unread (a table has a few hundred numbers).
pub const MAX_FILE_BYTES: u64 = 16 * 1024 * 1024;
/// Largest power a rules file may name or command [kW]: 10 MW, over 30× the largest vehicle's
/// (the truck's 300 kW). Past it a value is a typo or an attack, and at 1e306 kW the command
/// overflowed to infinity.
pub const MAX_POWER_KW: f64 = 10_000.0;

#[derive(Debug, thiserror::Error)]
pub enum RulesError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: String,
        source: std::io::Error,
    },
    #[error("{file}: larger than {limit_bytes} bytes; not a rules file")]
    TooLarge { file: String, limit_bytes: u64 },
    #[error("{file}: {message}")]
    Syntax { file: String, message: String },
    #[error("{file}: key `{key}`: {message}")]
    Field {
        file: String,
        key: String,
        message: String,
    },
}

/// A whole rules file: where the rules came from and the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RulesFile {
    /// Must be [`FORMAT`].
    pub format: u32,
    pub source: RulesSource,
    pub table: RuleTable,
}

/// Provenance: the DP scenario the rules were fitted to (informative; not used by the rule).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RulesSource {
    pub vehicle: String,
    pub cycle: String,
    pub sc: String,
    pub era: String,
    /// Initial SoC_sc of the DP trajectories whose (P_d, SoC_sc, u) were fitted.
    pub soc_sc0: Vec<f64>,
    /// Number of (P_d, SoC_sc, u) samples fitted.
    pub samples: u64,
    /// The extraction method in words.
    pub method: String,
}

/// The rule table (see the module doc for how it is evaluated).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleTable {
    /// n_pd + 1 strictly rising P_d band edges [kW]; the ends are the fitted data's range.
    pub p_d_edges_kw: Vec<f64>,
    /// n_soc + 1 strictly rising SoC_sc band edges in [0, 1].
    pub soc_edges: Vec<f64>,
    /// n_pd rows × n_soc: u at P = 0 [kW].
    pub offset_kw: Vec<Vec<f64>>,
    /// n_pd × n_soc: du/dP_d [kW/kW].
    pub slope: Vec<Vec<f64>>,
    /// n_pd × n_soc: the cell's fitted P_d range [kW] (P_d is clamped into it).
    pub p_d_min_kw: Vec<Vec<f64>>,
    pub p_d_max_kw: Vec<Vec<f64>>,
    /// n_pd × n_soc: samples behind each cell (0: copied from the nearest SoC band).
    pub samples: Vec<Vec<u64>>,
}

/// Index of the band of `x` among `edges` (n + 1 edges, n bands; outer bands open-ended).
fn band(edges: &[f64], x: f64) -> usize {
    let interior = &edges[1..edges.len() - 1];
    interior.partition_point(|&e| e <= x)
}

impl RuleTable {
    pub fn n_p_d(&self) -> usize {
        self.p_d_edges_kw.len() - 1
    }

    pub fn n_soc(&self) -> usize {
        self.soc_edges.len() - 1
    }

    /// The rule's SC command [W] for demand `p_d_w` [W] at `soc_sc`; 0 for a non-finite input.
    /// Assumes a validated table ([`RulesFile::validate`]).
    pub fn command_w(&self, p_d_w: f64, soc_sc: f64) -> f64 {
        let p = p_d_w / 1000.0;
        if !p.is_finite() || !soc_sc.is_finite() {
            return 0.0;
        }
        let (i, j) = (band(&self.p_d_edges_kw, p), band(&self.soc_edges, soc_sc));
        let p = p.clamp(self.p_d_min_kw[i][j], self.p_d_max_kw[i][j]);
        (self.offset_kw[i][j] + self.slope[i][j] * p) * 1000.0
    }
}

impl RulesFile {
    /// Read and validate a rules file (errors name the file and the key).
    pub fn load(path: &Path) -> Result<RulesFile, RulesError> {
        let file = path.display().to_string();
        let f = std::fs::File::open(path).map_err(|source| RulesError::Io {
            file: file.clone(),
            source,
        })?;
        let mut bytes = Vec::new();
        f.take(MAX_FILE_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|source| RulesError::Io {
                file: file.clone(),
                source,
            })?;
        if bytes.len() as u64 > MAX_FILE_BYTES {
            return Err(RulesError::TooLarge {
                file,
                limit_bytes: MAX_FILE_BYTES,
            });
        }
        let text = String::from_utf8(bytes).map_err(|_| RulesError::Syntax {
            file: file.clone(),
            message: "not UTF-8 text".into(),
        })?;
        RulesFile::from_toml_str(&file, &text)
    }

    /// Parse and validate a rules file's text (named `label` in errors).
    pub fn from_toml_str(label: &str, text: &str) -> Result<RulesFile, RulesError> {
        let value: toml::Value = toml::from_str(text).map_err(|e| RulesError::Syntax {
            file: label.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let rules: RulesFile = serde_path_to_error::deserialize(value).map_err(|e| {
            let key = e.path().to_string();
            RulesError::Field {
                file: label.to_string(),
                key: if key == "." {
                    "(top level)".into()
                } else {
                    key
                },
                message: e.inner().to_string().trim_end().to_string(),
            }
        })?;
        rules.validate(label)?;
        Ok(rules)
    }

    /// The file's text: a comment header saying how to read the table, the provenance, then the
    /// table with one line per P_d band (floats in Rust's shortest round-trip form, so the file
    /// reads back bit for bit).
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        #[derive(Serialize)]
        struct Head<'a> {
            format: u32,
            source: &'a RulesSource,
        }
        let head = toml::to_string_pretty(&Head {
            format: self.format,
            source: &self.source,
        })?;
        let s = &self.source;
        let t = &self.table;
        let list = |v: &[f64]| {
            let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
            format!("[{}]", items.join(", "))
        };
        let band = |i: usize| {
            format!(
                "P_d in [{}, {}) kW",
                t.p_d_edges_kw[i],
                t.p_d_edges_kw[i + 1]
            )
        };
        let mut body = format!(
            "\n[table]\n# P_d band edges [kW]; the outer bands are open-ended\np_d_edges_kw = {}\n\
             # SoC_sc band edges; the outer bands are open-ended\nsoc_edges = {}\n",
            list(&t.p_d_edges_kw),
            list(&t.soc_edges)
        );
        let rows: [(&str, &str, &Vec<Vec<f64>>); 4] = [
            ("offset_kw", "u at P_d = 0 [kW]", &t.offset_kw),
            ("slope", "du/dP_d [kW/kW]", &t.slope),
            (
                "p_d_min_kw",
                "lowest P_d the cell was fitted on [kW]",
                &t.p_d_min_kw,
            ),
            (
                "p_d_max_kw",
                "highest P_d the cell was fitted on [kW]",
                &t.p_d_max_kw,
            ),
        ];
        for (key, what, m) in rows {
            body.push_str(&format!(
                "# {what}: one row per P_d band, one column per SoC_sc band\n{key} = [\n"
            ));
            for (i, r) in m.iter().enumerate() {
                body.push_str(&format!("    {},  # {}\n", list(r), band(i)));
            }
            body.push_str("]\n");
        }
        body.push_str(
            "# DP samples behind each cell (0: copied from the nearest SoC_sc band)\nsamples = [\n",
        );
        for r in &t.samples {
            let items: Vec<String> = r.iter().map(u64::to_string).collect();
            body.push_str(&format!("    [{}],\n", items.join(", ")));
        }
        body.push_str("]\n");
        Ok(format!(
            "# hess rules file (format {FORMAT}), written by `hess rules extract`.\n\
             # Fitted to the DP optimum of {} on {} with SC {} (era {}) from SoC_sc,0 = {:?}.\n\
             # Rule: find the P_d band i (p_d_edges_kw) and the SoC_sc band j (soc_edges), clamp\n\
             # P_d [kW] to [p_d_min_kw, p_d_max_kw] of cell (i, j), then\n\
             #   u [kW] = offset_kw[i][j] + slope[i][j] * P_d   (positive = SC discharges)\n\
             # and the simulator projects u into the SC's feasible range.\n\n{head}{body}",
            s.vehicle, s.cycle, s.sc, s.era, s.soc_sc0
        ))
    }

    /// Write the file atomically.
    pub fn write(&self, path: &Path) -> anyhow::Result<()> {
        let text = self
            .to_toml()
            .map_err(|e| anyhow::anyhow!("{}: cannot serialise the rules: {e}", path.display()))?;
        write_atomic(path, text.as_bytes())
    }

    /// Every structural and numeric check, the first failure named by its key.
    pub fn validate(&self, file: &str) -> Result<(), RulesError> {
        let fail = |key: &str, message: String| {
            Err(RulesError::Field {
                file: file.to_string(),
                key: key.to_string(),
                message,
            })
        };
        if self.format != FORMAT {
            return fail(
                "format",
                format!(
                    "format {} is not supported (this hess reads format {FORMAT})",
                    self.format
                ),
            );
        }
        for (i, x) in self.source.soc_sc0.iter().enumerate() {
            if !(x.is_finite() && (0.0..=1.0).contains(x)) {
                return fail(
                    &format!("source.soc_sc0[{i}]"),
                    format!("value {x} is not a state of charge in [0, 1]"),
                );
            }
        }
        let t = &self.table;
        for (key, edges) in [
            ("table.p_d_edges_kw", &t.p_d_edges_kw),
            ("table.soc_edges", &t.soc_edges),
        ] {
            if edges.len() < 2 {
                return fail(key, format!("needs at least 2 edges, has {}", edges.len()));
            }
            for (i, x) in edges.iter().enumerate() {
                if !x.is_finite() {
                    return fail(&format!("{key}[{i}]"), format!("value {x} is not finite"));
                }
                if i > 0 && *x <= edges[i - 1] {
                    return fail(
                        &format!("{key}[{i}]"),
                        format!("edges must rise strictly ({} then {x})", edges[i - 1]),
                    );
                }
            }
        }
        if t.soc_edges[0] < 0.0 || t.soc_edges[t.soc_edges.len() - 1] > 1.0 {
            return fail(
                "table.soc_edges",
                "states of charge must lie in [0, 1]".into(),
            );
        }
        let (rows, cols) = (t.n_p_d(), t.n_soc());
        let shape = |key: &str, n_rows: usize, lens: &mut dyn Iterator<Item = usize>| {
            if n_rows != rows {
                return fail(
                    key,
                    format!("needs {rows} rows (one per P_d band), has {n_rows}"),
                );
            }
            for (i, n) in lens.enumerate() {
                if n != cols {
                    return fail(
                        &format!("{key}[{i}]"),
                        format!("needs {cols} entries (one per SoC band), has {n}"),
                    );
                }
            }
            Ok(())
        };
        for (key, m) in [
            ("table.offset_kw", &t.offset_kw),
            ("table.slope", &t.slope),
            ("table.p_d_min_kw", &t.p_d_min_kw),
            ("table.p_d_max_kw", &t.p_d_max_kw),
        ] {
            shape(key, m.len(), &mut m.iter().map(Vec::len))?;
            for (i, row) in m.iter().enumerate() {
                for (j, x) in row.iter().enumerate() {
                    if !x.is_finite() {
                        return fail(
                            &format!("{key}[{i}][{j}]"),
                            format!("value {x} is not finite"),
                        );
                    }
                }
            }
        }
        shape(
            "table.samples",
            t.samples.len(),
            &mut t.samples.iter().map(Vec::len),
        )?;
        for i in 0..rows {
            for j in 0..cols {
                // finite but huge values (1e306 kW) would overflow or leave the SC idle: the
                // command over the cell's fitted P_d range must be one a vehicle can ask for
                for (key, x) in [
                    ("table.p_d_min_kw", t.p_d_min_kw[i][j]),
                    ("table.p_d_max_kw", t.p_d_max_kw[i][j]),
                ] {
                    if x.abs() > MAX_POWER_KW {
                        return fail(
                            &format!("{key}[{i}][{j}]"),
                            format!("{} kW is beyond ±{MAX_POWER_KW} kW", num(x)),
                        );
                    }
                }
                for p in [t.p_d_min_kw[i][j], t.p_d_max_kw[i][j]] {
                    let u = t.offset_kw[i][j] + t.slope[i][j] * p;
                    if !(u.is_finite() && u.abs() <= MAX_POWER_KW) {
                        return fail(
                            &format!("table.offset_kw[{i}][{j}]"),
                            format!(
                                "with slope {} the cell's command at P_d = {} kW is {} kW, beyond ±{MAX_POWER_KW} kW",
                                num(t.slope[i][j]),
                                num(p),
                                num(u)
                            ),
                        );
                    }
                }
                if t.p_d_min_kw[i][j] > t.p_d_max_kw[i][j] {
                    return fail(
                        &format!("table.p_d_max_kw[{i}][{j}]"),
                        format!(
                            "the cell's P_d range is empty ({} > {})",
                            t.p_d_min_kw[i][j], t.p_d_max_kw[i][j]
                        ),
                    );
                }
            }
        }
        Ok(())
    }
}

/// `x` as written in messages: plainly, or in exponent form when huge (1e306, not 307 digits).
fn num(x: f64) -> String {
    if x.is_finite() && x.abs() >= 1e9 {
        format!("{x:e}")
    } else {
        x.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> RulesFile {
        RulesFile {
            format: FORMAT,
            source: RulesSource {
                vehicle: "sedan".into(),
                cycle: "cltc_p".into(),
                sc: "109s1p".into(),
                era: "2026".into(),
                soc_sc0: vec![0.5, 0.75],
                samples: 10,
                method: "test".into(),
            },
            table: RuleTable {
                p_d_edges_kw: vec![-20.0, 0.0, 30.0],
                soc_edges: vec![0.5, 0.75, 1.0],
                offset_kw: vec![vec![-1.0, -2.0], vec![0.5, 1.5]],
                slope: vec![vec![0.9, 0.8], vec![0.1, 0.25]],
                p_d_min_kw: vec![vec![-20.0, -10.0], vec![0.0, 0.0]],
                p_d_max_kw: vec![vec![0.0, 0.0], vec![30.0, 20.0]],
                samples: vec![vec![3, 2], vec![4, 1]],
            },
        }
    }

    #[test]
    fn bands_and_clamp() {
        let t = small().table;
        assert_eq!(band(&t.p_d_edges_kw, -100.0), 0);
        assert_eq!(band(&t.p_d_edges_kw, 0.0), 1);
        assert_eq!(band(&t.p_d_edges_kw, 1e9), 1);
        assert_eq!(band(&t.soc_edges, 0.75), 1);
        // P_d = 25 kW at SoC 0.9: cell (1, 1), clamped to 20 kW: 1.5 + 0.25·20 = 6.5 kW
        assert!((t.command_w(25e3, 0.9) - 6.5e3).abs() < 1e-9);
        // P_d = −5 kW at SoC 0.6: cell (0, 0): −1 + 0.9·(−5) = −5.5 kW
        assert!((t.command_w(-5e3, 0.6) + 5.5e3).abs() < 1e-9);
        assert_eq!(t.command_w(f64::NAN, 0.6), 0.0);
    }

    #[test]
    fn text_round_trips() {
        let r = small();
        let text = r.to_toml().unwrap();
        assert_eq!(RulesFile::from_toml_str("x.toml", &text).unwrap(), r);
    }
}
