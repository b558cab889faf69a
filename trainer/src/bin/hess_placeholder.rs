//! `hess-placeholder [--out FILE] [--json]`: fit the placeholder policy (seed 42, about a minute
//! in release) and write its blob (atomically). Run from the repository root:
//! `cargo run --release -p trainer --bin hess-placeholder`.

use anyhow::Result;
use clap::Parser;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "hess-placeholder",
    version,
    about = "Fit the placeholder controller policy and write its weights blob."
)]
struct Args {
    /// Where to write the blob.
    #[arg(long, default_value = "firmware-example/weights/placeholder.bin")]
    out: PathBuf,
    /// Print the fit report as JSON.
    #[arg(long)]
    json: bool,
}

fn main() -> Result<()> {
    let a = Args::parse();
    let (policy, report) = trainer::placeholder::fit(&Default::default())?;
    let n = hess::io::weights::write_blob(&a.out, &policy)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "wrote {} ({n} bytes): test rms {:.4}, max {:.4} of the rating",
            a.out.display(),
            report.test_rms,
            report.test_max_abs
        );
    }
    Ok(())
}
