//! Processor-in-the-loop: the firmware (firmware-example, `qemu-pil` binary, Cortex-M4F on QEMU's
//! mps2-an386) runs the controller on ≥ 1,000 measurements recorded from a SIL run (Sedan on
//! CLTC-P with the paper's 109s1p pack) plus adversarial ones (NaN, ±inf, extremes, window edges),
//! read from a host file over semihosting; its commands and status words must equal the host
//! build's bit for bit, on the f32 path and on the integer path, with and without a slew limit.
//!
//! Why bit-exact f32 is possible: both builds run the same Rust source, with only IEEE-754 +, −, ×,
//! ÷, comparisons and conversions, in the same order (Rust never reassociates floats). Rust/LLVM
//! never contract `a*b + c` into a fused multiply-add unless `mul_add` is called, and the
//! controller never calls it; on the M4F LLVM does emit `VMLA.F32`, which is the *chained*
//! (rounding after the multiply) multiply-accumulate, not `VFMA`, so it rounds exactly like the
//! host's separate multiply and add. The M4F FPU runs with flush-to-zero off (reset default), like
//! x86 SSE. The integer path is exact integer arithmetic; on the MCU it uses `SMLAD`, on the host
//! a portable equivalent, which this test also cross-checks.
//!
//! Needs `qemu-system-arm` and the `thumbv7em-none-eabihf` target (`.ci/pil-setup.sh` installs
//! them), so it is `#[ignore]`d by default and shows as ignored; run with `--include-ignored` (CI
//! does), where a missing tool is a failure naming it.
//! File layout: firmware-example/src/pil_io.rs.

use controller::{
    step, Limiter, LimiterConfig, Measurement, Network, Path as CtrlPath, QuantActor,
};
use hess::sim::strategy::sil::{self, Sil};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The blob `firmware-example/build.rs` embeds by default (its `POLICY_DIR` and the limiter
/// file's vehicle, whose pack the policy's summary names): the shipped general Sedan policy.
const FIRMWARE_POLICY: &str = "policies/general/sedan.bin";
fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `None` when everything needed is there, otherwise why not.
fn missing_tools() -> Option<String> {
    let qemu = Command::new("qemu-system-arm").arg("--version").output();
    if !qemu.is_ok_and(|o| o.status.success()) {
        return Some("qemu-system-arm not found (apt-get install qemu-system-arm)".into());
    }
    let libdir = Command::new("rustc")
        .args([
            "--print",
            "target-libdir",
            "--target",
            "thumbv7em-none-eabihf",
        ])
        .output();
    match libdir {
        Ok(o) if o.status.success() => {
            let dir = String::from_utf8_lossy(&o.stdout).trim().to_string();
            let has_core = std::fs::read_dir(&dir)
                .map(|d| {
                    d.flatten()
                        .any(|e| e.file_name().to_string_lossy().starts_with("libcore-"))
                })
                .unwrap_or(false);
            if !has_core {
                return Some(
                    "Rust target thumbv7em-none-eabihf not installed (rustup target add thumbv7em-none-eabihf)"
                        .into(),
                );
            }
        }
        _ => return Some("cannot ask rustc for the thumbv7em-none-eabihf target".into()),
    }
    None
}

/// Build the firmware (release, both binaries: so CI also compiles the STM32G474 build) into its
/// own target dir and return the QEMU ELF path.
fn build_firmware() -> PathBuf {
    let target_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("pil-firmware");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(repo().join("firmware-example"))
        .args(["build", "--release", "--bins"])
        .env("CARGO_TARGET_DIR", &target_dir)
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .env_remove("CARGO_BUILD_TARGET")
        .output()
        .expect("run cargo for the firmware");
    assert!(
        out.status.success(),
        "firmware build failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let dir = target_dir.join("thumbv7em-none-eabihf/release");
    assert!(dir.join("stm32g474").is_file(), "STM32G474 build missing");
    dir.join("qemu-pil")
}

fn put_f32(b: &mut Vec<u8>, v: f32) {
    b.extend_from_slice(&v.to_le_bytes());
}

fn input_file(cfg: &LimiterConfig, ms: &[Measurement]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(b"PILI");
    b.extend_from_slice(&(ms.len() as u32).to_le_bytes());
    for v in [
        cfg.rating_w,
        cfg.capacitance_f,
        cfg.v_sc_max_v,
        cfg.i_sc_max_a,
        cfg.soc_sc_min,
        cfg.soc_sc_max,
        cfg.ts_s,
        cfg.slew_w_per_s.unwrap_or(0.0),
        cfg.p_d_abs_max_w,
    ] {
        put_f32(&mut b, v);
    }
    for m in ms {
        for v in [
            m.p_d_w,
            m.soc_bat,
            m.v_sc_v,
            m.distance_m,
            m.expected_trip_m,
        ] {
            put_f32(&mut b, v);
        }
    }
    b
}

/// One firmware output record: (u_f32 bits, status, u_int bits, status).
type Rec = [u32; 4];

fn run_qemu(elf: &Path, dir: &Path, input: &[u8]) -> (Vec<Rec>, u32, u32) {
    std::fs::write(dir.join("pil_in.bin"), input).unwrap();
    let _ = std::fs::remove_file(dir.join("pil_out.bin"));
    let mut child = Command::new("qemu-system-arm")
        .current_dir(dir)
        .args(["-M", "mps2-an386", "-cpu", "cortex-m4"])
        .args(["-display", "none", "-monitor", "none", "-serial", "null"])
        .args(["-semihosting-config", "enable=on,target=native"])
        .arg("-kernel")
        .arg(elf)
        .spawn()
        .expect("start qemu-system-arm");
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("QEMU did not finish within 120 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(
        status.success(),
        "firmware exited with {status} (codes: firmware-example/src/bin/qemu_pil.rs)"
    );
    let out = std::fs::read(dir.join("pil_out.bin")).expect("firmware wrote no pil_out.bin");
    assert_eq!(&out[..4], b"PILO");
    let word = |i: usize| u32::from_le_bytes(out[i..i + 4].try_into().unwrap());
    let n = word(4) as usize;
    let (load_stack, decoder_stack) = (word(8), word(12));
    assert_eq!(out.len(), 20 + 24 * n, "output length");
    let recs = (0..n)
        .map(|k| {
            let o = 20 + 24 * k;
            [word(o), word(o + 4), word(o + 8), word(o + 12)]
        })
        .collect();
    (recs, load_stack, decoder_stack)
}

/// The host build's answer for the same sequence (fresh limiter per path, like the firmware).
fn host_reference(cfg: &LimiterConfig, ms: &[Measurement]) -> Vec<Rec> {
    let blob = std::fs::read(repo().join(FIRMWARE_POLICY)).unwrap();
    let policy = hess_tests_decode(&blob);
    let mut quant = Box::new(QuantActor::ZERO);
    quant.quantise_from(&policy.net).unwrap();
    let mut lf = Limiter::new(*cfg).unwrap();
    let mut li = Limiter::new(*cfg).unwrap();
    ms.iter()
        .map(|m| {
            let (norm, scale) = (&policy.meta.norm, policy.meta.action_scale_w);
            let a = step(norm, scale, Network::f32(&policy), &mut lf, m);
            let b = step(norm, scale, Network::Int(&quant), &mut li, m);
            [
                a.u_w.to_bits(),
                a.status_word(),
                b.u_w.to_bits(),
                b.status_word(),
            ]
        })
        .collect()
}

fn hess_tests_decode(blob: &[u8]) -> Box<controller::Policy> {
    let mut p = Box::new(controller::Policy::ZERO);
    controller::weights::decode_into(blob, &mut p).unwrap();
    p
}

/// Measurements from a SIL run: what the MCU would have received on the Sedan's CLTC-P trip.
fn sil_trace() -> (LimiterConfig, Vec<Measurement>) {
    let preset = hess::config::Preset::load("sedan").unwrap();
    let cycle = hess::cycle::Cycle::load("cltc_p").unwrap();
    let sc: hess::plant::supercap::ScConfig = sil::paper_sc_for("sedan").unwrap().parse().unwrap();
    let scen = hess::sim::scenario::Scenario::new(&preset, &cycle, Some(sc), None).unwrap();
    let mut s = Sil::from_file(&repo().join(FIRMWARE_POLICY), CtrlPath::F32).unwrap();
    s.recorded = Some(Vec::new());
    let _ = scen.run(&mut s, 0.75, false);
    let cfg = Sil::limiter_config(&scen.plant).unwrap();
    (cfg, s.recorded.take().unwrap())
}

/// NaN, ±inf, extremes and window edges in every field.
fn adversarial(cfg: &LimiterConfig) -> Vec<Measurement> {
    let vmax = cfg.v_sc_max_v;
    let base = Measurement {
        p_d_w: 12_000.0,
        soc_bat: 0.7,
        v_sc_v: 0.8 * vmax,
        distance_m: 3000.0,
        expected_trip_m: 14_000.0,
    };
    let specials = [
        f32::NAN,
        -f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::MAX,
        f32::MIN,
        f32::MIN_POSITIVE,
        1.0e-45,
        0.0,
        -0.0,
        -1.0,
        1.0,
        0.5,
        1.0000001,
        0.4999999,
    ];
    let mut v = Vec::new();
    for (field, x) in (0..5).flat_map(|f| specials.iter().map(move |x| (f, *x))) {
        let mut m = base;
        match field {
            0 => m.p_d_w = x * 1.0e5,
            1 => m.soc_bat = x,
            2 => m.v_sc_v = x * vmax,
            3 => m.distance_m = x * 1.0e4,
            _ => m.expected_trip_m = x * 1.0e4,
        }
        v.push(m);
    }
    // SoC window edges and huge demands in both directions.
    // (0.6 and 0.95: the edges of the narrower window the test also runs.)
    for soc in [
        0.5_f32, 0.500_001, 0.6, 0.600_001, 0.75, 0.949_999, 0.95, 0.999_999, 1.0,
    ] {
        for p in [
            -1.0e7_f32,
            -3.0e5,
            -5.0e4,
            0.0,
            5.0e4,
            3.0e5,
            1.0e7,
            1.0000001e7,
        ] {
            v.push(Measurement {
                p_d_w: p,
                v_sc_v: soc * vmax,
                ..base
            });
        }
    }
    v
}

#[test]
#[ignore = "needs qemu-system-arm and the thumbv7em-none-eabihf target; CI runs it with --include-ignored"]
fn pil_matches_host_bit_for_bit() {
    if let Some(why) = missing_tools() {
        panic!("PIL cannot run: {why} (see .ci/pil-setup.sh)");
    }
    let elf = build_firmware();
    let (cfg, trace) = sil_trace();
    assert!(
        trace.len() >= 1000,
        "SIL trace has only {} steps",
        trace.len()
    );
    let mut ms = trace;
    ms.extend(adversarial(&cfg));
    let dir =
        PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("pil-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();

    let slewed = LimiterConfig {
        slew_w_per_s: Some(20_000.0),
        ..cfg
    };
    // A narrower SoC window than the preset's (the configured window, not 0.5/1, on the MCU too).
    let narrow = LimiterConfig {
        soc_sc_min: 0.6,
        soc_sc_max: 0.95,
        ..cfg
    };
    for c in [cfg, slewed, narrow] {
        let (fw, load_stack, decode_stack) = run_qemu(&elf, &dir, &input_file(&c, &ms));
        let host = host_reference(&c, &ms);
        assert_eq!(fw.len(), host.len());
        let mut faults = 0;
        for (k, (a, b)) in fw.iter().zip(&host).enumerate() {
            assert_eq!(
                a, b,
                "record {k} (slew {:?}, window [{}, {}]) {:?}: firmware [u_f32 {}, st {:#x}, u_int {}, st {:#x}] vs host [{}, {:#x}, {}, {:#x}]",
                c.slew_w_per_s,
                c.soc_sc_min,
                c.soc_sc_max,
                ms[k],
                f32::from_bits(a[0]),
                a[1],
                f32::from_bits(a[2]),
                a[3],
                f32::from_bits(b[0]),
                b[1],
                f32::from_bits(b[2]),
                b[3]
            );
            faults += usize::from(a[1] >> 8 != 0);
        }
        // The decoder's stack bound (≤ 2 KiB), measured on the MCU by stack painting.
        assert!(
            decode_stack <= 2048,
            "weights decoder used {decode_stack} B of stack"
        );
        println!(
            "PIL: {} records (slew {:?}, window [{}, {}]) identical on both paths; {} faults; stack: decoder {} B, boot load {} B",
            ms.len(),
            c.slew_w_per_s,
            c.soc_sc_min,
            c.soc_sc_max,
            faults,
            decode_stack,
            load_stack
        );
        assert!(faults >= 20, "adversarial inputs must trip the fault path");
        let n_trace = ms.len() - adversarial(&cfg).len();
        let worst = host[..n_trace]
            .iter()
            .map(|r| (f32::from_bits(r[0]) - f32::from_bits(r[2])).abs() / c.rating_w)
            .fold(0.0_f32, f32::max);
        println!("PIL: int vs f32 command on the SIL trace: max |Δu| = {worst:.3e} of the rating");
    }
    std::fs::remove_dir_all(&dir).ok();
}
