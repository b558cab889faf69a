//! Training-environment throughput (issue goal: ≥ 1e6 steps/s per core): one `Env::step` is the
//! controller's limiter, the plant step and the next observation; `expert_label` is one DP
//! feedback label at a continuous state (what DAgger and the BC term cost per sample).
//! `cargo bench -p host-sim --bench env` (single-threaded); prints steps/s.
use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use hess::dp::DpSetup;
use hess::ems::expert::DpExpert;
use hess::sim::env::Env;
use hess::sim::scenario::ScenarioSpec;

fn bench(c: &mut Criterion) {
    let inputs = ScenarioSpec {
        vehicle: "sedan",
        cycle: Some("cltc_p"),
        sc: Some("109s1p"),
        ..Default::default()
    }
    .load()
    .unwrap();
    let setup = DpSetup::from_scenario(inputs.scenario().unwrap());
    let scen = &setup.scenario;
    let mut env = Env::new(scen, Env::training_normalisation(scen)).unwrap();
    let rating = env.rating_w() as f32;
    let mut g = c.benchmark_group("env_sedan_cltc_p_109s1p");
    g.throughput(Throughput::Elements(1));
    // a command that moves the SC (a fixed high-pass-like split of the normalised demand)
    env.reset(0.75);
    g.bench_function("step", |b| {
        b.iter(|| {
            let s = env.state();
            let step = env.step(black_box(0.3 * rating * s[0].clamp(-1.0, 1.0)));
            if step.done {
                env.reset(0.75);
            }
            black_box(step)
        })
    });
    let ex = DpExpert::new(&setup).unwrap();
    let n = ex.n_steps();
    let mut i = 0usize;
    g.bench_function("expert_label", |b| {
        b.iter(|| {
            i = (i + 1) % n;
            let x = 0.6 + 0.3 * ((i * 7919) % 1000) as f64 / 1000.0;
            black_box(ex.label_w(i, x))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
