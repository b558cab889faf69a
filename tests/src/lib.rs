//! `hess-tests`: the cross-crate integration tests, SIL and PIL — the controller crate against
//! host-sim's plant and on the firmware in QEMU — live in `tests/tests/`; this library is empty.
