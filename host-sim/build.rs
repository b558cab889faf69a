//! Embeds the shipped policies (`policies/<method>/*.bin` and the `.json` summaries beside them,
//! not the training logs) in the library, so that every default that uses a shipped policy is the
//! same wherever `hess` or the Python wheel runs (`io::policies`). Writes `$OUT_DIR/shipped_policies.rs`:
//! a sorted table of (`<method>/<file>`, bytes).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn main() {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let root = manifest.join("../policies");
    // a directory: cargo rescans every file under it for changes
    println!("cargo:rerun-if-changed={}", root.display());
    let mut files: Vec<(String, PathBuf)> = Vec::new();
    for method in sorted_entries(&root) {
        if !method.is_dir() {
            continue;
        }
        let m = file_name(&method);
        for f in sorted_entries(&method) {
            let name = file_name(&f);
            let shipped =
                name.ends_with(".bin") || (name.ends_with(".json") && !name.contains(".log."));
            if f.is_file() && shipped {
                files.push((format!("{m}/{name}"), f));
            }
        }
    }
    let mut out = String::from(
        "/// The shipped policy files, `<method>/<file>` (sorted) and their bytes.\n\
         pub static EMBEDDED: &[(&str, &[u8])] = &[\n",
    );
    for (key, path) in &files {
        let abs = path.canonicalize().expect("listed just now");
        writeln!(
            out,
            "    ({key:?}, include_bytes!({:?})),",
            abs.display().to_string()
        )
        .unwrap();
    }
    out.push_str("];\n");
    let dest = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets it"))
        .join("shipped_policies.rs");
    std::fs::write(&dest, out).unwrap_or_else(|e| panic!("{}: {e}", dest.display()));
}

/// The entries of `dir`, sorted by name; a missing `policies/` is a build error that says so.
fn sorted_entries(dir: &Path) -> Vec<PathBuf> {
    let rd = std::fs::read_dir(dir).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (host-sim embeds the shipped policies; build it inside the repository)",
            dir.display()
        )
    });
    let mut v: Vec<PathBuf> = rd
        .map(|e| e.expect("readable directory entry").path())
        .collect();
    v.sort();
    v
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .and_then(|n| n.to_str())
        .unwrap_or_else(|| panic!("{}: a file name that is not UTF-8", p.display()))
        .to_owned()
}
