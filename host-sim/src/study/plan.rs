//! The plan of a study: its work units (one DP solve of one candidate of one case, with every
//! initial SoC of `dp.soc0`), their stable ids (`<case directory>/<NsXpY>`), the study
//! fingerprint, and the estimates `hess study plan` prints and the shards balance on.
//!
//! The CPU estimate of a unit is a model of the DP's work, calibrated on this project's 2-core
//! machine (thread CPU time, so other load on the machine does not enter it): the backward pass
//! visits every (step, SoC node, control) once — [`NS_PER_TRANSITION`] each, branch-and-bound
//! pruning included on average — and every initial SoC costs a forward pass and a re-simulation
//! ([`NS_PER_FORWARD_STEP`] per step). Memory is the DP's own estimate
//! ([`crate::dp::memory_estimate_bytes`]) of one solve per thread, plus the process.

use super::file::Study;
use super::shard::{partition, Shard};
use crate::dp::{self, DpSetup, KernelMode};
use crate::sizing::store::MODEL_VERSION;
use anyhow::{Context, Result};
use serde::Serialize;
use sha2::{Digest, Sha256};

/// CPU per DP transition (step × SoC node × control) of the backward pass [ns], measured on
/// the 2-core machine under the load of other jobs: Sedan, SUV, Bus and Truck candidates took
/// 20–26 µs per step of thread CPU time at 101 × 251 with three initial SoC (the paper study's
/// 3,708 units 38.5 ms each as four shards, the smoke study's 43–48 ms), ≈ 0.85 ns per
/// transition with the forward work below taken off. A quiet machine is up to 20 % faster.
pub const NS_PER_TRANSITION: f64 = 0.85;
/// CPU per step of one forward pass plus its re-simulation [ns] (0.6 µs forward, measured by
/// `cargo bench -p host-sim --bench dp`, and 35 ns per step of the plant loop).
pub const NS_PER_FORWARD_STEP: f64 = 650.0;
/// CPU of a run besides its units: start, loading the study, the battery-only references [s].
pub const RUN_STARTUP_S: f64 = 0.2;
/// Resident memory of a run besides the DP solves [bytes]: code, presets, cycles (measured: a
/// run that finds every unit finished peaks at 7 MiB).
pub const BASE_RSS_BYTES: usize = 8 << 20;
/// Resident memory of one thread's solve over the DP's own estimate of its tables: the
/// re-simulations, the allocator's arenas (measured: 1 thread 26–28 MiB, 2 threads 45 MiB peak
/// for 18 MiB DP solves).
pub const DP_MEMORY_FACTOR: f64 = 1.25;
/// Memory held per finished unit until the run ends (its result) [bytes].
pub const RESULT_BYTES: usize = 4 << 10;

/// One unit of work.
#[derive(Debug, Clone, Serialize)]
pub struct Unit {
    /// `<case directory>/<NsXpY>`: stable for a study, the path of its file under the output.
    pub id: String,
    /// Its case (index into the study's cases) and candidate (index into the case's list).
    pub case: usize,
    pub candidate: usize,
    /// Estimated CPU time [s].
    pub cpu_s: f64,
}

/// A study with its units and fingerprint.
#[derive(Debug, Clone)]
pub struct Plan {
    pub study: Study,
    /// SHA-256 (first 128 bits, hex) of [`MODEL_VERSION`], the study's name and rule and every
    /// case (directory, label, era, variant, paper size, input fingerprint, candidates).
    pub fingerprint: String,
    /// Per case: the input fingerprint of its store (`sizing::store::fingerprint`).
    pub case_fingerprints: Vec<String>,
    pub units: Vec<Unit>,
}

/// Estimated CPU of one unit of a case with `steps` steps [s].
pub fn unit_cpu_s(steps: usize, soc_points: usize, control_points: usize, n_soc0: usize) -> f64 {
    let s = steps as f64;
    1e-9 * s
        * ((soc_points * control_points) as f64 * NS_PER_TRANSITION
            + n_soc0 as f64 * NS_PER_FORWARD_STEP)
}

impl Plan {
    pub fn new(study: Study) -> Result<Plan> {
        let case_fingerprints = study
            .cases
            .iter()
            .map(|c| Ok(c.manifest()?.fingerprint))
            .collect::<Result<Vec<_>>>()?;
        let mut h = Sha256::new();
        let mut part = |s: &str| {
            h.update((s.len() as u64).to_le_bytes());
            h.update(s.as_bytes());
        };
        part("hess study");
        part(&MODEL_VERSION.to_string());
        part(&study.name);
        part(&study.rule.to_string());
        for (c, fp) in study.cases.iter().zip(&case_fingerprints) {
            part(&c.dir);
            part(&c.label);
            part(&c.era_name());
            part(c.variant.as_deref().unwrap_or(""));
            part(c.paper_sc.as_deref().unwrap_or(""));
            part(fp);
            let list: Vec<String> = c.candidates.iter().map(|s| s.to_string()).collect();
            part(&list.join(","));
        }
        let fingerprint: String = h.finalize()[..16]
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        let mut units = Vec::new();
        for (i, c) in study.cases.iter().enumerate() {
            let dp = &c.preset.dp;
            let cpu = unit_cpu_s(
                c.cycle.time_s.len(),
                dp.soc_points,
                dp.control_points,
                dp.soc0.len(),
            );
            for (k, sc) in c.candidates.iter().enumerate() {
                units.push(Unit {
                    id: format!("{}/{sc}", c.dir),
                    case: i,
                    candidate: k,
                    cpu_s: cpu,
                });
            }
        }
        Ok(Plan {
            study,
            fingerprint,
            case_fingerprints,
            units,
        })
    }

    /// The shard of every unit for `n` shards (see [`partition`]).
    pub fn shard_of(&self, n: usize) -> Vec<usize> {
        let units: Vec<(&str, f64)> = self
            .units
            .iter()
            .map(|u| (u.id.as_str(), u.cpu_s))
            .collect();
        partition(&units, n)
    }

    /// The units of `shard`, in plan order.
    pub fn units_of(&self, shard: Shard) -> Vec<&Unit> {
        let of = self.shard_of(shard.n);
        self.units
            .iter()
            .zip(of)
            .filter(|(_, s)| *s == shard.k)
            .map(|(u, _)| u)
            .collect()
    }

    /// The DP memory of one solve of each case [bytes] (one problem built per distinct cycle
    /// length and grid, from the case's first candidate).
    pub fn dp_memory_bytes(&self) -> Result<Vec<usize>> {
        let mut known: Vec<((usize, usize, usize, usize), usize)> = Vec::new();
        self.study
            .cases
            .iter()
            .map(|c| {
                let dp = &c.preset.dp;
                let key = (
                    c.cycle.time_s.len(),
                    dp.soc_points,
                    dp.control_points,
                    dp.soc0.len(),
                );
                if let Some((_, m)) = known.iter().find(|(k, _)| *k == key) {
                    return Ok(*m);
                }
                let setup = DpSetup::new(&c.preset, &c.cycle, c.candidates[0], c.era.as_deref())
                    .with_context(|| format!("{}: {}", c.label, c.candidates[0]))?;
                let p = setup.problem(KernelMode::Pruned)?;
                let m = dp::memory_estimate_bytes(&p, dp.soc0.len(), false);
                known.push((key, m));
                Ok(m)
            })
            .collect()
    }

    /// What `hess study plan` prints: the cases, the shards with their estimated CPU time,
    /// wall time on `cpus` threads and memory, and `sbatch` options for the array.
    ///
    /// One pass over the units for the per-case and per-shard sums (a nested loop over cases or
    /// shards made a 10⁴-case plan take minutes). More shards than units is refused: the extra
    /// array tasks would have nothing to do.
    pub fn summary(&self, shards: usize, cpus: usize) -> Result<PlanSummary> {
        anyhow::ensure!(
            shards <= self.units.len().max(1),
            "--shards {shards}: the study has {} units, so at most {} shards get work",
            self.units.len(),
            self.units.len().max(1)
        );
        let mem = self.dp_memory_bytes()?;
        let cpus = cpus.max(1);
        let mut case_cpu = vec![0.0_f64; self.study.cases.len()];
        for u in &self.units {
            case_cpu[u.case] += u.cpu_s;
        }
        let cases = self
            .study
            .cases
            .iter()
            .zip(case_cpu)
            .enumerate()
            .map(|(i, (c, cpu_s))| CasePlan {
                dir: c.dir.clone(),
                label: c.label.clone(),
                era: c.era_name(),
                variant: c.variant.clone(),
                units: c.candidates.len(),
                steps: c.cycle.time_s.len(),
                cpu_s,
                dp_memory_bytes: mem[i],
            })
            .collect();
        let of = self.shard_of(shards);
        // per shard: units, CPU [s], largest DP solve [bytes]
        let mut per = vec![(0usize, 0.0_f64, 0usize); shards];
        for (u, &k) in self.units.iter().zip(&of) {
            let s = &mut per[k];
            s.0 += 1;
            s.1 += u.cpu_s;
            s.2 = s.2.max(mem[u.case]);
        }
        let shard_list: Vec<ShardPlan> = per
            .into_iter()
            .enumerate()
            .map(|(k, (units, cpu, dp_mem))| {
                let threads = cpus.min(units.max(1));
                ShardPlan {
                    shard: Shard { k, n: shards }.to_string(),
                    units,
                    cpu_s: cpu + RUN_STARTUP_S,
                    wall_s: cpu / threads as f64 + RUN_STARTUP_S,
                    memory_bytes: BASE_RSS_BYTES
                        + (threads as f64 * dp_mem as f64 * DP_MEMORY_FACTOR) as usize
                        + units * RESULT_BYTES,
                }
            })
            .collect();
        let wall = shard_list.iter().map(|s| s.wall_s).fold(0.0, f64::max);
        let memory = shard_list.iter().map(|s| s.memory_bytes).max().unwrap_or(0);
        Ok(PlanSummary {
            study: self.study.name.clone(),
            source: self.study.source.clone(),
            fingerprint: self.fingerprint.clone(),
            rule: self.study.rule.to_string(),
            units: self.units.len(),
            cpu_s: self.units.iter().map(|u| u.cpu_s).sum(),
            cases,
            cpus_per_task: cpus,
            shards: shard_list,
            sbatch: Sbatch {
                array: format!("0-{}", shards - 1),
                cpus_per_task: cpus,
                time: slurm_time(wall * TIME_MARGIN),
                mem: slurm_mem(memory as f64 * MEM_MARGIN),
            },
        })
    }
}

/// The margin on the estimated wall time of the slowest shard for `sbatch --time` (a cluster's
/// node may be slower than the machine the estimate is calibrated on; a task past its limit is
/// killed, and its rerun resumes, so a generous limit costs only queue priority).
pub const TIME_MARGIN: f64 = 3.0;
/// The margin on the estimated memory for `sbatch --mem`.
pub const MEM_MARGIN: f64 = 1.5;

/// `HH:MM:SS`, rounded up to whole minutes, at least 5 minutes.
pub fn slurm_time(s: f64) -> String {
    let min = ((s / 60.0).ceil() as u64).max(5);
    format!("{:02}:{:02}:00", min / 60, min % 60)
}

/// Megabytes, rounded up to 64 M, at least 256 M.
pub fn slurm_mem(bytes: f64) -> String {
    let mb = (bytes / (1 << 20) as f64 / 64.0).ceil() as u64 * 64;
    format!("{}M", mb.max(256))
}

#[derive(Debug, Clone, Serialize)]
pub struct CasePlan {
    pub dir: String,
    pub label: String,
    pub era: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
    pub units: usize,
    pub steps: usize,
    /// Estimated CPU of all its units [s].
    pub cpu_s: f64,
    /// One DP solve [bytes].
    pub dp_memory_bytes: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct ShardPlan {
    pub shard: String,
    pub units: usize,
    /// Estimated CPU time [s].
    pub cpu_s: f64,
    /// Estimated wall time on `cpus_per_task` threads [s].
    pub wall_s: f64,
    /// Estimated peak resident memory [bytes].
    pub memory_bytes: usize,
}

/// The options of the `sbatch` array from the estimates (with margins).
#[derive(Debug, Clone, Serialize)]
pub struct Sbatch {
    pub array: String,
    pub cpus_per_task: usize,
    pub time: String,
    pub mem: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct PlanSummary {
    pub study: String,
    pub source: String,
    pub fingerprint: String,
    pub rule: String,
    pub units: usize,
    /// Estimated CPU of every unit [s].
    pub cpu_s: f64,
    pub cases: Vec<CasePlan>,
    pub cpus_per_task: usize,
    pub shards: Vec<ShardPlan>,
    pub sbatch: Sbatch,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(text: &str) -> Plan {
        Plan::new(Study::from_toml_str("t.toml", text, None).unwrap()).unwrap()
    }

    const TWO: &str = "[study]\nname = \"t\"\n[[scenario]]\nvehicle = \"sedan\"\n[[scenario]]\nvehicle = \"bus\"\nsc = [\"166s1p\", \"100s2p\"]\n";

    #[test]
    fn units_have_stable_ids_and_every_shard_split_covers_them_once() {
        let p = plan(TWO);
        assert_eq!(p.units.len(), 64);
        assert_eq!(p.units[0].id, "sedan_cltc_p_2026/79s1p");
        assert_eq!(p.units[63].id, "bus_china_city_bus_2026/100s2p");
        for n in [1, 3, 7, 64, 100] {
            let mut seen = vec![0; p.units.len()];
            for k in 0..n {
                for u in p.units_of(Shard { k, n }) {
                    seen[p.units.iter().position(|x| x.id == u.id).unwrap()] += 1;
                }
            }
            assert!(seen.iter().all(|&c| c == 1), "n={n}");
        }
    }

    #[test]
    fn fingerprint_follows_what_the_results_depend_on() {
        let a = plan(TWO).fingerprint;
        assert_eq!(a, plan(TWO).fingerprint);
        assert_eq!(a.len(), 32);
        for other in [
            TWO.replace("\"t\"", "\"u\""),
            TWO.replace("100s2p", "101s2p"),
            TWO.replace("[study]\n", "[study]\nrule = \"min-loss\"\n"),
            format!("{TWO}eras = [\"2030\"]\n"),
            format!("{TWO}[scenario.overrides]\naging.rate_multiplier = 1.1\n"),
        ] {
            assert_ne!(a, plan(&other).fingerprint, "{other}");
        }
        // the description is not an input
        assert_eq!(
            a,
            plan(&TWO.replace("[study]\n", "[study]\ndescription = \"x\"\n")).fingerprint
        );
    }

    #[test]
    fn summary_and_slurm_options() {
        let s = plan(TWO).summary(3, 2).unwrap();
        assert_eq!(s.shards.iter().map(|x| x.units).sum::<usize>(), 64);
        assert_eq!(s.sbatch.array, "0-2");
        assert!(s.cases[0].dp_memory_bytes > 1 << 20);
        assert_eq!(slurm_time(10.0), "00:05:00");
        assert_eq!(slurm_time(3601.0), "01:01:00");
        assert_eq!(slurm_mem(100e6), "256M");
        assert_eq!(slurm_mem(700.0 * (1 << 20) as f64), "704M");
    }
}
