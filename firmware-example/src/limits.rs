//! The converter and SC-pack limits of the vehicle this firmware is built for, from
//! `config/limiter.toml` (written by `hess limiter-config --vehicle V --sc NsXp --out …`, turned
//! into constants and validated by `build.rs`). Nothing here is typed by hand.

use controller::LimiterConfig;

include!(concat!(env!("OUT_DIR"), "/limits.rs"));
