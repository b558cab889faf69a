//! Files in and out: atomic output writes ([`atomic`]) and weight-blob files ([`weights`]).
pub mod atomic;
pub mod weights;
