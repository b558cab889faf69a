//! The README's and the docs' result tables are generated, not typed: each block between
//! `<!-- generated: NAME.md -->` and `<!-- end generated -->` holds the body of the file
//! `NAME.md` that `hess reproduce` writes (its `## ` title line dropped, the page has its own
//! heading). The blocks live in the README and in the Markdown pages it links
//! ([`pages`]: `docs/RESULTS.md`, …). `hess reproduce --readme README.md` rewrites the blocks of
//! all of them ([`update`]); a test compares them with a fresh `reproduce` ([`stale_pages`]), so
//! neither the README nor a docs page can go stale.

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// The key figures the README shows (issue 21, item 5): the reproduce SVG and its caption. They
/// are copied to `docs/img/` beside the README by `hess reproduce --readme`, listed by the
/// generated block `readme_figures.md`, and checked for staleness with the blocks.
pub const FIGURES: [(&str, &str); 4] = [
    (
        "fig9_sedan_cltc_p.svg",
        "Fig. 9: DRL-BC beside the DP, Sedan CLTC-P",
    ),
    (
        "fig11_cost_split.svg",
        "Fig. 11: operation-cost split per strategy",
    ),
    (
        "fig13_bubble.svg",
        "Fig. 13: SC cost share against operation-cost reduction per era",
    ),
    (
        "fig17_sc-density.svg",
        "Fig. 17: sensitivity to the SC energy density",
    ),
];

/// Every reproduce Markdown file a README or docs page may embed as a generated block (the docs
/// test checks each page's blocks against this list; the slow reproduce test that `reproduce`
/// writes every one).
pub const BLOCK_FILES: [&str; 14] = [
    "readme_figures.md",
    "battery_only.md",
    "table4_physicals.md",
    "dp_tab_comp.md",
    "size_selection.md",
    "strategies_tab_comp.md",
    "feasibility_recommendations.md",
    "feasibility_scores.md",
    "feasibility_payback.md",
    "feasibility_paper.md",
    "policies_specialists.md",
    "policies_specialists_summary.md",
    "policies_general.md",
    "policies_general_summary.md",
];

/// Where the README's figures live, relative to the README's directory.
pub const IMG_DIR: &str = "docs/img";

/// The reproduce file `readme_figures.md`: the key figures `files` holds, as images under
/// [`IMG_DIR`].
pub fn figures_markdown(files: &[String]) -> String {
    let mut md = String::from(
        "## Key figures\n\nThe figures of `hess reproduce` (all of them are in `results/report.html`); \
         copies under `docs/img/`, rewritten by `hess reproduce --readme README.md`.\n\n",
    );
    for (file, caption) in FIGURES {
        if files.iter().any(|f| f == file) {
            md.push_str(&format!("![{caption}]({IMG_DIR}/{file})\n\n"));
        }
    }
    md
}

/// Copy the key figures of `results` to [`IMG_DIR`] under `readme_dir`; the files written.
pub fn copy_figures(results: &Path, readme_dir: &Path) -> Result<Vec<PathBuf>> {
    let dir = readme_dir.join(IMG_DIR);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut written = Vec::new();
    for (file, _) in FIGURES {
        let from = results.join(file);
        if !from.exists() {
            continue;
        }
        let Some(svg) = crate::io::read_stored_text(&from, MAX_FIGURE_BYTES, "README figure")
            .with_context(|| format!("reading {}", from.display()))?
        else {
            continue;
        };
        let bytes = svg.into_bytes();
        let to = dir.join(file);
        crate::io::atomic::write_atomic(&to, &bytes)?;
        written.push(to);
    }
    Ok(written)
}

/// The key figures of `results` whose copy under `readme_dir`'s [`IMG_DIR`] is missing or
/// differs (empty: the README's figures are current).
pub fn stale_figures(results: &Path, readme_dir: &Path) -> Vec<String> {
    FIGURES
        .iter()
        .filter(|(file, _)| results.join(file).exists())
        .filter(|(file, _)| {
            std::fs::read(results.join(file)).ok()
                != std::fs::read(readme_dir.join(IMG_DIR).join(file)).ok()
        })
        .map(|(file, _)| file.to_string())
        .collect()
}

/// Largest generated block spliced into a README, and largest key figure copied beside it: the
/// results directory's files are hess's own, so anything larger is not one of them.
const MAX_BLOCK_BYTES: u64 = 16 << 20;
const MAX_FIGURE_BYTES: u64 = 64 << 20;

const BEGIN: &str = "<!-- generated: ";
const END: &str = "<!-- end generated -->";

/// The README block for a reproduce Markdown file: its text without the `## ` title line.
fn block_body(md: &str) -> &str {
    let body = match md.strip_prefix("## ") {
        Some(rest) => rest.split_once('\n').map_or("", |(_, b)| b),
        None => md,
    };
    body.trim_matches('\n')
}

/// Byte offset of the first `marker` in `s` that starts a line (a marker quoted inside a
/// sentence, `` `<!-- generated: NAME.md -->` ``, is prose, not a block). `at_line_start`: `s`
/// itself begins a line.
fn find_at_line_start(s: &str, marker: &str, at_line_start: bool) -> Option<usize> {
    s.match_indices(marker).map(|(i, _)| i).find(|&i| {
        if i == 0 {
            at_line_start
        } else {
            s.as_bytes()[i - 1] == b'\n'
        }
    })
}

/// `readme` with every generated block replaced by the current file of `results`. Errors on an
/// unterminated block or a file `results` does not have. Markers count only at the start of a
/// line.
pub fn splice(readme: &str, results: &Path) -> Result<String> {
    let mut out = String::with_capacity(readme.len());
    let mut rest = readme;
    let mut line_start = true;
    while let Some(i) = find_at_line_start(rest, BEGIN, line_start) {
        let after = &rest[i + BEGIN.len()..];
        let Some(close) = after.find("-->") else {
            bail!("README: unterminated `{BEGIN}` marker");
        };
        let name = after[..close].trim();
        if name.contains('/') || name.contains("..") || !name.ends_with(".md") {
            bail!("README: generated block names `{name}`; expected a reproduce file like battery_only.md");
        }
        let Some(end) = find_at_line_start(after, END, false) else {
            bail!("README: the block for {name} has no `{END}`");
        };
        let md = crate::io::read_stored_text(&results.join(name), MAX_BLOCK_BYTES, "README block")
            .map_err(anyhow::Error::from)
            .and_then(|t| t.ok_or_else(|| anyhow::anyhow!("missing")))
            .with_context(|| {
                format!(
                    "README block {name}: reading {}",
                    results.join(name).display()
                )
            })?;
        out.push_str(&rest[..i]);
        out.push_str(BEGIN);
        out.push_str(name);
        out.push_str(" -->\n");
        out.push_str(block_body(&md));
        out.push('\n');
        out.push_str(END);
        rest = &after[end + END.len()..];
        line_start = false;
    }
    out.push_str(rest);
    Ok(out)
}

/// The relative Markdown links of `md` outside fenced code: the `target` of each `[text](target)`
/// without its `#anchor`, if it names a `.md` file by a relative path that stays inside the
/// linking file's directory (no `..`, no leading `/`, no URL).
fn md_links(md: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut fenced = false;
    for line in md.lines() {
        if line.starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            continue;
        }
        let mut rest = line;
        while let Some(at) = rest.find("](") {
            rest = &rest[at + 2..];
            let Some(close) = rest.find(')') else {
                break;
            };
            let target = rest[..close].split('#').next().unwrap_or_default();
            rest = &rest[close..];
            let inside = !target.is_empty()
                && !target.starts_with('/')
                && !target.contains("://")
                && !target.split('/').any(|c| c == "..");
            if inside && target.ends_with(".md") && !out.iter().any(|t| t == target) {
                out.push(target.to_string());
            }
        }
    }
    out
}

/// The pages whose generated blocks `hess reproduce --readme README` keeps current: the README
/// itself, then every existing Markdown file it links inside its own directory
/// (`docs/RESULTS.md`), once each, in the order of the first link. One level: a page the README
/// does not link is not one of them (the docs test requires every page with a block to be linked).
pub fn pages(readme: &Path, text: &str) -> Vec<PathBuf> {
    let dir = readme.parent().unwrap_or(Path::new(""));
    let mut out = vec![readme.to_path_buf()];
    for target in md_links(text) {
        let p = dir.join(&target);
        if p.is_file() && !out.contains(&p) {
            out.push(p);
        }
    }
    out
}

/// Read a page to update (README or docs page), capped like any README.
fn read_page(path: &Path) -> Result<String> {
    // a README is ~100 KB; 16 MiB bounds a wrong path (`/dev/zero`)
    Ok(crate::io::read_capped_text(
        path,
        MAX_BLOCK_BYTES,
        "README",
    )?)
}

/// Rewrite the generated blocks of `readme` and of every page it links ([`pages`]) from the
/// files of `results`, each atomically; the pages written: the README always, a linked page
/// when it holds a block. Every page is spliced before any is written, so a missing block file
/// leaves all of them as they were.
pub fn update(readme: &Path, results: &Path) -> Result<Vec<PathBuf>> {
    let text = read_page(readme)?;
    let mut new = Vec::new();
    for (i, page) in pages(readme, &text).into_iter().enumerate() {
        let old = if i == 0 {
            text.clone()
        } else {
            read_page(&page)?
        };
        if i > 0 && blocks(&old).is_empty() {
            continue;
        }
        let fresh = splice(&old, results).with_context(|| page.display().to_string())?;
        new.push((page, fresh));
    }
    for (page, fresh) in &new {
        crate::io::atomic::write_atomic(page, fresh.as_bytes())?;
    }
    Ok(new.into_iter().map(|(p, _)| p).collect())
}

/// The pages of `readme` ([`pages`]) whose generated blocks differ from the files of `results`,
/// as their paths relative to the README's directory (empty: all current), and how many blocks
/// the pages hold in all.
pub fn stale_pages(readme: &Path, results: &Path) -> Result<(Vec<String>, usize)> {
    let dir = readme.parent().unwrap_or(Path::new(""));
    let text = read_page(readme)?;
    let (mut stale, mut count) = (Vec::new(), 0);
    for page in pages(readme, &text) {
        let old = read_page(&page)?;
        count += blocks(&old).len();
        if splice(&old, results).with_context(|| page.display().to_string())? != old {
            let rel = page.strip_prefix(dir).unwrap_or(&page);
            stale.push(rel.display().to_string());
        }
    }
    Ok((stale, count))
}

/// Names of the reproduce files a page (README or docs page) embeds.
pub fn blocks(readme: &str) -> Vec<String> {
    readme
        .lines()
        .filter_map(|l| l.strip_prefix(BEGIN))
        .filter_map(|s| s.split_once("-->").map(|(n, _)| n.trim().to_string()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_are_replaced_and_the_rest_kept() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("t.md"), "## Title\n\nnew table\n").unwrap();
        let readme = "intro\n<!-- generated: t.md -->\nold table\n<!-- end generated -->\noutro\n";
        let s = splice(readme, dir.path()).unwrap();
        assert_eq!(
            s,
            "intro\n<!-- generated: t.md -->\nnew table\n<!-- end generated -->\noutro\n"
        );
        assert_eq!(splice(&s, dir.path()).unwrap(), s, "idempotent");
        assert_eq!(blocks(readme), vec!["t.md".to_string()]);
        // a marker quoted in prose is not a block
        let prose = "the `<!-- generated: NAME.md -->` and `<!-- end generated -->` markers\n";
        assert_eq!(splice(prose, dir.path()).unwrap(), prose);
        assert!(blocks(prose).is_empty());
        let both = format!("{readme}{prose}");
        assert_eq!(splice(&both, dir.path()).unwrap(), format!("{s}{prose}"));
    }

    /// The README's blocks and those of the pages it links are one mechanism: `update` rewrites
    /// them all, `stale_pages` names every page whose block is stale, README or docs page alike.
    #[test]
    fn blocks_of_linked_pages_are_updated_and_checked() {
        let results = tempfile::tempdir().unwrap();
        let root = tempfile::tempdir().unwrap();
        std::fs::create_dir(root.path().join("docs")).unwrap();
        std::fs::write(results.path().join("t.md"), "## T\n\nnew\n").unwrap();
        let block = "<!-- generated: t.md -->\nold\n<!-- end generated -->\n";
        let readme = root.path().join("README.md");
        std::fs::write(
            &readme,
            format!(
                "[r](docs/R.md#x) [plain](docs/P.md) [out](../O.md) [gone](docs/no.md)\n\
                 ```\n[fenced](docs/F.md)\n```\n{block}"
            ),
        )
        .unwrap();
        for page in ["R.md", "F.md"] {
            std::fs::write(root.path().join("docs").join(page), block).unwrap();
        }
        std::fs::write(root.path().join("docs/P.md"), "no blocks\n").unwrap();
        std::fs::write(root.path().join("O.md"), block).unwrap();
        let text = std::fs::read_to_string(&readme).unwrap();
        let p = pages(&readme, &text);
        assert_eq!(
            p,
            vec![
                readme.clone(),
                root.path().join("docs/R.md"),
                root.path().join("docs/P.md")
            ]
        );
        let (stale, count) = stale_pages(&readme, results.path()).unwrap();
        assert_eq!(stale, vec!["README.md".to_string(), "docs/R.md".into()]);
        assert_eq!(count, 2);
        let written = update(&readme, results.path()).unwrap();
        assert_eq!(written, vec![readme.clone(), root.path().join("docs/R.md")]);
        assert!(stale_pages(&readme, results.path()).unwrap().0.is_empty());
        let r = std::fs::read_to_string(root.path().join("docs/R.md")).unwrap();
        assert!(r.contains("\nnew\n"), "{r}");
        for untouched in ["docs/F.md", "O.md"] {
            let s = std::fs::read_to_string(root.path().join(untouched)).unwrap();
            assert_eq!(s, block, "{untouched} is not linked (fenced / outside)");
        }
        // a stale block in a docs page alone is caught the same way
        std::fs::write(results.path().join("t.md"), "## T\n\nnewer\n").unwrap();
        std::fs::write(&readme, text.replace(block, "")).unwrap();
        let (stale, _) = stale_pages(&readme, results.path()).unwrap();
        assert_eq!(stale, vec!["docs/R.md".to_string()]);
        // a missing block file writes nothing
        std::fs::write(
            root.path().join("docs/P.md"),
            "<!-- generated: gone.md -->\n<!-- end generated -->\n",
        )
        .unwrap();
        assert!(update(&readme, results.path()).is_err());
        let r2 = std::fs::read_to_string(root.path().join("docs/R.md")).unwrap();
        assert_eq!(r2, r, "nothing written when one page fails");
    }

    #[test]
    fn key_figures_are_listed_copied_and_checked() {
        let results = tempfile::tempdir().unwrap();
        let readme = tempfile::tempdir().unwrap();
        let (a, b) = (FIGURES[0].0, FIGURES[1].0);
        std::fs::write(results.path().join(a), "<svg>a</svg>").unwrap();
        let md = figures_markdown(&[a.to_string(), "other.svg".into()]);
        assert!(
            md.contains(&format!("]({IMG_DIR}/{a})")) && !md.contains(b),
            "{md}"
        );
        assert_eq!(
            stale_figures(results.path(), readme.path()),
            vec![a.to_string()]
        );
        let w = copy_figures(results.path(), readme.path()).unwrap();
        assert_eq!(w, vec![readme.path().join(IMG_DIR).join(a)]);
        assert!(stale_figures(results.path(), readme.path()).is_empty());
        std::fs::write(results.path().join(a), "<svg>new</svg>").unwrap();
        assert_eq!(
            stale_figures(results.path(), readme.path()),
            vec![a.to_string()]
        );
    }

    /// A block file or key figure that is a FIFO (or any non-regular file) in the results
    /// directory is named as such at once, never read until a writer comes.
    #[cfg(unix)]
    #[test]
    fn fifo_blocks_and_figures_are_refused_without_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = |p: &Path| {
            let c = std::ffi::CString::new(p.to_str().unwrap()).unwrap();
            // SAFETY: a valid NUL-terminated path
            assert_eq!(
                unsafe { libc::mkfifo(c.as_ptr(), 0o644) },
                0,
                "mkfifo {p:?}"
            );
        };
        fifo(&dir.path().join("t.md"));
        let readme = "<!-- generated: t.md -->\nold\n<!-- end generated -->\n";
        let e = format!("{:#}", splice(readme, dir.path()).unwrap_err());
        assert!(
            e.contains("t.md") && e.contains("not a regular file"),
            "{e}"
        );
        fifo(&dir.path().join(FIGURES[0].0));
        let out = tempfile::tempdir().unwrap();
        let e = format!("{:#}", copy_figures(dir.path(), out.path()).unwrap_err());
        assert!(
            e.contains(FIGURES[0].0) && e.contains("not a regular file"),
            "{e}"
        );
    }

    #[test]
    fn bad_markers_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        assert!(splice("<!-- generated: t.md -->\nx\n", dir.path()).is_err());
        assert!(splice(
            "<!-- generated: ../x.md -->\n<!-- end generated -->",
            dir.path()
        )
        .is_err());
        assert!(splice(
            "<!-- generated: missing.md -->\n<!-- end generated -->",
            dir.path()
        )
        .is_err());
    }
}
