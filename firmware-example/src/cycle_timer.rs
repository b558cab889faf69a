//! SysTick as a free-running down-counter for timing a control step. (DWT CYCCNT reads 0 in QEMU;
//! SysTick under `-icount shift=0` advances with the instruction count, which gives the
//! cross-check of the plugin's instruction counts.)

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;

const RELOAD: u32 = 0x00FF_FFFF;

/// Start SysTick free-running on the processor clock (no interrupt).
pub fn start(syst: &mut SYST) {
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(RELOAD);
    syst.clear_current();
    syst.enable_counter();
}

/// Current SysTick value (counts down).
#[inline(always)]
pub fn now() -> u32 {
    SYST::get_current()
}

/// Ticks elapsed from `start` to `end` (down-counter, 24 bits, at most one wrap).
#[inline(always)]
pub fn elapsed(start: u32, end: u32) -> u32 {
    start.wrapping_sub(end) & RELOAD
}
