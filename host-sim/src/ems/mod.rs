//! Energy-management strategies built on the DP (MODEL.md §11), a layer above `sim` and `dp`:
//! rules extracted from DP results ([`rule`], file format [`rules_file`]), the MPC ([`mpc`]), the
//! DP optimum replayed, the one `--strategy` syntax ([`StrategySpec`]) and `hess compare`
//! ([`compare`]). Every command line names a strategy with that syntax: `battery-only`,
//! `constant-split=F`, `rules=FILE`, `mpc[=HORIZON_S]`, `policy=BLOB[:f32|:int]` (the controller
//! crate through [`crate::sim::strategy::sil`]) and `dp`.

pub mod compare;
pub mod expert;
pub mod general;
pub mod mpc;
pub mod rule;
pub mod rules_file;

use crate::dp::{self, DpSetup};
use crate::io::policies::PolicyRef;
use crate::sim::scenario::Scenario;
/// The foreign-policy check lives beside SIL (`sim`), which needs it too; `ems` re-exports it.
pub use crate::sim::strategy::foreign::{self, ForeignPolicy};
use crate::sim::strategy::{sil, BatteryOnly, ConstantSplit, Replay, Strategy};
use anyhow::{anyhow, bail, Result};
use std::fmt;
use std::path::{Path, PathBuf};

/// Longest MPC horizon a strategy spec (`mpc=H`) takes [s]: the range of the preset key
/// `mpc.horizon_s`. A horizon past the cycle's end is clamped to it (each step then solves the
/// rest of the cycle, as the DP does once).
pub const MAX_MPC_HORIZON_S: f64 = 1e6;

/// The trained policies a project ships (MODEL.md §11): (label in tables, folder under the
/// policies directory), in tab_comp's row order.
pub const POLICY_METHODS: [(&str, &str); 3] = [("BC", "bc"), ("TD3", "td3"), ("DRL-BC", "drl-bc")];

/// Where the policy of `method` (a folder of [`POLICY_METHODS`]) for a vehicle, cycle and SC
/// size lives: `<dir>/<method>/<vehicle>-<cycle>-<NsXpY>.bin` (where the trainer writes it;
/// readers look policies up with [`crate::io::policies::PolicySet::find`]).
pub fn policy_file(dir: &Path, method: &str, vehicle: &str, cycle: &str, sc: &str) -> PathBuf {
    dir.join(method).join(format!("{vehicle}-{cycle}-{sc}.bin"))
}

/// A strategy as named on the command line (`--strategy`, `--strategies`). Parse with
/// [`str::parse`]; [`StrategySpec::build`] makes the strategy for a scenario.
#[derive(Debug, Clone, PartialEq)]
pub enum StrategySpec {
    /// u = 0.
    BatteryOnly,
    /// u = F·P_d, F in [0, 1].
    ConstantSplit { fraction: f64 },
    /// The rule table of a rules file ([`rule`]).
    Rules { file: PathBuf },
    /// The MPC ([`mpc`]); `None`: the preset's `mpc.horizon_s`.
    Mpc { horizon_s: Option<f64> },
    /// A controller weights blob through SIL ([`sil`]), f32 or integer actor: a file or an
    /// embedded policy (`builtin:<method>/<stem>`).
    Policy { blob: PolicyRef, int: bool },
    /// The DP optimum for the run's initial SoC_sc, replayed (offline: it knows the whole cycle).
    Dp,
}

/// The accepted forms, for error messages and `--help`.
pub const SYNTAX: &str =
    "battery-only, constant-split=F, rules=FILE, mpc[=HORIZON_S], policy=BLOB[:f32|:int] or dp";

impl std::str::FromStr for StrategySpec {
    type Err = String;

    fn from_str(spec: &str) -> Result<StrategySpec, String> {
        let bad = |why: String| {
            Err(format!(
                "strategy `{}`: {why}",
                crate::io::clip(spec, crate::io::text::MAX_QUOTED_CHARS)
            ))
        };
        let (name, arg) = match spec.split_once('=') {
            Some((n, a)) => (n, Some(a)),
            None => (spec, None),
        };
        match (name, arg) {
            ("battery-only", None) => Ok(StrategySpec::BatteryOnly),
            ("dp", None) => Ok(StrategySpec::Dp),
            ("mpc", None) => Ok(StrategySpec::Mpc { horizon_s: None }),
            ("constant-split", Some(f)) => match f.parse::<f64>() {
                Ok(fraction) if (0.0..=1.0).contains(&fraction) => {
                    Ok(StrategySpec::ConstantSplit { fraction })
                }
                Ok(_) => bad("the fraction must lie in [0, 1]".into()),
                Err(_) => bad(format!("`{f}` is not a number")),
            },
            ("mpc", Some(h)) => match h.parse::<f64>() {
                Ok(x) if (1.0..=MAX_MPC_HORIZON_S).contains(&x) => {
                    Ok(StrategySpec::Mpc { horizon_s: Some(x) })
                }
                Ok(_) => bad(format!(
                    "the horizon must lie in [1, {MAX_MPC_HORIZON_S:e}] s (the range of `mpc.horizon_s`)"
                )),
                Err(_) => bad(format!("horizon `{h}` is not a number of seconds")),
            },
            ("rules", Some(f)) if !f.is_empty() => Ok(StrategySpec::Rules { file: f.into() }),
            ("policy", Some(b)) if !b.is_empty() => {
                let (blob, int) = match b.rsplit_once(':') {
                    Some((path, "f32")) => (path, false),
                    Some((path, "int")) => (path, true),
                    _ => (b, false),
                };
                if blob.is_empty() {
                    return bad("give the weights blob: policy=BLOB[:f32|:int]".into());
                }
                Ok(StrategySpec::Policy {
                    blob: PolicyRef::parse(blob)
                        .map_err(|e| format!("strategy `{spec}`: {e:#}"))?,
                    int,
                })
            }
            ("rules", _) => bad("give the rules file: rules=FILE".into()),
            ("policy", _) => bad("give the weights blob: policy=BLOB[:f32|:int]".into()),
            ("battery-only" | "dp", Some(_)) => bad(format!("`{name}` takes no value")),
            ("constant-split", None) => bad("give the fraction: constant-split=F".into()),
            _ => bad(format!("unknown strategy (expected {SYNTAX})")),
        }
    }
}

impl fmt::Display for StrategySpec {
    /// The canonical spelling (it parses back to the same spec).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StrategySpec::BatteryOnly => write!(f, "battery-only"),
            StrategySpec::ConstantSplit { fraction } => write!(f, "constant-split={fraction}"),
            StrategySpec::Rules { file } => write!(f, "rules={}", file.display()),
            StrategySpec::Mpc { horizon_s: None } => write!(f, "mpc"),
            StrategySpec::Mpc { horizon_s: Some(h) } => write!(f, "mpc={h}"),
            StrategySpec::Policy { blob, int } => {
                write!(f, "policy={blob}:{}", if *int { "int" } else { "f32" })
            }
            StrategySpec::Dp => write!(f, "dp"),
        }
    }
}

/// A comma-separated list of strategies (`--strategies`).
pub fn parse_list(list: &str) -> Result<Vec<StrategySpec>, String> {
    let n = list.split(',').filter(|s| !s.trim().is_empty()).count();
    if n > MAX_STRATEGIES {
        return Err(format!(
            "{n} strategies: at most {MAX_STRATEGIES} can be compared in one run (each is a whole simulation, with its trace)"
        ));
    }
    let specs = list
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(str::parse)
        .collect::<Result<Vec<StrategySpec>, String>>()?;
    if specs.is_empty() {
        return Err(format!(
            "--strategies `{}`: no strategy given (expected a comma-separated list of {SYNTAX})",
            crate::io::clip(list, crate::io::text::MAX_QUOTED_CHARS)
        ));
    }
    Ok(specs)
}

/// Most strategies one `compare` runs: the paper's table has 7 rows; each row is a simulation
/// of the whole cycle (an MPC row a DP per step) and, with `--out`, a trace file.
pub const MAX_STRATEGIES: usize = 64;

impl StrategySpec {
    /// Whether the strategy needs the scenario (the MPC's P_d preview, the DP's whole cycle).
    pub fn needs_scenario(&self) -> bool {
        matches!(self, StrategySpec::Mpc { .. } | StrategySpec::Dp)
    }

    /// A strategy that needs no scenario (every one but `mpc` and `dp`); files are read and
    /// validated here, errors name them.
    pub fn build_standalone(&self) -> Result<Box<dyn Strategy>> {
        Ok(match self {
            StrategySpec::BatteryOnly => Box::new(BatteryOnly),
            StrategySpec::ConstantSplit { fraction } => Box::new(ConstantSplit {
                fraction: *fraction,
            }),
            StrategySpec::Rules { file } => Box::new(rule::Rules::from_file(file)?),
            StrategySpec::Policy { blob, int } => {
                let path = if *int {
                    controller::Path::Int
                } else {
                    controller::Path::F32
                };
                Box::new(sil::Sil::from_ref(blob, path)?)
            }
            StrategySpec::Mpc { .. } | StrategySpec::Dp => {
                bail!("strategy `{self}` needs the whole scenario (the P_d preview or the whole cycle) and cannot run here; `hess compare --strategies {self}` runs it")
            }
        })
    }

    /// The strategy for a run of `scen` from `soc_sc0`, refusing a policy trained for another
    /// scenario ([`foreign`]); [`StrategySpec::build_with`] can allow one.
    pub fn build<'s>(&self, scen: &'s Scenario, soc_sc0: f64) -> Result<Box<dyn Strategy + 's>> {
        Ok(self.build_with(scen, soc_sc0, ForeignPolicy::Refuse)?.0)
    }

    /// The strategy for a run of `scen` from `soc_sc0`, and the warning to report when `foreign`
    /// allowed a policy trained for another vehicle, pack or converter ([`foreign::check`]: here,
    /// where a blob first meets the scenario, so no caller can fly one unchecked).
    pub fn build_with<'s>(
        &self,
        scen: &'s Scenario,
        soc_sc0: f64,
        foreign: ForeignPolicy,
    ) -> Result<(Box<dyn Strategy + 's>, Option<String>)> {
        if scen.plant.sc.is_none() && *self != StrategySpec::BatteryOnly {
            bail!("strategy `{self}` needs an SC pack (--sc NsXpY)");
        }
        let mut warning = None;
        if let StrategySpec::Policy { blob, .. } = self {
            warning = foreign::check(blob, &foreign::Flight::of(scen), foreign)?;
        }
        Ok((self.build_unchecked(scen, soc_sc0)?, warning))
    }

    /// [`StrategySpec::build_with`] past its checks (SC pack, foreign policy); `dp` solves the
    /// DP here (an error if no feasible trajectory exists).
    fn build_unchecked<'s>(
        &self,
        scen: &'s Scenario,
        soc_sc0: f64,
    ) -> Result<Box<dyn Strategy + 's>> {
        match self {
            StrategySpec::Mpc { horizon_s } => Ok(Box::new(mpc::Mpc::new(
                scen,
                horizon_s.unwrap_or(scen.preset.mpc.horizon_s),
            )?)),
            StrategySpec::Dp => {
                // as `hess dp` does: where the power limits cannot be met, the shortfall mode
                // (MODEL.md §10) gives the reference; the replay's summary counts the unserved
                // steps (`over_limit_steps`, `shortfall_kwh`) and is flagged
                let setup = DpSetup::from_scenario(scen.clone());
                let t = dp::solve_one(&setup, soc_sc0, dp::Shortfall::Auto, false)?;
                // a plain DP row stays refused when SoC_bat leaves its window (`feasible`); a
                // shortfall row needs only to reach the terminal set (`model_feasible`)
                if !t.model_feasible || (!t.shortfall_mode && !t.feasible) {
                    bail!(
                        "strategy dp: no feasible DP trajectory on {} from SoC_sc {soc_sc0}: the terminal set |SoC_sc,N − {}| ≤ {} cannot be reached without breaking a limit{}",
                        scen.cycle.name, scen.preset.dp.soc_final, scen.preset.dp.soc_final_tol,
                        if t.shortfall_mode { " (even leaving power unserved)" } else { "" }
                    );
                }
                Ok(Box::new(Replay {
                    label: if t.shortfall_mode {
                        "dp (shortfall)"
                    } else {
                        "dp"
                    }
                    .into(),
                    u_w: t.u_w,
                }))
            }
            StrategySpec::Policy { .. } => {
                // the strategy cannot report errors from `reset`: refuse bad converter limits here
                let cfg = sil::Sil::limiter_config(&scen.plant)
                    .ok_or_else(|| anyhow!("SIL needs an SC pack"))?;
                controller::Limiter::new(cfg).map_err(|e| {
                    anyhow!("{}: invalid controller limits: {e:?}", scen.preset.name)
                })?;
                self.build_standalone()
            }
            _ => self.build_standalone(),
        }
    }
}

/// Parse a `--strategy` value and build a strategy that needs no scenario (see
/// [`StrategySpec::build_standalone`]; `mpc` and `dp` need [`StrategySpec::build`]).
pub fn parse(spec: &str) -> Result<Box<dyn Strategy>, String> {
    spec.parse::<StrategySpec>()?
        .build_standalone()
        .map_err(|e| format!("{e:#}"))
}
