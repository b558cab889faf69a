//! Training of the HESS actor network on the workstation, with burn 0.22 on the CPU:
//! behavioural cloning of the DP's feedback policy (BC), TD3, and DRL-BC (TD3 started from the
//! BC actor with a decaying BC term), all stepping host-sim's plant through the controller's own
//! state mapping and limiter, and exporting the controller's weights blob. The placeholder fit
//! ([`placeholder`]) is the controller's test fixture; the firmware flies the general Sedan policy
//! (`policies/general/sedan.bin`, [`general`]).
pub mod backend;
pub mod bc;
pub mod checkpoint;
pub mod dataset;
pub mod eval;
pub mod export;
pub mod general;
pub mod log;
pub mod nets;
pub mod placeholder;
pub mod replay;
pub mod rng;
pub mod scaling;
pub mod serde_nan;
pub mod settings;
pub mod shaping;
pub mod td3;
pub mod train;
