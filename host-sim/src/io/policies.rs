//! The shipped policies, embedded in this build (`host-sim/build.rs` includes every
//! `policies/<method>/*.bin` with its `.json` summary), so that a default never depends on the
//! working directory: `hess feasibility` outside the repository, or the Python wheel, uses the
//! same policies as a run at the repository root. A policies directory given explicitly (same
//! layout as `policies/`) replaces the embedded copy.
//!
//! Every policy has a name (`builtin:<method>/<stem>` or the file's path) and a fingerprint (the
//! blob's CRC-32, the one `hess weights inspect` prints and the firmware checks), which reports
//! carry so that a figure always says which weights made it.

use crate::io::weights;
use anyhow::{anyhow, bail, Context, Result};
use controller::weights::Policy;
use std::borrow::Cow;
use std::fmt;
use std::path::{Path, PathBuf};

include!(concat!(env!("OUT_DIR"), "/shipped_policies.rs"));

/// How a policy name refers to the embedded copy: `builtin:drl-bc/sedan-cltc_p-109s1p`.
pub const BUILTIN_PREFIX: &str = "builtin:";

/// The folder of the general (per vehicle and era) policies.
pub const GENERAL: &str = "general";

/// Largest `.json` summary read beside a blob (the general policies' are about 25 kB).
const MAX_SUMMARY_BYTES: u64 = 16 << 20;

/// One weights blob: embedded in this build, or a file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PolicyRef {
    /// The embedded `<method>/<stem>.bin` (the string is `<method>/<stem>`).
    Builtin(&'static str),
    /// A blob file.
    File(PathBuf),
}

impl fmt::Display for PolicyRef {
    /// `builtin:<method>/<stem>` or the path: what reports print and what [`PolicyRef::parse`]
    /// reads back.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PolicyRef::Builtin(stem) => write!(f, "{BUILTIN_PREFIX}{stem}"),
            PolicyRef::File(p) => write!(f, "{}", p.display()),
        }
    }
}

impl From<PathBuf> for PolicyRef {
    fn from(p: PathBuf) -> Self {
        PolicyRef::File(p)
    }
}

/// The embedded file `key` (`<method>/<file>`).
fn embedded(key: &str) -> Option<(&'static str, &'static [u8])> {
    EMBEDDED
        .binary_search_by(|(k, _)| (*k).cmp(key))
        .ok()
        .map(|i| EMBEDDED[i])
}

/// The names of every embedded blob (`builtin:<method>/<stem>`), sorted.
pub fn builtin_names() -> Vec<String> {
    EMBEDDED
        .iter()
        .filter_map(|(k, _)| k.strip_suffix(".bin"))
        .map(|s| format!("{BUILTIN_PREFIX}{s}"))
        .collect()
}

impl PolicyRef {
    /// `builtin:<method>/<stem>` (an error naming the embedded ones if there is no such policy)
    /// or a file path (read later, errors name it).
    pub fn parse(s: &str) -> Result<PolicyRef> {
        let Some(stem) = s.strip_prefix(BUILTIN_PREFIX) else {
            return Ok(PolicyRef::File(s.into()));
        };
        let key = format!("{stem}.bin");
        let (k, _) = embedded(&key).ok_or_else(|| {
            anyhow!(
                "no built-in policy `{s}`; this build has {}",
                builtin_names().join(", ")
            )
        })?;
        Ok(PolicyRef::Builtin(
            k.strip_suffix(".bin").expect("looked up with .bin"),
        ))
    }

    /// The file name without `.bin` (`sedan-2030`), the policy's short name in tables.
    pub fn stem(&self) -> String {
        match self {
            PolicyRef::Builtin(k) => k.rsplit('/').next().unwrap_or(k).to_owned(),
            PolicyRef::File(p) => p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
        }
    }

    /// The blob's bytes (a file is read with the blob size cap).
    pub fn bytes(&self) -> Result<Cow<'static, [u8]>> {
        match self {
            PolicyRef::Builtin(stem) => Ok(Cow::Borrowed(
                embedded(&format!("{stem}.bin"))
                    .expect("a Builtin ref names an embedded file")
                    .1,
            )),
            PolicyRef::File(p) => Ok(Cow::Owned(weights::read_blob_bytes(p)?)),
        }
    }

    /// Read and fully validate the blob (errors name it).
    pub fn read(&self) -> Result<Box<Policy>> {
        weights::decode_blob(&self.bytes()?).map_err(|e| anyhow!("{self}: {e}"))
    }

    /// The blob's CRC-32 as `hess weights inspect` prints it (`0x…`): which weights a report
    /// used, whatever the file is called.
    pub fn fingerprint(&self) -> Result<String> {
        let bytes = self.bytes()?;
        let (header, _) = controller::weights::inspect::<
            { controller::N_IN },
            { controller::N_H1 },
            { controller::N_H2 },
        >(&bytes)
        .map_err(|e| anyhow!("{self}: {e}"))?;
        Ok(format!("crc32:{:#010x}", header.crc32))
    }

    /// The summary parsed, or None for a blob file without a `.json` beside it (a bare blob;
    /// every embedded blob has one). A summary that exists but does not parse is an error.
    pub fn summary(&self) -> Result<Option<serde_json::Value>> {
        if let PolicyRef::File(p) = self {
            if !p.with_extension("json").is_file() {
                return Ok(None);
            }
        }
        serde_json::from_str(&self.summary_json()?)
            .map(Some)
            .with_context(|| format!("{self}: the summary is not JSON"))
    }

    /// The trainer's `.json` summary beside the blob (the general policies' metadata).
    pub fn summary_json(&self) -> Result<String> {
        match self {
            PolicyRef::Builtin(stem) => {
                let key = format!("{stem}.json");
                let (_, bytes) = embedded(&key)
                    .ok_or_else(|| anyhow!("{self}: no summary {BUILTIN_PREFIX}{key} embedded"))?;
                String::from_utf8(bytes.to_vec())
                    .map_err(|_| anyhow!("{BUILTIN_PREFIX}{key}: not UTF-8"))
            }
            PolicyRef::File(p) => {
                let path = p.with_extension("json");
                Ok(
                    crate::io::read_capped_text(&path, MAX_SUMMARY_BYTES, "policy summary")
                        .with_context(|| format!("{}: the policy's summary", path.display()))?,
                )
            }
        }
    }
}

/// Which policy a caller wants: the one lookup key of [`PolicySet::find`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PolicyKey<'a> {
    /// The folder: `bc`, `td3`, `drl-bc` (one policy per scenario) or [`GENERAL`].
    pub method: &'a str,
    pub vehicle: &'a str,
    /// (cycle, NsXpY) of a per-scenario method; None for [`GENERAL`].
    pub scenario: Option<(&'a str, &'a str)>,
    /// The era of a [`GENERAL`] policy (None: the preset's default era, `<vehicle>.bin`). The
    /// per-scenario policies are trained in the default era only and take None.
    pub era: Option<&'a str>,
}

impl PolicyKey<'_> {
    /// `<method>/<stem>` under a policies directory.
    fn stem(&self) -> Result<String> {
        let m = self.method;
        match (m == GENERAL, self.scenario, self.era) {
            (true, None, None) => Ok(format!("{m}/{}", self.vehicle)),
            (true, None, Some(era)) => Ok(format!("{m}/{}-{era}", self.vehicle)),
            (true, Some(_), _) => bail!("general policies are per vehicle and era, not per scenario"),
            (false, Some((cycle, sc)), None) => Ok(format!("{m}/{}-{cycle}-{sc}", self.vehicle)),
            (false, None, _) => bail!("`{m}` policies are per scenario: give the cycle and SC size"),
            (false, Some(_), Some(era)) => bail!(
                "`{m}` policies are trained in the default era only (no `{era}` variant); the era policies are `{GENERAL}`"
            ),
        }
    }
}

/// Where shipped policies come from: the copy embedded in this build (the default) or a
/// directory laid out like `policies/` (`<dir>/<method>/…`).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum PolicySet {
    #[default]
    Builtin,
    Dir(PathBuf),
}

impl fmt::Display for PolicySet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PolicySet::Builtin => write!(f, "the built-in policies"),
            PolicySet::Dir(d) => write!(f, "{}", d.display()),
        }
    }
}

impl PolicySet {
    /// An explicitly given directory, else the embedded copy.
    pub fn new(dir: Option<&Path>) -> PolicySet {
        dir.map_or(PolicySet::Builtin, |d| PolicySet::Dir(d.to_path_buf()))
    }

    /// A given directory must be one (a typo is an error, not a silent "no policy"); the error
    /// says what the path is instead (`/dev/null`: not a directory; a missing one: the OS's
    /// "No such file or directory").
    pub fn check(&self) -> Result<()> {
        match self {
            PolicySet::Dir(d) => match std::fs::metadata(d) {
                Ok(m) if m.is_dir() => Ok(()),
                Ok(_) => bail!("policies directory {}: is not a directory", d.display()),
                Err(e) => bail!("policies directory {}: {e}", d.display()),
            },
            PolicySet::Builtin => Ok(()),
        }
    }

    /// The one lookup of a shipped policy: the blob of `key` in this set, None if it has none.
    pub fn find(&self, key: &PolicyKey) -> Result<Option<PolicyRef>> {
        let stem = key.stem()?;
        Ok(match self {
            PolicySet::Builtin => embedded(&format!("{stem}.bin"))
                .map(|(k, _)| PolicyRef::Builtin(k.strip_suffix(".bin").expect("a .bin key"))),
            PolicySet::Dir(d) => {
                let f = d.join(format!("{stem}.bin"));
                f.is_file().then_some(PolicyRef::File(f))
            }
        })
    }

    /// Every blob under `<method>/` of this set, sorted by name.
    pub fn list(&self, method: &str) -> Result<Vec<PolicyRef>> {
        match self {
            PolicySet::Builtin => {
                let prefix = format!("{method}/");
                Ok(EMBEDDED
                    .iter()
                    .filter(|(k, _)| k.starts_with(&prefix) && k.ends_with(".bin"))
                    .map(|(k, _)| PolicyRef::Builtin(k.strip_suffix(".bin").expect("a .bin key")))
                    .collect())
            }
            PolicySet::Dir(root) => {
                let d = root.join(method);
                if !d.is_dir() {
                    return Ok(Vec::new());
                }
                let mut v: Vec<PathBuf> = std::fs::read_dir(&d)
                    .with_context(|| format!("reading {}", d.display()))?
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|e| e == "bin"))
                    .collect();
                v.sort();
                Ok(v.into_iter().map(PolicyRef::File).collect())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repo_policies() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies")
    }

    #[test]
    fn every_shipped_blob_and_summary_is_embedded_byte_for_byte() {
        let mut on_disk = 0;
        for (key, bytes) in EMBEDDED {
            assert_eq!(
                *bytes,
                &std::fs::read(repo_policies().join(key)).unwrap()[..],
                "{key}"
            );
            on_disk += 1;
        }
        // what build.rs takes: every .bin and .json, not the training logs
        let expected = std::fs::read_dir(repo_policies())
            .unwrap()
            .flat_map(|m| std::fs::read_dir(m.unwrap().path()).unwrap())
            .map(|f| f.unwrap().file_name().into_string().unwrap())
            .filter(|n| n.ends_with(".bin") || (n.ends_with(".json") && !n.contains(".log.")))
            .count();
        assert_eq!(on_disk, expected);
        assert!(on_disk > 20, "{on_disk}");
    }

    #[test]
    fn builtin_and_directory_lookups_agree() {
        let key = PolicyKey {
            method: "drl-bc",
            vehicle: "sedan",
            scenario: Some(("cltc_p", "109s1p")),
            era: None,
        };
        let b = PolicySet::Builtin.find(&key).unwrap().unwrap();
        assert_eq!(b.to_string(), "builtin:drl-bc/sedan-cltc_p-109s1p");
        let f = PolicySet::Dir(repo_policies()).find(&key).unwrap().unwrap();
        assert_eq!(b.bytes().unwrap(), f.bytes().unwrap());
        assert_eq!(b.fingerprint().unwrap(), f.fingerprint().unwrap());
        assert!(b.fingerprint().unwrap().starts_with("crc32:0x"));
        assert_eq!(*b.read().unwrap(), *f.read().unwrap());
        // the name parses back; an unknown name lists what there is
        assert_eq!(PolicyRef::parse(&b.to_string()).unwrap(), b);
        let e = PolicyRef::parse("builtin:drl-bc/lorry")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("builtin:drl-bc/lorry") && e.contains(&b.to_string()),
            "{e}"
        );
        // general policies: per vehicle and era, with their summary
        let g = PolicyKey {
            method: GENERAL,
            vehicle: "bus",
            scenario: None,
            era: Some("2030+"),
        };
        let gb = PolicySet::Builtin.find(&g).unwrap().unwrap();
        assert_eq!(gb.to_string(), "builtin:general/bus-2030+");
        assert_eq!(
            gb.summary_json().unwrap(),
            std::fs::read_to_string(repo_policies().join("general/bus-2030+.json")).unwrap()
        );
        let listed = PolicySet::Builtin.list(GENERAL).unwrap();
        let dir_listed = PolicySet::Dir(repo_policies()).list(GENERAL).unwrap();
        assert_eq!(listed.len(), dir_listed.len());
        assert!(listed.contains(&gb));
        // keys that name no layout are errors, a missing policy is None
        assert!(PolicySet::Builtin
            .find(&PolicyKey {
                era: Some("2030"),
                ..key
            })
            .is_err());
        assert!(PolicySet::Builtin
            .find(&PolicyKey {
                scenario: None,
                ..key
            })
            .is_err());
        assert_eq!(
            PolicySet::Builtin
                .find(&PolicyKey {
                    vehicle: "lorry",
                    ..key
                })
                .unwrap(),
            None
        );
        assert!(PolicySet::Dir("/nonexistent".into()).check().is_err());
    }
}
