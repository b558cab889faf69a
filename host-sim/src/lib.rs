//! hess: the host-side simulator of a battery + supercapacitor hybrid energy storage system.
//!
//! Every equation of `MODEL.md` lives in exactly one function here, cited by section.
pub mod cycle;
pub mod mine;
pub mod spectrum;
