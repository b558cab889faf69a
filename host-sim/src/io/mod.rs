//! Files in and out: size-capped input reads ([`read`]), outputs that never clobber what they
//! should not ([`atomic`]), weight-blob files ([`weights`]), the shipped policies embedded in
//! the build ([`policies`]), names that become path components ([`names`]), output directories
//! of one kind of run ([`outdir`]) and input text shown in messages ([`text`]); and the one
//! seeded generator ([`rng`]) every layer draws from (here because every layer may use `io`).
pub mod atomic;
pub mod names;
pub mod outdir;
pub mod policies;
pub mod read;
pub mod rng;
pub mod text;
pub mod weights;

pub use names::{check_component, is_safe_component, UnsafeName};
pub use read::{read_capped, read_capped_text, read_stored_text, ReadError};
pub use text::clip;
