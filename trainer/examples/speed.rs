use burn::optim::AdamConfig;
use std::time::Instant;
use trainer::bc::{self, FitConfig, Sample};
use trainer::nets::Actor;
use trainer::rng::SplitMix64;
fn main() -> anyhow::Result<()> {
    let mut g = SplitMix64::new(1);
    let data: Vec<Sample> = (0..20000)
        .map(|_| Sample {
            s: [
                g.unit() as f32,
                g.unit() as f32,
                g.unit() as f32,
                g.unit() as f32,
            ],
            u_unit: g.unit() as f32 - 0.5,
            w: 1.0,
        })
        .collect();
    let td = trainer::backend::train_device();
    for bs in [64, 256, 1024, 4096] {
        let actor = Actor::new(42, &td);
        let mut opt = AdamConfig::new().init();
        let cfg = FitConfig {
            batch: bs,
            ..Default::default()
        };
        let mut rng = SplitMix64::new(2);
        let n = 600;
        let t = Instant::now();
        let _ = bc::fit(actor, &mut opt, &data, &cfg, n, 0, n, &mut rng, &td)?;
        let s = t.elapsed().as_secs_f64();
        println!(
            "batch {bs}: {:.0} updates/s, {:.0} samples/s",
            n as f64 / s,
            n as f64 * bs as f64 / s
        );
    }
    Ok(())
}
