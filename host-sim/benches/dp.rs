//! DP throughput (issue goal: ≥ 500 M transitions/s per core): one backward pass of the Bus with
//! 166s1p on china_city_bus, per kernel mode and instruction set, plus the other phases of one
//! sweep candidate. A transition is one (state, control, step) triple: 101 × 251 × steps per pass.
//!
//! `cargo bench -p host-sim --bench dp` (single-threaded; the sweep runs one pass per core).
//! `HESS_BENCH_REPS=N` sets the repetitions (default 5, best time reported);
//! `HESS_BENCH_SKIP_SLOW=1` skips the exhaustive and scalar reference passes.
//!
//! Memory (issue 10.8): the peak heap of one whole candidate per step, from a counting
//! allocator, on the cycle and on the cycle repeated past the DP's full-tables budget (where it
//! keeps only every √steps-th cost-to-go row), beside the DP's own estimate
//! (`HESS_BENCH_MEMORY=0` skips it).
use hess::config::Preset;
use hess::cycle::{Cycle, CycleSource};
use hess::dp::{self, engine, DpSetup, Isa, KernelMode};
use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
use std::time::Instant;

/// The system allocator, counting the bytes in use and their peak.
struct Counting;
static IN_USE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is forwarded to the system allocator unchanged; only counters are added.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = System.alloc(l);
        if !p.is_null() {
            let now = IN_USE.fetch_add(l.size(), Relaxed) + l.size();
            PEAK.fetch_max(now, Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l);
        IN_USE.fetch_sub(l.size(), Relaxed);
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        let q = System.realloc(p, l, new);
        if !q.is_null() {
            let now = if new >= l.size() {
                IN_USE.fetch_add(new - l.size(), Relaxed) + (new - l.size())
            } else {
                IN_USE.fetch_sub(l.size() - new, Relaxed) - (l.size() - new)
            };
            PEAK.fetch_max(now, Relaxed);
        }
        q
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Peak heap growth over `f` [bytes] and its time [s].
fn peak_of<T>(f: impl FnOnce() -> T) -> (usize, f64) {
    let base = IN_USE.load(Relaxed);
    PEAK.store(base, Relaxed);
    let t = Instant::now();
    black_box(f());
    (PEAK.load(Relaxed) - base, t.elapsed().as_secs_f64())
}

/// `c` repeated `times` times.
fn repeated(c: &Cycle, times: usize) -> Cycle {
    let n = c.speed_kmh.len() * times;
    Cycle {
        name: format!("{} × {times}", c.name),
        source: CycleSource::Generated,
        time_s: (0..n).map(|k| k as f64).collect(),
        speed_kmh: c.speed_kmh.repeat(times),
        grade_pct: c.grade_pct.repeat(times),
        payload_kg: c.payload_kg.repeat(times),
    }
}

fn best_of<T>(reps: usize, mut f: impl FnMut() -> T) -> f64 {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            black_box(f());
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    // `cargo bench` passes `--bench`; ignore arguments.
    let reps: usize = std::env::var("HESS_BENCH_REPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    // HESS_BENCH_CASE="truck chtc_ht 200s5p" benches another vehicle / cycle / pack.
    let case =
        std::env::var("HESS_BENCH_CASE").unwrap_or_else(|_| "bus china_city_bus 166s1p".into());
    let parts: Vec<&str> = case.split_whitespace().collect();
    assert_eq!(parts.len(), 3, "HESS_BENCH_CASE = \"vehicle cycle NsXp\"");
    let skip_slow = std::env::var("HESS_BENCH_SKIP_SLOW").is_ok_and(|v| v == "1");
    let preset = Preset::load(parts[0]).unwrap();
    let cycle = Cycle::builtin(parts[1]).unwrap();
    let sc = parts[2].parse().unwrap();
    if std::env::var("HESS_BENCH_MEMORY").map_or(true, |v| v != "0") {
        memory(&preset, &cycle, sc);
    }
    let t_setup = best_of(reps, || DpSetup::new(&preset, &cycle, sc, None).unwrap());
    let setup = DpSetup::new(&preset, &cycle, sc, None).unwrap();
    let steps = setup.p_d_w.len();
    let transitions = (preset.dp.soc_points * preset.dp.control_points * steps) as f64;
    println!(
        "{case}: {} states × {} controls × {steps} steps = {:.3e} transitions per backward pass",
        preset.dp.soc_points, preset.dp.control_points, transitions
    );
    println!("detected ISA: {:?}", Isa::detect());
    println!(
        "setup (demand + battery-only V_oc run): {:.3} ms",
        t_setup * 1e3
    );
    let t_pre = best_of(reps, || setup.problem(KernelMode::Pruned).unwrap());
    println!(
        "per-candidate precompute (SC side, interpolation tables): {:.3} ms",
        t_pre * 1e3
    );
    for isa in [Isa::Avx512, Isa::Avx2, Isa::Portable] {
        for mode in [KernelMode::Pruned, KernelMode::Exhaustive] {
            if mode == KernelMode::Exhaustive && skip_slow {
                continue;
            }
            let mut p = setup.problem(mode).unwrap();
            p.set_isa(isa);
            if p.isa() != isa {
                println!("{isa:?}: not supported by this CPU");
                break;
            }
            // A fresh problem per repetition, so that the per-step J bounds (computed once per
            // candidate, on first use) are timed too.
            let t = (0..reps)
                .map(|_| {
                    let mut p = setup.problem(mode).unwrap();
                    p.set_isa(isa);
                    let t = Instant::now();
                    black_box(engine::backward(&p));
                    t.elapsed().as_secs_f64()
                })
                .fold(f64::INFINITY, f64::min);
            println!(
                "backward {isa:?}/{mode:?}: {:.2} ms = {:.0} M transitions/s per core",
                t * 1e3,
                transitions / t / 1e6
            );
        }
    }
    if !skip_slow {
        let t = best_of(1, || {
            engine::backward(&setup.problem(KernelMode::Scalar).unwrap())
        });
        println!(
            "backward Scalar (Plant::step_at per transition): {:.1} ms = {:.0} M transitions/s per core",
            t * 1e3,
            transitions / t / 1e6
        );
    }
    let p = setup.problem(KernelMode::Pruned).unwrap();
    let tables = engine::backward(&p);
    let t_fwd = best_of(reps, || engine::forward(&p, &tables, 0.75));
    println!("forward pass (one initial SoC): {:.3} ms", t_fwd * 1e3);
    let t_all = best_of(reps, || {
        dp::solve(&setup, &preset.dp.soc0, KernelMode::Pruned, false).unwrap()
    });
    println!(
        "whole candidate (precompute + backward + 3 × (forward + re-simulation)): {:.2} ms",
        t_all * 1e3
    );
}

/// Peak heap per step of the setup and of one whole candidate ([`dp::solve`]), on the cycle and
/// on it repeated past the full-tables budget; run first, while the bounds pool is empty.
fn memory(preset: &Preset, cycle: &Cycle, sc: hess::plant::supercap::ScConfig) {
    for times in [1, 40] {
        let c = repeated(cycle, times);
        let (setup_bytes, _) = peak_of(|| DpSetup::new(preset, &c, sc, None).unwrap());
        let setup = DpSetup::new(preset, &c, sc, None).unwrap();
        let n = setup.p_d_w.len();
        let (bytes, t) =
            peak_of(|| dp::solve(&setup, &preset.dp.soc0, KernelMode::Pruned, false).unwrap());
        let p = setup.problem(KernelMode::Pruned).unwrap();
        let est = dp::memory_estimate_bytes(&p, preset.dp.soc0.len(), false);
        let per = |b: usize| b as f64 / n as f64;
        println!(
            "peak memory, {n} steps (every {}-th cost-to-go row kept): solve {:.0} B per step ({:.1} MB; estimate {:.0} B per step) + setup {:.0} B per step; solve {:.1} µs per step",
            engine::Problem::keep_every(&p),
            per(bytes),
            bytes as f64 / 1048576.0,
            per(est),
            per(setup_bytes),
            t / n as f64 * 1e6
        );
    }
}
