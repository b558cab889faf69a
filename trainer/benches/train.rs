//! Training throughput on this machine: BC updates/s (4-64-64-1 actor, batch 256) and TD3
//! updates/s (batch 256, twin critics of the default width, and narrower ones for comparison).
//! `cargo bench -p trainer --bench train` prints the figures (criterion's time per update;
//! updates/s = 1 / that).

use burn::optim::AdamConfig;
use criterion::{criterion_group, criterion_main, Criterion};
use trainer::bc::{self, FitConfig, FitState, Sample};
use trainer::nets::Actor;
use trainer::replay::{Replay, Transition};
use trainer::rng::SplitMix64;
use trainer::td3::{Td3, Td3Config};

fn data(n: usize) -> Vec<Sample> {
    let mut g = SplitMix64::new(1);
    (0..n)
        .map(|_| Sample {
            s: [
                g.normal() as f32,
                g.normal() as f32,
                g.normal() as f32,
                g.normal() as f32,
            ],
            u_unit: g.range(-1.0, 1.0) as f32,
            w: 1.0,
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let td = trainer::backend::train_device();
    let pd = trainer::backend::device();
    let d = data(20_000);
    let mut g = c.benchmark_group(format!("train-{}", trainer::backend::BACKEND));
    g.sample_size(10);
    {
        let mut actor = Actor::new(42, &td);
        let mut opt = AdamConfig::new().init();
        let mut st = FitState::default();
        let mut rng = SplitMix64::new(2);
        let cfg = FitConfig::default();
        g.bench_function("bc_update_batch256", |b| {
            b.iter(|| {
                let (a, _) = bc::fit(
                    actor.clone(),
                    &mut opt,
                    &d,
                    &cfg,
                    &mut st,
                    1,
                    0,
                    1,
                    &mut rng,
                    &td,
                )
                .unwrap();
                actor = a;
            })
        });
    }
    let mut replay = Replay::new(50_000);
    let mut rng = SplitMix64::new(3);
    for _ in 0..20_000 {
        let s = [rng.normal() as f32, 0.0, rng.normal() as f32, 0.5];
        replay.push(&Transition {
            s,
            a: rng.range(-1.0, 1.0) as f32,
            r: rng.normal() as f32,
            s2: s,
            done: false,
            label: 0.1,
            label_w: 1.0,
        });
    }
    for hidden in [256, 128, 64] {
        let cfg = Td3Config {
            critic_hidden: hidden,
            ..Td3Config::default()
        };
        let mut agent = Td3::new(cfg, Actor::new(42, &td), 42, &td, &pd);
        g.bench_function(format!("td3_update_batch256_critic{hidden}"), |b| {
            b.iter(|| {
                let batch = replay.sample(256, &mut rng);
                agent.update(&batch, Some(1.0), true);
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
