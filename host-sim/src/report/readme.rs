//! The README's result tables are generated, not typed: each block between
//! `<!-- generated: NAME.md -->` and `<!-- end generated -->` holds the body of the file
//! `NAME.md` that `hess reproduce` writes (its `## ` title line dropped, the README has its own
//! heading). `hess reproduce --readme README.md` rewrites the blocks; a test compares them with a
//! fresh `reproduce`, so the README cannot go stale.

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

/// `readme` with every generated block replaced by the current file of `results`. Errors on an
/// unterminated block or a file `results` does not have.
pub fn splice(readme: &str, results: &Path) -> Result<String> {
    let mut out = String::with_capacity(readme.len());
    let mut rest = readme;
    while let Some(i) = rest.find(BEGIN) {
        let after = &rest[i + BEGIN.len()..];
        let Some(close) = after.find("-->") else {
            bail!("README: unterminated `{BEGIN}` marker");
        };
        let name = after[..close].trim();
        if name.contains('/') || name.contains("..") || !name.ends_with(".md") {
            bail!("README: generated block names `{name}`; expected a reproduce file like battery_only.md");
        }
        let Some(end) = after.find(END) else {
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
    }
    out.push_str(rest);
    Ok(out)
}

/// Names of the reproduce files the README embeds.
pub fn blocks(readme: &str) -> Vec<String> {
    readme
        .split(BEGIN)
        .skip(1)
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
