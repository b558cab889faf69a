//! Property tests of the safety envelope and the blob decoder (proptest, deterministic seed via
//! proptest's default config; failures are persisted to proptest-regressions/).
//!
//! - For every measurement, NaN and infinities included, and every raw policy command, the
//!   limited command is finite and within the rating; when the measurements are valid it keeps the
//!   exactly computed next SoC (f64, MODEL.md §5) within [0.5, 1] and the SC current within its
//!   limit; when they are not, the command is the safe 0 W with a fault flag.
//! - The same through the whole controller step with the placeholder policy, both paths.
//! - Random byte strings, truncated and 1–2-bit-flipped blobs never decode.

use controller::weights::{decode_into, encode, encoded_len};
use controller::{step, Limiter, LimiterConfig, Measurement, Path, Policy, QuantActor};
use proptest::prelude::*;

const BLOB: &[u8] = include_bytes!("../../firmware-example/weights/placeholder.bin");

/// Any f32, with the special values and window edges well represented.
fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        3 => any::<f32>(),
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(0.0_f32),
        1 => Just(f32::MAX),
        1 => Just(f32::MIN),
    ]
}

/// A physical-ish measurement value in a given range, or anything.
fn value(lo: f32, hi: f32) -> impl Strategy<Value = f32> {
    prop_oneof![4 => lo..=hi, 1 => any_f32()]
}

/// A plausible converter + pack: rating 1–500 kW, Ns 10–300, Np 1–10.
fn config() -> impl Strategy<Value = LimiterConfig> {
    (
        1.0e3_f32..5.0e5,
        10_u32..300,
        1_u32..10,
        prop::option::of(1.0e2_f32..1.0e6),
    )
        .prop_map(|(rating_w, ns, np, slew)| LimiterConfig {
            rating_w,
            capacitance_f: 3000.0 * np as f32 / ns as f32,
            v_sc_max_v: 2.7 * ns as f32,
            i_sc_max_a: 1900.0 * np as f32,
            ts_s: 1.0,
            slew_w_per_s: slew,
            p_d_abs_max_w: 1.0e7,
        })
}

fn measurement(vmax_hint: f32) -> impl Strategy<Value = Measurement> {
    (
        value(-1.0e6, 1.0e6),
        value(0.0, 1.0),
        prop_oneof![4 => 0.5_f32..=1.0, 1 => Just(0.5_f32), 1 => Just(1.0_f32), 1 => any_f32()],
        value(0.0, 1.0e5),
        value(0.0, 1.0e5),
    )
        .prop_map(move |(p, sb, soc_or_any, d, e)| Measurement {
            p_d_w: p,
            soc_bat: sb,
            v_sc_v: if (0.5..=1.0).contains(&soc_or_any) {
                soc_or_any * vmax_hint
            } else {
                soc_or_any
            },
            distance_m: d,
            expected_trip_m: e,
        })
}

/// Checks shared by the limiter-only and full-step properties.
fn check_envelope(
    cfg: &LimiterConfig,
    m: &Measurement,
    c: &controller::LimitedCommand,
) -> Result<(), TestCaseError> {
    prop_assert!(c.u_w.is_finite(), "command {} not finite", c.u_w);
    prop_assert!(
        c.u_w.abs() <= cfg.rating_w,
        "|u| {} > rating {}",
        c.u_w,
        cfg.rating_w
    );
    let valid = m.p_d_w.is_finite()
        && m.p_d_w.abs() <= cfg.p_d_abs_max_w
        && (0.0..=1.0).contains(&m.soc_bat)
        && (0.5 * cfg.v_sc_max_v..=cfg.v_sc_max_v).contains(&m.v_sc_v)
        && m.distance_m.is_finite()
        && m.distance_m >= 0.0
        && m.expected_trip_m.is_finite();
    if !valid {
        prop_assert!(c.fault.is_some(), "invalid measurement {m:?} without fault");
        prop_assert_eq!(c.u_w, 0.0);
        return Ok(());
    }
    if c.fault.is_none() {
        // Exact energy update in f64 from the f32 quantities (MODEL.md §5).
        let v = f64::from(m.v_sc_v);
        let vmax = f64::from(cfg.v_sc_max_v);
        let s = v / vmax;
        let u = f64::from(c.u_w);
        let next_sq =
            s * s - 2.0 * u * f64::from(cfg.ts_s) / (f64::from(cfg.capacitance_f) * vmax * vmax);
        prop_assert!(
            (0.25..=1.0).contains(&next_sq),
            "next SoC² {next_sq} outside [0.25, 1] (SoC {s}, u {u})"
        );
        prop_assert!(
            (u / v).abs() <= f64::from(cfg.i_sc_max_a),
            "SC current {} A",
            u / v
        );
    } else {
        prop_assert_eq!(c.u_w, 0.0);
    }
    Ok(())
}

fn policies() -> (Box<Policy>, Box<QuantActor>) {
    let mut p = Box::new(Policy::ZERO);
    decode_into(BLOB, &mut p).unwrap();
    let mut q = Box::new(QuantActor::ZERO);
    q.quantise_from(&p.net).unwrap();
    (p, q)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn limiter_keeps_envelope(
        cfg in config(),
        soc in 0.5_f32..=1.0,
        raw in any_f32(),
        prev in -1.0e6_f32..1.0e6,
        m in measurement(1.0),
    ) {
        let mut lim = Limiter::new(cfg).unwrap();
        // Put the slew state somewhere arbitrary first.
        let warm = Measurement { p_d_w: 0.0, soc_bat: 0.5, v_sc_v: 0.75 * cfg.v_sc_max_v, distance_m: 0.0, expected_trip_m: 0.0 };
        let _ = lim.limit(prev, &warm);
        // Rescale the voltage to this pack when the generator produced an in-window SoC.
        let mut m = m;
        if (0.5..=1.0).contains(&m.v_sc_v) {
            m.v_sc_v = soc * cfg.v_sc_max_v;
        }
        let c = lim.limit(raw, &m);
        check_envelope(&cfg, &m, &c)?;
    }

    #[test]
    fn full_step_keeps_envelope_on_both_paths(cfg in config(), m in measurement(1.0), soc in 0.5_f32..=1.0) {
        let (p, q) = policies();
        let mut m = m;
        if (0.5..=1.0).contains(&m.v_sc_v) {
            m.v_sc_v = soc * cfg.v_sc_max_v;
        }
        for path in [Path::F32, Path::Int] {
            let mut lim = Limiter::new(cfg).unwrap();
            let c = step(&p, Some(&q), &mut lim, &m, path);
            check_envelope(&cfg, &m, &c)?;
        }
    }

    #[test]
    fn random_bytes_never_decode(bytes in prop::collection::vec(any::<u8>(), 0..20_000), magic in any::<bool>()) {
        let mut b = bytes;
        if magic && b.len() >= 4 {
            b[..4].copy_from_slice(b"HESW");
        }
        let mut p = Box::new(Policy::ZERO);
        prop_assert!(decode_into(&b, &mut p).is_err());
        prop_assert_eq!(&*p, &Policy::ZERO);
    }

    #[test]
    fn bit_flipped_blobs_never_decode(i in 0..BLOB.len() * 8, j in 0..BLOB.len() * 8, two in any::<bool>()) {
        let mut b = BLOB.to_vec();
        b[i / 8] ^= 1 << (i % 8);
        if two && j != i {
            b[j / 8] ^= 1 << (j % 8);
        }
        let mut p = Box::new(Policy::ZERO);
        prop_assert!(decode_into(&b, &mut p).is_err(), "flip of bit {i} (and {j}: {two}) decoded");
    }

    #[test]
    fn truncated_blobs_never_decode(n in 0..BLOB.len()) {
        let mut p = Box::new(Policy::ZERO);
        prop_assert!(decode_into(&BLOB[..n], &mut p).is_err());
    }
}

#[test]
fn committed_blob_decodes_and_reencodes_identically() {
    let (p, _) = policies();
    assert!(p.meta.provenance.contains("PLACEHOLDER"));
    let mut out = vec![0_u8; encoded_len(&*p)];
    let n = encode(&*p, &mut out).unwrap();
    assert_eq!(&out[..n], BLOB);
}
