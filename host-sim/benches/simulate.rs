//! One battery-only CLTC-P Sedan run (issue goal: ≥ 10,000 simulations per second per core).
//!
//! `sim_loop` steps the plant over a precomputed demand (how sweeps and strategies use it);
//! `with_demand` also recomputes the demand (vehicle, motor map) from the cycle.
use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use hess::config::Preset;
use hess::cycle::Cycle;
use hess::sim::scenario::Scenario;
use hess::sim::strategy::BatteryOnly;

fn bench(c: &mut Criterion) {
    let preset = Preset::load("sedan").unwrap();
    let cycle = Cycle::builtin("cltc_p").unwrap();
    let scen = Scenario::new(&preset, &cycle, None, None).unwrap();
    let mut g = c.benchmark_group("battery_only_sedan_cltc_p");
    g.throughput(Throughput::Elements(1));
    g.bench_function("sim_loop", |b| {
        b.iter(|| {
            black_box(
                scen.run(&mut BatteryOnly, 0.0, false)
                    .summary
                    .cost_per_100km,
            )
        })
    });
    g.bench_function("with_demand", |b| {
        b.iter(|| {
            let s = Scenario::new(&preset, &cycle, None, None).unwrap();
            black_box(s.run(&mut BatteryOnly, 0.0, false).summary.cost_per_100km)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
