//! Input files read with a size cap: a path like `/dev/zero`, a FIFO fed forever or a stray
//! multi-gigabyte file must give an error, not fill the memory. Every input file of hess (preset,
//! cycle, weights blob, weights JSON) goes through [`read_capped`]; each caller picks a cap far
//! above any real file of its kind and justifies it where the constant is defined.

use std::io::Read;
use std::path::Path;

/// A file that could not be read. The cause is part of the message and not also a
/// [`std::error::Error::source`], so a chain printer (`{:#}`) shows it exactly once.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{path}: cannot read {what}: {cause}")]
    Io {
        path: String,
        what: &'static str,
        cause: std::io::Error,
    },
    #[error("{path}: file is larger than {max_bytes} bytes, the limit for a {what}")]
    TooLarge {
        path: String,
        what: &'static str,
        max_bytes: u64,
    },
    #[error("{path}:{line}: file is not valid UTF-8 text")]
    NotUtf8 { path: String, line: u64 },
}

/// The whole content of `path`, refused with [`ReadError::TooLarge`] if it holds more than
/// `max_bytes` bytes. `what` names the kind of file in errors ("cycle file"). A regular file is
/// checked by its length before reading; anything else (device, FIFO) is read through
/// `Read::take(max_bytes + 1)`, so at most one byte past the cap is ever held.
pub fn read_capped(path: &Path, max_bytes: u64, what: &'static str) -> Result<Vec<u8>, ReadError> {
    let io = |cause| ReadError::Io {
        path: path.display().to_string(),
        what,
        cause,
    };
    let too_large = || ReadError::TooLarge {
        path: path.display().to_string(),
        what,
        max_bytes,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if meta.is_file() && meta.len() > max_bytes {
        return Err(too_large());
    }
    let mut bytes = Vec::new();
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_large());
    }
    Ok(bytes)
}

/// [`read_capped`] for text files: invalid UTF-8 is an error naming the first bad line.
pub fn read_capped_text(
    path: &Path,
    max_bytes: u64,
    what: &'static str,
) -> Result<String, ReadError> {
    let bytes = read_capped(path, max_bytes, what)?;
    String::from_utf8(bytes).map_err(|e| {
        let valid = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        ReadError::NotUtf8 {
            path: path.display().to_string(),
            line: 1 + valid.iter().filter(|&&b| b == b'\n').count() as u64,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_up_to_the_cap_and_refuses_one_byte_more() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.txt");
        std::fs::write(&p, "abcd").unwrap();
        assert_eq!(read_capped(&p, 4, "test file").unwrap(), b"abcd");
        let e = read_capped(&p, 3, "test file").unwrap_err().to_string();
        assert_eq!(
            e,
            format!(
                "{}: file is larger than 3 bytes, the limit for a test file",
                p.display()
            )
        );
    }

    #[cfg(unix)]
    #[test]
    fn an_endless_device_stops_at_the_cap() {
        let e = read_capped(Path::new("/dev/zero"), 1000, "test file").unwrap_err();
        assert!(
            matches!(
                e,
                ReadError::TooLarge {
                    max_bytes: 1000,
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn io_errors_name_the_file_and_give_the_cause_once() {
        let dir = tempfile::tempdir().unwrap();
        let e = read_capped(dir.path(), 10, "test file").unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with(&format!(
                "{}: cannot read test file: ",
                dir.path().display()
            )),
            "{msg}"
        );
        assert!(std::error::Error::source(&e).is_none());
        let chain = format!("{:#}", anyhow::Error::from(e));
        assert_eq!(chain, msg);
    }

    #[test]
    fn bad_utf8_names_its_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.txt");
        std::fs::write(&p, b"ok\nok\n\xff\n").unwrap();
        let e = read_capped_text(&p, 100, "test file")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            format!("{}:3: file is not valid UTF-8 text", p.display())
        );
    }
}
