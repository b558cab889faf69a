//! The on-board HESS controller (see README.md): shared by SIL, the trainer and the firmware.
#![no_std]
