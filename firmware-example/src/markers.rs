//! Marker functions around each measured control step. scripts/firmware-budget's QEMU plugin
//! counts the instructions executed between a `begin` and the matching `end` (symbol addresses
//! from the ELF). Each marker does a volatile store of a distinct value, so the compiler can
//! neither drop the call (an empty function would be) nor fold the markers together; that costs
//! a few instructions per marker, included in the reported figure.

use core::sync::atomic::AtomicU32;

static MARK: AtomicU32 = AtomicU32::new(0);

#[inline(always)]
fn mark(v: u32) {
    // SAFETY: an aligned, always-valid static; volatile so the store (and the call) stay.
    unsafe { core::ptr::write_volatile(MARK.as_ptr(), v) }
}

#[inline(never)]
#[no_mangle]
pub extern "C" fn hess_mark_begin_f32() {
    mark(1);
}

#[inline(never)]
#[no_mangle]
pub extern "C" fn hess_mark_end_f32() {
    mark(2);
}

#[inline(never)]
#[no_mangle]
pub extern "C" fn hess_mark_begin_int() {
    mark(3);
}

#[inline(never)]
#[no_mangle]
pub extern "C" fn hess_mark_end_int() {
    mark(4);
}
