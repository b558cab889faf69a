//! hess: the host-side simulator of a battery + supercapacitor hybrid energy storage system (HESS).
//!
//! Every equation of the model (`docs/MODEL.md` in the repository, which links each equation,
//! default and open point to its code) lives in exactly one function here, whose doc comment cites
//! its section ("MODEL.md §N"). The folders follow the data flow, each depending only on those
//! above it (`host-sim/tests/docs.rs` checks this):
//!
//! | layer | what it holds |
//! |---|---|
//! | [`io`] | atomic output files, capped input reads, weight-blob files |
//! | [`config`] | presets: every model default as a TOML key, validated with its path |
//! | [`cycle`] | driving cycles, the mine-cycle generator, the load spectrum |
//! | [`vehicle`] | body road load, motor, the DC power demand P_d per step |
//! | [`plant`] | the one plant step: battery, supercap, DC/DC, aging, cost |
//! | [`paper`] | the paper's scenarios and published figures (comparison columns only) |
//! | [`sim`] | scenario (the one entry point), simulation loop, strategies, SIL |
//! | [`dp`] | the DP engine and the HESS problem on it |
//! | [`ems`] | strategies built on the DP: extracted rules, MPC, DP replay, `--strategy` syntax, compare |
//! | [`sizing`] | the §9 candidate arithmetic and the sizing sweep |
//! | [`feasibility`] | the §12 scores per scenario and era, payback, break-even, verdicts |
//! | [`study`] | study files, deterministic shards (Slurm arrays), the byte-identical merge |
//! | [`report`] | every text/Markdown renderer and figure, `hess reproduce` |
//! | [`api`] | the commands as library calls (checks + the `--json` value), for the CLI and Python |
//!
//! See `docs/ARCHITECTURE.md` for how the pieces fit, and why the package is `host-sim` while
//! this library and the binary are `hess`.
pub mod api;
pub mod config;
pub mod cycle;
pub mod dp;
pub mod ems;
pub mod feasibility;
pub mod io;
pub mod paper;
pub mod plant;
pub mod report;
pub mod sim;
pub mod sizing;
pub mod study;
pub mod vehicle;
