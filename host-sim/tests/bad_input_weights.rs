//! Bad-input catalogue, weights blobs (issue 10 item 9): blobs with a valid CRC but absurd
//! constants, provenance text carrying terminal escape sequences, and networks that cannot be
//! quantised. Each gets a clear error naming the field and the value (or is printed safely),
//! a non-zero exit and never a panic.

mod common;
use common::hess;

use controller::weights::{encode, encoded_len, Policy};
use std::path::{Path, PathBuf};

/// Fails with a non-zero exit, an `error:` message mentioning every `needle` and no panic (nor a
/// Debug rendering of an error variant).
fn assert_clean_error(args: &[&str], needles: &[&str]) {
    let o = hess(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{args:?} should fail");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    assert!(err.contains("error"), "{args:?}: no error line: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` missing from: {err}");
    }
    for debug in [
        "ScaleOutOfRange",
        "NonFinite {",
        "OutOfRange {",
        "InvalidValue",
    ] {
        assert!(!err.contains(debug), "{args:?}: Debug text in: {err}");
    }
}

/// CRC-32/ISO-HDLC (the blob's checksum), bit by bit: the test forges blobs that pass it.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0_u32;
    for b in bytes {
        c ^= u32::from(*b);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0xEDB8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// A well-formed policy: distinct constants (so they can be found in the bytes), small weights.
fn policy(provenance: &str) -> Box<Policy> {
    let mut p = Box::new(Policy::ZERO);
    p.meta.norm.p_d_mean_w = 1234.5;
    p.meta.norm.p_d_std_w = 9876.0;
    p.meta.action_scale_w = 50_000.0;
    p.meta.provenance.push_str(provenance).unwrap();
    let mut k = 0.0_f32;
    p.net
        .try_for_each_param_mut::<()>(|v| {
            k += 1.0;
            *v = (k * 0.37).sin() * 0.2;
            Ok(())
        })
        .unwrap();
    p
}

fn blob(p: &Policy) -> Vec<u8> {
    let mut out = vec![0_u8; encoded_len(p)];
    let n = encode(p, &mut out).unwrap();
    out.truncate(n);
    out
}

/// Replace the f32 `old` (its first occurrence) by `new` and re-seal the CRC.
fn forged(b: &[u8], old: f32, new: f32) -> Vec<u8> {
    let mut b = b.to_vec();
    let at = b
        .windows(4)
        .position(|w| w == old.to_le_bytes())
        .expect("constant present");
    b[at..at + 4].copy_from_slice(&new.to_le_bytes());
    let n = b.len();
    let crc = crc32(&b[..n - 4]);
    b[n - 4..].copy_from_slice(&crc.to_le_bytes());
    b
}

struct Dir(PathBuf);

impl Dir {
    fn new(tag: &str) -> Dir {
        let d = std::env::temp_dir().join(format!("hess-badw-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        Dir(d)
    }
    fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        std::fs::remove_dir_all(&self.0).ok();
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn absurd_constants_with_a_valid_crc_are_refused() {
    let dir = Dir::new("constants");
    let good = blob(&policy("test"));
    // The forgery machinery works: the good blob's CRC is the one computed here.
    let n = good.len();
    assert_eq!(crc32(&good[..n - 4]).to_le_bytes(), good[n - 4..]);
    for (old, new, field, shown) in [
        (50_000.0, 3.0e38, "action_scale_w", "3e38"),
        (9876.0, 1.0e-44, "p_d_std_w", "1e-44"),
        (1234.5, 3.0e38, "p_d_mean_w", "3e38"),
        (50_000.0, 0.0, "action_scale_w", "0e0"),
        (9876.0, -5.0, "p_d_std_w", "-5e0"),
    ] {
        let f = dir.write(&format!("{field}.bin"), &forged(&good, old, new));
        assert_clean_error(
            &["weights", "inspect", s(&f)],
            &[s(&f), field, shown, "physical range"],
        );
        assert_clean_error(&["weights", "to-json", s(&f)], &[s(&f), field, shown]);
        assert_clean_error(
            &["sil", "--vehicle", "sedan", "--weights", s(&f)],
            &[s(&f), field, shown],
        );
    }
}

#[test]
fn from_json_refuses_absurd_constants() {
    let dir = Dir::new("json");
    let good = dir.write("good.bin", &blob(&policy("test")));
    let o = hess(&["weights", "to-json", s(&good)]);
    assert!(o.status.success());
    let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    v["action_scale_w"] = serde_json::json!(3.0e38);
    let json = dir.write("bad.json", v.to_string().as_bytes());
    let out = dir.0.join("out.bin");
    assert_clean_error(
        &["weights", "from-json", s(&json), "--out", s(&out)],
        &["bad.json", "action_scale_w", "3e38"],
    );
    assert!(!out.exists(), "a refused blob must not be written");
}

#[test]
fn inspect_never_prints_raw_escape_sequences() {
    let dir = Dir::new("escape");
    let evil = "ok\u{1b}[2J\u{1b}]0;owned\u{7}\u{9b}31m\r\nfake line\u{202e}gnp.exe";
    let f = dir.write("evil.bin", &blob(&policy(evil)));
    let o = hess(&["weights", "inspect", s(&f)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    for bad in ['\u{1b}', '\u{7}', '\u{9b}', '\r', '\u{202e}'] {
        assert!(!text.contains(bad), "raw {bad:?} in: {text:?}");
    }
    assert!(!text.contains("\nfake line"), "{text}");
    let prov = text
        .lines()
        .find(|l| l.starts_with("provenance"))
        .expect("provenance line");
    assert!(
        prov.contains(
            "ok\\u{1b}[2J\\u{1b}]0;owned\\u{7}\\u{9b}31m\\u{d}\\u{a}fake line\\u{202e}gnp.exe"
        ),
        "{prov}"
    );
    // JSON escapes control characters itself and keeps the exact text.
    let o = hess(&["weights", "inspect", s(&f), "--json"]);
    assert!(o.status.success());
    assert!(!o.stdout.contains(&0x1b));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["provenance"], evil);
}

#[test]
fn unquantisable_network_names_the_field_and_value() {
    let dir = Dir::new("quant");
    let mut p = policy("test");
    p.net.w1[3][1] = 3.0e38;
    let f = dir.write("huge.bin", &blob(&p));
    assert_clean_error(
        &["weights", "inspect", s(&f)],
        &[s(&f), "`w1`", "3e38", "quantise"],
    );
    assert_clean_error(
        &[
            "sil",
            "--vehicle",
            "sedan",
            "--weights",
            s(&f),
            "--path",
            "int",
        ],
        &[s(&f), "`w1`", "3e38"],
    );
}
