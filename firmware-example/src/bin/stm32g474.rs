//! STM32G474 (Cortex-M4F) build: the controller runs from the SysTick exception once per
//! control period Ts = 1 s (SysTick at 1 kHz, every 1000th tick). Measurements come in through
//! [`MEASUREMENT`] and the command goes out through [`COMMAND`]: those two mailboxes are where the
//! converter's ADC/CAN driver and PWM loop plug in (board-specific, not part of this example).
//! Flash and run with `cargo run --release --bin stm32g474` (probe-rs runner, .cargo/config.toml).
#![no_std]
#![no_main]

use controller::{step_view, LimitedCommand, Limiter, LimiterConfig, Measurement, Path};
use core::cell::RefCell;
use cortex_m::interrupt::Mutex;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::{entry, exception};
use firmware_example::blob;

/// Core clock: the reset default HSI16 (this example does no clock tree setup; a board bring-up
/// that switches to the PLL, e.g. 170 MHz, must change this so Ts stays 1 s).
const CORE_HZ: u32 = 16_000_000;
/// SysTick rate and the number of ticks per control period (Ts = 1 s, MODEL.md).
const TICK_HZ: u32 = 1_000;
const TICKS_PER_STEP: u32 = TICK_HZ;

/// Which path this build runs: the integer path (exact, cheapest).
const PATH: Path = Path::Int;

/// Latest measurement, written by the acquisition driver.
pub static MEASUREMENT: Mutex<RefCell<Option<Measurement>>> = Mutex::new(RefCell::new(None));
/// Latest limited command, read by the converter's power stage.
pub static COMMAND: Mutex<RefCell<Option<LimitedCommand>>> = Mutex::new(RefCell::new(None));

struct State {
    policy: blob::Loaded,
    limiter: Limiter,
}

static STATE: Mutex<RefCell<Option<State>>> = Mutex::new(RefCell::new(None));

/// The converter this firmware drives: 50 kW DC/DC, 18s10p BCAP3000 pack (Sedan preset).
const CONFIG: LimiterConfig = LimiterConfig {
    rating_w: 50_000.0,
    capacitance_f: 3000.0 * 10.0 / 18.0,
    v_sc_max_v: 2.7 * 18.0,
    i_sc_max_a: 1900.0 * 10.0,
    ts_s: 1.0,
    slew_w_per_s: None,
    p_d_abs_max_w: 500_000.0,
};

#[entry]
fn main() -> ! {
    let Some(mut cp) = cortex_m::Peripherals::take() else {
        loop {
            cortex_m::asm::wfi();
        }
    };
    // A blob that does not decode leaves the converter idle (no command is ever published).
    if let (Ok(policy), Ok(limiter)) = (blob::load(), Limiter::new(CONFIG)) {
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
            let c = step_view(
                &p.norm,
                p.action_scale_w,
                &p.net,
                Some(p.quant),
                &mut s.limiter,
                &m,
                PATH,
            );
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
