//! DP throughput (issue goal: ≥ 500 M transitions/s per core): one backward pass of the Bus with
//! 166s1p on china_city_bus, per kernel mode and instruction set, plus the other phases of one
//! sweep candidate. A transition is one (state, control, step) triple: 101 × 251 × steps per pass.
//!
//! `cargo bench -p host-sim --bench dp` (single-threaded; the sweep runs one pass per core).
//! `HESS_BENCH_REPS=N` sets the repetitions (default 5, best time reported);
//! `HESS_BENCH_SKIP_SLOW=1` skips the exhaustive and scalar reference passes.
use hess::config::Preset;
use hess::cycle::Cycle;
use hess::dp::{self, engine, DpSetup, Isa, KernelMode};
use std::hint::black_box;
use std::time::Instant;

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
