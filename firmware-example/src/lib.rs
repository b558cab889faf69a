//! Shared pieces of the two firmware builds; one small module per capability.
#![no_std]

pub mod blob;
pub mod cycle_timer;
pub mod limits;
pub mod markers;
pub mod pil_io;
pub mod stack_probe;
