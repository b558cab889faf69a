//! Input files read with a size cap: a path like `/dev/zero`, a FIFO fed forever or a stray
//! multi-gigabyte file must give an error, not fill the memory. Every input file of hess (preset,
//! cycle, weights blob, weights JSON, study file, rules file, README to update) goes through
//! [`read_capped`]; each caller picks a cap far above any real file of its kind and justifies it
//! where the constant is defined. The files hess finds in its own directories (store and study
//! files) go through [`read_stored_text`], which also refuses anything but a regular file: a
//! file named on the command line may be a FIFO on purpose (`--cycle <(gen)`), one in a store
//! never is.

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
    #[error(
        "{path}: is {kind}, not a regular file; a {what} is always a regular file (remove it)"
    )]
    NotRegular {
        path: String,
        what: &'static str,
        kind: &'static str,
    },
}

/// The whole content of `path`, refused with [`ReadError::TooLarge`] if it holds more than
/// `max_bytes` bytes. `what` names the kind of file in errors ("cycle file"). A regular file is
/// checked by its length before reading; anything else (device, FIFO) is read through
/// `Read::take(max_bytes + 1)`, so at most one byte past the cap is ever held.
pub fn read_capped(path: &Path, max_bytes: u64, what: &'static str) -> Result<Vec<u8>, ReadError> {
    let file = std::fs::File::open(path).map_err(|cause| ReadError::Io {
        path: path.display().to_string(),
        what,
        cause,
    })?;
    read_open(file, path, max_bytes, what)
}

/// The content of the open `file` (named `path`), capped as [`read_capped`] says.
fn read_open(
    file: std::fs::File,
    path: &Path,
    max_bytes: u64,
    what: &'static str,
) -> Result<Vec<u8>, ReadError> {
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
    to_text(read_capped(path, max_bytes, what)?, path)
}

fn to_text(bytes: Vec<u8>, path: &Path) -> Result<String, ReadError> {
    String::from_utf8(bytes).map_err(|e| {
        let valid = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        ReadError::NotUtf8 {
            path: path.display().to_string(),
            line: 1 + valid.iter().filter(|&&b| b == b'\n').count() as u64,
        }
    })
}

/// "a FIFO", "a character device", …: what a non-regular file is, for errors.
fn kind_of(ft: std::fs::FileType) -> &'static str {
    if ft.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return "a FIFO";
        }
        if ft.is_char_device() {
            return "a character device";
        }
        if ft.is_block_device() {
            return "a block device";
        }
        if ft.is_socket() {
            return "a socket";
        }
    }
    "not a regular file"
}

/// A file hess finds in one of its own directories (a sizing store's `meta.json` and candidate
/// files, a study directory's `study.json` and unit files), read with the cap of
/// [`read_capped_text`]: `Ok(None)` if there is none, [`ReadError::NotRegular`] if the name (after
/// following links) is not a regular file. Such a file is never a device or a FIFO on purpose,
/// and reading one would block (a FIFO without a writer) or never end (`/dev/zero`); the file is
/// opened without blocking and checked again once open, so a swap between the check and the
/// open cannot block either.
pub fn read_stored_text(
    path: &Path,
    max_bytes: u64,
    what: &'static str,
) -> Result<Option<String>, ReadError> {
    let io = |cause| ReadError::Io {
        path: path.display().to_string(),
        what,
        cause,
    };
    let not_regular = |ft| ReadError::NotRegular {
        path: path.display().to_string(),
        what,
        kind: kind_of(ft),
    };
    match std::fs::metadata(path) {
        Ok(m) if !m.is_file() => return Err(not_regular(m.file_type())),
        Ok(_) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io(e)),
    }
    let mut opts = std::fs::OpenOptions::new();
    opts.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        opts.custom_flags(libc::O_NONBLOCK);
    }
    let file = match opts.open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io(e)),
    };
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(not_regular(meta.file_type()));
    }
    read_open(file, path, max_bytes, what).and_then(|b| to_text(b, path).map(Some))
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

    #[cfg(unix)]
    #[test]
    fn stored_files_must_be_regular_and_a_fifo_does_not_block() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("meta.json");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a valid NUL-terminated path
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
        let e = read_stored_text(&fifo, 100, "sweep manifest").unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "{}: is a FIFO, not a regular file; a sweep manifest is always a regular file (remove it)",
                fifo.display()
            )
        );
        let zero = dir.path().join("zero.json");
        std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
        let e = read_stored_text(&zero, 100, "candidate file").unwrap_err();
        assert!(e.to_string().contains("is a character device"), "{e}");
        assert!(read_stored_text(&dir.path().join("none.json"), 100, "x")
            .unwrap()
            .is_none());
        let ok = dir.path().join("ok.json");
        std::fs::write(&ok, "{}").unwrap();
        let link = dir.path().join("link.json");
        std::os::unix::fs::symlink(&ok, &link).unwrap();
        assert_eq!(read_stored_text(&link, 100, "x").unwrap().unwrap(), "{}");
        assert!(matches!(
            read_stored_text(&ok, 1, "x"),
            Err(ReadError::TooLarge { max_bytes: 1, .. })
        ));
    }
}
