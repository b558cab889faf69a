//! Bad-input catalogue, files in and out (issue 10 items 1, 7, 11): `--out` never clobbers
//! what it should not (devices, FIFOs, symlinks, hard links, read-only files, directories) and
//! never leaves its temporary file behind; every input file is read with a size cap; cycle CSV
//! errors name the likely cause and stay short; an IO cause is printed once.
//!
//! These run the `hess` binary as a user would; we usually run as root in containers, where
//! permission bits are not enforced by the kernel, so the read-only case is the one that matters.

mod common;
use common::hess;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// A 20-step cycle: the trace CSV is small and the run instant.
const TINY_CYCLE: &str = "time_s,speed_kmh\n0,0\n1,5\n2,10\n3,15\n4,20\n5,25\n6,30\n7,30\n8,30\n\
9,30\n10,30\n11,25\n12,20\n13,15\n14,10\n15,5\n16,0\n17,0\n18,0\n19,0\n20,0\n";

/// `hess simulate` of the tiny cycle with `--out out`.
fn simulate_to(dir: &Path, out: &Path) -> Output {
    let cycle = dir.join("tiny.csv");
    if !cycle.exists() {
        fs::write(&cycle, TINY_CYCLE).unwrap();
    }
    hess(&[
        "simulate",
        "--vehicle",
        "sedan",
        "--cycle",
        cycle.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

/// The trace CSV hess writes for the tiny cycle (to a fresh regular file).
fn expected_trace() -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("reference.csv");
    let o = simulate_to(dir.path(), &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = fs::read(&out).unwrap();
    assert!(bytes.starts_with(b"k,time_s,"), "not a trace");
    bytes
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit code 1, one `error:` line holding every needle, no panic.
fn assert_error(o: &Output, needles: &[&str]) -> String {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "expected exit 1: {err}");
    assert!(!err.contains("panicked"), "panicked: {err}");
    assert!(err.starts_with("error: "), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` missing from: {err}");
    }
    err
}

/// Names in `dir`, sorted (hidden ones included: that is where a stray temporary file would be).
fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn stray_temporaries(dir: &Path) -> Vec<String> {
    entries(dir)
        .into_iter()
        .filter(|n| n.starts_with(".hess-") || n.starts_with(".tmp"))
        .collect()
}

#[cfg(unix)]
fn mode(p: &Path) -> u32 {
    use std::os::unix::fs::PermissionsExt;
    fs::metadata(p).unwrap().permissions().mode() & 0o7777
}

#[cfg(unix)]
fn set_mode(p: &Path, m: u32) {
    use std::os::unix::fs::PermissionsExt;
    fs::set_permissions(p, fs::Permissions::from_mode(m)).unwrap();
}

// ---- item 1: --out never clobbers what it should not --------------------------------------

#[cfg(unix)]
#[test]
fn out_replaces_a_regular_file_keeping_its_mode_and_leaves_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("trace.csv");
    fs::write(
        &out,
        "an old, longer file that must be fully replaced\n".repeat(100),
    )
    .unwrap();
    set_mode(&out, 0o640);
    let o = simulate_to(dir.path(), &out);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(fs::read(&out).unwrap(), expected_trace());
    assert_eq!(mode(&out), 0o640);
    assert_eq!(entries(dir.path()), ["tiny.csv", "trace.csv"]);
}

#[test]
fn out_creates_a_new_file_and_its_directories() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a/b/trace.csv");
    let o = simulate_to(dir.path(), &out);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(fs::read(&out).unwrap(), expected_trace());
    assert_eq!(entries(&dir.path().join("a/b")), ["trace.csv"]);
}

#[cfg(unix)]
#[test]
fn out_follows_a_symlink_and_keeps_it() {
    let dir = tempfile::tempdir().unwrap();
    fs::create_dir(dir.path().join("data")).unwrap();
    let target = dir.path().join("data/real.csv");
    fs::write(&target, "old").unwrap();
    let link = dir.path().join("link.csv");
    std::os::unix::fs::symlink("data/real.csv", &link).unwrap();
    let o = simulate_to(dir.path(), &link);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(fs::read_link(&link).unwrap(), Path::new("data/real.csv"));
    assert_eq!(fs::read(&target).unwrap(), expected_trace());
    assert_eq!(entries(&dir.path().join("data")), ["real.csv"]);
}

/// The documented choice: a file with several hard links is written in place, so every name sees
/// the new content (as with the shell's `>`), instead of being split off by a rename.
#[cfg(unix)]
#[test]
fn out_writes_through_a_hard_linked_file_so_every_name_sees_it() {
    use std::os::unix::fs::MetadataExt;
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.csv");
    let b = dir.path().join("b.csv");
    fs::write(&a, "old content of the shared inode, longer than nothing").unwrap();
    fs::hard_link(&a, &b).unwrap();
    let ino = fs::metadata(&a).unwrap().ino();
    let o = simulate_to(dir.path(), &a);
    assert!(o.status.success(), "{}", stderr(&o));
    let want = expected_trace();
    assert_eq!(fs::read(&a).unwrap(), want);
    assert_eq!(fs::read(&b).unwrap(), want);
    assert_eq!(fs::metadata(&a).unwrap().ino(), ino);
    assert_eq!(fs::metadata(&a).unwrap().nlink(), 2);
}

/// Mode 0444 is refused even as root (who could write it: the kernel ignores the bits for root).
#[cfg(unix)]
#[test]
fn out_refuses_a_read_only_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("keep.csv");
    fs::write(&out, "precious").unwrap();
    set_mode(&out, 0o444);
    let o = simulate_to(dir.path(), &out);
    assert_error(&o, &[out.to_str().unwrap(), "read-only (mode 0444)"]);
    assert_eq!(fs::read(&out).unwrap(), b"precious");
    assert_eq!(mode(&out), 0o444);
    assert!(stray_temporaries(dir.path()).is_empty());
}

#[test]
fn out_naming_a_directory_or_root_is_an_error_and_leaves_no_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("sub");
    fs::create_dir(&sub).unwrap();
    let o = simulate_to(dir.path(), &sub);
    assert_error(&o, &[sub.to_str().unwrap(), "is a directory"]);
    assert!(
        stray_temporaries(dir.path()).is_empty(),
        "{:?}",
        entries(dir.path())
    );
    assert!(entries(&sub).is_empty());

    let before = stray_temporaries(Path::new("/"));
    let o = simulate_to(dir.path(), Path::new("/"));
    assert_error(&o, &["/: is a directory"]);
    assert_eq!(stray_temporaries(Path::new("/")), before);
}

#[test]
fn out_with_a_256_character_name_fails_without_leaving_a_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("n".repeat(256));
    let o = simulate_to(dir.path(), &out);
    let err = assert_error(&o, &["File name too long"]);
    assert_eq!(err.matches("os error").count(), 1, "{err}");
    assert_eq!(entries(dir.path()), ["tiny.csv"]);
}

#[cfg(unix)]
#[test]
fn out_into_a_fifo_feeds_its_reader_and_keeps_the_fifo() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || fs::read(fifo).unwrap())
    };
    let o = simulate_to(dir.path(), &fifo);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(reader.join().unwrap(), expected_trace());
    assert!(fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
}

/// A character device stays a device. Making one needs root (`mknod`); without it the test says
/// so and checks nothing rather than pretending.
#[cfg(unix)]
#[test]
fn out_to_a_character_device_writes_through_and_keeps_the_device() {
    use std::os::unix::fs::FileTypeExt;
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipped: mknod of a null device needs root");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let dev = dir.path().join("null");
    let c = std::ffi::CString::new(dev.to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path; (1, 3) is the null device on Linux.
    let made = unsafe { libc::mknod(c.as_ptr(), libc::S_IFCHR | 0o666, libc::makedev(1, 3)) };
    if made != 0 {
        eprintln!(
            "skipped: mknod failed ({}), e.g. no CAP_MKNOD in this container",
            std::io::Error::last_os_error()
        );
        return;
    }
    let o = simulate_to(dir.path(), &dev);
    assert!(o.status.success(), "{}", stderr(&o));
    let meta = fs::symlink_metadata(&dev).unwrap();
    assert!(meta.file_type().is_char_device(), "the device was replaced");
    assert_eq!(entries(dir.path()), ["null", "tiny.csv"]);
}

#[cfg(target_os = "linux")]
#[test]
fn out_to_dev_full_is_a_clear_enospc_error() {
    let full = Path::new("/dev/full");
    if !full.exists() {
        eprintln!("skipped: no /dev/full here");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let o = simulate_to(dir.path(), full);
    let err = assert_error(&o, &["/dev/full: cannot write: No space left on device"]);
    assert_eq!(err.matches("os error 28").count(), 1, "{err}");
}

/// `--out /dev/stdout` writes to hess's own stdout (a duplicate of descriptor 1), so with stdout
/// redirected to a file the trace and the summary both land there, neither overwriting the other.
#[cfg(target_os = "linux")]
#[test]
fn out_to_dev_stdout_shares_stdout_even_when_it_is_a_file() {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("tiny.csv"), TINY_CYCLE).unwrap();
    let captured = dir.path().join("stdout.txt");
    let run = |out: &str, stdout: Stdio| {
        Command::new(env!("CARGO_BIN_EXE_hess"))
            .args(["simulate", "--vehicle", "sedan", "--cycle"])
            .arg(dir.path().join("tiny.csv"))
            .args(["--out", out])
            .stdout(stdout)
            .output()
            .unwrap()
    };
    let o = run(
        "/dev/stdout",
        Stdio::from(fs::File::create(&captured).unwrap()),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let got = fs::read(&captured).unwrap();
    let summary = run(dir.path().join("t.csv").to_str().unwrap(), Stdio::piped()).stdout;
    assert!(!summary.is_empty());
    let trace = expected_trace();
    assert_eq!(got.len(), trace.len() + summary.len());
    let at = got
        .windows(trace.len())
        .position(|w| w == trace.as_slice())
        .expect("the trace is in stdout, whole");
    let mut rest = got[..at].to_vec();
    rest.extend_from_slice(&got[at + trace.len()..]);
    assert_eq!(rest, summary);
    assert!(fs::metadata(&captured).unwrap().is_file());
}

/// The weights blob writer shares the output rules (here: a symlink and a read-only file).
#[cfg(unix)]
#[test]
fn weights_blob_writer_follows_symlinks_and_refuses_read_only_files() {
    use controller::weights::Policy;
    let dir = tempfile::tempdir().unwrap();
    let mut p = Box::new(Policy::ZERO);
    p.meta.norm.p_d_std_w = 100.0;
    p.meta.action_scale_w = 1000.0;
    let real = dir.path().join("real.bin");
    fs::write(&real, "old").unwrap();
    let link = dir.path().join("w.bin");
    std::os::unix::fs::symlink("real.bin", &link).unwrap();
    hess::io::weights::write_blob(&link, &p).unwrap();
    assert!(fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(*hess::io::weights::read_blob(&real).unwrap(), *p);
    set_mode(&real, 0o400);
    let e = format!(
        "{:#}",
        hess::io::weights::write_blob(&link, &p).unwrap_err()
    );
    assert!(
        e.contains("w.bin") && e.contains("read-only (mode 0400)"),
        "{e}"
    );
    assert_eq!(entries(dir.path()), ["real.bin", "w.bin"]);
}

// ---- item 7: every input file is read with a size cap --------------------------------------

#[cfg(unix)]
#[test]
fn endless_inputs_stop_at_their_cap() {
    let dir = tempfile::tempdir().unwrap();
    let cycle = dir.path().join("tiny.csv");
    fs::write(&cycle, TINY_CYCLE).unwrap();
    let cases: [(&[&str], &str); 4] = [
        (
            &["simulate", "--vehicle", "/dev/zero"],
            "/dev/zero: file is larger than 1048576 bytes, the limit for a preset file",
        ),
        (
            &["simulate", "--vehicle", "sedan", "--cycle", "/dev/zero"],
            "/dev/zero: file is larger than 67108864 bytes, the limit for a cycle file",
        ),
        (
            &[
                "sil",
                "--vehicle",
                "sedan",
                "--cycle",
                cycle.to_str().unwrap(),
                "--weights",
                "/dev/zero",
            ],
            "/dev/zero: file is larger than",
        ),
        (
            &["weights", "inspect", "/dev/zero"],
            "the limit for a weights blob",
        ),
    ];
    for (args, needle) in cases {
        let t = std::time::Instant::now();
        assert_error(&hess(args), &[needle]);
        assert!(
            t.elapsed().as_secs() < 20,
            "{args:?} took {:?}",
            t.elapsed()
        );
    }
}

#[test]
fn a_weights_json_file_is_capped_too() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("w.json");
    let f = fs::File::create(&json).unwrap();
    // Sparse: one byte over the cap, no disk used.
    f.set_len(hess::io::weights::MAX_JSON_BYTES + 1).unwrap();
    drop(f);
    let out = dir.path().join("w.bin");
    let o = hess(&[
        "weights",
        "from-json",
        json.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_error(&o, &["w.json: file is larger than", "weights JSON file"]);
    assert!(!out.exists());
}

// ---- item 11: errors that name the likely cause, stay short, print a cause once ------------

fn cycle_error(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    fs::write(&path, text).unwrap();
    let o = hess(&[
        "simulate",
        "--vehicle",
        "sedan",
        "--cycle",
        path.to_str().unwrap(),
    ]);
    let err = assert_error(&o, &[path.to_str().unwrap()]);
    assert_eq!(err.lines().count(), 1, "{err}");
    err
}

#[test]
fn european_excel_csv_is_named_as_such() {
    let dir = tempfile::tempdir().unwrap();
    let err = cycle_error(
        dir.path(),
        "excel.csv",
        "time_s;speed_kmh\r\n0;0\r\n1;3,6\r\n2;7,2\r\n",
    );
    assert!(
        err.contains("excel.csv:1: bad header: looks like a ';'-separated file with decimal commas; hess needs ',' separators and '.' decimals"),
        "{err}"
    );
    let err = cycle_error(dir.path(), "semi.csv", "time_s;speed_kmh\n0;0\n1;3\n");
    assert!(err.contains("looks like a ';'-separated file;"), "{err}");
}

#[test]
fn trailing_empty_column_and_header_case_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let err = cycle_error(dir.path(), "t1.csv", "time_s,speed_kmh,\n0,0,\n1,3,\n");
    assert!(
        err.contains("t1.csv:1: bad header: the header ends with an empty column (a trailing ',')"),
        "{err}"
    );
    let err = cycle_error(dir.path(), "t2.csv", "time_s,speed_kmh\n0,0,\n1,3,\n");
    assert!(
        err.contains("t2.csv:2: row has 3 fields, the header has 2; the extra fields are empty"),
        "{err}"
    );
    let err = cycle_error(dir.path(), "case.csv", "Time_s,speed_kmh\n0,0\n1,3\n");
    assert!(
        err.contains("unknown column 'Time_s' (did you mean 'time_s'?"),
        "{err}"
    );
}

#[test]
fn an_unbalanced_quote_does_not_put_the_file_in_the_message() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("time_s,speed_kmh\n0,0\n1,\"5\n");
    for t in 2..3000 {
        text.push_str(&format!("{t},5\n"));
    }
    assert!(text.len() > 15_000);
    let err = cycle_error(dir.path(), "quote.csv", &text);
    assert!(
        err.contains("quote.csv:3: speed_kmh: cannot read '5"),
        "{err}"
    );
    assert!(err.contains("an unbalanced '\"'?"), "{err}");
    assert!(err.len() < 400, "{} bytes: {err}", err.len());
}

#[test]
fn huge_values_are_printed_as_written() {
    let dir = tempfile::tempdir().unwrap();
    let err = cycle_error(dir.path(), "big.csv", "time_s,speed_kmh\n0,0\n1,1e308\n");
    assert!(
        err.contains("big.csv:3: speed_kmh = 1e308 exceeds the sanity limit"),
        "{err}"
    );
    let o = hess(&["cycle", "mine", "--kind", "uphill", "--grade-pct", "1e308"]);
    let err = assert_error(&o, &["grade_pct = 1e308:"]);
    assert!(!err.contains("0000000000"), "{err}");
}

/// An IO error's cause appears once ("Is a directory (os error 21)", not twice), for every kind
/// of input and for an output.
#[test]
fn io_causes_are_printed_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let missing: PathBuf = dir.path().join("missing.toml");
    let cases: [Vec<&str>; 5] = [
        vec!["simulate", "--vehicle", d],
        vec!["simulate", "--vehicle", missing.to_str().unwrap()],
        vec!["simulate", "--vehicle", "sedan", "--cycle", d],
        vec!["weights", "inspect", d],
        vec!["simulate", "--vehicle", "sedan", "--out", d],
    ];
    for args in cases {
        let err = assert_error(&hess(&args), &[d]);
        assert!(err.matches("os error").count() <= 1, "{args:?}: {err}");
        let first = err.lines().next().unwrap();
        for cause in [
            "Is a directory",
            "No such file or directory",
            "is a directory",
        ] {
            assert!(first.matches(cause).count() <= 1, "{args:?}: {err}");
        }
    }
}
