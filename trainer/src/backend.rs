//! The burn device the trainer runs on, chosen by cargo feature: burn's `flex` CPU backend
//! (default feature `flex`) or the deprecated `burn-ndarray` (`--no-default-features --features
//! ndarray`, kept as a supported alternative that CI builds and smoke-tests).

use burn::tensor::Device;

#[cfg(not(any(feature = "flex", feature = "ndarray")))]
compile_error!("trainer needs a burn backend: enable feature `flex` (default) or `ndarray`");

/// Name of the backend, for provenance strings and the README.
#[cfg(feature = "flex")]
pub const BACKEND: &str = "flex";
/// Name of the backend, for provenance strings and the README.
#[cfg(all(feature = "ndarray", not(feature = "flex")))]
pub const BACKEND: &str = "ndarray";

/// The plain (inference) device: target networks, evaluation.
#[cfg(feature = "flex")]
pub fn device() -> Device {
    Device::flex()
}

/// The plain (inference) device: target networks, evaluation.
#[cfg(all(feature = "ndarray", not(feature = "flex")))]
pub fn device() -> Device {
    // burn 0.22 deprecates burn-ndarray in favour of flex; it stays a supported feature here
    // (issue 11 item 1), so constructing its device is deliberate.
    #[allow(deprecated)]
    Device::ndarray()
}

/// The training device: [`device`] with autodiff.
pub fn train_device() -> Device {
    device().autodiff()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_differ_only_by_autodiff() {
        assert!(!device().is_autodiff());
        assert!(train_device().is_autodiff());
        assert!(!BACKEND.is_empty());
    }
}
