//! The seeded generator every random choice of the trainer draws from (host-sim's, so the
//! library's synthetic cycles and sensor noise use the same one).
pub use hess::io::rng::SplitMix64;
