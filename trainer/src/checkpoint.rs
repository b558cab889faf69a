//! Training checkpoints: one file holding a JSON header (configuration fingerprint, counters,
//! generator states, the convergence log so far) and named binary sections (burn module records
//! of the networks, which keep their parameter ids, burn optimizer records keyed by those ids,
//! the replay buffer), closed by a CRC-32. Written atomically (temporary file + rename), so a
//! kill at any moment leaves the previous checkpoint or the new one, never half of one.
//!
//! Layout: `b"HESSCKPT"`, u32 format version, u64 header length, the header (UTF-8 JSON),
//! u32 section count, per section (u32 name length, name, u64 data length, data), u32 CRC-32/
//! ISO-HDLC of every preceding byte; integers little endian.

use anyhow::{anyhow, bail, ensure, Context, Result};
use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;
use std::collections::BTreeMap;
use std::path::Path;

const MAGIC: &[u8; 8] = b"HESSCKPT";
/// Format version of this layout.
pub const FORMAT_VERSION: u32 = 1;
const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// A decoded checkpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    pub header: serde_json::Value,
    pub sections: BTreeMap<String, Vec<u8>>,
}

impl Checkpoint {
    /// The named section, or an error naming it and the file.
    pub fn section(&self, name: &str) -> Result<&[u8]> {
        self.sections
            .get(name)
            .map(Vec::as_slice)
            .ok_or_else(|| anyhow!("checkpoint has no section `{name}`"))
    }
}

/// Encode header and sections.
pub fn encode(header: &serde_json::Value, sections: &[(&str, &[u8])]) -> Result<Vec<u8>> {
    let h = serde_json::to_vec(header)?;
    let mut out = Vec::with_capacity(
        32 + h.len()
            + sections
                .iter()
                .map(|(n, d)| 12 + n.len() + d.len())
                .sum::<usize>(),
    );
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(h.len() as u64).to_le_bytes());
    out.extend_from_slice(&h);
    out.extend_from_slice(&u32::try_from(sections.len())?.to_le_bytes());
    for (name, data) in sections {
        out.extend_from_slice(&u32::try_from(name.len())?.to_le_bytes());
        out.extend_from_slice(name.as_bytes());
        out.extend_from_slice(&(data.len() as u64).to_le_bytes());
        out.extend_from_slice(data);
    }
    let crc = CRC32.checksum(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

/// A cursor that refuses to read past the end.
struct Cursor<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|e| *e <= self.b.len())
            .ok_or_else(|| anyhow!("truncated checkpoint (reading {what})"))?;
        let s = &self.b[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn u32(&mut self, what: &str) -> Result<u32> {
        let s = self.take(4, what)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn u64(&mut self, what: &str) -> Result<usize> {
        let s = self.take(8, what)?;
        let mut w = [0u8; 8];
        w.copy_from_slice(s);
        usize::try_from(u64::from_le_bytes(w)).map_err(|_| anyhow!("{what} too large"))
    }
}

/// Decode and verify a checkpoint's bytes.
pub fn decode(b: &[u8]) -> Result<Checkpoint> {
    ensure!(
        b.len() >= MAGIC.len() + 4 && &b[..MAGIC.len()] == MAGIC,
        "not a hess-train checkpoint (magic is not \"HESSCKPT\")"
    );
    let body_len = b.len() - 4;
    let stored = u32::from_le_bytes([
        b[body_len],
        b[body_len + 1],
        b[body_len + 2],
        b[body_len + 3],
    ]);
    let computed = CRC32.checksum(&b[..body_len]);
    ensure!(
        stored == computed,
        "checkpoint is corrupt: CRC-32 stored {stored:#010x}, computed {computed:#010x}"
    );
    let mut c = Cursor {
        b: &b[..body_len],
        pos: MAGIC.len(),
    };
    let version = c.u32("format version")?;
    ensure!(
        version == FORMAT_VERSION,
        "checkpoint format version {version} is not supported (this build reads {FORMAT_VERSION})"
    );
    let hl = c.u64("header length")?;
    let header = serde_json::from_slice(c.take(hl, "header")?).context("checkpoint header")?;
    let n = c.u32("section count")?;
    let mut sections = BTreeMap::new();
    for _ in 0..n {
        let nl = c.u32("section name length")? as usize;
        let name = std::str::from_utf8(c.take(nl, "section name")?)
            .context("checkpoint section name")?
            .to_owned();
        let dl = c.u64("section length")?;
        let data = c.take(dl, &name)?.to_vec();
        if sections.insert(name.clone(), data).is_some() {
            bail!("checkpoint has section `{name}` twice");
        }
    }
    ensure!(c.pos == body_len, "checkpoint has trailing bytes");
    Ok(Checkpoint { header, sections })
}

/// Write atomically to `path`.
pub fn write(path: &Path, header: &serde_json::Value, sections: &[(&str, &[u8])]) -> Result<()> {
    let bytes = encode(header, sections)?;
    hess::io::atomic::write_atomic(path, &bytes)
        .with_context(|| format!("writing checkpoint {}", path.display()))?;
    Ok(())
}

/// Read and verify `path`; errors name the file.
pub fn read(path: &Path) -> Result<Checkpoint> {
    let b =
        std::fs::read(path).with_context(|| format!("reading checkpoint {}", path.display()))?;
    decode(&b).with_context(|| format!("checkpoint {}", path.display()))
}

/// A module's burn record (parameter ids included) as bytes.
pub fn module_bytes<M: Module>(m: &M) -> Result<Vec<u8>> {
    let b = m
        .clone()
        .into_record()
        .into_bytes()
        .map_err(|e| anyhow!("saving network: {e}"))?;
    Ok(b.to_vec())
}

/// Load a module record saved by [`module_bytes`] into `m` (same architecture; parameter ids
/// restored, so optimizer state keyed by them applies again).
pub fn load_module<M: Module>(m: M, bytes: &[u8], what: &str) -> Result<M> {
    let rec = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes.to_vec()))
        .map_err(|e| anyhow!("checkpoint section `{what}`: {e}"))?;
    m.try_load_record(rec)
        .map_err(|e| anyhow!("checkpoint section `{what}`: {e}"))
}

/// An optimizer's state as bytes.
pub fn optimizer_bytes(o: &ModuleOptimizer) -> Result<Vec<u8>> {
    Ok(o.into_bytes()
        .map_err(|e| anyhow!("saving optimizer state: {e}"))?
        .to_vec())
}

/// Restore optimizer state saved by [`optimizer_bytes`] into a fresh optimizer.
pub fn load_optimizer(o: ModuleOptimizer, bytes: &[u8], what: &str) -> Result<ModuleOptimizer> {
    o.from_bytes(Bytes::from_bytes_vec(bytes.to_vec()))
        .map_err(|e| anyhow!("checkpoint section `{what}`: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::train_device;
    use crate::nets::{param_values, tensor2, Actor};
    use burn::optim::{AdamConfig, GradientsParams};

    #[test]
    fn container_round_trip_and_damage() {
        let h = serde_json::json!({"a": 1, "b": [1.5, "x"]});
        let s1 = vec![1u8, 2, 3];
        let s2 = vec![0u8; 1000];
        let bytes = encode(&h, &[("one", &s1), ("two", &s2)]).unwrap();
        let c = decode(&bytes).unwrap();
        assert_eq!(c.header, h);
        assert_eq!(c.section("one").unwrap(), &s1[..]);
        assert_eq!(c.section("two").unwrap(), &s2[..]);
        assert!(c
            .section("three")
            .unwrap_err()
            .to_string()
            .contains("three"));
        // Any flipped byte or truncation is refused.
        for i in [0, 9, 20, bytes.len() / 2, bytes.len() - 1] {
            let mut b = bytes.clone();
            b[i] ^= 0x40;
            assert!(decode(&b).is_err(), "byte {i}");
        }
        assert!(decode(&bytes[..bytes.len() - 3]).is_err());
        assert!(decode(b"garbage")
            .unwrap_err()
            .to_string()
            .contains("HESSCKPT"));
    }

    /// Networks and optimizer state survive a round trip: the restored pair takes exactly the
    /// step the original takes.
    #[test]
    fn network_and_optimizer_round_trip() {
        let td = train_device();
        let s = tensor2(vec![0.1, 0.5, 0.7, 0.2, -1.0, 0.4, 0.9, 0.8], 2, 4, &td);
        let y = tensor2(vec![0.3, -0.2], 2, 1, &td);
        let step = |a: Actor, o: &mut ModuleOptimizer| -> Actor {
            let l = (a.forward(s.clone()) - y.clone()).powi_scalar(2).mean();
            let g = GradientsParams::from_grads(l.backward(), &a);
            o.step(1e-2, a, g)
        };
        let mut opt = AdamConfig::new().init();
        let mut a = Actor::new(42, &td);
        for _ in 0..3 {
            a = step(a, &mut opt);
        }
        let (ab, ob) = (module_bytes(&a).unwrap(), optimizer_bytes(&opt).unwrap());
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("c.ckpt");
        write(
            &f,
            &serde_json::json!({"k": 3}),
            &[("actor", &ab), ("opt", &ob)],
        )
        .unwrap();
        let c = read(&f).unwrap();
        let mut a2 = load_module(Actor::new(7, &td), c.section("actor").unwrap(), "actor").unwrap();
        let mut opt2 =
            load_optimizer(AdamConfig::new().init(), c.section("opt").unwrap(), "opt").unwrap();
        assert!(
            param_values(&a2) == param_values(&a),
            "weights differ after load"
        );
        a = step(a, &mut opt);
        a2 = step(a2, &mut opt2);
        assert!(
            param_values(&a2) == param_values(&a),
            "the restored optimizer takes another step"
        );
        // A fresh optimizer (no moments) would not.
        let mut a3 = load_module(Actor::new(7, &td), &ab, "actor").unwrap();
        let mut fresh = AdamConfig::new().init();
        a3 = step(a3, &mut fresh);
        assert!(param_values(&a3) != param_values(&a));
        // A record of another network is refused with the section's name.
        let c2 = crate::nets::Critics::new(1, 16, &td);
        let e = load_module(c2, &ab, "critics").unwrap_err().to_string();
        assert!(e.contains("critics"), "{e}");
    }
}
