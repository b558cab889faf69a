//! hess: the host-side simulator of a battery + supercapacitor hybrid energy storage system (HESS).
//!
//! Every equation of `MODEL.md` lives in exactly one function here, whose doc comment cites it.
//! Data flows one way: cycle + preset → [`demand`] → [`strategy`] → [`plant`] step → [`simulate`]
//! summary → reports.
pub mod aging;
pub mod battery;
pub mod calibrate;
pub mod commands;
pub mod cost;
pub mod cycle;
pub mod dcdc;
pub mod demand;
pub mod dp;
pub mod mine;
pub mod motor;
pub mod output;
pub mod placeholder_policy;
pub mod plant;
pub mod presets;
pub mod report;
pub mod scenario;
pub mod simulate;
pub mod size;
pub mod sizing;
pub mod spectrum;
pub mod strategy;
pub mod supercap;
pub mod vehicle;
pub mod weights_cli;
