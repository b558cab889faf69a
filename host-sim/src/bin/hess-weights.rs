//! `hess-weights`: write, inspect and fit controller weight blobs (format: `controller::weights`).
//! The logic lives in `weights_cli.rs` and `placeholder_policy.rs` (library functions); this file
//! only parses arguments and prints.
#[path = "../placeholder_policy.rs"]
mod placeholder_policy;
// Some helpers serve library users (SIL, tests) rather than this binary.
#[allow(dead_code)]
#[path = "../weights_cli.rs"]
mod weights_cli;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "hess-weights",
    about = "Write and inspect hess controller weight blobs"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Fit the placeholder policy (seed 42) and write its blob.
    Placeholder {
        /// Output blob.
        #[arg(long, default_value = "firmware-example/weights/placeholder.bin")]
        out: PathBuf,
        /// Print the fit report as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Validate a blob and print its header, provenance and int-vs-f32 error.
    Inspect {
        file: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Print a blob's weights as JSON (fields of `WeightsJson` in weights_cli.rs).
    ToJson { file: PathBuf },
    /// Encode a JSON weights file into a blob (validated like every blob; atomic write).
    FromJson {
        json: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
}

fn run() -> anyhow::Result<()> {
    match Cli::parse().cmd {
        Cmd::Placeholder { out, json } => {
            let cfg = placeholder_policy::PlaceholderConfig::default();
            let (policy, report) = placeholder_policy::fit(&cfg)?;
            let n = weights_cli::write_blob(&out, &policy)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                println!(
                    "wrote {} ({n} bytes): train rms {:.4}, test rms {:.4}, test max {:.4} (fractions of the rating)",
                    out.display(),
                    report.train_rms,
                    report.test_rms,
                    report.test_max_abs
                );
            }
        }
        Cmd::Inspect { file, json } => {
            let s = weights_cli::inspect(&file)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&s)?);
            } else {
                print!("{}", weights_cli::render(&s));
            }
        }
        Cmd::ToJson { file } => println!("{}", weights_cli::blob_to_json(&file)?),
        Cmd::FromJson { json, out } => {
            let n = weights_cli::json_to_blob(&json, &out)?;
            println!("wrote {} ({n} bytes)", out.display());
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
