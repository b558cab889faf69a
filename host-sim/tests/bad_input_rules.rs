//! Rules files (MODEL.md §11): `hess rules extract` writes a file that reads back to the same
//! table, and every malformed file is refused with an error naming the file and the key, a
//! non-zero exit and no panic, wherever a rules file is read (`rules show`, `--strategies rules=`,
//! `--strategy rules=`).

mod common;
use common::hess;

use hess::ems::rules_file::RulesFile;
use std::path::{Path, PathBuf};

/// Extract the Sedan's rules on a short user cycle into `dir` (fast: a 2-minute cycle).
fn extract(dir: &Path) -> PathBuf {
    let cycle = dir.join("short.csv");
    let mut csv = String::from("time_s,speed_kmh\n");
    for t in 0..=120 {
        let v = if t < 60 { t as f64 } else { (120 - t) as f64 };
        csv.push_str(&format!("{t},{v}\n"));
    }
    std::fs::write(&cycle, csv).unwrap();
    let out = dir.join("sedan.toml");
    let o = hess(&[
        "rules",
        "extract",
        "--vehicle",
        "sedan",
        "--cycle",
        cycle.to_str().unwrap(),
        "--sc",
        "109s1p",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        o.status.success(),
        "extract: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

#[test]
fn extracted_rules_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let file = extract(dir.path());
    let r = RulesFile::load(&file).unwrap();
    assert_eq!(r.source.vehicle, "sedan");
    assert_eq!(r.source.soc_sc0, vec![0.5, 0.75, 0.95]);
    assert_eq!(r.source.samples, 3 * 120);
    let n: u64 = r.table.samples.iter().flatten().sum();
    assert_eq!(n, r.source.samples, "every sample lies in one cell");
    // write → read gives the same table, bit for bit
    let again = dir.path().join("again.toml");
    r.write(&again).unwrap();
    assert_eq!(RulesFile::load(&again).unwrap(), r);
    // `rules show --json` prints the same content
    let o = hess(&["rules", "show", file.to_str().unwrap(), "--json"]);
    assert!(o.status.success());
    let shown = String::from_utf8(o.stdout).unwrap();
    assert_eq!(shown.trim_end(), serde_json::to_string_pretty(&r).unwrap());
}

/// `text` as a rules file must be refused everywhere with every needle in the error.
fn assert_refused(dir: &Path, text: &str, needles: &[&str]) {
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, text).unwrap();
    let b = bad.to_str().unwrap();
    let spec = format!("rules={b}");
    for args in [
        vec!["rules", "show", b],
        vec![
            "compare",
            "--vehicle",
            "sedan",
            "--sc",
            "109s1p",
            "--strategies",
            &spec,
        ],
        vec![
            "simulate",
            "--vehicle",
            "sedan",
            "--sc",
            "109s1p",
            "--strategy",
            &spec,
        ],
    ] {
        let o = hess(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} should fail");
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
        assert!(o.stdout.is_empty(), "{args:?}: output despite the error");
        for n in needles.iter().chain([&"bad.toml"]) {
            assert!(err.contains(n), "{args:?}: `{n}` missing from: {err}");
        }
    }
}

#[test]
fn bad_rules_files_are_named_by_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(extract(dir.path())).unwrap();
    let replace = |from: &str, to: &str| {
        assert!(good.contains(from), "fixture lacks `{from}`");
        good.replacen(from, to, 1)
    };
    // a missing file, and text that is not TOML
    let o = hess(&["rules", "show", "/no/such/rules.toml"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("/no/such/rules.toml") && !err.contains("panicked")
    );
    assert_refused(dir.path(), "this is [not toml", &[]);
    // wrong format version
    assert_refused(
        dir.path(),
        &replace("format = 1", "format = 7"),
        &["key `format`", "7"],
    );
    // unknown key, with its path
    assert_refused(
        dir.path(),
        &replace("[table]\n", "[table]\nthreshold_kw = 3.0\n"),
        &["threshold_kw"],
    );
    // missing key
    let start = good.find("slope = [").unwrap();
    let end = start + good[start..].find("\n]\n").unwrap() + 3;
    let missing = format!("{}{}", &good[..start], &good[end..]);
    assert_refused(dir.path(), &missing, &["slope"]);
    // wrong type
    assert_refused(
        dir.path(),
        &replace("samples = 360", "samples = \"many\""),
        &["source.samples"],
    );
    // edges that do not rise
    assert_refused(
        dir.path(),
        &replace("soc_edges = [0.5, ", "soc_edges = [0.95, "),
        &["table.soc_edges[1]", "rise"],
    );
    // a non-finite coefficient (TOML has nan and inf literals)
    let i = good.find("offset_kw = [\n    [").unwrap() + "offset_kw = [\n    [".len();
    let j = i + good[i..].find(',').unwrap();
    let nan = format!("{}nan{}", &good[..i], &good[j..]);
    assert_refused(dir.path(), &nan, &["table.offset_kw[0][0]", "finite"]);
    // a row too few: the table no longer matches its P_d bands
    let k = good.find("slope = [\n").unwrap() + "slope = [\n".len();
    let row_end = k + good[k..].find('\n').unwrap() + 1;
    let short = format!("{}{}", &good[..k], &good[row_end..]);
    assert_refused(dir.path(), &short, &["table.slope", "rows"]);
    // SoC edges beyond [0, 1]
    assert_refused(
        dir.path(),
        &replace("0.9, 1.0]", "0.9, 1.5]"),
        &["table.soc_edges", "[0, 1]"],
    );
}

/// Issue 22 item 9: finite but absurd values (1e306 kW) were accepted and left the SC idle;
/// `rules show` printed a file's terminal escape codes.
#[test]
fn huge_commands_are_refused_and_rules_show_escapes_control_characters() {
    let dir = tempfile::tempdir().unwrap();
    let good = RulesFile::load(&extract(dir.path())).unwrap();
    let mut r = good.clone();
    r.table.offset_kw[0][0] = 1e306;
    assert_refused(
        dir.path(),
        &toml::to_string(&r).unwrap(),
        &["table.offset_kw[0][0]", "beyond ±10000 kW"],
    );
    let mut r = good.clone();
    r.table.slope[0][0] = 1e306;
    assert_refused(
        dir.path(),
        &toml::to_string(&r).unwrap(),
        &["table.offset_kw[0][0]", "with slope 1e306"],
    );
    let mut r = good.clone();
    r.table.p_d_max_kw[0][0] = 1e7;
    assert_refused(
        dir.path(),
        &toml::to_string(&r).unwrap(),
        &["table.p_d_max_kw[0][0]", "10000000 kW is beyond ±10000 kW"],
    );
    let mut r = good;
    r.source.vehicle = "\u{1b}[2J\u{1b}]0;pwned\u{7}sedan".into();
    let f = dir.path().join("esc.toml");
    std::fs::write(&f, toml::to_string(&r).unwrap()).unwrap();
    let o = hess(&["rules", "show", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        !o.stdout.iter().any(|&b| b == 0x1b || b == 0x07),
        "raw control bytes in the listing"
    );
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(
        text.contains("rules of \\u{1b}[2J\\u{1b}]0;pwned\\u{7}sedan on"),
        "{text}"
    );
}
