//! MPC solve time (issue goals: ≤ 1 ms per step, a whole CLTC-P run of the Sedan ≤ 2 s).
//!
//! `solve_step` solves one receding-horizon step (10 s window on the DP's 101 × 251 grid) from the
//! states of the MPC's own run, cycling through every step of the cycle, so its mean is the mean
//! per-step solve time over the cycle; `whole_run` is one whole closed-loop run (build + 1,800
//! solves + plant). `cargo bench -p host-sim --bench mpc` (single-threaded).
//! `HESS_BENCH_CASE="truck mine_uphill 200s5p"` benches another vehicle / cycle / pack.
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hess::ems::mpc::Mpc;
use hess::sim::scenario::ScenarioSpec;

fn bench(c: &mut Criterion) {
    let case = std::env::var("HESS_BENCH_CASE").unwrap_or_else(|_| "sedan cltc_p 109s1p".into());
    let parts: Vec<&str> = case.split_whitespace().collect();
    assert_eq!(parts.len(), 3, "HESS_BENCH_CASE = \"vehicle cycle NsXpY\"");
    let inputs = ScenarioSpec {
        vehicle: parts[0],
        cycle: Some(parts[1]),
        sc: Some(parts[2]),
        ..Default::default()
    }
    .load()
    .unwrap();
    let scen = inputs.scenario().unwrap();
    let horizon = inputs.preset.mpc.horizon_s;
    let soc0 = inputs.preset.dp.soc_final;
    let mut mpc = Mpc::new(&scen, horizon).unwrap();
    let states: Vec<(usize, f64)> = scen
        .run(&mut mpc, soc0, true)
        .trace
        .iter()
        .map(|t| (t.k, t.soc_sc))
        .collect();
    let mut g = c.benchmark_group(format!("mpc_{}", case.replace(' ', "_")));
    let mut i = 0;
    g.bench_function("solve_step", |b| {
        b.iter(|| {
            let (k, x) = states[i];
            i = (i + 1) % states.len();
            black_box(mpc.solve_step(k, x))
        })
    });
    g.sample_size(10);
    g.bench_function("whole_run", |b| {
        b.iter(|| {
            let mut m = Mpc::new(&scen, horizon).unwrap();
            black_box(scen.run(&mut m, soc0, false).summary.cost_per_100km)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
