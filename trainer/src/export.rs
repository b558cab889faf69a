//! Actor → the controller's weights blob (`controller::weights`, MODEL.md §11): burn's `Linear`
//! stores `W` as `[d_in, d_out]` (y = x·W + b), the controller `w[j][i]` (neuron j, input i), so
//! every weight matrix is transposed here; μ/σ of P_d come from the training cycle and the action
//! scale is the converter rating. The provenance names method, scenario, seed, steps, backend and
//! the source revision. Blobs are written atomically (`hess::io::weights::write_blob`).

use crate::nets::Actor;
use crate::scaling::InputScaling;
use anyhow::{anyhow, ensure, Result};
use burn::module::Param;
use burn::tensor::Tensor;
use controller::weights::{Policy, PROVENANCE_CAP};
use controller::{Actor as CtrlActor, Normalisation, N_H1, N_H2, N_IN};
use std::path::Path;

/// The git revision the trainer was built from (`git rev-parse --short HEAD` in build.rs;
/// "unknown" outside a git checkout), with "+dirty" if tracked files differed at build time.
pub const SOURCE_REVISION: &str = env!("HESS_TRAINER_REVISION");

fn values<const D: usize>(p: &Param<Tensor<D>>) -> Result<Vec<f32>> {
    p.val()
        .without_autodiff()
        .into_data()
        .try_into_vec::<f32>()
        .map_err(|e| anyhow!("reading actor weights: {e:?}"))
}

fn bias(p: &Option<Param<Tensor<1>>>, n: usize) -> Result<Vec<f32>> {
    match p {
        Some(b) => values(b),
        None => Ok(vec![0.0; n]),
    }
}

/// The actor's weights in the controller's layout (transposed from burn's `[d_in, d_out]`),
/// with the training's input scaling folded into the first layer: for scaled inputs
/// (x − m)/σ, `w1'[j][i] = w1[j][i]/σ_i` and `b1'_j = b1_j − Σ_i w1[j][i]·m_i/σ_i`.
pub fn to_controller(actor: &Actor, scaling: &InputScaling) -> Result<Box<CtrlActor>> {
    let mut net = Box::new(CtrlActor::ZERO);
    let w1 = values(&actor.l1.weight)?;
    let w2 = values(&actor.l2.weight)?;
    let w3 = values(&actor.l3.weight)?;
    let (b1, b2, b3) = (
        bias(&actor.l1.bias, N_H1)?,
        bias(&actor.l2.bias, N_H2)?,
        bias(&actor.l3.bias, 1)?,
    );
    ensure!(
        w1.len() == N_IN * N_H1
            && w2.len() == N_H1 * N_H2
            && w3.len() == N_H2
            && b1.len() == N_H1
            && b2.len() == N_H2
            && b3.len() == 1,
        "actor shapes differ from the controller's {N_IN}-{N_H1}-{N_H2}-1"
    );
    for (j, row) in net.w1.iter_mut().enumerate() {
        let mut shift = 0.0_f64;
        for (i, w) in row.iter_mut().enumerate() {
            let raw = f64::from(w1[i * N_H1 + j]);
            let (m, sd) = (f64::from(scaling.mean[i]), f64::from(scaling.std[i]));
            *w = (raw / sd) as f32;
            shift += raw * m / sd;
        }
        net.b1[j] = (f64::from(b1[j]) - shift) as f32;
    }
    for (j, row) in net.w2.iter_mut().enumerate() {
        for (i, w) in row.iter_mut().enumerate() {
            *w = w2[i * N_H2 + j];
        }
    }
    net.w3.copy_from_slice(&w3);
    net.b2.copy_from_slice(&b2);
    net.b3 = b3[0];
    Ok(net)
}

/// What the provenance string records.
#[derive(Clone, Debug)]
pub struct Provenance<'a> {
    /// `bc`, `td3` or `drl-bc`.
    pub method: &'a str,
    pub vehicle: &'a str,
    pub cycle: &'a str,
    pub sc: &'a str,
    pub seed: u64,
    /// Gradient updates of the shipped actor.
    pub steps: u64,
}

impl Provenance<'_> {
    /// The provenance text (≤ [`PROVENANCE_CAP`] bytes; cut at a character boundary).
    pub fn text(&self) -> String {
        let s = format!(
            "hess-train {} {}/{}/{} seed {} steps {} burn {} rev {}",
            self.method,
            self.vehicle,
            self.cycle,
            self.sc,
            self.seed,
            self.steps,
            crate::backend::BACKEND,
            SOURCE_REVISION
        );
        let mut end = s.len().min(PROVENANCE_CAP);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        s[..end].to_owned()
    }
}

/// The blob of `actor`: controller weights, the training cycle's normalisation, the rating as
/// action scale, and the provenance.
pub fn policy(
    actor: &Actor,
    scaling: &InputScaling,
    norm: Normalisation,
    rating_w: f64,
    prov: &Provenance<'_>,
) -> Result<Box<Policy>> {
    let mut p = Box::new(Policy::ZERO);
    p.net = *to_controller(actor, scaling)?;
    p.meta.norm = norm;
    p.meta.action_scale_w = rating_w as f32;
    p.meta
        .provenance
        .push_str(&prov.text())
        .map_err(|()| anyhow!("provenance longer than {PROVENANCE_CAP} bytes"))?;
    // The encoder checks μ, σ and the scale against their physical ranges; fail here, naming
    // them, rather than at write time.
    let mut buf = vec![0_u8; controller::weights::encoded_len(&*p)];
    controller::weights::encode(&*p, &mut buf)
        .map_err(|e| anyhow!("cannot encode the policy: {e}"))?;
    Ok(p)
}

/// Write `policy` atomically to `path` (temporary file + rename); returns the blob size.
pub fn write(path: &Path, policy: &Policy) -> Result<usize> {
    hess::io::weights::write_blob(path, policy)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::device;
    use crate::nets::{tensor2, Actor};
    use crate::rng::SplitMix64;
    use controller::QuantActor;

    fn states(n: usize) -> Vec<[f32; N_IN]> {
        let mut g = SplitMix64::new(7);
        (0..n)
            .map(|_| {
                [
                    g.range(-4.0, 4.0) as f32,
                    g.range(0.5, 0.7) as f32,
                    g.range(0.5, 1.0) as f32,
                    g.range(0.0, 1.0) as f32,
                ]
            })
            .collect()
    }

    /// The controller's f32 forward (fast tanh) gives the trainer's own forward within 1e-5 of
    /// the rating on many states; the integer path's deviation is reported.
    #[test]
    fn controller_forward_matches_trainer_forward() {
        let d = device();
        let actor = Actor::new(42, &d);
        // The controller gets raw states, the trainer's actor scaled ones.
        let scaling = InputScaling {
            mean: [0.3, 0.6, 0.75, 0.5],
            std: [1.5, 0.02, 0.144, 0.29],
        };
        let net = to_controller(&actor, &scaling).unwrap();
        let xs = states(4000);
        let flat: Vec<f32> = xs.iter().flat_map(|x| scaling.apply(x)).collect();
        let ours: Vec<f32> = actor
            .forward(tensor2(flat, xs.len(), N_IN, &d))
            .into_data()
            .try_into_vec()
            .unwrap();
        let mut q = Box::new(QuantActor::ZERO);
        q.quantise_from(&net).unwrap();
        let (mut worst_f32, mut worst_int) = (0.0_f32, 0.0_f32);
        for (x, y) in xs.iter().zip(&ours) {
            worst_f32 = worst_f32.max((net.forward_unit(x) - y).abs());
            worst_int = worst_int.max((q.forward(x, 1.0) - y).abs());
        }
        println!("max |controller f32 − trainer| = {worst_f32:e}, integer path {worst_int:e} (of the rating)");
        assert!(worst_f32 <= 1e-5, "f32 path deviates by {worst_f32}");
        assert!(worst_int <= 2e-2, "integer path deviates by {worst_int}");
    }

    #[test]
    fn blob_round_trip_and_provenance() {
        let d = device();
        let actor = Actor::new(42, &d);
        let norm = Normalisation {
            p_d_mean_w: 3000.0,
            p_d_std_w: 9000.0,
        };
        let prov = Provenance {
            method: "drl-bc",
            vehicle: "sedan",
            cycle: "cltc_p",
            sc: "109s1p",
            seed: 42,
            steps: 1234,
        };
        let p = policy(&actor, &InputScaling::IDENTITY, norm, 50_000.0, &prov).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("x.bin");
        let n = write(&f, &p).unwrap();
        let back = hess::io::weights::read_blob(&f).unwrap();
        assert_eq!(std::fs::metadata(&f).unwrap().len() as usize, n);
        assert_eq!(*back, *p);
        let text = back.meta.provenance.as_str();
        for part in [
            "drl-bc",
            "sedan/cltc_p/109s1p",
            "seed 42",
            "steps 1234",
            "rev ",
        ] {
            assert!(text.contains(part), "{text}");
        }
        assert!(!text.contains("PLACEHOLDER"));
        // A σ outside the blob's physical range is refused before anything is written.
        let bad = Normalisation {
            p_d_std_w: 1.0,
            ..norm
        };
        let e = policy(&actor, &InputScaling::IDENTITY, bad, 50_000.0, &prov)
            .unwrap_err()
            .to_string();
        assert!(e.contains("p_d_std"), "{e}");
    }

    #[test]
    fn provenance_is_capped() {
        let long = "x".repeat(400);
        let prov = Provenance {
            method: "bc",
            vehicle: &long,
            cycle: "c",
            sc: "1s1p",
            seed: 1,
            steps: 0,
        };
        assert!(prov.text().len() <= PROVENANCE_CAP);
    }
}
