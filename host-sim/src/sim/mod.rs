//! Running a scenario: the one entry point ([`scenario`]), the simulation loop written once for
//! every strategy ([`simulate`]), the strategies themselves ([`strategy`], SIL included), the
//! `Q_ref` calibration, the cycle report and the strategy comparison (`hess compare`).
pub mod calibrate;
pub mod cycle_report;
pub mod env;
pub mod scenario;
pub mod simulate;
pub mod strategy;
