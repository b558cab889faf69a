//! Placeholder actor until a trained one replaces it: the 4-64-64-1 network fitted by least
//! squares (full-batch Adam on the mean squared error, f64, seed 42) to a simple, documented
//! reference policy of the state. The blob's provenance says "PLACEHOLDER". Written by
//! `cargo run --release -p trainer --bin hess-placeholder` (firmware-example/weights/placeholder.bin).
//!
//! Reference policy (a proportional high-pass power split with SoC regulation), in W:
//!
//! ```text
//! u_ref = clamp( k·(P_d − μ) − g·rating·(0.75 − SoC_sc)/0.25 , −0.9·rating, +0.9·rating )
//! ```
//!
//! The SC takes the fraction `k` of the demand's deviation from its mean μ (the fast part of the
//! load, as a low-pass-filter split would give it) and is pulled back to SoC 0.75 with gain `g`
//! (u > 0 discharges the SC, so at SoC 0.5 it asks for g·rating of charging). SoC_bat and τ̂ are
//! inputs of the network but the reference ignores them. The limiter still enforces every hard
//! limit at run time.

use controller::weights::Policy;
use controller::{Actor, Normalisation, N_H1, N_H2, N_IN};
use serde::Serialize;

/// Parameters of the reference policy and of the fit.
#[derive(Clone, Debug, Serialize)]
pub struct PlaceholderConfig {
    /// Converter rating and action scale, W.
    pub rating_w: f64,
    /// μ of P_d, W (nominal, not from a cycle: the placeholder is not trained on data).
    pub p_d_mean_w: f64,
    /// σ of P_d, W (nominal).
    pub p_d_std_w: f64,
    /// Share of the demand deviation the SC takes.
    pub k_split: f64,
    /// SoC-regulation gain (fraction of the rating per 0.25 of SoC error).
    pub g_soc: f64,
    /// Training states (sampled uniformly; P̃_d ∈ [−4, 4], SoC_bat ∈ [0.1, 1], SoC_sc ∈ [0.5, 1],
    /// τ̂ ∈ [0, 1]).
    pub samples: usize,
    /// Adam iterations (full batch).
    pub iterations: usize,
    pub learning_rate: f64,
    pub seed: u64,
}

impl Default for PlaceholderConfig {
    fn default() -> Self {
        Self {
            rating_w: 50_000.0,
            p_d_mean_w: 5_000.0,
            p_d_std_w: 15_000.0,
            k_split: 0.6,
            g_soc: 0.5,
            samples: 4096,
            iterations: 1500,
            learning_rate: 3.0e-3,
            seed: 42,
        }
    }
}

/// How well the fit reproduces the reference (on held-out states), as fractions of the rating.
#[derive(Clone, Debug, Serialize)]
pub struct FitReport {
    pub config: PlaceholderConfig,
    pub train_rms: f64,
    pub test_rms: f64,
    pub test_max_abs: f64,
    pub test_samples: usize,
}

/// The reference policy `u_ref / rating` for state `s = [P̃_d, SoC_bat, SoC_sc, τ̂]`.
pub fn reference_unit(cfg: &PlaceholderConfig, s: &[f64; N_IN]) -> f64 {
    let dev_w = s[0] * cfg.p_d_std_w; // P_d − μ
    let u = cfg.k_split * dev_w / cfg.rating_w - cfg.g_soc * (0.75 - s[2]) / 0.25;
    u.clamp(-0.9, 0.9)
}

/// SplitMix64: a tiny, fully specified generator so the fit is identical everywhere.
struct SplitMix(u64);
impl SplitMix {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

fn sample_states(rng: &mut SplitMix, n: usize) -> Vec<[f64; N_IN]> {
    (0..n)
        .map(|_| {
            [
                rng.range(-4.0, 4.0),
                rng.range(0.1, 1.0),
                rng.range(0.5, 1.0),
                rng.range(0.0, 1.0),
            ]
        })
        .collect()
}

/// f64 copy of the network for training.
struct Net {
    w1: Vec<f64>, // [N_H1][N_IN]
    b1: Vec<f64>,
    w2: Vec<f64>, // [N_H2][N_H1]
    b2: Vec<f64>,
    w3: Vec<f64>,
    b3: f64,
}

impl Net {
    fn init(rng: &mut SplitMix) -> Self {
        // Glorot-uniform weights, zero biases.
        let mut layer = |fan_in: usize, fan_out: usize| -> Vec<f64> {
            let a = (6.0 / (fan_in + fan_out) as f64).sqrt();
            (0..fan_in * fan_out).map(|_| rng.range(-a, a)).collect()
        };
        Self {
            w1: layer(N_IN, N_H1),
            b1: vec![0.0; N_H1],
            w2: layer(N_H1, N_H2),
            b2: vec![0.0; N_H2],
            w3: layer(N_H2, 1),
            b3: 0.0,
        }
    }

    fn params_mut(&mut self) -> Vec<&mut f64> {
        let mut v: Vec<&mut f64> = Vec::new();
        v.extend(self.w1.iter_mut());
        v.extend(self.b1.iter_mut());
        v.extend(self.w2.iter_mut());
        v.extend(self.b2.iter_mut());
        v.extend(self.w3.iter_mut());
        v.push(&mut self.b3);
        v
    }

    /// Output in [-1, 1] and the hidden activations.
    fn forward(&self, x: &[f64; N_IN], h1: &mut [f64; N_H1], h2: &mut [f64; N_H2]) -> f64 {
        for (j, h) in h1.iter_mut().enumerate() {
            let row = &self.w1[j * N_IN..(j + 1) * N_IN];
            *h = (self.b1[j] + row.iter().zip(x).map(|(w, v)| w * v).sum::<f64>()).tanh();
        }
        for (j, h) in h2.iter_mut().enumerate() {
            let row = &self.w2[j * N_H1..(j + 1) * N_H1];
            *h = (self.b2[j] + row.iter().zip(h1.iter()).map(|(w, v)| w * v).sum::<f64>()).tanh();
        }
        (self.b3
            + self
                .w3
                .iter()
                .zip(h2.iter())
                .map(|(w, v)| w * v)
                .sum::<f64>())
        .tanh()
    }

    /// Mean squared error and its gradient (same layout as `params_mut`).
    fn loss_grad(&self, xs: &[[f64; N_IN]], ys: &[f64], grad: &mut [f64]) -> f64 {
        grad.iter_mut().for_each(|g| *g = 0.0);
        let (gw1, rest) = grad.split_at_mut(N_IN * N_H1);
        let (gb1, rest) = rest.split_at_mut(N_H1);
        let (gw2, rest) = rest.split_at_mut(N_H1 * N_H2);
        let (gb2, rest) = rest.split_at_mut(N_H2);
        let (gw3, gb3) = rest.split_at_mut(N_H2);
        let n = xs.len() as f64;
        let mut loss = 0.0;
        let mut h1 = [0.0; N_H1];
        let mut h2 = [0.0; N_H2];
        let mut d2 = [0.0; N_H2];
        for (x, y) in xs.iter().zip(ys) {
            let out = self.forward(x, &mut h1, &mut h2);
            let e = out - y;
            loss += e * e / n;
            let d3 = 2.0 * e / n * (1.0 - out * out);
            gb3[0] += d3;
            for j in 0..N_H2 {
                gw3[j] += d3 * h2[j];
                d2[j] = d3 * self.w3[j] * (1.0 - h2[j] * h2[j]);
                gb2[j] += d2[j];
            }
            for i in 0..N_H1 {
                let mut d1 = 0.0;
                for j in 0..N_H2 {
                    gw2[j * N_H1 + i] += d2[j] * h1[i];
                    d1 += d2[j] * self.w2[j * N_H1 + i];
                }
                let d1 = d1 * (1.0 - h1[i] * h1[i]);
                gb1[i] += d1;
                for k in 0..N_IN {
                    gw1[i * N_IN + k] += d1 * x[k];
                }
            }
        }
        loss
    }
}

/// Fit the placeholder and return the policy (boxed: 18 KB) and the fit report.
pub fn fit(cfg: &PlaceholderConfig) -> anyhow::Result<(Box<Policy>, FitReport)> {
    anyhow::ensure!(
        cfg.rating_w > 0.0 && cfg.p_d_std_w > 0.0,
        "placeholder: rating_w and p_d_std_w must be > 0"
    );
    let mut rng = SplitMix(cfg.seed);
    let mut net = Net::init(&mut rng);
    let xs = sample_states(&mut rng, cfg.samples);
    let ys: Vec<f64> = xs.iter().map(|s| reference_unit(cfg, s)).collect();
    let n_params = Actor::PARAMS;
    let mut grad = vec![0.0; n_params];
    let mut m = vec![0.0; n_params];
    let mut v = vec![0.0; n_params];
    let (b1, b2, eps) = (0.9, 0.999, 1e-8);
    let mut train_loss = f64::NAN;
    for t in 1..=cfg.iterations {
        train_loss = net.loss_grad(&xs, &ys, &mut grad);
        let lr = cfg.learning_rate * (1.0 - b1_pow(b2, t)).sqrt() / (1.0 - b1_pow(b1, t));
        for (((p, g), mi), vi) in net
            .params_mut()
            .into_iter()
            .zip(&grad)
            .zip(m.iter_mut())
            .zip(v.iter_mut())
        {
            *mi = b1 * *mi + (1.0 - b1) * g;
            *vi = b2 * *vi + (1.0 - b2) * g * g;
            *p -= lr * *mi / (vi.sqrt() + eps);
        }
    }
    // Held-out evaluation of the f32 controller network (what the MCU runs).
    let mut policy = Box::new(Policy::ZERO);
    {
        let mut src = net.params_mut().into_iter().map(|p| *p as f32);
        policy
            .net
            .try_for_each_param_mut::<()>(|dst| {
                *dst = src.next().ok_or(())?;
                Ok(())
            })
            .map_err(|()| anyhow::anyhow!("placeholder: parameter count mismatch"))?;
    }
    policy.meta.norm = Normalisation {
        p_d_mean_w: cfg.p_d_mean_w as f32,
        p_d_std_w: cfg.p_d_std_w as f32,
    };
    policy.meta.action_scale_w = cfg.rating_w as f32;
    let test = sample_states(&mut rng, 2000);
    let mut se = 0.0;
    let mut worst = 0.0_f64;
    for s in &test {
        let x = [s[0] as f32, s[1] as f32, s[2] as f32, s[3] as f32];
        let e = f64::from(policy.net.forward_unit(&x)) - reference_unit(cfg, s);
        se += e * e;
        worst = worst.max(e.abs());
    }
    let report = FitReport {
        config: cfg.clone(),
        train_rms: train_loss.sqrt(),
        test_rms: (se / test.len() as f64).sqrt(),
        test_max_abs: worst,
        test_samples: test.len(),
    };
    let prov = format!(
        "PLACEHOLDER, not trained: LSQ fit (Adam, seed {}, {} states, {} it) of \
         u=clamp(k(Pd-mu)-g*rating*(0.75-SoCsc)/0.25, +-0.9rating), k={} g={} rating={}W \
         mu={}W sigma={}W (nominal); test rms {:.4} of rating",
        cfg.seed,
        cfg.samples,
        cfg.iterations,
        cfg.k_split,
        cfg.g_soc,
        cfg.rating_w,
        cfg.p_d_mean_w,
        cfg.p_d_std_w,
        report.test_rms
    );
    let cap = controller::weights::PROVENANCE_CAP;
    let prov: String = prov.chars().take(cap).collect();
    let mut end = prov.len().min(cap);
    while !prov.is_char_boundary(end) {
        end -= 1;
    }
    policy
        .meta
        .provenance
        .push_str(&prov[..end])
        .map_err(|()| anyhow::anyhow!("placeholder: provenance longer than {cap} bytes"))?;
    Ok((policy, report))
}

fn b1_pow(b: f64, t: usize) -> f64 {
    b.powi(t.min(i32::MAX as usize) as i32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_is_documented_shape() {
        let c = PlaceholderConfig::default();
        assert_eq!(reference_unit(&c, &[0.0, 0.5, 0.75, 0.0]), 0.0);
        assert_eq!(reference_unit(&c, &[0.0, 0.5, 0.5, 0.0]), -0.5);
        assert_eq!(reference_unit(&c, &[100.0, 0.5, 0.75, 0.0]), 0.9);
    }

    /// The committed blob is exactly what `hess-placeholder` produces (about a minute in release,
    /// so ignored by default; CI runs it with --include-ignored).
    #[test]
    #[ignore = "slow (refits the placeholder, ~1 min); CI runs it with --include-ignored"]
    fn committed_blob_is_reproducible() {
        let (policy, _) = fit(&PlaceholderConfig::default()).unwrap();
        let mut buf = vec![0_u8; controller::weights::encoded_len(&*policy)];
        let n = controller::weights::encode(&*policy, &mut buf).unwrap();
        let committed = std::fs::read(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../firmware-example/weights/placeholder.bin"),
        )
        .unwrap();
        assert!(
            buf[..n] == committed[..],
            "placeholder fit no longer reproduces the committed blob"
        );
    }

    #[test]
    fn small_fit_reduces_error() {
        let c = PlaceholderConfig {
            samples: 256,
            iterations: 150,
            ..PlaceholderConfig::default()
        };
        let (_, r) = fit(&c).unwrap();
        // The reference has rms ≈ 0.4 of the rating; a working fit is far below that.
        assert!(r.test_rms < 0.1, "{r:?}");
    }
}
