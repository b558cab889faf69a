//! Stack high-water measurement: paint the unused stack below the current stack pointer, run a
//! function, count how deep it wrote. Used to check the weights decoder's ≤ 2 KiB stack bound.

const PAINT: u32 = 0xC0DE_5AFE;
/// How far below the caller's stack pointer the probe paints (bytes).
pub const PROBE_BYTES: usize = 8 * 1024;

/// Run `f` and return (its result, the stack bytes it used below the caller's frame).
#[inline(never)]
pub fn measure<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let sp = cortex_m::register::msp::read() as usize;
    // Leave 256 bytes for this function's own frame and the call into `f`.
    let top = (sp - 256) & !3;
    let bottom = top - PROBE_BYTES;
    // SAFETY: [bottom, top) lies below the live stack and above the static data (the linker
    // script leaves the whole RAM above .bss to the stack, far more than 8 KiB here).
    unsafe {
        let mut p = bottom;
        while p < top {
            core::ptr::write_volatile(p as *mut u32, PAINT);
            p += 4;
        }
    }
    let r = f();
    let mut p = bottom;
    // SAFETY: same region as above.
    unsafe {
        while p < top && core::ptr::read_volatile(p as *const u32) == PAINT {
            p += 4;
        }
    }
    (r, sp - p)
}
