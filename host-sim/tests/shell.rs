//! `hess completions SHELL` and `hess man`: generated from the clap definitions, so they list
//! every command and option the binary has; the bash script really completes, and the man pages
//! render.

mod common;
use common::{hess, ok_stdout};
use std::process::{Command, Stdio};

/// Every top-level command, from `hess --help`.
fn commands() -> Vec<String> {
    let help = ok_stdout(&["--help"]);
    help.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(str::to_owned))
        .filter(|c| c != "help")
        .collect()
}

#[test]
fn bash_completion_completes_commands_and_options() {
    let script = ok_stdout(&["completions", "bash"]);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("hess.bash");
    std::fs::write(&file, &script).unwrap();
    // what bash offers after `hess fea<TAB>` and `hess feasibility --pol<TAB>`
    let complete = |words: &str, cword: usize| -> String {
        let o = Command::new("bash")
            .arg("-c")
            .arg(format!(
                // as bash calls a completion function: command, current word, previous word
                "source {}; COMP_WORDS=({words}); COMP_CWORD={cword}; \
                 _hess hess \"${{COMP_WORDS[COMP_CWORD]}}\" \"${{COMP_WORDS[COMP_CWORD-1]}}\"; \
                 echo \"${{COMPREPLY[@]}}\"",
                file.display()
            ))
            .output()
            .expect("run bash");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    assert_eq!(complete("hess fea", 1).trim(), "feasibility");
    assert!(
        complete("hess feasibility --pol", 2).contains("--policies"),
        "--policies"
    );
    let all = complete("hess ''", 1);
    for c in commands() {
        assert!(
            all.split_whitespace().any(|w| w == c),
            "`{c}` missing: {all}"
        );
    }
}

#[test]
fn every_shell_gets_a_script_and_a_bad_shell_is_an_error() {
    for shell in ["zsh", "fish", "elvish", "powershell"] {
        let s = ok_stdout(&["completions", shell]);
        assert!(
            s.contains("feasibility") && s.contains("--policies"),
            "{shell}"
        );
    }
    let o = hess(&["completions", "tcsh"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("tcsh") && err.contains("bash"), "{err}");
}

#[test]
fn man_pages_list_every_command_and_render() {
    let page = ok_stdout(&["man"]);
    assert!(
        page.contains(".TH hess 1"),
        "{}",
        &page[..200.min(page.len())]
    );
    for c in commands() {
        // roff writes a hyphen as `\-`
        assert!(
            page.contains(&c.replace('-', "\\-")),
            "`{c}` missing from hess.1"
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let listed = ok_stdout(&["man", "--dir", dir.path().to_str().unwrap()]);
    for c in commands() {
        let f = dir.path().join(format!("hess-{c}.1"));
        assert!(f.is_file(), "{}: {listed}", f.display());
    }
    let feas = std::fs::read_to_string(dir.path().join("hess-feasibility.1")).unwrap();
    assert!(feas.contains("policies"), "{feas}");
    // groff renders it without a warning (where groff is installed)
    let Ok(mut groff) = Command::new("groff")
        .args(["-k", "-man", "-Tutf8", "-ww", "-z"]) // -k: preconv, as man(1) runs it
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
    else {
        eprintln!("groff not installed: rendering not checked");
        return;
    };
    use std::io::Write as _;
    groff
        .stdin
        .take()
        .unwrap()
        .write_all(feas.as_bytes())
        .unwrap();
    let o = groff.wait_with_output().unwrap();
    assert!(o.status.success());
    assert_eq!(String::from_utf8_lossy(&o.stderr), "", "groff warnings");
}
