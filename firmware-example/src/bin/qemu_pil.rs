//! QEMU mps2-an386 (Cortex-M4F) processor-in-the-loop build: reads measurement records from the
//! host file `pil_in.bin` over semihosting, runs the controller on both paths (f32 and integer,
//! each with its own limiter state), writes `pil_out.bin` and exits with a semihosting status
//! (0 = success). Layout of both files: `firmware_example::pil_io`.
#![no_std]
#![no_main]

use controller::{step, Limiter};
use cortex_m_rt::entry;
use firmware_example::{blob, cycle_timer, markers, pil_io, stack_probe};
use semihosting::fs::File;
use semihosting::io::{Read, Write};

/// Exit codes (also printed by the PIL test on failure).
const EXIT_IO: i32 = 2;
const EXIT_FORMAT: i32 = 3;
const EXIT_WEIGHTS: i32 = 4;
const EXIT_CONFIG: i32 = 5;

fn run() -> Result<(), i32> {
    let mut cp = cortex_m::Peripherals::take().ok_or(EXIT_IO)?;
    cycle_timer::start(&mut cp.SYST);

    // Stack of the streaming decoder core (the validation pass `decode_into` also runs) ...
    let (checked, inspect_stack) = stack_probe::measure(|| {
        controller::weights::inspect::<
            { controller::N_IN },
            { controller::N_H1 },
            { controller::N_H2 },
        >(blob::BLOB)
        .is_ok()
    });
    if !checked {
        return Err(EXIT_WEIGHTS);
    }
    // ... and of what this firmware does at boot: validate, borrow, quantise.
    let (loaded, decode_stack) = stack_probe::measure(blob::load);
    let p = loaded.map_err(|_| EXIT_WEIGHTS)?;

    let mut input = File::open(c"pil_in.bin").map_err(|_| EXIT_IO)?;
    let mut head = [0_u8; 8];
    input.read_exact(&mut head).map_err(|_| EXIT_IO)?;
    if head[..4] != pil_io::IN_MAGIC {
        return Err(EXIT_FORMAT);
    }
    let n = u32::from_le_bytes([head[4], head[5], head[6], head[7]]);
    let mut cfg = [0_u8; pil_io::CONFIG_BYTES];
    input.read_exact(&mut cfg).map_err(|_| EXIT_IO)?;
    let cfg = pil_io::config(&cfg);
    let mut lim_f32 = Limiter::new(cfg).map_err(|_| EXIT_CONFIG)?;
    let mut lim_int = lim_f32;

    let mut output = File::create(c"pil_out.bin").map_err(|_| EXIT_IO)?;
    let mut out_head = [0_u8; pil_io::OUT_HEADER_BYTES];
    out_head[..4].copy_from_slice(&pil_io::OUT_MAGIC);
    out_head[4..8].copy_from_slice(&n.to_le_bytes());
    out_head[8..12].copy_from_slice(&(decode_stack as u32).to_le_bytes());
    out_head[12..16].copy_from_slice(&(inspect_stack as u32).to_le_bytes());
    out_head[16..20].copy_from_slice(&(blob::BLOB.len() as u32).to_le_bytes());
    output.write_all(&out_head).map_err(|_| EXIT_IO)?;

    let mut rec = [0_u8; pil_io::RECORD_IN_BYTES];
    for _ in 0..n {
        input.read_exact(&mut rec).map_err(|_| EXIT_IO)?;
        let m = pil_io::measurement(&rec);

        let t0 = cycle_timer::now();
        markers::hess_mark_begin_f32();
        let a = step(&p.norm, p.action_scale_w, p.f32(), &mut lim_f32, &m);
        markers::hess_mark_end_f32();
        let t1 = cycle_timer::now();
        markers::hess_mark_begin_int();
        let b = step(&p.norm, p.action_scale_w, p.int(), &mut lim_int, &m);
        markers::hess_mark_end_int();
        let t2 = cycle_timer::now();

        let words = [
            a.u_w.to_bits(),
            a.status_word(),
            b.u_w.to_bits(),
            b.status_word(),
            cycle_timer::elapsed(t0, t1),
            cycle_timer::elapsed(t1, t2),
        ];
        output
            .write_all(&pil_io::record_out(words))
            .map_err(|_| EXIT_IO)?;
    }
    Ok(())
}

#[entry]
fn main() -> ! {
    match run() {
        Ok(()) => semihosting::process::exit(0),
        Err(code) => semihosting::process::exit(code),
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    semihosting::process::exit(101)
}
