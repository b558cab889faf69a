//! The documentation against the code, so neither can drift from the other:
//! - `docs/MODEL.md` has every section §1–§15 that the code cites, and every "MODEL.md §N" in the
//!   code, the presets and the READMEs names a section that exists;
//! - every relative link in `README.md`, `docs/*.md` and the crates' READMEs points to an existing
//!   file, a linked Rust item (`` [`Type::fn`](file.rs) ``) is defined in that file, and an anchor
//!   (`#x`, `PAGE.md#x`) names a heading of its page;
//! - every generated block of the README and of the docs pages names a reproduce file, lives in
//!   one page only, and sits in a page `hess reproduce --readme README.md` rewrites (the README
//!   or a page it links);
//! - the README is a landing page (at most 250 lines) whose set-up block is the two commands,
//!   the second the test command `.ci/run` runs; the study file format in `docs/STUDIES.md` is
//!   the one documented in `study/file.rs`;
//! - every preset key named in `docs/MODEL.md` exists, and a quoted default (`` `key = value` ``)
//!   equals the value in `host-sim/presets/common.toml`;
//! - host-sim's layers use only the layers `docs/ARCHITECTURE.md` allows.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    root.canonicalize().unwrap_or(root)
}

/// `p` relative to the repository, for messages.
fn rel(p: &Path) -> String {
    let root = repo();
    p.strip_prefix(&root).unwrap_or(p).display().to_string()
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Files under `dir` (recursively) whose name ends with one of `exts`.
fn files(dir: &Path, exts: &[&str], out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            if p.file_name().is_some_and(|n| n == "target") {
                continue;
            }
            files(&p, exts, out);
        } else if exts
            .iter()
            .any(|x| p.to_string_lossy().ends_with(&format!(".{x}")))
        {
            out.push(p);
        }
    }
}

/// GitHub's anchor of a Markdown heading.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// (level, text) of every heading outside code blocks.
fn headings(md: &str) -> Vec<(usize, String)> {
    let mut fenced = false;
    let mut out = Vec::new();
    for line in md.lines() {
        if line.starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            continue;
        }
        let level = line.chars().take_while(|&c| c == '#').count();
        if level > 0 && line[level..].starts_with(' ') {
            out.push((level, line[level + 1..].to_string()));
        }
    }
    out
}

/// The section numbers ("3", "10.1") of MODEL.md's headings.
fn model_sections() -> BTreeSet<String> {
    headings(&read(&repo().join("docs/MODEL.md")))
        .into_iter()
        .filter_map(|(_, h)| {
            let num: String = h
                .chars()
                .take_while(|c| c.is_ascii_digit() || *c == '.')
                .collect();
            let num = num.trim_end_matches('.').to_string();
            (!num.is_empty()).then_some(num)
        })
        .collect()
}

#[test]
fn model_md_has_the_cited_section_numbering() {
    let have = model_sections();
    for n in 1..=15 {
        assert!(have.contains(&n.to_string()), "docs/MODEL.md has no §{n}");
    }
}

#[test]
fn every_model_md_citation_names_an_existing_section() {
    let have = model_sections();
    let root = repo();
    let mut all = Vec::new();
    for dir in [
        "host-sim/src",
        "host-sim/tests",
        "host-sim/benches",
        "host-sim/presets",
        "controller",
        "tests",
        "trainer",
        "firmware-example/src",
        "scripts",
    ] {
        files(&root.join(dir), &["rs", "toml", "md"], &mut all);
    }
    files(&root.join("docs"), &["md"], &mut all);
    all.push(root.join("README.md"));
    all.push(root.join("firmware-example/README.md"));
    let mut bad = Vec::new();
    let mut count = 0;
    for f in &all {
        for (i, line) in read(f).lines().enumerate() {
            let Some(at) = line.find("MODEL.md") else {
                continue;
            };
            let rest = &line[at..];
            for part in rest.split('§').skip(1) {
                let num: String = part
                    .chars()
                    .take_while(|c| c.is_ascii_digit() || *c == '.')
                    .collect();
                let num = num.trim_end_matches('.');
                if num.is_empty() {
                    continue;
                }
                count += 1;
                if !have.contains(num) {
                    bad.push(format!("{}:{}: §{num}", rel(f), i + 1));
                }
            }
        }
    }
    assert!(
        count > 100,
        "only {count} citations found: is the scan broken?"
    );
    assert!(
        bad.is_empty(),
        "citations of missing sections:\n{}",
        bad.join("\n")
    );
}

/// `[text](target)` links of a Markdown text, outside code blocks.
fn links(md: &str) -> Vec<(usize, String, String)> {
    let mut out = Vec::new();
    let mut fenced = false;
    for (i, line) in md.lines().enumerate() {
        if line.starts_with("```") {
            fenced = !fenced;
        }
        if fenced {
            continue;
        }
        let mut rest = line;
        while let Some(mid) = rest.find("](") {
            let Some(open) = rest[..mid].rfind('[') else {
                rest = &rest[mid + 2..];
                continue;
            };
            let Some(close) = rest[mid + 2..].find(')') else {
                break;
            };
            let text = rest[open + 1..mid].to_string();
            let target = rest[mid + 2..mid + 2 + close].to_string();
            out.push((i + 1, text, target));
            rest = &rest[mid + 2 + close..];
        }
    }
    out
}

fn is_ident_char(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// `word` occurs in `text` as a whole identifier.
fn has_word(text: &str, word: &str) -> bool {
    text.match_indices(word).any(|(i, _)| {
        let before = text[..i].chars().next_back();
        let after = text[i + word.len()..].chars().next();
        !before.is_some_and(is_ident_char) && !after.is_some_and(is_ident_char)
    })
}

/// `name` is defined in the Rust source `src` (an item, a field or an enum variant).
fn defines(src: &str, name: &str) -> bool {
    let items = [
        "fn",
        "struct",
        "enum",
        "trait",
        "type",
        "const",
        "static",
        "mod",
        "macro_rules!",
    ];
    src.lines().any(|line| {
        let t = line.trim_start();
        let t = t.strip_prefix("pub(crate) ").unwrap_or(t);
        let t = t.strip_prefix("pub(super) ").unwrap_or(t);
        let t = t.strip_prefix("pub ").unwrap_or(t);
        let t = t.strip_prefix("unsafe ").unwrap_or(t);
        items.iter().any(|kw| {
            t.strip_prefix(kw)
                .and_then(|r| r.strip_prefix(' '))
                .and_then(|r| r.strip_prefix(name))
                .is_some_and(|r| !r.starts_with(is_ident_char))
        }) || t
            .strip_prefix(name)
            .is_some_and(|r| r.starts_with([':', ',', '(']) || r.starts_with(" {"))
    })
}

/// The Markdown pages whose links are checked: the README, every `docs/*.md` page and the
/// crates' READMEs.
fn markdown_pages() -> Vec<PathBuf> {
    let root = repo();
    let mut pages = vec![root.join("README.md")];
    let mut docs = Vec::new();
    files(&root.join("docs"), &["md"], &mut docs);
    docs.sort();
    pages.extend(docs);
    for crate_readme in [
        "trainer/README.md",
        "controller/README.md",
        "firmware-example/README.md",
    ] {
        pages.push(root.join(crate_readme));
    }
    pages
}

fn anchors_of(md: &str) -> BTreeSet<String> {
    headings(md).iter().map(|(_, h)| slug(h)).collect()
}

#[test]
fn docs_links_resolve_to_existing_files_items_and_headings() {
    let root = repo();
    let mut bad = Vec::new();
    let mut checked_items = 0;
    let mut checked_links = 0;
    for path in markdown_pages() {
        let name = rel(&path);
        let base = path.parent().unwrap().to_path_buf();
        let md = read(&path);
        let anchors = anchors_of(&md);
        for (line, text, target) in links(&md) {
            let at = format!("{name}:{line}: [{text}]({target})");
            if target.starts_with("http://")
                || target.starts_with("https://")
                || target.starts_with("mailto:")
            {
                continue;
            }
            checked_links += 1;
            if let Some(anchor) = target.strip_prefix('#') {
                if !anchors.contains(anchor) {
                    bad.push(format!("{at}: no such heading"));
                }
                continue;
            }
            let (file, anchor) = match target.split_once('#') {
                Some((f, a)) => (f, Some(a)),
                None => (target.as_str(), None),
            };
            let resolved = base.join(file);
            if !resolved.exists() {
                bad.push(format!("{at}: no such file"));
                continue;
            }
            if !resolved.starts_with(&root)
                && !resolved.canonicalize().is_ok_and(|r| r.starts_with(&root))
            {
                bad.push(format!("{at}: outside the repository"));
                continue;
            }
            if let (Some(anchor), true) = (anchor, file.ends_with(".md")) {
                if !anchors_of(&read(&resolved)).contains(anchor) {
                    bad.push(format!("{at}: {file} has no such heading"));
                }
            }
            let item = text.strip_prefix('`').and_then(|t| t.strip_suffix('`'));
            let (Some(item), true) = (item, file.ends_with(".rs")) else {
                continue;
            };
            if item.ends_with(".rs") {
                continue;
            }
            let src = read(&resolved);
            let segments: Vec<&str> = item.split("::").collect();
            let last = segments[segments.len() - 1];
            checked_items += 1;
            if !defines(&src, last) {
                bad.push(format!("{at}: `{last}` is not defined there"));
            }
            // `Type::item`: the type must be defined or implemented in the same file.
            if segments.len() == 2 && segments[0].starts_with(char::is_uppercase) {
                let ty = segments[0];
                let implemented = src.lines().any(|l| {
                    let t = l.trim_start();
                    (t.starts_with("impl") || t.contains("struct ") || t.contains("enum "))
                        && has_word(t, ty)
                });
                if !implemented {
                    bad.push(format!("{at}: `{ty}` is not defined or implemented there"));
                }
            }
        }
    }
    assert!(
        checked_items > 100 && checked_links > 300,
        "only {checked_items} item links of {checked_links} links checked"
    );
    assert!(bad.is_empty(), "broken links:\n{}", bad.join("\n"));
}

/// The README's and the docs pages' generated blocks are one mechanism: each names a file
/// `hess reproduce` writes, appears in one page only, and sits in a page that
/// `hess reproduce --readme README.md` rewrites, so a stale block anywhere is caught by the slow
/// `reproduce_main_job` the same way.
#[test]
fn generated_blocks_name_reproduce_files_in_pages_the_readme_reaches() {
    use hess::report::readme;
    let root = repo();
    let readme_path = root.join("README.md");
    let reached = readme::pages(&readme_path, &read(&readme_path));
    let mut pages = vec![readme_path.clone()];
    files(&root.join("docs"), &["md"], &mut pages);
    let mut bad = Vec::new();
    let mut seen: Vec<(String, String)> = Vec::new();
    for page in &pages {
        let name = rel(page);
        let md = read(page);
        let blocks = readme::blocks(&md);
        let ends = md
            .lines()
            .filter(|l| l.starts_with("<!-- end generated -->"))
            .count();
        if ends != blocks.len() {
            bad.push(format!(
                "{name}: {} generated blocks but {ends} end markers",
                blocks.len()
            ));
        }
        for b in &blocks {
            if !readme::BLOCK_FILES.contains(&b.as_str()) {
                bad.push(format!(
                    "{name}: block `{b}` is not a reproduce file (report::readme::BLOCK_FILES)"
                ));
            }
            if let Some((_, other)) = seen.iter().find(|(n, _)| n == b) {
                bad.push(format!("{name}: block `{b}` is also in {other}"));
            }
            seen.push((b.clone(), name.clone()));
        }
        if !blocks.is_empty() && !reached.contains(page) {
            bad.push(format!(
                "{name} holds generated blocks but README.md does not link it, so \
                 `hess reproduce --readme README.md` would not update it"
            ));
        }
    }
    assert!(
        seen.len() >= 8,
        "only {} generated blocks found: is the scan broken?",
        seen.len()
    );
    assert!(
        seen.iter()
            .any(|(n, p)| n == "readme_figures.md" && p == "README.md"),
        "the key figures block belongs in README.md (its image paths are relative to it)"
    );
    assert!(bad.is_empty(), "generated blocks:\n{}", bad.join("\n"));
}

/// The README is a landing page, and its set-up block is the two commands of the project's
/// guide: the main job on built-in defaults, then the test command — the one `.ci/run` runs
/// (with the ignored tests added).
#[test]
fn readme_is_a_landing_page_with_the_two_commands_ci_runs() {
    let root = repo();
    let md = read(&root.join("README.md"));
    let lines = md.lines().count();
    assert!(
        lines <= 250,
        "README.md has {lines} lines; the landing page keeps to 250 (move detail to docs/)"
    );
    let setup = md
        .split("\n## Set-up")
        .nth(1)
        .expect("README has a `## Set-up` section");
    let block = setup
        .split("```sh\n")
        .nth(1)
        .and_then(|b| b.split("\n```").next())
        .expect("the set-up section opens with a ```sh block");
    let commands: Vec<&str> = block
        .lines()
        .map(|l| l.split(" #").next().unwrap_or_default().trim())
        .filter(|l| !l.is_empty())
        .collect();
    assert_eq!(commands.len(), 2, "set-up is two commands: {commands:?}");
    assert!(
        commands[0].starts_with("cargo run --release -p host-sim --bin hess -- reproduce"),
        "the first runs the main job: {}",
        commands[0]
    );
    let test = commands[1];
    assert!(
        test.starts_with("cargo test"),
        "the second runs the tests: {test}"
    );
    let ci = read(&root.join(".ci/run"));
    let want = format!("{test} -- --include-ignored");
    assert!(
        ci.lines().any(|l| l.trim() == want),
        ".ci/run does not run the README's test command `{want}`"
    );
}

#[test]
fn study_file_format_in_docs_equals_the_module_doc() {
    let root = repo();
    let module: String = read(&root.join("host-sim/src/study/file.rs"))
        .lines()
        .take_while(|l| l.starts_with("//!"))
        .map(|l| {
            l.strip_prefix("//! ")
                .unwrap_or(l.trim_start_matches("//!"))
        })
        .collect::<Vec<_>>()
        .join("\n");
    let toml_block = |s: &str| -> String {
        s.split("```toml\n")
            .nth(1)
            .and_then(|b| b.split("\n```").next())
            .unwrap_or_default()
            .to_string()
    };
    let doc = toml_block(&module);
    assert!(
        doc.contains("[[scenario]]"),
        "file.rs lost its format block"
    );
    assert_eq!(
        toml_block(&read(&root.join("docs/STUDIES.md"))),
        doc,
        "docs/STUDIES.md's study file format differs from host-sim/src/study/file.rs's"
    );
}

const PRESET_SECTIONS: [&str; 13] = [
    "constants",
    "powertrain",
    "battery_cell",
    "sc_cell",
    "dcdc",
    "aging",
    "prices",
    "sizing",
    "dp",
    "feasibility",
    "vehicle",
    "motor",
    "battery",
];

/// The value at `key` (`a.b`, `a.b[].c` for every element of an array of tables) in `t`.
fn lookup(t: &toml::Table, key: &str) -> Vec<toml::Value> {
    let mut cur = vec![toml::Value::Table(t.clone())];
    for seg in key.split('.') {
        let (name, each) = match seg.strip_suffix("[]") {
            Some(n) => (n, true),
            None => (seg, false),
        };
        let mut next = Vec::new();
        for v in &cur {
            let Some(x) = v.as_table().and_then(|t| t.get(name)) else {
                continue;
            };
            match (each, x) {
                (true, toml::Value::Array(a)) => next.extend(a.iter().cloned()),
                (true, _) => {}
                (false, x) => next.push(x.clone()),
            }
        }
        cur = next;
    }
    cur
}

#[test]
fn preset_keys_and_defaults_in_model_md_exist() {
    let root = repo();
    let parse = |f: &str| -> toml::Table {
        toml::from_str(&read(&root.join("host-sim/presets").join(f))).unwrap()
    };
    let common = parse("common.toml");
    let vehicles: Vec<toml::Table> = ["sedan.toml", "suv.toml", "bus.toml", "truck.toml"]
        .iter()
        .map(|f| parse(f))
        .collect();
    let md = read(&root.join("docs/MODEL.md"));
    let mut bad = Vec::new();
    let (mut keys, mut values) = (0, 0);
    for (i, span) in md.split('`').enumerate().filter(|(i, _)| i % 2 == 1) {
        let (key, value) = match span.split_once(" = ") {
            Some((k, v)) => (k.trim(), Some(v.trim())),
            None => (span.trim(), None),
        };
        let Some((section, _)) = key.split_once('.') else {
            continue;
        };
        let is_key = PRESET_SECTIONS.contains(&section)
            && key
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || "_.[]".contains(c))
            && ![".rs", ".toml", ".md", ".csv"]
                .iter()
                .any(|x| key.ends_with(x));
        if !is_key {
            continue;
        }
        keys += 1;
        let in_common = lookup(&common, key);
        let in_all_vehicles = vehicles.iter().all(|v| !lookup(v, key).is_empty());
        if in_common.is_empty() && !in_all_vehicles {
            bad.push(format!("span {i}: `{key}` is not a preset key"));
            continue;
        }
        if let Some(v) = value {
            values += 1;
            let quoted: toml::Table = toml::from_str(&format!("x = {v}"))
                .unwrap_or_else(|e| panic!("`{span}`: value does not parse: {e}"));
            if in_common.is_empty() || in_common.iter().any(|c| Some(c) != quoted.get("x")) {
                bad.push(format!(
                    "`{span}`: common.toml has {in_common:?}, not the quoted default"
                ));
            }
        }
    }
    assert!(
        keys > 80 && values > 30,
        "only {keys} keys / {values} defaults found"
    );
    assert!(bad.is_empty(), "MODEL.md vs presets:\n{}", bad.join("\n"));
}

/// The layer table of docs/ARCHITECTURE.md: each top-level module of the library and the
/// modules it may use (`io` is usable everywhere).
const LAYERS: [(&str, &[&str]); 14] = [
    ("io", &[]),
    ("config", &["io"]),
    ("cycle", &["io"]),
    ("paper", &["io"]),
    ("vehicle", &["io", "config", "cycle"]),
    ("plant", &["io", "config"]),
    (
        "sim",
        &["io", "config", "cycle", "paper", "vehicle", "plant"],
    ),
    (
        "dp",
        &["io", "config", "cycle", "paper", "vehicle", "plant", "sim"],
    ),
    (
        "ems",
        &[
            "io", "config", "cycle", "paper", "vehicle", "plant", "sim", "dp",
        ],
    ),
    (
        "sizing",
        &[
            "io", "config", "cycle", "paper", "vehicle", "plant", "sim", "dp", "ems",
        ],
    ),
    (
        "study",
        &[
            "io", "config", "cycle", "paper", "vehicle", "plant", "sim", "dp", "ems", "sizing",
        ],
    ),
    (
        "feasibility",
        &[
            "io", "config", "cycle", "paper", "vehicle", "plant", "sim", "dp", "ems", "sizing",
            "study",
        ],
    ),
    (
        "report",
        &[
            "io",
            "config",
            "cycle",
            "paper",
            "vehicle",
            "plant",
            "sim",
            "dp",
            "ems",
            "sizing",
            "feasibility",
            "study",
        ],
    ),
    (
        "api",
        &[
            "io",
            "config",
            "cycle",
            "paper",
            "vehicle",
            "plant",
            "sim",
            "dp",
            "ems",
            "sizing",
            "feasibility",
            "study",
            "report",
        ],
    ),
];

#[test]
fn host_sim_layers_use_only_the_layers_architecture_md_allows() {
    let src = repo().join("host-sim/src");
    let lib = read(&src.join("lib.rs"));
    let mut bad = Vec::new();
    for line in lib.lines() {
        let Some(m) = line.trim().strip_prefix("pub mod ") else {
            continue;
        };
        let module = m.trim_end_matches(';');
        let Some((_, allowed)) = LAYERS.iter().find(|(n, _)| *n == module) else {
            bad.push(format!(
                "module `{module}` is not in the layer table (docs/ARCHITECTURE.md and this test)"
            ));
            continue;
        };
        let mut sources = Vec::new();
        let dir = src.join(module);
        if dir.is_dir() {
            files(&dir, &["rs"], &mut sources);
        } else {
            sources.push(src.join(format!("{module}.rs")));
        }
        for f in sources {
            for (i, line) in read(&f).lines().enumerate() {
                if line.trim_start().starts_with("//") {
                    continue;
                }
                for (at, _) in line.match_indices("crate::") {
                    let used: String = line[at + 7..]
                        .chars()
                        .take_while(|&c| is_ident_char(c))
                        .collect();
                    if used != module && !allowed.contains(&used.as_str()) {
                        bad.push(format!("{}:{}: `{module}` uses `{used}`", rel(&f), i + 1));
                    }
                }
            }
        }
    }
    assert!(bad.is_empty(), "layer violations:\n{}", bad.join("\n"));
}

/// The test map of docs/ARCHITECTURE.md ("Where tests live") is true: in each row that links a
/// test folder, every `name.rs` it lists is a file of that folder, and every integration-test
/// file of `host-sim/tests/` and `tests/tests/` is listed.
#[test]
fn architecture_test_map_lists_the_test_files_where_they_are() {
    let root = repo();
    let md = read(&root.join("docs/ARCHITECTURE.md"));
    let map = md
        .split("## Where tests live")
        .nth(1)
        .expect("ARCHITECTURE.md has a `## Where tests live` section");
    let mut bad = Vec::new();
    let mut listed: BTreeSet<PathBuf> = BTreeSet::new();
    for row in map.lines().filter(|l| l.starts_with('|')) {
        let Some((_, _, dir)) = links(row)
            .into_iter()
            .find(|(_, _, t)| t.ends_with("/tests") || t.ends_with("/benches"))
        else {
            continue;
        };
        let dir = root.join("docs").join(&dir);
        for (i, span) in row.split('`').enumerate() {
            if i % 2 == 0 || !span.ends_with(".rs") || span.contains('/') {
                continue;
            }
            let p = dir.join(span);
            if !p.is_file() {
                bad.push(format!("`{span}` is not in {}", rel(&dir)));
            }
            listed.insert(p.canonicalize().unwrap_or(p));
        }
    }
    for dir in ["host-sim/tests", "tests/tests"] {
        for e in std::fs::read_dir(root.join(dir)).unwrap().flatten() {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "rs") && !listed.contains(&p) {
                bad.push(format!("{} is not in the test map", rel(&p)));
            }
        }
    }
    assert!(
        listed.len() > 30,
        "only {} files listed: is the scan broken?",
        listed.len()
    );
    assert!(
        bad.is_empty(),
        "docs/ARCHITECTURE.md test map:\n{}",
        bad.join("\n")
    );
}
