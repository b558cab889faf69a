//! Bad-input catalogue for cycle files (MODEL.md §1): every malformed file gives a clear error
//! that starts with `file:line:` and says what is wrong — never a panic, never a silent default.
//! The fixtures live in `host-sim/tests/fixtures/cycles/`; the huge-file cases are written at test time.

use hess::cycle::{Cycle, CycleError, CycleSource, MAX_FILE_BYTES, MAX_ROWS};
use std::path::PathBuf;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/cycles")
        .join(name)
}

/// Loads a fixture, expecting an error whose message starts with `path:line:` and contains
/// `phrase`.
fn expect_error(name: &str, line: u64, phrase: &str) -> CycleError {
    let path = fixture(name);
    let err = match Cycle::load(path.to_str().unwrap()) {
        Ok(c) => panic!("{name}: accepted a bad file ({} steps)", c.steps()),
        Err(e) => e,
    };
    let msg = err.to_string();
    let prefix = format!("{}:{line}: ", path.display());
    assert!(
        msg.starts_with(&prefix),
        "{name}: '{msg}' does not start with '{prefix}'"
    );
    assert!(
        msg.contains(phrase),
        "{name}: '{msg}' does not mention '{phrase}'"
    );
    err
}

#[test]
fn catalogue_of_malformed_files() {
    // (fixture, line of the problem, phrase the message must contain)
    let cases: &[(&str, u64, &str)] = &[
        ("empty.csv", 1, "empty file"),
        (
            "header_only.csv",
            2,
            "only 0 data row(s); a cycle needs at least 2",
        ),
        ("one_row.csv", 3, "only 1 data row(s)"),
        ("no_header.csv", 1, "the first line is data"),
        ("missing_speed.csv", 1, "missing column 'speed_kmh'"),
        ("unknown_column.csv", 1, "unknown column 'slope'"),
        (
            "duplicate_column.csv",
            1,
            "column 'speed_kmh' appears twice",
        ),
        (
            "malformed_number.csv",
            3,
            "speed_kmh: cannot read 'abc' as a number",
        ),
        (
            "empty_speed_cell.csv",
            3,
            "speed_kmh: cannot read '' as a number",
        ),
        (
            "wrong_column_count.csv",
            3,
            "row has 3 fields, the header has 2",
        ),
        (
            "too_few_columns.csv",
            3,
            "row has 2 fields, the header has 3",
        ),
        ("time_not_zero.csv", 2, "time_s is 1 but 0 was expected"),
        ("non_monotonic.csv", 5, "time_s is 1 but 3 was expected"),
        ("time_gap.csv", 4, "time_s is 3 but 2 was expected"),
        ("fractional_time.csv", 3, "time_s is 0.5 but 1 was expected"),
        ("nan_speed.csv", 4, "speed_kmh is NaN"),
        ("inf_speed.csv", 3, "speed_kmh is inf"),
        ("negative_speed.csv", 4, "speed_kmh = -3 is negative"),
        (
            "too_fast.csv",
            3,
            "speed_kmh = 600 exceeds the sanity limit of 500 km/h",
        ),
        (
            "steep_grade.csv",
            3,
            "grade_pct = 45: |grade| must be at most 40 %",
        ),
        (
            "steep_downgrade.csv",
            3,
            "grade_pct = -40.5: |grade| must be at most 40 %",
        ),
        ("nan_grade.csv", 2, "grade_pct is NaN"),
        ("negative_payload.csv", 3, "payload_kg = -1 is negative"),
        ("inf_payload.csv", 4, "payload_kg is -inf"),
        ("not_utf8.csv", 3, "not valid UTF-8"),
    ];
    for &(name, line, phrase) in cases {
        expect_error(name, line, phrase);
    }
}

#[test]
fn errors_are_typed_for_callers() {
    assert!(matches!(
        expect_error("nan_speed.csv", 4, "NaN"),
        CycleError::Value {
            line: 4,
            column: "speed_kmh",
            ..
        }
    ));
    assert!(matches!(
        expect_error("non_monotonic.csv", 5, "time_s"),
        CycleError::Time {
            line: 5,
            expected: 3,
            ..
        }
    ));
}

#[test]
fn a_good_file_with_every_column_loads() {
    let path = fixture("good_full.csv");
    let c = Cycle::load(path.to_str().unwrap()).unwrap();
    assert_eq!(c.name, "good_full");
    assert_eq!(c.source, CycleSource::File(path));
    assert_eq!(c.steps(), 3);
    assert_eq!(c.grade_pct, vec![2.0, 2.0, -1.5, 0.0]);
    assert_eq!(
        c.payload_kg,
        vec![Some(1000.0), Some(1000.0), None, Some(0.0)]
    );
}

#[test]
fn unknown_names_and_missing_files() {
    let msg = Cycle::load("cltc").unwrap_err().to_string();
    assert!(msg.contains("'cltc' is neither a built-in cycle"), "{msg}");
    for name in Cycle::builtin_names() {
        assert!(msg.contains(name), "{msg} lacks {name}");
    }
    let msg = Cycle::builtin("chtc_b").unwrap_err().to_string();
    assert!(msg.contains("unknown built-in cycle 'chtc_b'") && msg.contains("china_city_bus"));
    let missing = fixture("does_not_exist.csv");
    let msg = Cycle::load(missing.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        msg.starts_with(&format!("{}: cannot read", missing.display())),
        "{msg}"
    );
}

#[test]
fn huge_file_is_refused_without_reading_it_whole() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("cycles_bad_input");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("huge.csv");
    let file = std::fs::File::create(&path).unwrap();
    // A sparse file one byte over the limit: costs no disk, and reading it whole would be the bug.
    file.set_len(MAX_FILE_BYTES + 1).unwrap();
    drop(file);
    let msg = Cycle::load(path.to_str().unwrap()).unwrap_err().to_string();
    std::fs::remove_file(&path).unwrap();
    assert!(
        msg.starts_with(&format!("{}: file is larger than", path.display())),
        "{msg}"
    );
}

/// The full one-million-row case takes several seconds in a debug build, so it is ignored by
/// default (CI runs it with --include-ignored); the limit logic itself is unit-tested in
/// `cycle/mod.rs` with a small limit.
#[test]
#[ignore = "slow (builds and parses a 1,000,001-row cycle); CI runs it with --include-ignored"]
fn too_many_rows_is_an_error_at_the_first_row_past_the_limit() {
    use std::fmt::Write;
    let mut text = String::from("time_s,speed_kmh\n");
    for t in 0..=MAX_ROWS {
        let _ = writeln!(text, "{t},1");
    }
    let msg = Cycle::from_csv_str("big.csv", &text, CycleSource::Generated)
        .unwrap_err()
        .to_string();
    // Header on line 1, row index MAX_ROWS (the first one too many) on line MAX_ROWS + 2.
    assert!(
        msg.starts_with(&format!(
            "big.csv:{}: more than {MAX_ROWS} data rows",
            MAX_ROWS + 2
        )),
        "{msg}"
    );
}

#[test]
fn arbitrary_bytes_never_panic() {
    // A deterministic xorshift stream of short CSV-ish texts: every outcome is Ok or Err.
    let alphabet = b"0123456789.,-+eEnaiNfty_smkhpgdl\n\r \"";
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for _ in 0..2000 {
        let len = (next() % 80) as usize;
        let mut text = String::from(if next() % 2 == 0 {
            "time_s,speed_kmh\n"
        } else {
            ""
        });
        for _ in 0..len {
            text.push(alphabet[(next() % alphabet.len() as u64) as usize] as char);
        }
        if let Ok(c) = Cycle::from_csv_str("fuzz.csv", &text, CycleSource::Generated) {
            assert!(c.steps() >= 1);
            assert!(c.speed_kmh.iter().all(|v| v.is_finite() && *v >= 0.0));
            let _ = c.stats();
        }
    }
}
