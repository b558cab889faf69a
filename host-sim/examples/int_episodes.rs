//! Re-measure the integer-path episode of shipped specialist policies after a change to the
//! controller's integer path, and write it into each policy's JSON summary (`shipped_int`,
//! `gap_int_pct`), which `scripts/policy-table` prints; the blobs and every other field stay.
//!
//! ```sh
//! cargo run --release -p host-sim --example int_episodes -- policies/{bc,td3,drl-bc}/*.json
//! cargo run --release -p host-sim --example int_episodes -- --check policies/drl-bc/*.json
//! ```
//!
//! The episode is the trainer's (`trainer::eval::both_paths`): [`Env::fly`] on the training
//! scenario from SoC_sc 0.75, the actor's command through the controller's limiter. Before
//! writing anything the f32 episode is flown the same way and must equal the summary's
//! `shipped_f32` field for field, bit for bit, so the re-measured integer episode is the one the
//! trainer would write today. `--check` writes nothing and fails if a summary's `shipped_int`
//! is not the current integer path's episode.
use anyhow::{bail, ensure, Context, Result};
use controller::QuantActor;
use hess::sim::env::Env;
use serde::{Deserialize, Serialize};

/// `trainer::eval::Episode` (same fields, same order).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
struct Episode {
    soc_sc0: f64,
    cost_cny: f64,
    final_soc_sc: f64,
    corrected_cost_cny: f64,
    success: bool,
    limited_steps: usize,
}

#[derive(Deserialize)]
struct Config {
    vehicle: String,
    cycle: String,
    sc: String,
}

#[derive(Deserialize)]
struct Dp {
    corrected_cost_cny: f64,
}

#[derive(Deserialize)]
struct Summary {
    config: Config,
    dp: Dp,
    shipped_f32: Episode,
    shipped_int: Episode,
    gap_int_pct: f64,
}

fn fly(env: &mut Env<'_>, soc0: f64, forward: impl Fn(&[f32; 4], f32) -> f32) -> Episode {
    let scale = env.rating_w() as f32;
    let limited = env.fly(soc0, |_, _, s| forward(s, scale));
    Episode {
        soc_sc0: env.soc_sc0(),
        cost_cny: env.episode_cost_cny(),
        final_soc_sc: env.soc_sc(),
        corrected_cost_cny: env.corrected_cost_cny(),
        success: env.success(),
        limited_steps: limited,
    }
}

/// `text` with the value of top-level key `key` (a one-line scalar or a `{ … }` block at
/// two-space indent, as `serde_json::to_string_pretty` writes it) replaced by `value`.
fn splice(text: &str, key: &str, value: &str) -> Result<String> {
    let head = format!("\n  \"{key}\": ");
    let start = text.find(&head).context(key.to_string())? + head.len();
    let rest = &text[start..];
    let len = if rest.starts_with('{') {
        rest.find("\n  }").context("unterminated block")? + 4
    } else {
        rest.find([',', '\n']).context("unterminated value")?
    };
    Ok(format!("{}{value}{}", &text[..start], &rest[len..]))
}

fn main() -> Result<()> {
    let mut check = false;
    let mut files = Vec::new();
    for a in std::env::args().skip(1) {
        if a == "--check" {
            check = true;
        } else {
            files.push(a);
        }
    }
    if files.is_empty() {
        bail!("usage: int_episodes [--check] policies/<method>/<name>.json …");
    }
    let mut stale = 0;
    for file in &files {
        let text = std::fs::read_to_string(file).with_context(|| file.clone())?;
        let s: Summary = serde_json::from_str(&text).with_context(|| file.clone())?;
        let blob = std::path::Path::new(file).with_extension("bin");
        let policy = hess::io::weights::read_blob(&blob)?;
        let c = &s.config;
        let inputs = hess::sim::scenario::ScenarioSpec {
            vehicle: &c.vehicle,
            cycle: Some(&c.cycle),
            sc: Some(&c.sc),
            ..Default::default()
        }
        .load()?;
        let scen = inputs.scenario()?;
        ensure!(
            policy.meta.norm == Env::training_normalisation(&scen),
            "{file}: the blob's normalisation is not its training scenario's"
        );
        let mut env = Env::new(&scen, policy.meta.norm)?;
        let soc0 = env.soc_target().0;
        let f32_ep = fly(&mut env, soc0, |x, k| policy.net.forward(x, k));
        ensure!(
            f32_ep == s.shipped_f32,
            "{file}: the f32 episode {f32_ep:?} is not the summary's {:?}: not the trainer's episode",
            s.shipped_f32
        );
        let mut q = Box::new(QuantActor::ZERO);
        q.quantise_from(&policy.net)
            .map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
        let int_ep = fly(&mut env, soc0, |x, k| q.forward(x, k));
        let gap =
            100.0 * (int_ep.corrected_cost_cny - s.dp.corrected_cost_cny) / s.dp.corrected_cost_cny;
        println!(
            "{file}: int gap {:.3} % → {gap:.3} %, final SoC_sc {:.4} → {:.4}",
            s.gap_int_pct, s.shipped_int.final_soc_sc, int_ep.final_soc_sc
        );
        if int_ep == s.shipped_int && gap == s.gap_int_pct {
            continue;
        }
        stale += 1;
        if !check {
            let block = serde_json::to_string_pretty(&int_ep)?.replace('\n', "\n  ");
            let new = splice(&text, "shipped_int", &block)?;
            let new = splice(&new, "gap_int_pct", &serde_json::to_string(&gap)?)?;
            let back: Summary = serde_json::from_str(&new)?;
            ensure!(back.shipped_int == int_ep && back.gap_int_pct == gap);
            std::fs::write(file, new).with_context(|| file.clone())?;
        }
    }
    if check && stale > 0 {
        bail!("{stale} summaries hold a stale integer episode: run without --check");
    }
    Ok(())
}
