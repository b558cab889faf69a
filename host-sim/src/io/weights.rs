//! Host side of the weights blob (format: `controller::weights`): write, read and inspect files.
//! Every function returns a value or an error naming the file; writes go to a temporary file in
//! the same directory and are renamed into place, so a failed write never leaves half a blob.

use controller::weights::{self, Policy};
use controller::{QuantActor, N_IN};
use serde::Serialize;
use std::path::Path;

/// Encode `policy` and write it atomically to `path`.
pub fn write_blob(path: &Path, policy: &Policy) -> anyhow::Result<usize> {
    let buf = encode_blob(policy)
        .map_err(|e| anyhow::anyhow!("{}: cannot encode weights: {e}", path.display()))?;
    crate::io::atomic::write_atomic(path, &buf)?;
    Ok(buf.len())
}

/// The blob bytes of `policy` (the encoder validates every constant).
fn encode_blob(policy: &Policy) -> Result<Vec<u8>, weights::WeightsError> {
    let mut buf = vec![0_u8; weights::encoded_len(policy)];
    let n = weights::encode(policy, &mut buf)?;
    buf.truncate(n);
    Ok(buf)
}

/// Largest file read as a blob: the encoded size of this build's network with a provenance of
/// the format's maximum length ([`weights::PROVENANCE_CAP`] bytes), about 18.5 KB. No larger
/// file can be a valid blob, so reading stops one byte past it (`--weights /dev/zero`).
pub fn max_blob_bytes() -> u64 {
    let mut p = Box::new(Policy::ZERO);
    // Cannot fail: exactly PROVENANCE_CAP bytes.
    let _ = p
        .meta
        .provenance
        .push_str(&"x".repeat(weights::PROVENANCE_CAP));
    weights::encoded_len(&p) as u64
}

/// Largest weights JSON file read. The JSON of a blob ([`blob_to_json`]: 4,545 numbers) is
/// 87 KB for the placeholder; 16 MiB (~190×) leaves room for any formatting or digit count and
/// still stops a runaway input (`/dev/zero`) long before it matters for memory.
pub const MAX_JSON_BYTES: u64 = 16 * 1024 * 1024;

/// A blob file's bytes, refused past [`max_blob_bytes`].
pub(crate) fn read_blob_bytes(path: &Path) -> anyhow::Result<Vec<u8>> {
    Ok(crate::io::read_capped(
        path,
        max_blob_bytes(),
        "weights blob",
    )?)
}

/// Read and fully validate a blob.
pub fn read_blob(path: &Path) -> anyhow::Result<Box<Policy>> {
    let bytes = read_blob_bytes(path)?;
    decode_blob(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// Decode a blob held in memory.
pub fn decode_blob(bytes: &[u8]) -> Result<Box<Policy>, weights::WeightsError> {
    let mut p = Box::new(Policy::ZERO);
    weights::decode_into(bytes, &mut p)?;
    Ok(p)
}

/// What `inspect` reports about a blob.
#[derive(Clone, Debug, Serialize)]
pub struct BlobSummary {
    pub file: String,
    pub bytes: usize,
    pub format_version: u16,
    pub shape: [u16; 4],
    pub params: usize,
    pub p_d_mean_w: f32,
    pub p_d_std_w: f32,
    pub action_scale_w: f32,
    pub provenance: String,
    pub placeholder: bool,
    pub crc32: String,
    pub max_abs_weight: f32,
    /// Real value of one int16 weight LSB per layer on the integer path.
    pub int_weight_scales: [f32; 3],
    /// Largest |u_int − u_f32| / action scale over [`int_error_grid`] states.
    pub int_vs_f32_max_error: f64,
    pub int_error_states: usize,
}

/// The state grid used for the int-vs-f32 comparison: P̃_d ∈ [−4, 4] (33 points) × SoC_bat
/// {0.2, 0.8} × SoC_sc [0.5, 1] (11) × τ̂ {0, 0.5, 1}.
pub fn int_error_grid() -> Vec<[f32; N_IN]> {
    let mut v = Vec::new();
    for a in 0..=32 {
        for soc_bat in [0.2_f32, 0.8] {
            for c in 0..=10 {
                for tau in [0.0_f32, 0.5, 1.0] {
                    v.push([-4.0 + 0.25 * a as f32, soc_bat, 0.5 + 0.05 * c as f32, tau]);
                }
            }
        }
    }
    v
}

/// Max |int − f32| output difference over `states`, as a fraction of the action scale.
pub fn int_vs_f32_max_error(policy: &Policy, quant: &QuantActor, states: &[[f32; N_IN]]) -> f64 {
    states
        .iter()
        .map(|s| {
            let yf = f64::from(policy.net.forward_unit(s));
            let yq = f64::from(quant.forward_q12(s)) / 4096.0;
            (yf - yq).abs()
        })
        .fold(0.0, f64::max)
}

/// Inspect a blob file.
pub fn inspect(path: &Path) -> anyhow::Result<BlobSummary> {
    inspect_ref(&crate::io::policies::PolicyRef::File(path.to_path_buf()))
}

/// Inspect a blob, embedded (`builtin:<method>/<stem>`) or a file.
pub fn inspect_ref(blob: &crate::io::policies::PolicyRef) -> anyhow::Result<BlobSummary> {
    let bytes = blob.bytes()?;
    let name = blob.to_string();
    let (header, _) =
        weights::inspect::<{ controller::N_IN }, { controller::N_H1 }, { controller::N_H2 }>(
            &bytes,
        )
        .map_err(|e| anyhow::anyhow!("{}: {e}", name))?;
    let policy = decode_blob(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", name))?;
    let mut quant = Box::new(QuantActor::ZERO);
    quant
        .quantise_from(&policy.net)
        .map_err(|e| anyhow::anyhow!("{}: {e}", name))?;
    let mut max_abs = 0.0_f32;
    policy
        .net
        .for_each_param(|v| max_abs = max_abs.max(v.abs()));
    let grid = int_error_grid();
    Ok(BlobSummary {
        file: name,
        bytes: bytes.len(),
        format_version: header.version,
        shape: header.shape,
        params: controller::Actor::PARAMS,
        p_d_mean_w: header.norm.p_d_mean_w,
        p_d_std_w: header.norm.p_d_std_w,
        action_scale_w: header.action_scale_w,
        provenance: policy.meta.provenance.as_str().to_owned(),
        placeholder: policy.meta.provenance.contains("PLACEHOLDER"),
        crc32: format!("{:#010x}", header.crc32),
        max_abs_weight: max_abs,
        int_weight_scales: quant.weight_scale,
        int_vs_f32_max_error: int_vs_f32_max_error(&policy, &quant, &grid),
        int_error_states: grid.len(),
    })
}

/// The blob's content as JSON (for training tools outside Rust): `w1[j][i]` is the weight from
/// input `i` to neuron `j`; `w2` likewise; `w3[i]` from hidden-2 neuron `i` to the output.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WeightsJson {
    pub p_d_mean_w: f32,
    pub p_d_std_w: f32,
    pub action_scale_w: f32,
    pub provenance: String,
    pub w1: Vec<Vec<f32>>,
    pub b1: Vec<f32>,
    pub w2: Vec<Vec<f32>>,
    pub b2: Vec<f32>,
    pub w3: Vec<f32>,
    pub b3: f32,
}

impl WeightsJson {
    /// Copy of a decoded policy.
    pub fn from_policy(p: &Policy) -> Self {
        let n = &p.net;
        WeightsJson {
            p_d_mean_w: p.meta.norm.p_d_mean_w,
            p_d_std_w: p.meta.norm.p_d_std_w,
            action_scale_w: p.meta.action_scale_w,
            provenance: p.meta.provenance.as_str().to_owned(),
            w1: n.w1.iter().map(|r| r.to_vec()).collect(),
            b1: n.b1.to_vec(),
            w2: n.w2.iter().map(|r| r.to_vec()).collect(),
            b2: n.b2.to_vec(),
            w3: n.w3.to_vec(),
            b3: n.b3,
        }
    }

    /// Build a policy, checking every shape (errors name the field and the sizes).
    pub fn to_policy(&self) -> anyhow::Result<Box<Policy>> {
        fn fill<const N: usize>(
            dst: &mut [f32; N],
            src: &[f32],
            field: &str,
        ) -> anyhow::Result<()> {
            anyhow::ensure!(
                src.len() == N,
                "field `{field}`: {} values, expected {N}",
                src.len()
            );
            dst.copy_from_slice(src);
            Ok(())
        }
        let mut p = Box::new(Policy::ZERO);
        p.meta.norm.p_d_mean_w = self.p_d_mean_w;
        p.meta.norm.p_d_std_w = self.p_d_std_w;
        p.meta.action_scale_w = self.action_scale_w;
        p.meta.provenance.push_str(&self.provenance).map_err(|()| {
            anyhow::anyhow!(
                "field `provenance`: {} bytes, at most {}",
                self.provenance.len(),
                weights::PROVENANCE_CAP
            )
        })?;
        anyhow::ensure!(
            self.w1.len() == p.net.w1.len(),
            "field `w1`: {} rows, expected {}",
            self.w1.len(),
            p.net.w1.len()
        );
        for (k, (d, s)) in p.net.w1.iter_mut().zip(&self.w1).enumerate() {
            fill(d, s, &format!("w1[{k}]"))?;
        }
        fill(&mut p.net.b1, &self.b1, "b1")?;
        anyhow::ensure!(
            self.w2.len() == p.net.w2.len(),
            "field `w2`: {} rows, expected {}",
            self.w2.len(),
            p.net.w2.len()
        );
        for (k, (d, s)) in p.net.w2.iter_mut().zip(&self.w2).enumerate() {
            fill(d, s, &format!("w2[{k}]"))?;
        }
        fill(&mut p.net.b2, &self.b2, "b2")?;
        fill(&mut p.net.w3, &self.w3, "w3")?;
        p.net.b3 = self.b3;
        Ok(p)
    }
}

/// Write the JSON form of a blob.
pub fn blob_to_json(path: &Path) -> anyhow::Result<String> {
    let p = read_blob(path)?;
    Ok(serde_json::to_string_pretty(&WeightsJson::from_policy(&p))?)
}

/// Encode a JSON weights file (see [`WeightsJson`]) into a blob at `out` (atomic write).
pub fn json_to_blob(json: &Path, out: &Path) -> anyhow::Result<usize> {
    let text = crate::io::read_capped_text(json, MAX_JSON_BYTES, "weights JSON file")?;
    let w: WeightsJson =
        serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", json.display()))?;
    let p = w
        .to_policy()
        .map_err(|e| anyhow::anyhow!("{}: {e}", json.display()))?;
    // Content errors name the JSON file, write errors `out`: each the file they are about.
    let buf = encode_blob(&p)
        .map_err(|e| anyhow::anyhow!("{}: cannot encode weights: {e}", json.display()))?;
    crate::io::atomic::write_atomic(out, &buf)?;
    Ok(buf.len())
}

/// `text` safe to print on a terminal: control characters (C0, DEL, C1: ESC starts terminal
/// escape sequences) and the invisible bidirectional/format characters (which can reorder or hide
/// what is shown) are written as `\u{..}` escapes; everything else is kept.
pub fn terminal_safe(text: &str) -> String {
    let hidden = |c: char| {
        c.is_control()
            || matches!(c, '\u{200b}'..='\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2060}'..='\u{2069}' | '\u{feff}')
    };
    text.chars()
        .map(|c| {
            if hidden(c) {
                c.escape_unicode().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// Human-readable rendering of a [`BlobSummary`] (file name and provenance made terminal-safe,
/// [`terminal_safe`]: a blob's provenance is free text from whoever wrote the blob).
pub fn render(s: &BlobSummary) -> String {
    format!(
        "file            {}\nbytes           {}\nformat version  {}\nshape           {:?}\nparameters      {}\n\
         P_d mean / std  {} W / {} W\naction scale    {} W\nplaceholder     {}\nCRC-32          {}\n\
         max |weight|    {}\nint LSB scales  {:?}\nint vs f32      max |Δ| = {:.3e} of the action scale over {} states\n\
         provenance      {}\n",
        terminal_safe(&s.file),
        s.bytes,
        s.format_version,
        s.shape,
        s.params,
        s.p_d_mean_w,
        s.p_d_std_w,
        s.action_scale_w,
        s.placeholder,
        s.crc32,
        s.max_abs_weight,
        s.int_weight_scales,
        s.int_vs_f32_max_error,
        s.int_error_states,
        terminal_safe(&s.provenance)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_read_round_trip_and_errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.bin");
        let mut p = Box::new(Policy::ZERO);
        p.meta.norm.p_d_std_w = 1000.0;
        p.meta.action_scale_w = 1000.0;
        p.net.b3 = 0.25;
        write_blob(&path, &p).unwrap();
        let q = read_blob(&path).unwrap();
        assert_eq!(*q, *p);
        let mut bytes = std::fs::read(&path).unwrap();
        bytes.truncate(bytes.len() - 3);
        let bad = dir.path().join("bad.bin");
        std::fs::write(&bad, &bytes).unwrap();
        let e = read_blob(&bad).unwrap_err().to_string();
        assert!(e.contains("bad.bin") && e.contains("truncated"), "{e}");
        let s = inspect(&path).unwrap();
        assert!(!s.placeholder);
        assert_eq!(s.shape, [4, 64, 64, 1]);
        // JSON round trip, and a clear error for a wrong shape.
        let json = dir.path().join("w.json");
        std::fs::write(&json, blob_to_json(&path).unwrap()).unwrap();
        let back = dir.path().join("back.bin");
        json_to_blob(&json, &back).unwrap();
        assert_eq!(std::fs::read(&back).unwrap(), std::fs::read(&path).unwrap());
        let mut w: WeightsJson =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        w.b2.pop();
        std::fs::write(&json, serde_json::to_string(&w).unwrap()).unwrap();
        let e = json_to_blob(&json, &back).unwrap_err().to_string();
        assert!(e.contains("w.json") && e.contains("`b2`"), "{e}");
    }

    #[test]
    fn the_largest_possible_blob_is_read_and_one_byte_more_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("max.bin");
        let mut p = Box::new(Policy::ZERO);
        p.meta.norm.p_d_std_w = 100.0;
        p.meta.action_scale_w = 1000.0;
        p.meta
            .provenance
            .push_str(&"p".repeat(weights::PROVENANCE_CAP))
            .unwrap();
        let n = write_blob(&path, &p).unwrap();
        assert_eq!(n as u64, max_blob_bytes());
        assert!((18_000..19_000).contains(&n), "{n}");
        assert_eq!(*read_blob(&path).unwrap(), *p);
        let big = dir.path().join("big.bin");
        std::fs::write(&big, vec![0_u8; n + 1]).unwrap();
        let e = format!("{:#}", read_blob(&big).unwrap_err());
        assert_eq!(
            e,
            format!(
                "{}: file is larger than {n} bytes, the limit for a weights blob",
                big.display()
            )
        );
    }

    #[test]
    fn terminal_safe_escapes_control_and_bidi_characters() {
        assert_eq!(terminal_safe("plain ünïcode €"), "plain ünïcode €");
        assert_eq!(
            terminal_safe("a\u{1b}[31mred\u{7}\u{9b}2J\r\n\u{202e}x"),
            "a\\u{1b}[31mred\\u{7}\\u{9b}2J\\u{d}\\u{a}\\u{202e}x"
        );
    }
}
