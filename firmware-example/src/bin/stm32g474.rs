//! STM32G474 (Cortex-M4F) build: the controller runs from the SysTick exception once per
//! control period Ts (SysTick at 1 kHz; Ts = 1 s from config/limiter.toml: every 1000th tick). Measurements come in through
//! [`MEASUREMENT`] and the command goes out through [`COMMAND`]: those two mailboxes are where the
//! converter's ADC/CAN driver and PWM loop plug in (board-specific, not part of this example).
//! Flash and run with `cargo run --release --bin stm32g474` (probe-rs runner, .cargo/config.toml).
#![no_std]
#![no_main]

use controller::{step, LimitedCommand, Limiter, Measurement};
use core::cell::RefCell;
use cortex_m::interrupt::Mutex;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::{entry, exception};
use firmware_example::{blob, limits};

/// Core clock: the reset default HSI16 (this example does no clock tree setup; a board bring-up
/// that switches to the PLL, e.g. 170 MHz, must change this so Ts stays 1 s).
const CORE_HZ: u32 = 16_000_000;
/// SysTick rate and the number of ticks per control period Ts (from config/limiter.toml, the
/// preset's `constants.ts_s`: 1 s, so 1000 ticks).
const TICK_HZ: u32 = 1_000;
const TICKS_PER_STEP: u32 = (limits::LIMITER.ts_s * TICK_HZ as f32) as u32;
const _: () = assert!(
    TICKS_PER_STEP >= 1,
    "control period shorter than one SysTick tick"
);

/// Latest measurement, written by the acquisition driver.
pub static MEASUREMENT: Mutex<RefCell<Option<Measurement>>> = Mutex::new(RefCell::new(None));
/// Latest limited command, read by the converter's power stage.
pub static COMMAND: Mutex<RefCell<Option<LimitedCommand>>> = Mutex::new(RefCell::new(None));

struct State {
    policy: blob::Loaded,
    limiter: Limiter,
}

static STATE: Mutex<RefCell<Option<State>>> = Mutex::new(RefCell::new(None));

#[entry]
fn main() -> ! {
    let Some(mut cp) = cortex_m::Peripherals::take() else {
        loop {
            cortex_m::asm::wfi();
        }
    };
    // A blob that does not decode leaves the converter idle (no command is ever published).
    // The converter and pack limits come from config/limiter.toml (`hess limiter-config`, see
    // `firmware_example::limits`), validated at build time and again here.
    if let (Ok(policy), Ok(limiter)) = (blob::load(), Limiter::new(limits::LIMITER)) {
        cortex_m::interrupt::free(|cs| {
            STATE.borrow(cs).replace(Some(State { policy, limiter }));
        });
        cp.SYST.set_clock_source(SystClkSource::Core);
        cp.SYST.set_reload(CORE_HZ / TICK_HZ - 1);
        cp.SYST.clear_current();
        cp.SYST.enable_interrupt();
        cp.SYST.enable_counter();
    }
    loop {
        cortex_m::asm::wfi();
    }
}

#[exception]
fn SysTick() {
    static mut TICKS: u32 = 0;
    *TICKS += 1;
    if *TICKS < TICKS_PER_STEP {
        return;
    }
    *TICKS = 0;
    cortex_m::interrupt::free(|cs| {
        let m = *MEASUREMENT.borrow(cs).borrow();
        if let (Some(m), Some(s)) = (m, STATE.borrow(cs).borrow_mut().as_mut()) {
            let p = &s.policy;
            // The integer path: exact and the cheapest.
            let c = step(&p.norm, p.action_scale_w, p.int(), &mut s.limiter, &m);
            COMMAND.borrow(cs).replace(Some(c));
        }
    });
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {
        cortex_m::asm::wfi();
    }
}
