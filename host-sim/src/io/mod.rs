//! Files in and out: size-capped input reads ([`read`]), outputs that never clobber what they
//! should not ([`atomic`]), weight-blob files ([`weights`]) and the shipped policies embedded in
//! the build ([`policies`]); and the one seeded generator
//! ([`rng`]) every layer draws from (here because every layer may use `io`).
pub mod atomic;
pub mod policies;
pub mod read;
pub mod rng;
pub mod weights;

pub use read::{read_capped, read_capped_text, ReadError};
