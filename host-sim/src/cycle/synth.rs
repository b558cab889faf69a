//! Stochastic drive-cycle synthesis (MODEL.md §14, `hess cycle synth`): a first-order Markov
//! chain on (speed × acceleration) states fitted to one or more source cycles, the standard
//! technique for statistically similar cycles (Lee & Filipi; Shi et al.).
//!
//! Method. Row k of a cycle is in state (speed bin of v_k, acceleration bin of the step that led
//! into it, a_{k−1}; a_{−1} = 0, the vehicle starts from rest). Speed bins are
//! [`SPEED_BIN_KMH`] = 2 km/h wide with a bin of its own for exactly 0 km/h (so a stop is a
//! state, not a slow crawl); acceleration bins are [`ACCEL_BIN_MS2`] = 0.2 m/s² wide, centred
//! on 0. Fitting stores, for every state seen in the sources, every acceleration that followed
//! it (a_k, with multiplicity): drawing one uniformly *is* drawing from the row of the
//! transition-count matrix, and keeping the exact source value rather than a bin centre keeps
//! the RMS acceleration and the per-sign maxima of the sources. Sampling integrates
//! v_{k+1} = v_k + a_k·Ts from rest with a seeded SplitMix64 stream.
//!
//! Two refinements, both found necessary by measurement (without them the synthesized stop
//! fraction came out 20–40 % low on every built-in set): a step on which a source came to rest
//! brings the vehicle to rest too, because the synthesized speed sits elsewhere in the same
//! bin and a plain speed change would leave it creeping at a few hundredths of a km/h, a speed
//! the sources never hold; and standstills are drawn whole from the sources' standstill lengths
//! and left with one of their launches, because a first-order chain can only make geometric
//! stop lengths. The fallback for unseen states (below) stays among moving or among standing
//! states for the same reason as the first.
//!
//! Speeds are whole thousandths of a km/h throughout (the built-in CSVs' 3 decimals), so the
//! arithmetic is integer, the bounds below hold exactly, and the output is the same bytes on
//! every machine for the same (sources, seed, duration).
//!
//! Bounds (checked again on the result before it is returned): v ∈ [0, the sources' max];
//! every acceleration within the sources' max per sign (clamping at 0 or at the max only
//! shortens a step); no idle period (as [`Cycle::stats`] counts them) longer than the sources'
//! longest; the cycle starts at 0 and ends at 0 km/h after exactly `duration_s` steps. A state
//! the sources never left (off the fitted chain because speed and bins drift apart) falls back
//! to the nearest fitted state of the same kind (moving or standing). Near the end the chain only takes a step after which the
//! vehicle can still stop in the remaining time at the sources' mean deceleration; the first
//! step that would not is replaced by a linear deceleration to 0 and, if time is left, idle.

use crate::cycle::{Cycle, CycleError, MAX_ROWS, MAX_SPEED_KMH};
use crate::io::rng::SplitMix64;
use std::collections::BTreeMap;

/// Width of a speed bin (plus the bin of exactly 0 km/h).
pub const SPEED_BIN_KMH: f64 = 2.0;
/// Width of an acceleration bin, centred on 0.
pub const ACCEL_BIN_MS2: f64 = 0.2;
/// Longest cycle [`synthesize`] makes: `duration_s + 1` rows must fit the cycle row limit
/// [`MAX_ROWS`] (10⁶), so 999 999 s (about 11.6 days).
pub const MAX_DURATION_S: u32 = (MAX_ROWS - 1) as u32;

/// Speeds are integers in thousandths of a km/h ("milli"): the built-in CSVs' resolution.
const MILLI: f64 = 1000.0;
/// [`SPEED_BIN_KMH`] in milli-km/h.
const SPEED_BIN_MILLI: i64 = 2000;
/// [`ACCEL_BIN_MS2`] as a speed change over one 1 s step, in milli-km/h (0.2 · 3.6 · 1000).
const ACCEL_BIN_MILLI: i64 = 720;

/// What [`synthesize`] is asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SynthOptions {
    /// Seed of the random stream; the same seed and sources give the same cycle.
    pub seed: u64,
    /// Length of the cycle: `duration_s + 1` rows at t = 0 … duration_s; 1 to [`MAX_DURATION_S`].
    pub duration_s: u32,
}

/// The figures `hess cycle synth` compares a synthesized cycle with its sources by. For several
/// cycles they are pooled: totals over all of them (mean speed = total distance / total time,
/// stop fraction = total idle time / total time, RMS over all steps), extremes over all of them.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SynthStats {
    pub duration_s: f64,
    pub distance_km: f64,
    /// Distance / duration, stops included.
    pub mean_speed_kmh: f64,
    pub max_speed_kmh: f64,
    /// Idle time as [`Cycle::stats`] counts it (samples at 0 whose neighbours are at 0).
    pub stop_time_s: f64,
    /// stop_time_s / duration_s.
    pub stop_fraction: f64,
    pub stop_count: usize,
    /// Longest idle period, s.
    pub longest_stop_s: f64,
    /// √(mean of a_k²) over all steps, m/s².
    pub rms_accel_ms2: f64,
    /// Largest a_k, m/s² (0 if the speed never rises).
    pub max_accel_ms2: f64,
    /// Largest −a_k, m/s² (0 if the speed never falls).
    pub max_decel_ms2: f64,
}

/// Everything `hess cycle synth --json` prints.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SynthReport {
    /// Where the CSV was written (None: standard output).
    pub out: Option<String>,
    pub name: String,
    pub seed: u64,
    pub duration_s: u32,
    pub sources: Vec<String>,
    /// Of the synthesized cycle.
    pub stats: SynthStats,
    /// Of the sources, pooled.
    pub source_stats: SynthStats,
}

/// Lengths (in samples) of the idle periods of a speed trace, idle as [`Cycle::stats`] defines
/// it: a sample at 0 whose one or two neighbours are at 0 too.
fn idle_runs<T: Copy + PartialEq + Default>(v: &[T]) -> Vec<usize> {
    let zero = T::default();
    let idle = |i: usize| {
        v[i] == zero && (i == 0 || v[i - 1] == zero) && (i + 1 == v.len() || v[i + 1] == zero)
    };
    let mut runs = Vec::new();
    let mut run = 0usize;
    for i in 0..v.len() {
        if idle(i) {
            run += 1;
        } else if run > 0 {
            runs.push(run);
            run = 0;
        }
    }
    if run > 0 {
        runs.push(run);
    }
    runs
}

/// [`SynthStats`] of `cycles` pooled (see there); all zeros for none.
pub fn pooled_stats(cycles: &[&Cycle]) -> SynthStats {
    let mut s = SynthStats {
        duration_s: 0.0,
        distance_km: 0.0,
        mean_speed_kmh: 0.0,
        max_speed_kmh: 0.0,
        stop_time_s: 0.0,
        stop_fraction: 0.0,
        stop_count: 0,
        longest_stop_s: 0.0,
        rms_accel_ms2: 0.0,
        max_accel_ms2: 0.0,
        max_decel_ms2: 0.0,
    };
    let mut sum_a2 = 0.0;
    let mut steps = 0usize;
    for c in cycles {
        let st = c.stats();
        s.duration_s += st.duration_s;
        s.distance_km += st.distance_km;
        s.max_speed_kmh = s.max_speed_kmh.max(st.max_speed_kmh);
        s.stop_time_s += st.stop_time_s;
        s.stop_count += st.stop_count;
        let longest = idle_runs(&c.speed_kmh).into_iter().max().unwrap_or(0);
        s.longest_stop_s = s.longest_stop_s.max(longest as f64 * super::STEP_S);
        for w in c.speed_kmh.windows(2) {
            let a = (w[1] / 3.6 - w[0] / 3.6) / super::STEP_S;
            sum_a2 += a * a;
            s.max_accel_ms2 = s.max_accel_ms2.max(a);
            s.max_decel_ms2 = s.max_decel_ms2.max(-a);
        }
        steps += c.speed_kmh.len().saturating_sub(1);
    }
    if s.duration_s > 0.0 {
        s.mean_speed_kmh = s.distance_km / (s.duration_s / 3600.0);
        s.stop_fraction = s.stop_time_s / s.duration_s;
    }
    if steps > 0 {
        s.rms_accel_ms2 = (sum_a2 / steps as f64).sqrt();
    }
    s
}

/// `name` with every character outside `[a-z0-9_-]` (after lower-casing) replaced by `_`, so
/// `+` stays the unambiguous separator of [`synth_name`].
fn sanitize(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            let c = c.to_ascii_lowercase();
            if c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() {
        "cycle".into()
    } else {
        s
    }
}

/// Name of the generated cycle: `synth-<src1>+<src2>-s<seed>-d<duration>` (only `[a-z0-9_+-]`
/// characters: each source name lower-cased, anything else replaced by `_`), so the name alone
/// says how to regenerate it.
pub fn synth_name(sources: &[&str], opts: &SynthOptions) -> String {
    let names: Vec<String> = sources.iter().map(|s| sanitize(s)).collect();
    format!(
        "synth-{}-s{}-d{}",
        names.join("+"),
        opts.seed,
        opts.duration_s
    )
}

fn speed_bin(v: i64) -> i64 {
    if v == 0 {
        0
    } else {
        1 + (v - 1).div_euclid(SPEED_BIN_MILLI)
    }
}

fn accel_bin(dv: i64) -> i64 {
    (dv + ACCEL_BIN_MILLI / 2).div_euclid(ACCEL_BIN_MILLI)
}

fn ceil_div(a: i64, b: i64) -> i64 {
    (a + b - 1).div_euclid(b)
}

/// One observed step out of a state.
#[derive(Debug, Clone, Copy)]
struct Succ {
    /// Speed change, milli-km/h per step.
    dv: i64,
    /// The source came to a standstill with it. The synthesized vehicle, at a slightly different
    /// speed in the same bin, stops too (as far as the largest deceleration allows) instead of
    /// being left creeping at a few hundredths of a km/h, which the sources never do.
    stops: bool,
}

/// The fitted chain and the sources' bounds, all speeds in milli-km/h.
struct Model {
    /// Fitted states: (speed bin, accel bin) → index into `next`.
    index: BTreeMap<(i64, i64), usize>,
    /// Per fitted state: every step that followed it.
    next: Vec<Vec<Succ>>,
    /// Fitted states by speed bin, each list sorted by acceleration bin: (accel bin, index).
    by_speed: BTreeMap<i64, Vec<(i64, usize)>>,
    /// Speed changes out of a standstill (v_k = 0, v_{k+1} > 0), for a forced departure.
    launches: Vec<i64>,
    /// Lengths (samples at 0 km/h, arrival included) of the sources' standstills between two
    /// stretches of driving; every standstill if there are none such, else `[1]`.
    stop_runs: Vec<usize>,
    v_max: i64,
    up_max: i64,
    /// Largest deceleration, as a positive speed change per step.
    down_max: i64,
    /// Mean deceleration over the decelerating steps: the rate of the final stop.
    down_mean: i64,
    /// Longest idle period, samples.
    max_stop: usize,
}

fn synth_err(flag: &'static str, message: String) -> CycleError {
    CycleError::Synth { flag, message }
}

impl Model {
    fn fit(sources: &[&Cycle]) -> Result<Model, CycleError> {
        let mut index: BTreeMap<(i64, i64), usize> = BTreeMap::new();
        let mut next: Vec<Vec<Succ>> = Vec::new();
        let mut launches = Vec::new();
        let (mut interior_runs, mut all_runs) = (Vec::new(), Vec::new());
        let (mut v_max, mut up_max, mut down_max) = (0i64, 0i64, 0i64);
        let (mut down_sum, mut down_steps) = (0i64, 0i64);
        let mut max_stop = 0usize;
        for c in sources {
            let mut m = Vec::with_capacity(c.speed_kmh.len());
            for (row, &v) in c.speed_kmh.iter().enumerate() {
                if !(v.is_finite() && (0.0..=MAX_SPEED_KMH).contains(&v)) {
                    return Err(synth_err(
                        "--like",
                        format!(
                            "source '{}' row {row}: speed {v} km/h is not in [0, {MAX_SPEED_KMH}]",
                            c.name
                        ),
                    ));
                }
                // v ≤ 500, so v·1000 fits an i64 exactly
                m.push((v * MILLI).round() as i64);
            }
            if m.iter().all(|&v| v == 0) {
                return Err(synth_err(
                    "--like",
                    format!(
                        "source '{}' never moves (every speed is 0 km/h): there is no driving to learn from",
                        c.name
                    ),
                ));
            }
            for k in 0..m.len() - 1 {
                let prev = if k == 0 { 0 } else { m[k] - m[k - 1] };
                let dv = m[k + 1] - m[k];
                let state = (speed_bin(m[k]), accel_bin(prev));
                let i = *index.entry(state).or_insert_with(|| {
                    next.push(Vec::new());
                    next.len() - 1
                });
                next[i].push(Succ {
                    dv,
                    stops: m[k] > 0 && m[k + 1] == 0,
                });
                up_max = up_max.max(dv);
                down_max = down_max.max(-dv);
                if dv < 0 {
                    down_sum += -dv;
                    down_steps += 1;
                }
                if m[k] == 0 && dv > 0 {
                    launches.push(dv);
                }
            }
            let mut start = None;
            for k in 0..=m.len() {
                let zero = m.get(k) == Some(&0);
                match (zero, start) {
                    (true, None) => start = Some(k),
                    (false, Some(s)) => {
                        all_runs.push(k - s);
                        if s > 0 && k < m.len() {
                            interior_runs.push(k - s);
                        }
                        start = None;
                    }
                    _ => {}
                }
            }
            v_max = v_max.max(m.iter().copied().max().unwrap_or(0));
            max_stop = max_stop.max(idle_runs(&m).into_iter().max().unwrap_or(0));
        }
        if sources.is_empty() {
            return Err(synth_err("--like", "no source cycle given".into()));
        }
        let names = || {
            sources
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(",")
        };
        if up_max == 0 || down_max == 0 {
            return Err(synth_err(
                "--like",
                format!(
                    "the sources ({}) never {} a cycle that starts and ends at rest cannot stay within their accelerations",
                    names(),
                    if up_max == 0 { "speed up:" } else { "slow down:" }
                ),
            ));
        }
        let mut by_speed: BTreeMap<i64, Vec<(i64, usize)>> = BTreeMap::new();
        for (&(vb, ab), &i) in &index {
            by_speed.entry(vb).or_default().push((ab, i));
        }
        // BTreeMap order already sorts each list by acceleration bin
        let down_mean = (down_sum / down_steps.max(1)).clamp(1, down_max);
        Ok(Model {
            index,
            next,
            by_speed,
            launches,
            stop_runs: [interior_runs, all_runs, vec![1]]
                .into_iter()
                .find(|r| !r.is_empty())
                .unwrap_or_default(),
            v_max,
            up_max,
            down_max,
            down_mean,
            max_stop,
        })
    }

    /// The fitted state nearest to (speed bin, accel bin) by |Δ speed bin| + |Δ accel bin|;
    /// ties go to the lower speed bin, then the lower acceleration bin. The state itself if it
    /// was fitted. A moving vehicle only falls back to moving states and a standing one to
    /// standing states while there are any: a standstill's "stay" steps applied at 0.5 km/h
    /// would leave the vehicle creeping.
    fn nearest(&self, vb: i64, ab: i64) -> usize {
        if let Some(&i) = self.index.get(&(vb, ab)) {
            return i;
        }
        self.nearest_among(vb, ab, true)
            .or_else(|| self.nearest_among(vb, ab, false))
            .unwrap_or(0)
    }

    fn nearest_among(&self, vb: i64, ab: i64, same_kind: bool) -> Option<usize> {
        let mut best: Option<(i64, i64, i64, usize)> = None; // (cost, vb, ab, index)
        for (&svb, list) in &self.by_speed {
            if same_kind && (svb == 0) != (vb == 0) {
                continue;
            }
            let dv = (svb - vb).abs();
            if best.is_some_and(|b| dv > b.0) {
                if svb > vb {
                    break;
                }
                continue;
            }
            // nearest accel bins in this speed bin: around the insertion point
            let at = list.partition_point(|&(a, _)| a < ab);
            for j in [at.wrapping_sub(1), at] {
                if let Some(&(sab, i)) = list.get(j) {
                    let cand = (dv + (sab - ab).abs(), svb, sab, i);
                    if best.is_none_or(|b| (cand.0, cand.1, cand.2) < (b.0, b.1, b.2)) {
                        best = Some(cand);
                    }
                }
            }
        }
        best.map(|b| b.3)
    }

    /// Steps to stop from `v` at the mean deceleration.
    fn soft_stop_steps(&self, v: i64) -> i64 {
        ceil_div(v, self.down_mean)
    }
}

/// Whether a standstill of `run` samples so far (`from_start`: the cycle began in it) may go on
/// one more sample with `left` steps to go: either the vehicle can stay until the end within the
/// longest stop, or it can still leave afterwards (a 2-step trip needs ≥ 2 steps left then) with
/// the idle period so far within the longest stop.
fn may_stay(run: usize, from_start: bool, left: usize, max_stop: usize) -> bool {
    let edge = usize::from(!from_start); // the sample after motion is not idle
    let to_end = run + left - edge;
    to_end <= max_stop || (left >= 3 && run - edge <= max_stop)
}

/// A cycle statistically like `sources` (see the module documentation), `opts.duration_s`
/// seconds long. Errors (never a panic): no sources, a source that never moves, never speeds up
/// or never slows down, a speed outside [0, 500] km/h (a hand-built [`Cycle`]), a duration of 0
/// or over [`MAX_DURATION_S`], or a 1 s duration when the sources never idle 2 samples (the only
/// 1 s cycle from rest to rest is 2 idle samples).
pub fn synthesize(sources: &[&Cycle], opts: &SynthOptions) -> Result<Cycle, CycleError> {
    if !(1..=MAX_DURATION_S).contains(&opts.duration_s) {
        return Err(synth_err(
            "--duration",
            format!(
                "{} s is not in 1 to {MAX_DURATION_S} s (the cycle row limit)",
                opts.duration_s
            ),
        ));
    }
    let model = Model::fit(sources)?;
    let d = opts.duration_s as usize;
    if d == 1 && model.max_stop < 2 {
        return Err(synth_err(
            "--duration",
            format!(
                "1 s from rest to rest is a 2-sample stop, longer than the sources' longest ({} samples); ask for at least 2 s",
                model.max_stop
            ),
        ));
    }
    let v = generate(&model, opts.seed, d);
    check(&model, &v, d)?;
    let names: Vec<&str> = sources.iter().map(|c| c.name.as_str()).collect();
    let name = synth_name(&names, opts);
    let speeds: Vec<f64> = v.iter().map(|&m| m as f64 / MILLI).collect();
    Cycle::from_arrays(&name, &speeds, None, None)
}

/// A synthetic drive fitted to the built-in cycles `names`, each driven `tempo` times as fast
/// ([`Cycle::tempo_scaled`]; 1 = as they are). The one way a general policy's pool drive is
/// made from what its JSON records (sources, tempo, seed, duration): the trainer builds the
/// pool with it and `hess policies` rebuilds the same drive with it.
pub fn synthesize_builtin(
    names: &[String],
    tempo: f64,
    opts: &SynthOptions,
) -> Result<Cycle, CycleError> {
    let sources: Vec<Cycle> = names
        .iter()
        .map(|n| {
            let c = Cycle::builtin(n)?;
            if tempo == 1.0 {
                Ok(c)
            } else {
                c.tempo_scaled(tempo)
            }
        })
        .collect::<Result<_, CycleError>>()?;
    let refs: Vec<&Cycle> = sources.iter().collect();
    synthesize(&refs, opts)
}

/// Linear deceleration from `v` (> 0) to 0 within `left` steps, then idle: over the steps the
/// mean deceleration needs if they fit (idling at most the longest stop at the end), else over
/// all `left` (the caller guarantees that is within the largest deceleration).
fn stop_by_end(model: &Model, v: i64, left: usize, out: &mut Vec<i64>) {
    let left_i = left as i64;
    let soft = model.soft_stop_steps(v);
    let n = if soft <= left_i {
        let idle = (left_i - soft).min(model.max_stop as i64);
        left_i - idle
    } else {
        left_i
    };
    for j in 1..=n {
        out.push(v * (n - j) / n);
    }
    out.resize(out.len() + (left_i - n) as usize, 0);
}

/// The sampled speed trace (milli-km/h), `d + 1` rows.
fn generate(model: &Model, seed: u64, d: usize) -> Vec<i64> {
    let mut rng = SplitMix64::new(seed);
    let mut out: Vec<i64> = Vec::with_capacity(d + 1);
    out.push(0);
    let mut prev_dv = 0i64;
    let mut zero_run = 1usize;
    let mut from_start = true;
    // smallest trip: one step up and one down, within every bound
    let hop = model.up_max.min(model.down_max).min(model.v_max);
    // standstills are drawn whole (see the module documentation)
    let draw_stop = |rng: &mut SplitMix64| {
        model
            .stop_runs
            .get(rng.below(model.stop_runs.len()))
            .copied()
            .unwrap_or(1)
    };
    let mut stop_len = draw_stop(&mut rng);
    while out.len() <= d {
        let k = out.len() - 1;
        let v = out[k];
        let left = d - k;
        let state = model.nearest(speed_bin(v), accel_bin(prev_dv));
        let successors = &model.next[state];
        let Succ { dv, stops } = successors[rng.below(successors.len())];
        // a speed after this step from which the end can still be reached softly
        let fits = |v1: i64| {
            v1 <= model.v_max
                && model.soft_stop_steps(v1) <= (left - 1) as i64
                && (v1 > 0 || left - 1 != 1 || model.max_stop >= 1)
        };
        let v1 = if v == 0 {
            let stay = may_stay(zero_run, from_start, left, model.max_stop);
            let launch = match model.launches.len() {
                _ if zero_run < stop_len && stay => None,
                0 if dv > 0 => Some(dv.min(model.v_max)),
                0 => Some(hop),
                n => Some(model.launches[rng.below(n)].min(model.v_max)),
            };
            match launch {
                None => 0,
                Some(v1) if fits(v1) => v1,
                _ if stay => 0,
                _ => {
                    // must leave and no drawn launch fits: a hop, then stop by the end
                    out.push(hop);
                    stop_by_end(model, hop, left - 1, &mut out);
                    break;
                }
            }
        } else {
            let v1 = if stops {
                (v - model.down_max).max(0)
            } else {
                (v + dv).clamp(0, model.v_max)
            };
            if !fits(v1) {
                stop_by_end(model, v, left, &mut out);
                break;
            }
            v1
        };
        if v1 == 0 {
            if v == 0 {
                zero_run += 1;
            } else {
                zero_run = 1;
                from_start = false;
                stop_len = draw_stop(&mut rng);
            }
        }
        prev_dv = v1 - v;
        out.push(v1);
    }
    out
}

/// The bounds of the module documentation on the finished trace: a violation is a bug here,
/// reported as an error rather than returned as a cycle.
fn check(model: &Model, v: &[i64], d: usize) -> Result<(), CycleError> {
    let bad = |what: String| {
        Err(synth_err(
            "--like",
            format!("internal error, please report: the synthesized cycle {what}"),
        ))
    };
    if v.len() != d + 1 || v.first() != Some(&0) || v.last() != Some(&0) {
        return bad(format!(
            "has {} rows or does not start and end at 0",
            v.len()
        ));
    }
    if let Some(k) = v.iter().position(|&x| x < 0 || x > model.v_max) {
        return bad(format!("leaves [0, max speed] at row {k}"));
    }
    if let Some(k) = v
        .windows(2)
        .position(|w| w[1] - w[0] > model.up_max || w[0] - w[1] > model.down_max)
    {
        return bad(format!("exceeds the sources' acceleration at step {k}"));
    }
    if idle_runs(v).into_iter().any(|r| r > model.max_stop) {
        return bad("has a stop longer than the sources' longest".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn builtins(names: &str) -> Vec<Cycle> {
        names
            .split(',')
            .map(|n| Cycle::builtin(n).unwrap())
            .collect()
    }

    fn opts(seed: u64, duration_s: u32) -> SynthOptions {
        SynthOptions { seed, duration_s }
    }

    #[test]
    fn names_use_only_safe_characters() {
        let o = opts(7, 3600);
        assert_eq!(
            synth_name(&["cltc_p", "udds"], &o),
            "synth-cltc_p+udds-s7-d3600"
        );
        assert_eq!(
            synth_name(&["My Cycle.v2", "a+b", ""], &o),
            "synth-my_cycle_v2+a_b+cycle-s7-d3600"
        );
    }

    #[test]
    fn idle_runs_follow_cycle_stats() {
        for c in builtins("cltc_p,udds,nedc,china_city_bus") {
            let runs = idle_runs(&c.speed_kmh);
            let st = c.stats();
            assert_eq!(runs.len(), st.stop_count, "{}", c.name);
            assert_eq!(runs.iter().sum::<usize>() as f64, st.stop_time_s);
        }
        assert_eq!(idle_runs(&[0, 0, 5, 0, 0, 0, 7, 0]), vec![1, 1]);
    }

    #[test]
    fn result_is_a_generated_cycle_of_the_asked_length() {
        let src = builtins("cltc_p");
        let refs: Vec<&Cycle> = src.iter().collect();
        let c = synthesize(&refs, &opts(3, 1000)).unwrap();
        assert_eq!(c.name, "synth-cltc_p-s3-d1000");
        assert_eq!(c.source, crate::cycle::CycleSource::Generated);
        assert_eq!(c.time_s.len(), 1001);
        assert!(c.grade_pct.iter().all(|&g| g == 0.0));
        assert!(c.payload_kg.iter().all(Option::is_none));
        assert_eq!((c.speed_kmh[0], c.speed_kmh[1000]), (0.0, 0.0));
        for &v in &c.speed_kmh {
            assert_eq!((v * 1000.0).round() / 1000.0, v, "3 decimals");
        }
    }

    /// Relative tolerances of the statistics check for 20 000 s cycles, seeds 0..8, on each
    /// seed and on the mean of the seeds' relative errors: (mean speed, stop-time fraction, max
    /// speed, RMS acceleration) against the sources' pooled figures. Measured for the four sets
    /// below: worst seed off by 24.8 %, 33.1 %, 0.3 % and 4.9 % (cltc_p mean speed and stop
    /// fraction, chtc_ht RMS), mean over the seeds by at most 7.5 %, 8.9 %, 0.04 % and 1.3 %
    /// (cltc_p); the tolerances leave about a fifth of headroom. A single seed varies this much
    /// because a first-order chain fitted to 20–40 minutes of driving mixes slowly (a run of
    /// high-speed states can last minutes); the average is close.
    const TOL_SEED: [f64; 4] = [0.30, 0.40, 0.02, 0.06];
    const TOL_MEAN: [f64; 4] = [0.10, 0.12, 0.01, 0.03];

    fn figures(s: &SynthStats) -> [f64; 4] {
        [
            s.mean_speed_kmh,
            s.stop_fraction,
            s.max_speed_kmh,
            s.rms_accel_ms2,
        ]
    }

    #[test]
    fn statistics_match_the_sources() {
        const LABELS: [&str; 4] = ["mean speed", "stop fraction", "max speed", "RMS accel"];
        const SEEDS: u64 = 8;
        for set in ["cltc_p", "udds,nedc", "china_city_bus", "chtc_ht"] {
            let src = builtins(set);
            let refs: Vec<&Cycle> = src.iter().collect();
            let want = figures(&pooled_stats(&refs));
            let mut sum = [0.0; 4];
            for seed in 0..SEEDS {
                let c = synthesize(&refs, &opts(seed, 20_000)).unwrap();
                let got = figures(&pooled_stats(&[&c]));
                for i in 0..4 {
                    let rel = got[i] / want[i] - 1.0;
                    sum[i] += rel;
                    assert!(
                        rel.abs() <= TOL_SEED[i],
                        "{set} seed {seed}: {} {:.4} vs sources {:.4} ({rel:+.3})",
                        LABELS[i],
                        got[i],
                        want[i]
                    );
                }
            }
            for i in 0..4 {
                let rel = sum[i] / SEEDS as f64;
                assert!(
                    rel.abs() <= TOL_MEAN[i],
                    "{set}: {} off by {rel:+.3} on average",
                    LABELS[i]
                );
            }
        }
    }

    #[test]
    fn same_seed_same_cycle_other_seed_other_cycle() {
        let src = builtins("udds,nedc");
        let refs: Vec<&Cycle> = src.iter().collect();
        let a = synthesize(&refs, &opts(11, 3000)).unwrap();
        let b = synthesize(&refs, &opts(11, 3000)).unwrap();
        let c = synthesize(&refs, &opts(12, 3000)).unwrap();
        assert_eq!(a.to_csv_string(), b.to_csv_string());
        assert_ne!(a.speed_kmh, c.speed_kmh);
        // pinned: the same bytes on every machine (FNV-1a of the CSV)
        let fnv = a
            .to_csv_string()
            .bytes()
            .fold(0xcbf2_9ce4_8422_2325u64, |h, x| {
                (h ^ u64::from(x)).wrapping_mul(0x0100_0000_01b3)
            });
        assert_eq!(fnv, 14_192_507_648_670_746_202, "the bytes changed");
    }

    #[test]
    fn bounds_hold_for_every_seed_and_length() {
        // including tiny durations, where the end and the stop limit constrain most
        let sets = ["cltc_p", "udds,nedc", "china_city_bus", "chtc_ht", "hwfet"];
        for set in sets {
            let src = builtins(set);
            let refs: Vec<&Cycle> = src.iter().collect();
            let model = Model::fit(&refs).unwrap();
            for seed in 0..20 {
                for d in [1, 2, 3, 4, 5, 10, 37, 100, 600, 5000] {
                    let v = generate(&model, seed, d);
                    check(&model, &v, d).unwrap_or_else(|e| panic!("{set} {seed} {d}: {e}"));
                }
            }
        }
    }

    #[test]
    fn sources_that_never_idle_still_give_valid_cycles() {
        // max stop 0: every stop touches 0 for one sample; the end must land exactly
        let a =
            Cycle::from_arrays("hop", &[0.0, 7.2, 14.4, 7.2, 0.0, 3.6, 0.0], None, None).unwrap();
        let model = Model::fit(&[&a]).unwrap();
        assert_eq!(model.max_stop, 0);
        for seed in 0..50 {
            for d in 2..60 {
                let v = generate(&model, seed, d);
                check(&model, &v, d).unwrap_or_else(|e| panic!("{seed} {d}: {e}"));
            }
        }
        let e = synthesize(&[&a], &opts(1, 1)).unwrap_err().to_string();
        assert!(e.starts_with("--duration: "), "{e}");
    }

    #[test]
    fn bad_inputs_are_errors_naming_the_flag() {
        let c = Cycle::builtin("cltc_p").unwrap();
        let idle = Cycle::from_arrays("parked", &[0.0; 5], None, None).unwrap();
        let up = Cycle::from_arrays("ramp", &[0.0, 1.0, 2.0], None, None).unwrap();
        let mut nan = c.clone();
        nan.speed_kmh[3] = f64::NAN;
        let mut empty = c.clone();
        empty.speed_kmh.clear();
        let cases: Vec<(Vec<&Cycle>, u32, &str, &str)> = vec![
            (vec![], 100, "--like", "no source"),
            (vec![&c], 0, "--duration", "0 s is not in 1 to 999999"),
            (vec![&c], MAX_DURATION_S + 1, "--duration", "not in 1 to"),
            (vec![&c, &idle], 100, "--like", "'parked' never moves"),
            (vec![&up], 100, "--like", "never slow down"),
            (vec![&nan], 100, "--like", "row 3: speed NaN"),
            (vec![&empty], 100, "--like", "never moves"),
        ];
        for (src, d, flag, phrase) in cases {
            let e = synthesize(&src, &opts(1, d)).unwrap_err().to_string();
            assert!(e.starts_with(&format!("{flag}: ")), "{e}");
            assert!(e.contains(phrase), "{e} lacks {phrase}");
        }
    }

    #[test]
    fn the_largest_duration_is_accepted() {
        let c = Cycle::builtin("nedc").unwrap();
        let s = synthesize(&[&c], &opts(1, MAX_DURATION_S)).unwrap();
        assert_eq!(s.time_s.len(), MAX_ROWS);
    }

    #[test]
    fn nearest_prefers_the_closest_fitted_state() {
        let c = Cycle::builtin("nedc").unwrap();
        let m = Model::fit(&[&c]).unwrap();
        // a fitted state is its own nearest
        for (&vb, list) in &m.by_speed {
            for &(ab, i) in list {
                assert_eq!(m.nearest(vb, ab), i);
            }
        }
        // far off the chain (above every speed, huge acceleration): still a valid index
        assert!(m.nearest(10_000, 10_000) < m.next.len());
        assert!(m.nearest(-5, -10_000) < m.next.len());
    }
}
