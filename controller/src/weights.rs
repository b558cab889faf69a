//! The weights blob shared by the host tools (`hess weights`, SIL) and the firmware, and the format
//! the trainer is to export (it is not written yet).
//!
//! Layout (format version 1), every field after the magic encoded with postcard:
//!
//! | field | postcard type |
//! |---|---|
//! | magic `b"HESW"` | 4 raw bytes |
//! | format version | `u16` |
//! | total blob length in bytes (magic to CRC inclusive) | `u32` |
//! | layer shapes `n_in, n_h1, n_h2, n_out` | 4 × `u16` |
//! | μ of P_d, σ of P_d (W, MODEL.md §11) | 2 × `f32` |
//! | action scale (W, output = scale · tanh) | `f32` |
//! | provenance (UTF-8, ≤ [`PROVENANCE_CAP`] bytes) | `str` |
//! | padding: 0–3 zero bytes so the parameters start at a multiple of 4 bytes | `[u8]` |
//! | parameters: w1 (row-major `[n_h1][n_in]`), b1, w2 (`[n_h2][n_h1]`), b2, w3, b3 | `f32` each |
//! | CRC-32/ISO-HDLC of all preceding bytes | 4 raw bytes, little endian |
//!
//! Decoding streams the parameters one `postcard::take_from_bytes::<f32>` at a time straight
//! into caller-provided (static) storage, so the stack stays small (a `from_bytes` of the whole
//! struct would need tens of KiB). It validates everything (length, CRC, version, shapes, finite
//! values) in a first pass before writing anything, so on error the target is untouched.
//! [`view`] instead borrows the parameters in place (no copy: f32 little endian, 4-byte aligned
//! thanks to the padding), for an MCU that keeps the blob in flash.

use crate::observation::Normalisation;
use crate::policy::{Mlp, MlpView};
use core::fmt;

/// First four bytes of every blob.
pub const MAGIC: [u8; 4] = *b"HESW";
/// The format version this crate reads and writes.
pub const FORMAT_VERSION: u16 = 1;
/// Maximum provenance length in bytes.
pub const PROVENANCE_CAP: usize = 256;

const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);
const CRC_LEN: usize = 4;

/// Largest plausible |P_d| of any vehicle the controller can drive, W: 10 MW, more than twice the
/// DC-bus power of the largest electric haul trucks (≈ 4 MW traction) and 30× the largest preset
/// (Truck, 300 kW converter). The same figure bounds the P_d measurement on the host
/// (`hess::sim::strategy::sil::P_D_PLAUSIBLE_MAX_W`).
pub const P_D_ABS_MAX_W: f32 = 1.0e7;

/// Physical range of μ of P_d, W: a mean of a signal bounded by |P_d| ≤ [`P_D_ABS_MAX_W`] is
/// itself bounded by it (negative on a net-regenerating cycle, e.g. downhill).
pub const P_D_MEAN_RANGE_W: (f32, f32) = (-P_D_ABS_MAX_W, P_D_ABS_MAX_W);

/// Physical range of σ of P_d, W. Upper: σ² = E\[P_d²\] − μ² ≤ E\[P_d²\] ≤ P_max², so σ ≤
/// [`P_D_ABS_MAX_W`]. Lower: P̃_d = (P_d − μ)/σ saturates at ±15 (MODEL.md §11), so with σ < 10 W
/// every demand more than 150 W from the mean — less than the auxiliary load of any EV — would
/// read as saturated and the policy would see only the sign of the demand; no drive cycle has a
/// demand spread that small.
pub const P_D_STD_RANGE_W: (f32, f32) = (10.0, P_D_ABS_MAX_W);

/// Physical range of the action scale (the DC/DC rating the tanh output is scaled to), W.
/// Upper: no vehicle converter exceeds the largest plausible bus power [`P_D_ABS_MAX_W`]. Lower:
/// 100 W, a tenth of the smallest traction DC/DC converters (light EVs, ≈ 1 kW); it also catches a
/// rating written in kW (50 for 50 kW) for every converter below 100 kW.
pub const ACTION_SCALE_RANGE_W: (f32, f32) = (100.0, P_D_ABS_MAX_W);

/// Everything in a blob except the network parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Meta {
    pub norm: Normalisation,
    /// Output scale in W: the actor commands `action_scale_w · tanh(·)`.
    pub action_scale_w: f32,
    /// Free text: who made this, from what, when; "PLACEHOLDER" marks a non-trained fit.
    pub provenance: heapless::String<PROVENANCE_CAP>,
}

impl Meta {
    /// All-zero metadata (action scale 0: a never-decoded policy commands 0 W, or faults safely);
    /// all zero so a `static` of it lands in `.bss`.
    pub const EMPTY: Self = Self {
        norm: Normalisation {
            p_d_mean_w: 0.0,
            p_d_std_w: 0.0,
        },
        action_scale_w: 0.0,
        provenance: heapless::String::new(),
    };
}

/// A decoded policy: metadata and f32 weights.
#[derive(Clone, Debug, PartialEq)]
pub struct PolicyBlob<const I: usize, const H1: usize, const H2: usize> {
    pub meta: Meta,
    pub net: Mlp<I, H1, H2>,
}

/// The paper's 4-64-64-1 policy.
pub type Policy = PolicyBlob<{ crate::N_IN }, { crate::N_H1 }, { crate::N_H2 }>;

impl<const I: usize, const H1: usize, const H2: usize> PolicyBlob<I, H1, H2> {
    /// Zero policy; `const` so `static mut P: Policy = Policy::ZERO` lands in `.bss`.
    pub const ZERO: Self = Self {
        meta: Meta::EMPTY,
        net: Mlp::ZERO,
    };
}

/// Why a blob was refused. Every variant names what is wrong; none leaves a usable policy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WeightsError {
    /// The blob ends before `needed` bytes (it has `found`).
    Truncated { needed: usize, found: usize },
    /// The blob is longer than its header says.
    TrailingBytes { expected: usize, found: usize },
    /// The first four bytes are not `HESW`.
    BadMagic,
    /// A format version this build cannot read.
    WrongVersion { found: u16, supported: u16 },
    /// The CRC-32 does not match (the blob is corrupt).
    Crc { stored: u32, computed: u32 },
    /// Layer shapes `[n_in, n_h1, n_h2, n_out]` differ from the network this build runs.
    WrongShape { expected: [u16; 4], found: [u16; 4] },
    /// A field could not be decoded (bad varint, bad UTF-8, provenance too long …).
    Corrupt { field: &'static str },
    /// A parameter or constant is NaN or infinite (`index` counts parameters in file order).
    NonFinite { field: &'static str, index: usize },
    /// A constant is outside its physical range (see [`P_D_MEAN_RANGE_W`],
    /// [`P_D_STD_RANGE_W`], [`ACTION_SCALE_RANGE_W`]).
    OutOfRange {
        field: &'static str,
        value: f32,
        min: f32,
        max: f32,
    },
    /// Encoding: the output buffer is too small.
    BufferTooSmall,
    /// [`view`]: the blob is not 4-byte aligned in memory (or the target is big endian).
    Misaligned,
}

impl fmt::Display for WeightsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Truncated { needed, found } => {
                write!(f, "truncated weights blob: needs {needed} bytes, has {found}")
            }
            Self::TrailingBytes { expected, found } => write!(
                f,
                "weights blob has trailing bytes: header says {expected} bytes, file has {found}"
            ),
            Self::BadMagic => write!(f, "not a hess weights blob (magic is not \"HESW\")"),
            Self::WrongVersion { found, supported } => write!(
                f,
                "weights format version {found} is not supported (this build reads {supported})"
            ),
            Self::Crc { stored, computed } => write!(
                f,
                "weights blob is corrupt: CRC-32 stored {stored:#010x}, computed {computed:#010x}"
            ),
            Self::WrongShape { expected, found } => write!(
                f,
                "wrong network shape: blob has {found:?}, this build runs {expected:?} (in, h1, h2, out)"
            ),
            Self::Corrupt { field } => write!(f, "weights blob is corrupt in field `{field}`"),
            Self::NonFinite { field, index } => {
                write!(f, "non-finite value in field `{field}` (index {index})")
            }
            Self::OutOfRange {
                field,
                value,
                min,
                max,
            } => write!(
                f,
                "field `{field}` = {value:e} W is outside its physical range [{min:e}, {max:e}] W"
            ),
            Self::BufferTooSmall => write!(f, "output buffer too small for the weights blob"),
            Self::Misaligned => write!(
                f,
                "weights blob is not 4-byte aligned in memory (or the target is big endian)"
            ),
        }
    }
}

impl core::error::Error for WeightsError {}

/// Header of a blob (everything before the parameters except the provenance text).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Header {
    pub version: u16,
    pub total_len: usize,
    pub shape: [u16; 4],
    pub norm: Normalisation,
    pub action_scale_w: f32,
    pub crc32: u32,
}

fn take<'a, T: serde::Deserialize<'a>>(
    bytes: &'a [u8],
    field: &'static str,
) -> Result<(T, &'a [u8]), WeightsError> {
    postcard::take_from_bytes::<T>(bytes).map_err(|_| WeightsError::Corrupt { field })
}

fn finite(v: f32, field: &'static str, index: usize) -> Result<f32, WeightsError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(WeightsError::NonFinite { field, index })
    }
}

fn in_range(value: f32, field: &'static str, (min, max): (f32, f32)) -> Result<(), WeightsError> {
    finite(value, field, 0)?;
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(WeightsError::OutOfRange {
            field,
            value,
            min,
            max,
        })
    }
}

/// The blob's constants against their physical ranges (decoder and encoder alike).
fn check_constants(mean: f32, std: f32, scale: f32) -> Result<(), WeightsError> {
    in_range(mean, "p_d_mean_w", P_D_MEAN_RANGE_W)?;
    in_range(std, "p_d_std_w", P_D_STD_RANGE_W)?;
    in_range(scale, "action_scale_w", ACTION_SCALE_RANGE_W)
}

/// Name of parameter `index` for error messages.
fn param_field<const I: usize, const H1: usize, const H2: usize>(index: usize) -> &'static str {
    let l1 = I * H1;
    let b1 = l1 + H1;
    let l2 = b1 + H1 * H2;
    let b2 = l2 + H2;
    let l3 = b2 + H2;
    if index < l1 {
        "w1"
    } else if index < b1 {
        "b1"
    } else if index < l2 {
        "w2"
    } else if index < b2 {
        "b2"
    } else if index < l3 {
        "w3"
    } else {
        "b3"
    }
}

/// Check length, magic, version, CRC and shapes; return the header, the provenance and the
/// bytes where the parameters start.
fn parse_header<const I: usize, const H1: usize, const H2: usize>(
    bytes: &[u8],
) -> Result<(Header, &str, &[u8]), WeightsError> {
    let (magic, rest) = match bytes.split_first_chunk::<4>() {
        Some(v) => v,
        None => {
            return Err(WeightsError::Truncated {
                needed: MAGIC.len(),
                found: bytes.len(),
            })
        }
    };
    if *magic != MAGIC {
        return Err(WeightsError::BadMagic);
    }
    // Before the length field is known, running out of bytes means the blob is truncated.
    let short = |e: WeightsError| match e {
        WeightsError::Corrupt { .. } if rest.len() < 8 => WeightsError::Truncated {
            needed: bytes.len() + 1,
            found: bytes.len(),
        },
        e => e,
    };
    let (version, rest) = take::<u16>(rest, "version").map_err(short)?;
    if version != FORMAT_VERSION {
        return Err(WeightsError::WrongVersion {
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    let (total, rest) = take::<u32>(rest, "total_len").map_err(short)?;
    let total = total as usize;
    if bytes.len() < total {
        return Err(WeightsError::Truncated {
            needed: total,
            found: bytes.len(),
        });
    }
    if bytes.len() > total {
        return Err(WeightsError::TrailingBytes {
            expected: total,
            found: bytes.len(),
        });
    }
    let body_len = total
        .checked_sub(CRC_LEN)
        .ok_or(WeightsError::Corrupt { field: "total_len" })?;
    let (body, crc_bytes) = bytes
        .split_at_checked(body_len)
        .ok_or(WeightsError::Corrupt { field: "total_len" })?;
    let stored = match crc_bytes.first_chunk::<4>() {
        Some(c) => u32::from_le_bytes(*c),
        None => return Err(WeightsError::Corrupt { field: "crc32" }),
    };
    let computed = CRC32.checksum(body);
    if stored != computed {
        return Err(WeightsError::Crc { stored, computed });
    }
    // From here on only parse `body`'s tail (`rest` minus the CRC).
    let rest = rest
        .get(..rest.len().saturating_sub(CRC_LEN))
        .ok_or(WeightsError::Corrupt { field: "total_len" })?;
    let mut shape = [0_u16; 4];
    let mut rest = rest;
    for s in shape.iter_mut() {
        let (v, r) = take::<u16>(rest, "shape")?;
        *s = v;
        rest = r;
    }
    let expected = [I as u16, H1 as u16, H2 as u16, 1];
    if shape != expected || I > usize::from(u16::MAX) {
        return Err(WeightsError::WrongShape {
            expected,
            found: shape,
        });
    }
    let (mean, rest) = take::<f32>(rest, "p_d_mean_w")?;
    let (std, rest) = take::<f32>(rest, "p_d_std_w")?;
    let (scale, rest) = take::<f32>(rest, "action_scale_w")?;
    check_constants(mean, std, scale)?;
    let (prov, rest) = take::<&str>(rest, "provenance")?;
    if prov.len() > PROVENANCE_CAP {
        return Err(WeightsError::Corrupt {
            field: "provenance",
        });
    }
    let (pad, rest) = take::<&[u8]>(rest, "padding")?;
    let params_at = bytes.len() - CRC_LEN - rest.len();
    if pad.len() > 3 || pad.iter().any(|b| *b != 0) || params_at & 3 != 0 {
        return Err(WeightsError::Corrupt { field: "padding" });
    }
    let header = Header {
        version,
        total_len: total,
        shape,
        norm: Normalisation {
            p_d_mean_w: mean,
            p_d_std_w: std,
        },
        action_scale_w: scale,
        crc32: stored,
    };
    Ok((header, prov, rest))
}

/// Stream the parameters, calling `sink(index, value)` for each; the bytes must end exactly there.
fn walk_params<const I: usize, const H1: usize, const H2: usize>(
    mut rest: &[u8],
    mut sink: impl FnMut(usize, f32),
) -> Result<(), WeightsError> {
    for index in 0..Mlp::<I, H1, H2>::PARAMS {
        let field = param_field::<I, H1, H2>(index);
        let (v, r) = take::<f32>(rest, field)?;
        sink(index, finite(v, field, index)?);
        rest = r;
    }
    if rest.is_empty() {
        Ok(())
    } else {
        Err(WeightsError::Corrupt {
            field: "parameters (extra bytes before the CRC)",
        })
    }
}

/// Read only the header (for inspection tools), after full validation of the blob.
pub fn inspect<const I: usize, const H1: usize, const H2: usize>(
    bytes: &[u8],
) -> Result<(Header, &str), WeightsError> {
    let (header, prov, rest) = parse_header::<I, H1, H2>(bytes)?;
    walk_params::<I, H1, H2>(rest, |_, _| ())?;
    Ok((header, prov))
}

/// Decode `bytes` into `target` (typically a `static`). Validates the whole blob first; on error
/// `target` is left unchanged. Stack use is a few hundred bytes whatever the network size.
pub fn decode_into<const I: usize, const H1: usize, const H2: usize>(
    bytes: &[u8],
    target: &mut PolicyBlob<I, H1, H2>,
) -> Result<Header, WeightsError> {
    let (header, prov, rest) = parse_header::<I, H1, H2>(bytes)?;
    walk_params::<I, H1, H2>(rest, |_, _| ())?;
    // Second pass: everything is known good; write in place.
    target.meta.norm = header.norm;
    target.meta.action_scale_w = header.action_scale_w;
    target.meta.provenance.clear();
    target
        .meta
        .provenance
        .push_str(prov)
        .map_err(|()| WeightsError::Corrupt {
            field: "provenance",
        })?;
    let mut values = ParamWriter::new(&mut target.net);
    walk_params::<I, H1, H2>(rest, |_, v| values.push(v))?;
    Ok(header)
}

/// Writes parameters in file order into an [`Mlp`].
struct ParamWriter<'a, const I: usize, const H1: usize, const H2: usize> {
    net: &'a mut Mlp<I, H1, H2>,
    index: usize,
}

impl<'a, const I: usize, const H1: usize, const H2: usize> ParamWriter<'a, I, H1, H2> {
    fn new(net: &'a mut Mlp<I, H1, H2>) -> Self {
        Self { net, index: 0 }
    }

    fn push(&mut self, v: f32) {
        let target = self.index;
        // Locate the slot without indexing: walk the sections by size.
        let l1 = I * H1;
        let slot: Option<&mut f32> = if target < l1 {
            self.net
                .w1
                .get_mut(target / I.max(1))
                .and_then(|r| r.get_mut(target % I.max(1)))
        } else if target < l1 + H1 {
            self.net.b1.get_mut(target - l1)
        } else if target < l1 + H1 + H1 * H2 {
            let t = target - l1 - H1;
            self.net
                .w2
                .get_mut(t / H1.max(1))
                .and_then(|r| r.get_mut(t % H1.max(1)))
        } else if target < l1 + H1 + H1 * H2 + H2 {
            self.net.b2.get_mut(target - l1 - H1 - H1 * H2)
        } else if target < l1 + H1 + H1 * H2 + 2 * H2 {
            self.net.w3.get_mut(target - l1 - H1 - H1 * H2 - H2)
        } else {
            Some(&mut self.net.b3)
        };
        if let Some(s) = slot {
            *s = v;
        }
        self.index += 1;
    }
}

fn put<T: serde::Serialize>(v: &T, out: &mut [u8], pos: &mut usize) -> Result<(), WeightsError> {
    let tail = out.get_mut(*pos..).ok_or(WeightsError::BufferTooSmall)?;
    let used = postcard::to_slice(v, tail)
        .map_err(|_| WeightsError::BufferTooSmall)?
        .len();
    *pos += used;
    Ok(())
}

/// Encode `policy` into `out`; returns the number of bytes written. Refuses non-finite values and
/// constants outside their physical ranges (the same checks as the decoder), so every written
/// blob decodes.
pub fn encode<const I: usize, const H1: usize, const H2: usize>(
    policy: &PolicyBlob<I, H1, H2>,
    out: &mut [u8],
) -> Result<usize, WeightsError> {
    let m = &policy.meta;
    check_constants(m.norm.p_d_mean_w, m.norm.p_d_std_w, m.action_scale_w)?;
    let mut bad: Option<usize> = None;
    let mut idx = 0;
    policy.net.for_each_param(|v| {
        if !v.is_finite() && bad.is_none() {
            bad = Some(idx);
        }
        idx += 1;
    });
    if let Some(index) = bad {
        return Err(WeightsError::NonFinite {
            field: param_field::<I, H1, H2>(index),
            index,
        });
    }
    let total = encoded_len(policy);
    if out.len() < total {
        return Err(WeightsError::BufferTooSmall);
    }
    let mut pos = 0;
    let head = out
        .get_mut(..MAGIC.len())
        .ok_or(WeightsError::BufferTooSmall)?;
    head.copy_from_slice(&MAGIC);
    pos += MAGIC.len();
    put(&FORMAT_VERSION, out, &mut pos)?;
    put(&(total as u32), out, &mut pos)?;
    for s in [I as u16, H1 as u16, H2 as u16, 1_u16] {
        put(&s, out, &mut pos)?;
    }
    put(&m.norm.p_d_mean_w, out, &mut pos)?;
    put(&m.norm.p_d_std_w, out, &mut pos)?;
    put(&m.action_scale_w, out, &mut pos)?;
    put(&m.provenance.as_str(), out, &mut pos)?;
    let zeros = [0_u8; 3];
    let pad = zeros
        .get(..padding_len(pos))
        .ok_or(WeightsError::BufferTooSmall)?;
    put(&pad, out, &mut pos)?;
    let mut res = Ok(());
    policy.net.for_each_param(|v| {
        if res.is_ok() {
            res = put(&v, out, &mut pos);
        }
    });
    res?;
    let body = out.get(..pos).ok_or(WeightsError::BufferTooSmall)?;
    let crc = CRC32.checksum(body);
    let tail = out
        .get_mut(pos..pos + CRC_LEN)
        .ok_or(WeightsError::BufferTooSmall)?;
    tail.copy_from_slice(&crc.to_le_bytes());
    pos += CRC_LEN;
    debug_assert_eq!(pos, total);
    Ok(pos)
}

fn varint_len(mut v: u64) -> usize {
    let mut n = 1;
    while v >= 0x80 {
        v >>= 7;
        n += 1;
    }
    n
}

/// Padding bytes after a header of `header_len` bytes: the 1-byte length prefix plus the padding
/// bring the parameters to a multiple of 4.
fn padding_len(header_len: usize) -> usize {
    (4 - (header_len + 1) % 4) % 4
}

/// Exact encoded size of `policy` in bytes.
pub fn encoded_len<const I: usize, const H1: usize, const H2: usize>(
    policy: &PolicyBlob<I, H1, H2>,
) -> usize {
    let prov = policy.meta.provenance.len();
    // Everything before the padding, except the total-length field.
    let head = MAGIC.len()
        + varint_len(u64::from(FORMAT_VERSION))
        + [I, H1, H2, 1]
            .iter()
            .map(|s| varint_len(*s as u64))
            .sum::<usize>()
        + 3 * 4
        + varint_len(prov as u64)
        + prov;
    let tail = 4 * Mlp::<I, H1, H2>::PARAMS + CRC_LEN;
    // The length field counts itself and moves the padding: iterate to the fixed point.
    let mut total = head + tail + 1;
    for _ in 0..8 {
        let h = head + varint_len(total as u64);
        let next = h + 1 + padding_len(h) + tail;
        if next == total {
            break;
        }
        total = next;
    }
    total
}

/// Validate `bytes` completely and borrow its parameters in place (no copy). Needs the blob to
/// start at a 4-byte aligned address (embed it in a `#[repr(align(4))]` wrapper) and a
/// little-endian target; otherwise [`WeightsError::Misaligned`].
pub fn view<const I: usize, const H1: usize, const H2: usize>(
    bytes: &[u8],
) -> Result<(Header, &str, MlpView<'_, I, H1, H2>), WeightsError> {
    let (header, prov, rest) = parse_header::<I, H1, H2>(bytes)?;
    walk_params::<I, H1, H2>(rest, |_, _| ())?;
    if cfg!(target_endian = "big") {
        return Err(WeightsError::Misaligned);
    }
    let (w1, rest) = cast::<[[f32; I]; H1]>(rest)?;
    let (b1, rest) = cast::<[f32; H1]>(rest)?;
    let (w2, rest) = cast::<[[f32; H1]; H2]>(rest)?;
    let (b2, rest) = cast::<[f32; H2]>(rest)?;
    let (w3, rest) = cast::<[f32; H2]>(rest)?;
    let (b3, _) = cast::<f32>(rest)?;
    Ok((
        header,
        prov,
        MlpView {
            w1,
            b1,
            w2,
            b2,
            w3,
            b3: *b3,
        },
    ))
}

fn cast<T: bytemuck::Pod>(bytes: &[u8]) -> Result<(&T, &[u8]), WeightsError> {
    let (head, rest) =
        bytes
            .split_at_checked(core::mem::size_of::<T>())
            .ok_or(WeightsError::Corrupt {
                field: "parameters",
            })?;
    let v = bytemuck::try_from_bytes::<T>(head).map_err(|_| WeightsError::Misaligned)?;
    Ok((v, rest))
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::boxed::Box;
    use std::vec;
    use std::vec::Vec;

    type Small = PolicyBlob<2, 3, 2>;

    fn sample() -> Box<Policy> {
        let mut p = Box::new(Policy::ZERO);
        p.meta.norm = Normalisation {
            p_d_mean_w: 1234.5,
            p_d_std_w: 9876.0,
        };
        p.meta.action_scale_w = 50_000.0;
        p.meta.provenance.push_str("unit test").unwrap();
        let mut k = 0.0_f32;
        p.net
            .try_for_each_param_mut::<()>(|v| {
                k += 1.0;
                *v = libm::sinf(k) * 0.3;
                Ok(())
            })
            .unwrap();
        p
    }

    fn blob(p: &Policy) -> Vec<u8> {
        let mut out = vec![0_u8; encoded_len(p)];
        let n = encode(p, &mut out).unwrap();
        assert_eq!(n, out.len());
        out
    }

    #[test]
    fn round_trip() {
        let p = sample();
        let b = blob(&p);
        let mut q = Box::new(Policy::ZERO);
        let h = decode_into(&b, &mut q).unwrap();
        assert_eq!(*q, *p);
        assert_eq!(h.shape, [4, 64, 64, 1]);
        assert_eq!(h.total_len, b.len());
    }

    #[test]
    fn view_borrows_the_same_weights() {
        let p = sample();
        let b = blob(&p);
        // Copy into a 4-byte aligned buffer, as the firmware's wrapper does.
        let mut words = vec![0_u32; b.len().div_ceil(4)];
        let aligned: &mut [u8] = bytemuck::cast_slice_mut(&mut words);
        let aligned = &mut aligned[..b.len()];
        aligned.copy_from_slice(&b);
        let (h, prov, v) = view::<4, 64, 64>(aligned).unwrap();
        assert_eq!(prov, "unit test");
        assert_eq!(h.action_scale_w, 50_000.0);
        assert_eq!(v, p.net.as_view());
        // One byte off alignment: refused, not misread.
        let mut off = vec![0_u32; b.len().div_ceil(4) + 1];
        let bytes: &mut [u8] = bytemuck::cast_slice_mut(&mut off);
        bytes[1..1 + b.len()].copy_from_slice(&b);
        assert_eq!(
            view::<4, 64, 64>(&bytes[1..1 + b.len()]).map(|_| ()),
            Err(WeightsError::Misaligned)
        );
    }

    #[test]
    fn typed_errors() {
        let p = sample();
        let b = blob(&p);
        let mut q = Box::new(Policy::ZERO);
        assert!(matches!(
            decode_into(&b[..b.len() - 1], &mut q),
            Err(WeightsError::Truncated { .. })
        ));
        for n in [2, 4, 5, 6] {
            assert!(
                matches!(
                    decode_into(&b[..n], &mut q),
                    Err(WeightsError::Truncated { .. })
                ),
                "{n} bytes"
            );
        }
        let mut longer = b.clone();
        longer.push(0);
        assert!(matches!(
            decode_into(&longer, &mut q),
            Err(WeightsError::TrailingBytes { .. })
        ));
        let mut bad = b.clone();
        bad[0] = b'X';
        assert_eq!(decode_into(&bad, &mut q), Err(WeightsError::BadMagic));
        let mut bad = b.clone();
        bad[4] = 2;
        assert!(matches!(
            decode_into(&bad, &mut q),
            Err(WeightsError::WrongVersion { found: 2, .. })
        ));
        let mut bad = b.clone();
        let mid = bad.len() / 2;
        bad[mid] ^= 0x10;
        assert!(matches!(
            decode_into(&bad, &mut q),
            Err(WeightsError::Crc { .. })
        ));
        let mut small = Small::ZERO;
        assert!(matches!(
            decode_into(&b, &mut small),
            Err(WeightsError::WrongShape {
                expected: [2, 3, 2, 1],
                found: [4, 64, 64, 1]
            })
        ));
        // Nothing was written on error.
        assert_eq!(*q, Policy::ZERO);
    }

    #[test]
    fn encoder_refuses_non_finite() {
        let mut p = sample();
        p.net.w2[1][2] = f32::INFINITY;
        let mut out = vec![0_u8; encoded_len(&p)];
        assert_eq!(
            encode(&p, &mut out),
            Err(WeightsError::NonFinite {
                field: "w2",
                index: 4 * 64 + 64 + 64 + 2
            })
        );
    }

    #[test]
    fn non_finite_in_blob_is_rejected_even_with_good_crc() {
        let p = sample();
        let mut b = blob(&p);
        // Overwrite the last parameter (b3) with NaN and fix the CRC.
        let n = b.len();
        b[n - 8..n - 4].copy_from_slice(&f32::NAN.to_le_bytes());
        let crc = CRC32.checksum(&b[..n - 4]);
        b[n - 4..].copy_from_slice(&crc.to_le_bytes());
        let mut q = Box::new(Policy::ZERO);
        assert_eq!(
            decode_into(&b, &mut q),
            Err(WeightsError::NonFinite {
                field: "b3",
                index: Actor::PARAMS - 1
            })
        );
    }

    /// Overwrite the first occurrence of the f32 `old` in `b` with `new` and fix the CRC: a blob
    /// that passes every integrity check but carries the new constant.
    fn patched(b: &[u8], old: f32, new: f32) -> Vec<u8> {
        let mut b = b.to_vec();
        let at = b
            .windows(4)
            .position(|w| w == old.to_le_bytes())
            .expect("constant present");
        b[at..at + 4].copy_from_slice(&new.to_le_bytes());
        let n = b.len();
        let crc = CRC32.checksum(&b[..n - 4]);
        b[n - 4..].copy_from_slice(&crc.to_le_bytes());
        b
    }

    /// Issue 10 item 9: absurd constants behind a valid CRC are refused, naming field and value.
    #[test]
    fn absurd_constants_are_refused_with_field_and_value() {
        let p = sample();
        let b = blob(&p);
        let cases = [
            (50_000.0, 3.0e38, "action_scale_w"),
            (50_000.0, 1.0e-44, "action_scale_w"),
            (50_000.0, 50.0, "action_scale_w"),
            (50_000.0, -50_000.0, "action_scale_w"),
            (9876.0, 1.0e-44, "p_d_std_w"),
            (9876.0, 0.0, "p_d_std_w"),
            (9876.0, 2.0e7, "p_d_std_w"),
            (1234.5, 3.0e38, "p_d_mean_w"),
            (1234.5, -1.1e7, "p_d_mean_w"),
        ];
        for (old, new, field) in cases {
            let bad = patched(&b, old, new);
            let mut q = Box::new(Policy::ZERO);
            let e = decode_into(&bad, &mut q).unwrap_err();
            assert!(
                matches!(e, WeightsError::OutOfRange { field: f, value, .. } if f == field && value == new),
                "{field} = {new:e}: {e:?}"
            );
            let msg = std::format!("{e}");
            assert!(
                msg.contains(field) && msg.contains(&std::format!("{new:e}")),
                "{msg}"
            );
            assert_eq!(*q, Policy::ZERO);
            assert!(inspect::<4, 64, 64>(&bad).is_err());
        }
        // The edges of each range are accepted.
        for (old, new) in [
            (50_000.0, ACTION_SCALE_RANGE_W.0),
            (50_000.0, ACTION_SCALE_RANGE_W.1),
            (9876.0, P_D_STD_RANGE_W.0),
            (1234.5, P_D_MEAN_RANGE_W.0),
        ] {
            let mut q = Box::new(Policy::ZERO);
            decode_into(&patched(&b, old, new), &mut q).unwrap();
        }
        // NaN stays a NonFinite error.
        let mut q = Box::new(Policy::ZERO);
        assert!(matches!(
            decode_into(&patched(&b, 9876.0, f32::NAN), &mut q),
            Err(WeightsError::NonFinite {
                field: "p_d_std_w",
                ..
            })
        ));
    }

    #[test]
    fn encoder_refuses_absurd_constants() {
        let mut p = sample();
        p.meta.action_scale_w = 3.0e38;
        let mut out = vec![0_u8; encoded_len(&p)];
        assert!(matches!(
            encode(&p, &mut out),
            Err(WeightsError::OutOfRange {
                field: "action_scale_w",
                ..
            })
        ));
        let mut p = sample();
        p.meta.norm.p_d_std_w = 1.0e-44;
        assert!(matches!(
            encode(&p, &mut out),
            Err(WeightsError::OutOfRange {
                field: "p_d_std_w",
                ..
            })
        ));
    }

    #[test]
    fn errors_are_core_errors() {
        let e: &dyn core::error::Error = &WeightsError::BadMagic;
        assert!(std::format!("{e}").contains("HESW"));
    }

    use crate::policy::Actor;
}
