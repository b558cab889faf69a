//! Shards: which units a run computes. A shard is `K/N` (K in 0..N); the units are dealt to the
//! N shards by estimated cost (longest first, each to the least loaded shard, ties to the lower
//! shard), so the partition depends only on the study and N: every machine, every rerun and the
//! merge agree on it. Units of equal estimate are dealt in the order of a hash of their id, not
//! in file order: neighbouring candidates (Np = 1, 2, 1, 2, …) differ in real cost, and dealing
//! them round-robin would give some shards all the dear ones.
//!
//! Where K and N come from, first match wins:
//!
//! | source | K | N |
//! |---|---|---|
//! | `--shard K/N` | K | N |
//! | a Slurm job array (`sbatch --array=0-(N-1)`) | `SLURM_ARRAY_TASK_ID` − `SLURM_ARRAY_TASK_MIN` | `SLURM_ARRAY_TASK_COUNT` |
//! | a Kubernetes Indexed Job | `JOB_COMPLETION_INDEX` | `--shards N` (the Job's `completions`) |
//! | none of these | 0 | 1 (the whole study) |
//!
//! GNU parallel or `xargs -P` hand out `--shard {}/N` themselves.

use anyhow::{bail, Result};
use serde::Serialize;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::str::FromStr;

/// The most shards a study may be cut into (beyond that a shard is less than one unit of most
/// studies, and `--array` sizes of real clusters end around 10^4–10^5).
pub const MAX_SHARDS: usize = 100_000;

/// Shard K of N.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Shard {
    pub k: usize,
    pub n: usize,
}

impl Shard {
    /// The whole study in one run.
    pub const ALL: Shard = Shard { k: 0, n: 1 };

    fn new(k: usize, n: usize, what: &str) -> Result<Shard> {
        if n == 0 || n > MAX_SHARDS {
            bail!("{what}: the shard count must lie in [1, {MAX_SHARDS}], not {n}");
        }
        if k >= n {
            bail!("{what}: shard index {k} is not below the shard count {n} (shards are 0..{n})");
        }
        Ok(Shard { k, n })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

impl FromStr for Shard {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Shard> {
        let what = format!("shard `{s}`");
        let Some((k, n)) = s.split_once('/') else {
            bail!("{what}: write K/N, e.g. 0/4 (the first of four)");
        };
        let num = |t: &str| -> Result<usize> {
            t.trim()
                .parse()
                .map_err(|_| anyhow::anyhow!("{what}: `{t}` is not a whole number"))
        };
        Shard::new(num(k)?, num(n)?, &what)
    }
}

/// The shard of this run and where it came from (for the log): `--shard`, else a Slurm array
/// task, else a Kubernetes Indexed Job's index with `--shards`, else the whole study. `env` reads
/// an environment variable (the process environment in the binary; a table in tests).
pub fn resolve(
    flag: Option<Shard>,
    shards: Option<usize>,
    env: &dyn Fn(&str) -> Option<String>,
) -> Result<(Shard, String)> {
    let same_n = |s: Shard, source: &str| -> Result<()> {
        match shards {
            Some(n) if n != s.n => {
                bail!("--shards {n} disagrees with the {} shards of {source}", s.n)
            }
            _ => Ok(()),
        }
    };
    if let Some(s) = flag {
        same_n(s, "--shard")?;
        return Ok((s, format!("--shard {s}")));
    }
    let num = |var: &str| -> Result<Option<usize>> {
        match env(var) {
            None => Ok(None),
            Some(v) => v
                .trim()
                .parse()
                .map(Some)
                .map_err(|_| anyhow::anyhow!("{var}={v} is not a whole number")),
        }
    };
    if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
        let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
        let Some(count) = num("SLURM_ARRAY_TASK_COUNT")? else {
            bail!("SLURM_ARRAY_TASK_ID={id} is set but SLURM_ARRAY_TASK_COUNT is not: pass --shard K/N");
        };
        if let Some(step) = num("SLURM_ARRAY_TASK_STEP")? {
            if step != 1 {
                bail!("the Slurm array has step {step}: submit it as --array=0-(N-1) (every index, no step), or pass --shard K/N");
            }
        }
        let source = format!(
            "the Slurm array task (SLURM_ARRAY_TASK_ID={id}, SLURM_ARRAY_TASK_MIN={min}, SLURM_ARRAY_TASK_COUNT={count})"
        );
        if id < min {
            bail!("{source}: the task id lies below the array's first index");
        }
        let s = Shard::new(id - min, count, &source).map_err(|e| {
            e.context("submit the array as --array=0-(N-1) without gaps, or pass --shard K/N")
        })?;
        same_n(s, &source)?;
        return Ok((s, source));
    }
    if let Some(index) = num("JOB_COMPLETION_INDEX")? {
        let source = format!("the Kubernetes Indexed Job (JOB_COMPLETION_INDEX={index})");
        let Some(n) = shards else {
            bail!(
                "{source}: the shard count is not known; pass --shards N (the Job's completions)"
            );
        };
        return Ok((Shard::new(index, n, &source)?, source));
    }
    if let Some(n) = shards {
        bail!("--shards {n} needs a shard index: --shard K/{n}, a Slurm array task or JOB_COMPLETION_INDEX");
    }
    Ok((Shard::ALL, "the whole study (no shard given)".into()))
}

/// The shard of each unit `(id, estimated cost)`: longest first (ties: by the SHA-256 of the id,
/// then the id), each to the shard with the least cost so far (ties: the lower shard).
pub fn partition(units: &[(&str, f64)], n: usize) -> Vec<usize> {
    use sha2::{Digest, Sha256};
    let key: Vec<[u8; 8]> = units
        .iter()
        .map(|(id, _)| {
            let d = Sha256::digest(id.as_bytes());
            let mut k = [0u8; 8];
            k.copy_from_slice(&d[..8]);
            k
        })
        .collect();
    let costs: Vec<f64> = units.iter().map(|u| u.1).collect();
    let mut order: Vec<usize> = (0..units.len()).collect();
    order.sort_by(|&a, &b| {
        costs[b]
            .total_cmp(&costs[a])
            .then(key[a].cmp(&key[b]))
            .then(units[a].0.cmp(units[b].0))
    });
    // the least loaded shard, ties to the lower index: a min-heap on (load, index), so a
    // unit costs log(n), not n (10⁵ shards × 10⁵ units was 10¹⁰ steps)
    let mut load: BinaryHeap<Reverse<(Load, usize)>> =
        (0..n.max(1)).map(|i| Reverse((Load(0.0), i))).collect();
    let mut of = vec![0usize; costs.len()];
    for u in order {
        let Some(Reverse((Load(l), best))) = load.pop() else {
            break;
        };
        of[u] = best;
        load.push(Reverse((Load(l + costs[u]), best)));
    }
    of
}

/// A shard's load, ordered by `f64::total_cmp` (costs are finite and non-negative).
struct Load(f64);

impl PartialEq for Load {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other).is_eq()
    }
}

impl Eq for Load {}

impl PartialOrd for Load {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Load {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env_of(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: HashMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k: &str| m.get(k).cloned()
    }

    #[test]
    fn parse_and_refuse() {
        assert_eq!("2/4".parse::<Shard>().unwrap(), Shard { k: 2, n: 4 });
        for (bad, needle) in [
            ("4/4", "not below the shard count 4"),
            ("1/0", "must lie in [1, 100000]"),
            ("x/4", "`x` is not a whole number"),
            ("3", "write K/N"),
        ] {
            let e = format!("{:#}", bad.parse::<Shard>().unwrap_err());
            assert!(e.contains(needle), "{bad}: {e}");
        }
    }

    #[test]
    fn sources_in_order() {
        let none = env_of(&[]);
        assert_eq!(resolve(None, None, &none).unwrap().0, Shard::ALL);
        let slurm = env_of(&[
            ("SLURM_ARRAY_TASK_ID", "7"),
            ("SLURM_ARRAY_TASK_MIN", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("JOB_COMPLETION_INDEX", "1"),
        ]);
        assert_eq!(resolve(None, None, &slurm).unwrap().0, Shard { k: 2, n: 4 });
        // the flag wins over the environment
        let flag = Shard { k: 1, n: 3 };
        assert_eq!(resolve(Some(flag), None, &slurm).unwrap().0, flag);
        let k8s = env_of(&[("JOB_COMPLETION_INDEX", "3")]);
        assert_eq!(
            resolve(None, Some(5), &k8s).unwrap().0,
            Shard { k: 3, n: 5 }
        );
        for (env, shards, needle) in [
            (
                env_of(&[("JOB_COMPLETION_INDEX", "3")]),
                None,
                "pass --shards N",
            ),
            (
                env_of(&[("JOB_COMPLETION_INDEX", "5")]),
                Some(5),
                "not below",
            ),
            (
                env_of(&[("SLURM_ARRAY_TASK_ID", "1")]),
                None,
                "SLURM_ARRAY_TASK_COUNT is not",
            ),
            (
                env_of(&[
                    ("SLURM_ARRAY_TASK_ID", "6"),
                    ("SLURM_ARRAY_TASK_COUNT", "4"),
                ]),
                None,
                "without gaps",
            ),
            (
                env_of(&[
                    ("SLURM_ARRAY_TASK_ID", "2"),
                    ("SLURM_ARRAY_TASK_COUNT", "4"),
                    ("SLURM_ARRAY_TASK_STEP", "2"),
                ]),
                None,
                "step 2",
            ),
            (
                env_of(&[
                    ("SLURM_ARRAY_TASK_ID", "2"),
                    ("SLURM_ARRAY_TASK_COUNT", "4"),
                ]),
                Some(3),
                "--shards 3 disagrees",
            ),
            (env_of(&[]), Some(3), "needs a shard index"),
        ] {
            let e = format!("{:#}", resolve(None, shards, &env).unwrap_err());
            assert!(e.contains(needle), "{e}");
        }
    }

    #[test]
    fn partition_is_balanced_and_complete() {
        let ids: Vec<String> = (0..103).map(|i| format!("case/{i}s1p")).collect();
        let costs: Vec<f64> = (0..103).map(|i| 1.0 + (i % 7) as f64).collect();
        let units: Vec<(&str, f64)> = ids
            .iter()
            .map(|s| s.as_str())
            .zip(costs.iter().copied())
            .collect();
        for n in [1, 2, 3, 4, 10, 200] {
            let of = partition(&units, n);
            assert_eq!(of.len(), costs.len());
            assert!(of.iter().all(|&s| s < n));
            let mut load = vec![0.0; n];
            for (u, &s) in of.iter().enumerate() {
                load[s] += costs[u];
            }
            let max = load.iter().cloned().fold(0.0, f64::max);
            let min = load.iter().cloned().fold(f64::INFINITY, f64::min);
            let biggest = costs.iter().cloned().fold(0.0, f64::max);
            if n <= costs.len() {
                // longest-first greedy: no shard more than one unit above another
                assert!(max - min <= biggest + 1e-9, "n={n}: {load:?}");
            }
            assert_eq!(partition(&units, n), of, "deterministic");
        }
    }

    #[test]
    fn equal_estimates_are_not_dealt_round_robin() {
        // 64 units of equal estimate whose real cost alternates: no shard of 4 gets only the
        // dear (odd) ones, as dealing in file order would
        let ids: Vec<String> = (0..64)
            .map(|i| format!("c/{}s{}p", 80 + i / 2, 1 + i % 2))
            .collect();
        let units: Vec<(&str, f64)> = ids.iter().map(|s| (s.as_str(), 1.0)).collect();
        let of = partition(&units, 4);
        for k in 0..4 {
            let mine: Vec<usize> = (0..64).filter(|&u| of[u] == k).collect();
            assert_eq!(mine.len(), 16);
            let dear = mine.iter().filter(|&&u| u % 2 == 1).count();
            assert!((3..=13).contains(&dear), "shard {k}: {dear} of 16 dear");
        }
    }
}
