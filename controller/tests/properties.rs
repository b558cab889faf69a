//! Property tests of the safety envelope and the blob decoder (proptest, deterministic seed via
//! proptest's default config; failures are persisted to proptest-regressions/).
//!
//! - For every converter/pack configuration within the valid ranges (SoC window [SoC_min, SoC_max]
//!   random inside (0, 1], edges included), every measurement, NaN and infinities included, and
//!   every raw policy command, the limited command is finite and within the rating; when the
//!   measurements are valid it keeps the exactly computed next SoC (f64, MODEL.md §5) within the
//!   configured window (from the 1 ppm tolerance band just outside it: no further out) and the SC
//!   current within its limit, and an accepted measurement is never flagged; when they are not
//!   valid, the command is the safe 0 W with a fault.
//! - The same through the whole controller step with the placeholder policy, both paths.
//! - Random byte strings, truncated and 1–2-bit-flipped blobs never decode.

use controller::limiter::V_SC_EDGE_TOLERANCE;
use controller::weights::{decode_into, encode, encoded_len};
use controller::{step, Limiter, LimiterConfig, Measurement, Network, Policy, QuantActor};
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

/// A SoC window 0 < SoC_min ≤ SoC_max ≤ 1, with the preset default [0.5, 1] and degenerate or
/// extreme windows well represented.
fn soc_window() -> impl Strategy<Value = (f32, f32)> {
    prop_oneof![
        2 => Just((0.5_f32, 1.0_f32)),
        1 => Just((0.6_f32, 1.0_f32)),
        1 => Just((0.6_f32, 0.6_f32)),
        1 => Just((1.0_f32, 1.0_f32)),
        1 => Just((1.0e-3_f32, 1.0_f32)),
        6 => (1.0e-3_f32..=1.0, 0.0_f32..=1.0).prop_map(|(a, t)| (a, a + t * (1.0 - a))),
    ]
}

/// A plausible converter + pack: rating 1–500 kW, Ns 10–300, Np 1–10, any valid SoC window.
fn config() -> impl Strategy<Value = LimiterConfig> {
    (
        1.0e3_f32..5.0e5,
        10_u32..300,
        1_u32..10,
        prop::option::of(1.0e2_f32..1.0e6),
        soc_window(),
    )
        .prop_map(|(rating_w, ns, np, slew, (lo, hi))| LimiterConfig {
            rating_w,
            capacitance_f: 3000.0 * np as f32 / ns as f32,
            v_sc_max_v: 2.7 * ns as f32,
            i_sc_max_a: 1900.0 * np as f32,
            soc_sc_min: lo,
            soc_sc_max: hi.max(lo),
            ts_s: 1.0,
            slew_w_per_s: slew,
            p_d_abs_max_w: 1.0e7,
        })
}

/// Where in (or around) the configured window the SC voltage lies.
#[derive(Clone, Copy, Debug)]
enum Position {
    /// Fraction of the window: 0 = SoC_min, 1 = SoC_max; outside [0, 1] leaves it.
    InWindow(f32),
    /// Relative offset from SoC_min·V_max (a few ppm: the edge tolerance band and beyond).
    NearMin(f32),
    /// Relative offset from SoC_max·V_max.
    NearMax(f32),
    /// Any f32 voltage.
    Raw(f32),
}

fn soc_position() -> impl Strategy<Value = Position> {
    prop_oneof![
        6 => (0.0_f32..=1.0).prop_map(Position::InWindow),
        1 => Just(Position::InWindow(0.0)),
        1 => Just(Position::InWindow(1.0)),
        1 => (-1.0_f32..0.0).prop_map(Position::InWindow),
        1 => (1.0_f32..2.0).prop_map(Position::InWindow),
        2 => (-4.0e-6_f32..4.0e-6).prop_map(Position::NearMin),
        2 => (-4.0e-6_f32..4.0e-6).prop_map(Position::NearMax),
        2 => any_f32().prop_map(Position::Raw),
    ]
}

/// The SC voltage for a window position, a raw value, or a relative offset from an edge.
fn v_sc(cfg: &LimiterConfig, pos: Position) -> f32 {
    match pos {
        Position::InWindow(t) => {
            (cfg.soc_sc_min + t * (cfg.soc_sc_max - cfg.soc_sc_min)) * cfg.v_sc_max_v
        }
        Position::Raw(v) => v,
        Position::NearMin(d) => cfg.soc_sc_min * cfg.v_sc_max_v * (1.0 + d),
        Position::NearMax(d) => cfg.soc_sc_max * cfg.v_sc_max_v * (1.0 + d),
    }
}

fn measurement() -> impl Strategy<Value = Measurement> {
    (
        value(-1.0e6, 1.0e6),
        value(0.0, 1.0),
        value(0.0, 1.0e5),
        value(0.0, 1.0e5),
    )
        .prop_map(|(p, sb, d, e)| Measurement {
            p_d_w: p,
            soc_bat: sb,
            v_sc_v: f32::NAN, // set from the configuration by the test
            distance_m: d,
            expected_trip_m: e,
        })
}

/// Checks shared by the limiter-only and full-step properties.
/// `finite_command`: the raw command was finite (so only the measurement can fault).
fn check_envelope(
    cfg: &LimiterConfig,
    m: &Measurement,
    c: &controller::LimitedCommand,
    finite_command: bool,
) -> Result<(), TestCaseError> {
    prop_assert!(c.u_w.is_finite(), "command {} not finite", c.u_w);
    prop_assert!(
        c.u_w.abs() <= cfg.rating_w,
        "|u| {} > rating {}",
        c.u_w,
        cfg.rating_w
    );
    // Exact SoC of the measured voltage (f64 holds the f32 quotient's operands exactly).
    let vmax = f64::from(cfg.v_sc_max_v);
    let s = f64::from(m.v_sc_v) / vmax;
    let (lo, hi) = (f64::from(cfg.soc_sc_min), f64::from(cfg.soc_sc_max));
    let others_valid = m.p_d_w.is_finite()
        && m.p_d_w.abs() <= cfg.p_d_abs_max_w
        && (0.0..=1.0).contains(&m.soc_bat)
        && m.distance_m.is_finite()
        && m.distance_m >= 0.0
        && m.expected_trip_m.is_finite();
    // Accepted: the window widened by the edge tolerance (1 ppm; a little less or more is the
    // f32 rounding of the bounds). Clearly outside (3 ppm) must fault.
    let tol = f64::from(V_SC_EDGE_TOLERANCE);
    let near = m.v_sc_v.is_finite() && s >= lo * (1.0 - 3.0 * tol) && s <= hi * (1.0 + 3.0 * tol);
    if !(others_valid && near) {
        prop_assert!(c.fault.is_some(), "invalid measurement {m:?} without fault");
        prop_assert_eq!(c.u_w, 0.0);
        return Ok(());
    }
    let accepted = s >= lo * (1.0 - 0.5 * tol) && s <= hi * (1.0 + 0.5 * tol);
    if c.fault.is_none() {
        // Exact energy update in f64 from the f32 quantities (MODEL.md §5): inside the window, or
        // from just outside it, no further out than now.
        let u = f64::from(c.u_w);
        let next_sq =
            s * s - 2.0 * u * f64::from(cfg.ts_s) / (f64::from(cfg.capacitance_f) * vmax * vmax);
        let (min_sq, max_sq) = ((lo * lo).min(s * s), (hi * hi).max(s * s));
        prop_assert!(
            (min_sq..=max_sq).contains(&next_sq),
            "next SoC² {next_sq} outside [{min_sq}, {max_sq}] (SoC {s}, window [{lo}, {hi}], u {u})"
        );
        prop_assert!(
            (u / f64::from(m.v_sc_v)).abs() <= f64::from(cfg.i_sc_max_a),
            "SC current {} A",
            u / f64::from(m.v_sc_v)
        );
    } else {
        prop_assert!(
            !(accepted && finite_command),
            "fault {:?} on an accepted measurement",
            c.fault
        );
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
        pos in soc_position(),
        raw in any_f32(),
        prev in -1.0e6_f32..1.0e6,
        m in measurement(),
    ) {
        let mut lim = Limiter::new(cfg).unwrap();
        // Put the slew state somewhere arbitrary first.
        let mid = 0.5 * (cfg.soc_sc_min + cfg.soc_sc_max) * cfg.v_sc_max_v;
        let warm = Measurement { p_d_w: 0.0, soc_bat: 0.5, v_sc_v: mid, distance_m: 0.0, expected_trip_m: 0.0 };
        let _ = lim.limit(prev, &warm);
        let m = Measurement { v_sc_v: v_sc(&cfg, pos), ..m };
        let c = lim.limit(raw, &m);
        check_envelope(&cfg, &m, &c, raw.is_finite())?;
    }

    #[test]
    fn full_step_keeps_envelope_on_both_paths(cfg in config(), m in measurement(), pos in soc_position()) {
        let (p, q) = policies();
        let m = Measurement { v_sc_v: v_sc(&cfg, pos), ..m };
        for net in [Network::f32(&p), Network::Int(&q)] {
            let mut lim = Limiter::new(cfg).unwrap();
            let c = step(&p.meta.norm, p.meta.action_scale_w, net, &mut lim, &m);
            check_envelope(&cfg, &m, &c, true)?;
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
