//! README's commands run as written (issue 24 item 4): every line of README.md's `sh` blocks
//! but the `cargo` ones (the two set-up commands are what CI runs, `cargo install` is that build
//! again), in order, through `sh -c` with the built `hess` first on the
//! PATH, in a fresh directory holding what a checkout has beside it (`policies/`, `studies/`,
//! `firmware-example/config/`) and a fresh `$HOME`. Each must exit 0 with nothing on stderr that
//! says `error`. What the README leaves to the reader is stated here once:
//! - optional parts written `[--flag …]` are dropped (the command as first run);
//! - `my-sedan.toml` is a user preset (`base = "sedan"`), `my.bin` a user's bus policy (the
//!   shipped bus specialist copied under that name, with its JSON);
//! - three commands are left to the slow tests that run the same work, because each takes minutes
//!   here: `hess size --paper` and `hess reproduce` (`cli.rs::reproduce_main_job` runs the paper
//!   sweep and the whole reproduction) and `hess feasibility --paper --era all`
//!   (`feasibility.rs::paper_all_eras`).

mod common;
use common::repo;
use std::path::Path;
use std::process::Command;

/// Lines of README.md's `sh` blocks but comments, blanks and `cargo` lines, comments stripped.
fn readme_hess_lines() -> Vec<String> {
    let text = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let mut out = Vec::new();
    let mut in_sh = false;
    for line in text.lines() {
        if line.starts_with("```") {
            in_sh = !in_sh && line.trim() == "```sh";
            continue;
        }
        let skip = line.is_empty() || line.starts_with('#') || line.starts_with("cargo ");
        if in_sh && !skip {
            let cmd = match line.find("  #") {
                Some(i) => &line[..i],
                None => line,
            };
            out.push(cmd.trim_end().to_string());
        }
    }
    out
}

/// `cmd` with its optional `[--…]` groups dropped.
fn without_optional(cmd: &str) -> String {
    let mut s = cmd.to_string();
    while let Some(i) = s.find(" [--") {
        let Some(j) = s[i..].find(']') else { break };
        s.replace_range(i..i + j + 1, "");
    }
    s
}

/// Left to the slow tests named in the module doc.
const LEFT_TO_SLOW_TESTS: &[&str] = &[
    "hess size --paper",
    "hess reproduce",
    "hess feasibility --paper --era all",
];

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dst = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &dst);
        } else {
            std::fs::copy(e.path(), dst).unwrap();
        }
    }
}

#[test]
fn the_readme_parses_into_commands() {
    let lines = readme_hess_lines();
    assert!(lines.len() >= 25, "{lines:#?}");
    assert_eq!(
        without_optional("hess study run s.toml --out r [--shard K/N]"),
        "hess study run s.toml --out r"
    );
    for skip in LEFT_TO_SLOW_TESTS {
        assert!(
            lines.iter().any(|l| l.starts_with(skip)),
            "README no longer has `{skip}`: drop it from LEFT_TO_SLOW_TESTS"
        );
    }
}

#[test]
#[ignore = "slow: runs README's commands (about 15 s)"]
fn every_readme_command_runs_as_written() {
    let dir = tempfile::tempdir().unwrap();
    let work = dir.path().join("work");
    let home = dir.path().join("home");
    std::fs::create_dir_all(&home).unwrap();
    copy_dir(&repo().join("policies"), &work.join("policies"));
    copy_dir(&repo().join("studies"), &work.join("studies"));
    copy_dir(
        &repo().join("firmware-example/config"),
        &work.join("firmware-example/config"),
    );
    std::fs::write(
        work.join("my-sedan.toml"),
        "base = \"sedan\"\nname = \"my-sedan\"\n",
    )
    .unwrap();
    for ext in ["bin", "json"] {
        std::fs::copy(
            repo().join(format!("policies/drl-bc/bus-china_city_bus-166s1p.{ext}")),
            work.join(format!("my.{ext}")),
        )
        .unwrap();
    }
    let bin = Path::new(env!("CARGO_BIN_EXE_hess")).parent().unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let mut ran = 0;
    for line in readme_hess_lines() {
        if LEFT_TO_SLOW_TESTS.iter().any(|s| line.starts_with(s)) {
            continue;
        }
        let cmd = without_optional(&line);
        let t0 = std::time::Instant::now();
        let o = Command::new("sh")
            .arg("-c")
            .arg(&cmd)
            .current_dir(&work)
            .env("PATH", &path)
            .env("HOME", &home)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            o.status.success() && !err.to_lowercase().contains("error"),
            "README command `{cmd}` failed ({}):\n{err}",
            o.status
        );
        eprintln!("ok {:>6.1} s  {cmd}", t0.elapsed().as_secs_f64());
        ran += 1;
    }
    assert!(ran >= 25, "only {ran} commands ran");
}
