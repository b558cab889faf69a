//! Where the integer actor path loses accuracy (issue 20 item 6; the measurement behind the
//! design of `controller::QuantMlp`, MODEL.md §11). Emulates variants of the integer path in
//! exact i64 arithmetic (input Q formats, per-layer or per-neuron weight scales, tanh table step,
//! activation and output formats; the rescale in f64, so a variant equal to the controller's
//! can differ from it by a rounding or two), measures each one's per-layer error against an f64
//! reference on the states of the policy's f32 run, and flies it closed loop through the
//! controller's limiter on the six paper scenarios' policies:
//!
//! ```sh
//! cargo run --release -p host-sim --example int_variants [-- policies/drl-bc]   # ONLY=substring filters variants
//! ```
//!
//! Columns: RMS error of the first and second hidden layers' activations, RMS, mean (bias) and
//! largest error of the output (fraction of the action scale), then the closed-loop corrected
//! gap to the DP and the final SoC_sc.
use controller::{Limiter, Measurement, Policy};
use hess::ems::StrategySpec;
use hess::plant::Plant;
use hess::sim::strategy::sil::Sil;
use hess::sim::strategy::Observation;
use hess::sim::strategy::Strategy;

#[derive(Clone, Copy, Debug)]
struct Variant {
    name: &'static str,
    in_shift: [u32; 4],
    in_max: [f64; 4],
    per_channel: [bool; 2],
    /// tanh input format (Q of the requantised pre-activation)
    z_shift: u32,
    /// hidden activation Q (i16, saturating)
    act_shift: u32,
    /// table spacing 2^-t; None = exact tanh rounded to act Q
    table_t: Option<u32>,
    /// final output Q
    out_shift: u32,
}

/// Largest |input| of the Q14 inputs, as `controller::policy::UNIT_INPUT_ABS_MAX`.
const UNIT_MAX: f64 = 32_767.0 / 16_384.0;

/// The integer path before issue 20: every input Q11 (±15), one weight scale per layer, Q12
/// activations, the 1/32 table, Q12 output.
const BASE: Variant = Variant {
    name: "before: Q11 inputs, one scale per layer",
    in_shift: [11; 4],
    in_max: [15.0; 4],
    per_channel: [false; 2],
    z_shift: 12,
    act_shift: 12,
    table_t: Some(5),
    out_shift: 12,
};

struct QNet {
    v: Variant,
    w1: Vec<Vec<i64>>,
    b1: Vec<i64>,
    f1: Vec<f64>, // acc -> z real
    w2: Vec<Vec<i64>>,
    b2: Vec<i64>,
    f2: Vec<f64>,
    w3: Vec<i64>,
    b3: i64,
    f3: f64,
    table: Vec<i64>,
}

fn layer(
    rows: &[Vec<f64>],
    b: &[f64],
    in_lsb: &[f64],
    in_max_q: &[f64],
    per_channel: bool,
) -> (Vec<Vec<i64>>, Vec<i64>, Vec<f64>) {
    // fold input lsb into weights: w' = w * lsb_i, acc = sum q(w'/s) * xq
    let folded: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| r.iter().zip(in_lsb).map(|(w, l)| w * l).collect())
        .collect();
    let need = |r: &Vec<f64>, b: f64| -> f64 {
        let max_w = r.iter().fold(0.0_f64, |m, w| m.max(w.abs()));
        let l1: f64 = r.iter().zip(in_max_q).map(|(w, m)| w.abs() * m).sum();
        let n = r.len() as f64;
        let head =
            2_147_483_647.0 - 0.5 * (n * in_max_q.iter().cloned().fold(0.0, f64::max) + 1.0) - 1.0;
        (max_w / 32767.0).max((l1 + b.abs()) / head)
    };
    let scales: Vec<f64> = if per_channel {
        folded.iter().zip(b).map(|(r, b)| need(r, *b)).collect()
    } else {
        let s = folded
            .iter()
            .zip(b)
            .map(|(r, b)| need(r, *b))
            .fold(0.0, f64::max);
        vec![s; rows.len()]
    };
    let w = folded
        .iter()
        .zip(&scales)
        .map(|(r, s)| r.iter().map(|w| (w / s).round() as i64).collect())
        .collect();
    let bq = b
        .iter()
        .zip(&scales)
        .map(|(b, s)| (b / s).round() as i64)
        .collect();
    (w, bq, scales)
}

impl QNet {
    fn new(p: &Policy, v: Variant) -> QNet {
        let n = &p.net;
        let in_lsb: Vec<f64> = v
            .in_shift
            .iter()
            .map(|s| 1.0 / f64::from(1u32 << s))
            .collect();
        let in_max_q: Vec<f64> = v
            .in_shift
            .iter()
            .zip(v.in_max)
            .map(|(s, m)| m * f64::from(1u32 << s))
            .collect();
        let r1: Vec<Vec<f64>> =
            n.w1.iter()
                .map(|r| r.iter().map(|&w| f64::from(w)).collect())
                .collect();
        let b1: Vec<f64> = n.b1.iter().map(|&b| f64::from(b)).collect();
        let (w1, b1, f1) = layer(&r1, &b1, &in_lsb, &in_max_q, v.per_channel[0]);
        let a_lsb = 1.0 / f64::from(1u32 << v.act_shift);
        let a_max = f64::from((1u32 << v.act_shift).min(32767));
        let r2: Vec<Vec<f64>> =
            n.w2.iter()
                .map(|r| r.iter().map(|&w| f64::from(w)).collect())
                .collect();
        let b2: Vec<f64> = n.b2.iter().map(|&b| f64::from(b)).collect();
        let (w2, b2, f2) = layer(
            &r2,
            &b2,
            &vec![a_lsb; 64],
            &vec![a_max; 64],
            v.per_channel[1],
        );
        let r3 = vec![n.w3.iter().map(|&w| f64::from(w)).collect::<Vec<f64>>()];
        let (w3, b3, f3) = layer(
            &r3,
            &[f64::from(n.b3)],
            &vec![a_lsb; 64],
            &vec![a_max; 64],
            false,
        );
        let table = match v.table_t {
            Some(t) => {
                let n = 8 << t; // entries over [-8, 8]
                (0..=2 * n)
                    .map(|i| {
                        (((i as f64 - n as f64) / f64::from(1u32 << t)).tanh()
                            * f64::from(1u32 << v.act_shift))
                        .round() as i64
                    })
                    .collect()
            }
            None => vec![],
        };
        QNet {
            v,
            w1,
            b1,
            f1,
            w2,
            b2,
            f2,
            w3: w3.into_iter().next().unwrap(),
            b3: b3[0],
            f3: f3[0],
            table,
        }
    }

    /// real z -> z in Q(z_shift), rounded (as the Requant does)
    fn zq(&self, acc: i64, s: f64) -> i64 {
        (acc as f64 * s * f64::from(1u32 << self.v.z_shift)).round() as i64
    }

    fn tanh_act(&self, z: i64, shift: u32) -> i64 {
        let zs = self.v.z_shift;
        let max = if shift >= 15 { 32767 } else { 1 << shift };
        let y = match self.v.table_t {
            None => ((z as f64 / f64::from(1u32 << zs)).tanh() * f64::from(1u32 << shift)).round()
                as i64,
            Some(t) => {
                let fb = zs - t; // fractional bits
                let half = 8_i64 << zs;
                let u = z.clamp(-half, half - 1) + half;
                let idx = (u >> fb) as usize;
                let frac = u & ((1 << fb) - 1);
                let lo = self.table[idx];
                let hi = self.table[idx + 1];
                let y = lo + (((hi - lo) * frac + (1 << (fb - 1))) >> fb);
                // table is in act Q; rescale to `shift`
                if shift >= self.v.act_shift {
                    y << (shift - self.v.act_shift)
                } else {
                    (y + (1 << (self.v.act_shift - shift - 1))) >> (self.v.act_shift - shift)
                }
            }
        };
        y.clamp(-max.max(1 << shift.min(14)), max)
    }

    /// (h1 real, h2 real, out unit)
    fn forward(&self, x: &[f32; 4]) -> (Vec<f64>, Vec<f64>, f64) {
        let xq: Vec<i64> = x
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                let c = f64::from(v).clamp(-self.v.in_max[i], self.v.in_max[i]);
                let q = (c * f64::from(1u32 << self.v.in_shift[i])).round() as i64;
                q.clamp(-32767, 32767)
            })
            .collect();
        let a = self.v.act_shift;
        let h1: Vec<i64> = self
            .w1
            .iter()
            .zip(&self.b1)
            .zip(&self.f1)
            .map(|((r, b), s)| {
                let acc = b + r.iter().zip(&xq).map(|(w, x)| w * x).sum::<i64>();
                assert!(acc.abs() < 1 << 31);
                self.tanh_act(self.zq(acc, *s), a)
            })
            .collect();
        let h2: Vec<i64> = self
            .w2
            .iter()
            .zip(&self.b2)
            .zip(&self.f2)
            .map(|((r, b), s)| {
                let acc = b + r.iter().zip(&h1).map(|(w, x)| w * x).sum::<i64>();
                assert!(acc.abs() < 1 << 31);
                self.tanh_act(self.zq(acc, *s), a)
            })
            .collect();
        let acc = self.b3 + self.w3.iter().zip(&h2).map(|(w, x)| w * x).sum::<i64>();
        assert!(acc.abs() < 1 << 31);
        let y = self.tanh_act(self.zq(acc, self.f3), self.v.out_shift);
        let al = 1.0 / f64::from(1u32 << a);
        (
            h1.iter().map(|&v| v as f64 * al).collect(),
            h2.iter().map(|&v| v as f64 * al).collect(),
            y as f64 / f64::from(1u32 << self.v.out_shift),
        )
    }
}

fn reference(p: &Policy, x: &[f32; 4]) -> (Vec<f64>, Vec<f64>, f64) {
    let n = &p.net;
    let h1: Vec<f64> = (0..64)
        .map(|j| {
            (f64::from(n.b1[j])
                + (0..4)
                    .map(|i| f64::from(n.w1[j][i]) * f64::from(x[i]))
                    .sum::<f64>())
            .tanh()
        })
        .collect();
    let h2: Vec<f64> = (0..64)
        .map(|j| {
            (f64::from(n.b2[j]) + (0..64).map(|i| f64::from(n.w2[j][i]) * h1[i]).sum::<f64>())
                .tanh()
        })
        .collect();
    let y = (f64::from(n.b3) + (0..64).map(|i| f64::from(n.w3[i]) * h2[i]).sum::<f64>()).tanh();
    (h1, h2, y)
}

struct VSil<'a> {
    p: &'a Policy,
    q: Option<&'a QNet>,
    lim: Option<Limiter>,
}

impl Strategy for VSil<'_> {
    fn name(&self) -> String {
        "v".into()
    }
    fn reset(&mut self, plant: &Plant) {
        self.lim = Sil::limiter_config(plant).and_then(|c| Limiter::new(c).ok());
    }
    fn command(&mut self, obs: &Observation, _plant: &Plant) -> f64 {
        let lim = self.lim.as_mut().unwrap();
        let m: Measurement = Sil::measurement(obs);
        if lim.validate(&m).is_err() {
            return f64::from(lim.limit(0.0, &m).u_w);
        }
        let s = controller::observation::state(&m, &self.p.meta.norm, lim.config().v_sc_max_v);
        let u = match self.q {
            Some(q) => (q.forward(&s).2 * f64::from(self.p.meta.action_scale_w)) as f32,
            None => self.p.net.forward(&s, self.p.meta.action_scale_w),
        };
        f64::from(lim.limit(u, &m).u_w)
    }
}

fn main() {
    let dir = std::env::args().nth(1).unwrap_or("policies/drl-bc".into());
    let q14 = [11, 14, 14, 14];
    let q14_max = [15.0, UNIT_MAX, UNIT_MAX, UNIT_MAX];
    let shipped = Variant {
        name: "shipped: Q14 inputs, per-neuron layer 1",
        in_shift: q14,
        in_max: q14_max,
        per_channel: [true, false],
        ..BASE
    };
    let variants = [
        BASE,
        Variant {
            name: "exact tanh (rounded to Q12)",
            table_t: None,
            ..BASE
        },
        Variant {
            name: "table step 1/128, Q16 tanh input",
            table_t: Some(7),
            z_shift: 16,
            ..BASE
        },
        Variant {
            name: "Q15 activations",
            act_shift: 15,
            ..BASE
        },
        Variant {
            name: "Q15 output",
            out_shift: 15,
            ..BASE
        },
        Variant {
            name: "Q14 unit-range inputs",
            in_shift: q14,
            in_max: q14_max,
            ..BASE
        },
        Variant {
            name: "per-neuron scales, layer 1",
            per_channel: [true, false],
            ..BASE
        },
        Variant {
            name: "per-neuron scales, layers 1 and 2",
            per_channel: [true, true],
            ..BASE
        },
        Variant {
            name: "Q14 inputs, per-neuron layer 2",
            per_channel: [false, true],
            ..shipped
        },
        shipped,
        Variant {
            name: "shipped + per-neuron layer 2",
            per_channel: [true, true],
            ..shipped
        },
        Variant {
            name: "shipped + exact tanh",
            table_t: None,
            ..shipped
        },
        Variant {
            name: "shipped + Q15 act, 1/128 table, Q15 out",
            act_shift: 15,
            table_t: Some(7),
            z_shift: 16,
            out_shift: 15,
            ..shipped
        },
    ];
    let only: Option<String> = std::env::var("ONLY").ok();
    for s in &hess::paper::SCENARIOS {
        let blob = std::path::Path::new(&dir)
            .join(format!("{}-{}-{}.bin", s.vehicle, s.cycle, s.paper_sc));
        if !blob.is_file() {
            continue;
        }
        let p = hess::io::weights::read_blob(&blob).unwrap();
        let preset = hess::config::Preset::load(s.vehicle).unwrap();
        let cycle = hess::cycle::Cycle::load(s.cycle).unwrap();
        let sc = s.paper_sc.parse().unwrap();
        let scen = hess::sim::scenario::Scenario::new(&preset, &cycle, Some(sc), None).unwrap();
        let mut dp = StrategySpec::Dp.build(&scen, 0.75).unwrap();
        let dps = scen.run(dp.as_mut(), 0.75, false).summary;
        let dpc = hess::ems::compare::corrected_per_100km(&dps);
        let gap = |sum: &hess::sim::simulate::RunSummary| {
            100.0 * (hess::ems::compare::corrected_per_100km(sum) - dpc) / dpc
        };
        let mut f = VSil {
            p: &p,
            q: None,
            lim: None,
        };
        let mut rec = Sil::from_file(&blob, controller::Path::F32).unwrap();
        rec.recorded = Some(vec![]);
        let rf = scen.run(&mut f, 0.75, false).summary;
        let _ = scen.run(&mut rec, 0.75, false);
        let lim = Limiter::new(Sil::limiter_config(&scen.plant).unwrap()).unwrap();
        let states: Vec<[f32; 4]> = rec
            .recorded
            .unwrap()
            .iter()
            .map(|m| controller::observation::state(m, &p.meta.norm, lim.config().v_sc_max_v))
            .collect();
        println!(
            "\n## {} ({} steps): f32 gap {:.3} % final {:.4}",
            s.label,
            states.len(),
            gap(&rf),
            rf.final_soc_sc.unwrap()
        );
        // f32 path open-loop error vs f64
        let mut fe = (0.0_f64, 0.0_f64);
        for x in &states {
            let r = reference(&p, x).2;
            let e = f64::from(p.net.forward_unit(x)) - r;
            fe.0 += e;
            fe.1 = fe.1.max(e.abs());
        }
        println!(
            "f32 vs f64: out mean {:+.2e} max {:.2e}",
            fe.0 / states.len() as f64,
            fe.1
        );
        for v in &variants {
            if let Some(o) = &only {
                if !v.name.contains(o.as_str()) {
                    continue;
                }
            }
            let q = QNet::new(&p, *v);
            let (mut e1, mut e2, mut eo, mut bo) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
            let mut mo = 0.0_f64;
            for x in &states {
                let (rh1, rh2, ry) = reference(&p, x);
                let (h1, h2, y) = q.forward(x);
                e1 += rh1
                    .iter()
                    .zip(&h1)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
                    / 64.0;
                e2 += rh2
                    .iter()
                    .zip(&h2)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
                    / 64.0;
                let d = y - ry;
                eo += d * d;
                bo += d;
                mo = mo.max(d.abs());
            }
            let n = states.len() as f64;
            let mut vs = VSil {
                p: &p,
                q: Some(&q),
                lim: None,
            };
            let r = scen.run(&mut vs, 0.75, false).summary;
            println!(
                "{:45} h1 rms {:.2e} h2 rms {:.2e} out rms {:.2e} bias {:+.2e} max {:.2e} | gap {:.3} % final {:.4}",
                v.name,
                (e1 / n).sqrt(),
                (e2 / n).sqrt(),
                (eo / n).sqrt(),
                bo / n,
                mo,
                gap(&r),
                r.final_soc_sc.unwrap()
            );
        }
    }
}
