//! The README's result tables are generated, not typed: each block between
//! `<!-- generated: NAME.md -->` and `<!-- end generated -->` holds the body of the file
//! `NAME.md` that `hess reproduce` writes (its `## ` title line dropped, the README has its own
//! heading). `hess reproduce --readme README.md` rewrites the blocks; a test compares them with a
//! fresh `reproduce`, so the README cannot go stale.

use anyhow::{bail, Context, Result};
use std::path::Path;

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
        let md = std::fs::read_to_string(results.join(name)).with_context(|| {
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
