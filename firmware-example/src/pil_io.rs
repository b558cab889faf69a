//! Processor-in-the-loop file format (little endian), read and written over semihosting files
//! (not stdin: QEMU's semihosting stdin is unreliable). tests/tests/pil.rs writes and reads the
//! same layout; keep the two in step.
//!
//! Input `pil_in.bin`:  `b"PILI"`, u32 record count, limiter config as 9 × f32
//! (rating W, C F, V_max V, I_max A, SoC_min, SoC_max, Ts s, slew W/s (≤ 0: none), |P_d| max W),
//! then per record
//! 5 × f32: P_d W, SoC_bat, V_sc V, distance m, expected trip m.
//!
//! Output `pil_out.bin`: `b"PILO"`, u32 record count, u32 stack bytes of the boot-time load
//! (validate + borrow + quantise), u32 stack bytes of the streaming decoder core
//! (`weights::inspect`), u32 blob bytes, then per record: f32 u (f32 path), u32 status word, f32 u (int path), u32 status word,
//! u32 SysTick ticks of the f32 step, u32 SysTick ticks of the int step.

use controller::{LimiterConfig, Measurement};

pub const IN_MAGIC: [u8; 4] = *b"PILI";
pub const OUT_MAGIC: [u8; 4] = *b"PILO";
pub const CONFIG_BYTES: usize = 9 * 4;
pub const RECORD_IN_BYTES: usize = 5 * 4;
pub const RECORD_OUT_BYTES: usize = 6 * 4;
pub const OUT_HEADER_BYTES: usize = 5 * 4;

fn f32_at(b: &[u8], i: usize) -> f32 {
    let mut w = [0_u8; 4];
    if let Some(s) = b.get(4 * i..4 * i + 4) {
        w.copy_from_slice(s);
    }
    f32::from_le_bytes(w)
}

/// Decode the limiter configuration block.
pub fn config(b: &[u8; CONFIG_BYTES]) -> LimiterConfig {
    let slew = f32_at(b, 7);
    LimiterConfig {
        rating_w: f32_at(b, 0),
        capacitance_f: f32_at(b, 1),
        v_sc_max_v: f32_at(b, 2),
        i_sc_max_a: f32_at(b, 3),
        soc_sc_min: f32_at(b, 4),
        soc_sc_max: f32_at(b, 5),
        ts_s: f32_at(b, 6),
        slew_w_per_s: if slew > 0.0 { Some(slew) } else { None },
        p_d_abs_max_w: f32_at(b, 8),
    }
}

/// Decode one input record.
pub fn measurement(b: &[u8; RECORD_IN_BYTES]) -> Measurement {
    Measurement {
        p_d_w: f32_at(b, 0),
        soc_bat: f32_at(b, 1),
        v_sc_v: f32_at(b, 2),
        distance_m: f32_at(b, 3),
        expected_trip_m: f32_at(b, 4),
    }
}

/// Encode one output record.
pub fn record_out(words: [u32; 6]) -> [u8; RECORD_OUT_BYTES] {
    let mut out = [0_u8; RECORD_OUT_BYTES];
    for (chunk, w) in out.chunks_exact_mut(4).zip(words.iter()) {
        chunk.copy_from_slice(&w.to_le_bytes());
    }
    out
}
