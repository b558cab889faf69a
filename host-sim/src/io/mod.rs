//! Files in and out: size-capped input reads ([`read`]), outputs that never clobber what they
//! should not ([`atomic`]) and weight-blob files ([`weights`]).
pub mod atomic;
pub mod read;
pub mod weights;

pub use read::{read_capped, read_capped_text, ReadError};
