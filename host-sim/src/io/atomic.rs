//! Output files. [`write_atomic`] replaces a file only by renaming a complete, synced temporary
//! file over it, so a crash, a kill or a full disk never leaves half an output; and it never
//! replaces what is not an ordinary file (a device, a FIFO, a symlink, a read-only file).
//!
//! What each kind of target gets (the path is resolved link by link first):
//!
//! | target | what happens |
//! |---|---|
//! | new path | temporary file beside it (missing directories created), fsync, rename, directory fsync; mode 0666 minus the umask |
//! | regular file | the same, keeping the file's permission bits |
//! | symlink | followed (also when dangling): the file it points to gets the output, the link stays |
//! | regular file with more than one hard link | written in place (truncate + write + fsync), so every name sees the new content; this is the one case that is not atomic |
//! | character device, FIFO, anything under `/proc` | written through (open for write, no rename, no truncation), so `/dev/null` stays a device, `/dev/full` reports ENOSPC and a FIFO's reader gets the data |
//! | one of this process's descriptors (`/dev/stdout`, `/dev/fd/N`, `/proc/self/fd/N`) | written to that descriptor (a `dup` of it), so the output lands where stdout goes, in order with what hess prints there, even when stdout is a file |
//! | read-only file (no write bit in its mode — checked explicitly, since root ignores the bits) | error |
//! | directory, block device, socket | error |
//!
//! Errors name the path (as given, and as resolved if a link led elsewhere) and give the
//! operating system's cause once. A failed rename removes the temporary file at once.

use anyhow::anyhow;
use std::fs::{self, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Longest chain of symlinks followed (Linux's own limit, `MAXSYMLINKS`).
const MAX_SYMLINKS: usize = 40;

/// Write `bytes` to `path` without ever leaving a half-written or clobbered file; see the module
/// documentation for what each kind of target gets.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    anyhow::ensure!(
        !path.as_os_str().is_empty(),
        "an empty path is not a file name"
    );
    let name = |p: &Path| shown(path, p);
    match resolve(path)? {
        Target::New(p) => replace(&p, &name(&p), bytes, None),
        Target::Fd(fd) => write_fd(fd, &name(Path::new(&format!("/proc/self/fd/{fd}"))), bytes),
        Target::Regular { path: p, meta } => {
            check_writable(&p, &name(&p), &meta)?;
            if nlink(&meta) > 1 {
                write_through(&p, &name(&p), bytes, true)
            } else {
                replace(&p, &name(&p), bytes, Some(&meta))
            }
        }
        Target::Stream { path: p, meta } => {
            if let Some(meta) = &meta {
                check_writable(&p, &name(&p), meta)?;
            }
            write_through(&p, &name(&p), bytes, false)
        }
    }
}

/// What a path finally names, after following symlinks.
enum Target {
    /// Nothing there yet.
    New(PathBuf),
    /// This process's open descriptor `N` (`/proc/self/fd/N`).
    Fd(i32),
    /// An ordinary file.
    Regular { path: PathBuf, meta: fs::Metadata },
    /// Something written through without a rename: a character device, a FIFO or a file under
    /// `/proc` (`/dev/stdout` → `/proc/self/fd/1`); `meta` when known.
    Stream {
        path: PathBuf,
        meta: Option<fs::Metadata>,
    },
}

/// Follow `path` link by link (so a dangling link resolves to the path it names) and classify
/// what is at the end.
fn resolve(path: &Path) -> anyhow::Result<Target> {
    let mut p = path.to_path_buf();
    for _ in 0..=MAX_SYMLINKS {
        if let Some(fd) = own_fd(&p) {
            return Ok(Target::Fd(fd));
        }
        if under_proc(&p) {
            // A descriptor alias or a kernel file: the kernel follows the link when we open it.
            return Ok(Target::Stream {
                meta: fs::metadata(&p).ok(),
                path: p,
            });
        }
        let meta = match fs::symlink_metadata(&p) {
            Ok(m) => m,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Target::New(p)),
            Err(e) => return Err(fail(path, "cannot write", e)),
        };
        let ft = meta.file_type();
        if ft.is_symlink() {
            let to = fs::read_link(&p).map_err(|e| fail(&p, "cannot read the link", e))?;
            p = match p.parent() {
                Some(dir) => dir.join(to),
                None => to,
            };
            continue;
        }
        if ft.is_file() {
            return Ok(Target::Regular { path: p, meta });
        }
        if ft.is_dir() {
            return Err(anyhow!("{}: is a directory, not a file", shown(path, &p)));
        }
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt;
            if ft.is_char_device() || ft.is_fifo() {
                return Ok(Target::Stream {
                    path: p,
                    meta: Some(meta),
                });
            }
            let kind = if ft.is_block_device() {
                "a block device"
            } else if ft.is_socket() {
                "a socket"
            } else {
                "not a regular file"
            };
            return Err(anyhow!(
                "{}: is {kind}; hess writes only to files, character devices and FIFOs",
                shown(path, &p)
            ));
        }
        #[cfg(not(unix))]
        return Err(anyhow!("{}: is not a regular file", shown(path, &p)));
    }
    Err(anyhow!(
        "{}: more than {MAX_SYMLINKS} levels of symbolic links",
        path.display()
    ))
}

fn shown(given: &Path, resolved: &Path) -> String {
    if given == resolved {
        given.display().to_string()
    } else {
        format!("{} (→ {})", given.display(), resolved.display())
    }
}

/// `N` if `p` is `/proc/<this process>/fd/N` (its directory resolved: `/proc/self/fd/1`,
/// `/dev/fd/1`).
fn own_fd(p: &Path) -> Option<i32> {
    let n: i32 = p.file_name()?.to_str()?.parse().ok()?;
    let dir = fs::canonicalize(p.parent()?).ok()?;
    let own = Path::new("/proc")
        .join(std::process::id().to_string())
        .join("fd");
    (dir == own).then_some(n)
}

/// Whether `p` lives under `/proc` (its directory, resolved, is there).
fn under_proc(p: &Path) -> bool {
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    fs::canonicalize(dir).is_ok_and(|d| d.starts_with("/proc"))
}

#[cfg(unix)]
fn nlink(meta: &fs::Metadata) -> u64 {
    use std::os::unix::fs::MetadataExt;
    meta.nlink()
}

#[cfg(not(unix))]
fn nlink(_meta: &fs::Metadata) -> u64 {
    1
}

/// A target whose mode has no write bit is read-only even for root (who would otherwise
/// overwrite it: root ignores permission bits); for other users `access(2)` decides.
fn check_writable(p: &Path, name: &str, meta: &fs::Metadata) -> anyhow::Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = meta.permissions().mode() & 0o7777;
        if mode & 0o222 == 0 {
            return Err(anyhow!(
                "{name}: is read-only (mode {mode:04o}); not overwriting it"
            ));
        }
        use std::os::unix::ffi::OsStrExt;
        if let Ok(c) = std::ffi::CString::new(p.as_os_str().as_bytes()) {
            // SAFETY: `c` is a valid NUL-terminated path for the duration of the call.
            if unsafe { libc::access(c.as_ptr(), libc::W_OK) } != 0 {
                return Err(fail_named(name, "cannot write", io::Error::last_os_error()));
            }
        }
    }
    #[cfg(not(unix))]
    if meta.permissions().readonly() {
        let _ = p;
        return Err(anyhow!("{name}: is read-only; not overwriting it"));
    }
    Ok(())
}

/// Temporary file in `p`'s directory, written, synced, given `old`'s permission bits (or 0666
/// minus the umask for a new file), renamed over `p`; then the directory is synced so the
/// rename itself survives a power cut. On any error the temporary file is removed at once.
fn replace(p: &Path, name: &str, bytes: &[u8], old: Option<&fs::Metadata>) -> anyhow::Result<()> {
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if old.is_none() {
        fs::create_dir_all(dir).map_err(|e| fail(dir, "cannot create the directory", e))?;
    }
    let mut builder = tempfile::Builder::new();
    builder.prefix(".hess-").suffix(".tmp");
    #[cfg(unix)]
    let mode = {
        use std::os::unix::fs::PermissionsExt;
        match old {
            Some(m) => m.permissions().mode() & 0o777,
            None => 0o666,
        }
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // Applied at creation, so the umask filters it, as for any new file.
        builder.permissions(fs::Permissions::from_mode(mode));
    }
    let mut tmp = builder
        .tempfile_in(dir)
        .map_err(|e| fail(dir, "cannot create a temporary file in", e))?;
    tmp.write_all(bytes)
        .map_err(|e| fail_named(name, "cannot write", e))?;
    #[cfg(unix)]
    if old.is_some() {
        use std::os::unix::fs::PermissionsExt;
        // An existing file keeps its exact bits, whatever the umask.
        tmp.as_file()
            .set_permissions(fs::Permissions::from_mode(mode))
            .map_err(|e| fail_named(name, "cannot set the permissions of", e))?;
    }
    tmp.as_file()
        .sync_all()
        .map_err(|e| fail_named(name, "cannot write", e))?;
    // `persist` hands the temporary file back on failure; dropping it here deletes it (an error
    // value holding it would keep it on disk until the process exits, or forever after
    // `process::exit`).
    tmp.persist(p).map_err(|e| {
        let tempfile::PersistError { error, file } = e;
        drop(file);
        fail_named(name, "cannot write", error)
    })?;
    sync_dir(dir)
}

#[cfg(unix)]
fn sync_dir(dir: &Path) -> anyhow::Result<()> {
    fs::File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| fail(dir, "cannot sync the directory", e))
}

#[cfg(not(unix))]
fn sync_dir(_dir: &Path) -> anyhow::Result<()> {
    Ok(())
}

/// Open `p` for writing (never creating it) and write `bytes` into it: with `truncate` for a
/// hard-linked regular file (then synced), appending otherwise (a device, a FIFO or a
/// descriptor alias such as `/dev/stdout`, whose earlier content is not ours to cut).
fn write_through(p: &Path, name: &str, bytes: &[u8], truncate: bool) -> anyhow::Result<()> {
    let mut f = OpenOptions::new()
        .write(true)
        .truncate(truncate)
        .append(!truncate)
        .open(p)
        .map_err(|e| fail_named(name, "cannot write", e))?;
    f.write_all(bytes)
        .and_then(|()| f.flush())
        .map_err(|e| fail_named(name, "cannot write", e))?;
    if truncate {
        f.sync_all()
            .map_err(|e| fail_named(name, "cannot write", e))?;
    }
    Ok(())
}

/// Write `bytes` to a duplicate of descriptor `fd`: the duplicate shares the file offset, so the
/// bytes follow whatever was written there before (stdout is flushed first) instead of
/// overwriting it as a second `open` of `/proc/self/fd/N` would for a regular file.
#[cfg(unix)]
fn write_fd(fd: i32, name: &str, bytes: &[u8]) -> anyhow::Result<()> {
    use std::os::fd::FromRawFd;
    if fd == 1 {
        io::stdout()
            .flush()
            .map_err(|e| fail_named(name, "cannot write", e))?;
    }
    // SAFETY: `dup` takes any integer; a negative result is an error, a non-negative one is a
    // new descriptor that nothing else owns, so the `File` may own and close it.
    let dup = unsafe { libc::dup(fd) };
    if dup < 0 {
        return Err(fail_named(name, "cannot write", io::Error::last_os_error()));
    }
    // SAFETY: see above; `dup` is ours alone.
    let mut f = unsafe { fs::File::from_raw_fd(dup) };
    f.write_all(bytes)
        .map_err(|e| fail_named(name, "cannot write", e))
}

#[cfg(not(unix))]
fn write_fd(_fd: i32, name: &str, _bytes: &[u8]) -> anyhow::Result<()> {
    Err(anyhow!("{name}: descriptors are supported on Unix only"))
}

fn fail(p: &Path, doing: &str, e: io::Error) -> anyhow::Error {
    fail_named(&p.display().to_string(), doing, e)
}

/// `path: doing: cause`, with the cause as the innermost error's text only: tempfile wraps its
/// errors in one that repeats the cause and names the hidden temporary path, which helps nobody.
fn fail_named(name: &str, doing: &str, e: io::Error) -> anyhow::Error {
    let mut cause: &dyn std::error::Error = &e;
    while let Some(inner) = cause.source() {
        cause = inner;
    }
    anyhow!("{name}: {doing}: {cause}")
}

/// Serialise rows as CSV (header from the field names).
pub fn csv_string<T: serde::Serialize>(rows: &[T]) -> anyhow::Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)?;
    }
    Ok(String::from_utf8(w.into_inner()?)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(unix)]
    fn mode(p: &Path) -> u32 {
        use std::os::unix::fs::PermissionsExt;
        fs::metadata(p).unwrap().permissions().mode() & 0o7777
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn new_file_in_a_new_directory() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a/b/out.csv");
        write_atomic(&p, b"x,y\n").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"x,y\n");
        assert_eq!(entries(&dir.path().join("a/b")), ["out.csv"]);
    }

    #[cfg(unix)]
    #[test]
    fn existing_file_is_replaced_and_keeps_its_mode() {
        use std::os::unix::fs::{MetadataExt, PermissionsExt};
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.csv");
        fs::write(&p, "old content, longer than the new one").unwrap();
        fs::set_permissions(&p, fs::Permissions::from_mode(0o640)).unwrap();
        let ino = fs::metadata(&p).unwrap().ino();
        write_atomic(&p, b"new").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"new");
        assert_eq!(mode(&p), 0o640);
        assert_ne!(fs::metadata(&p).unwrap().ino(), ino, "replaced by rename");
        assert_eq!(entries(dir.path()), ["out.csv"]);
    }

    #[cfg(unix)]
    #[test]
    fn relative_and_chained_symlinks_are_followed() {
        let dir = tempfile::tempdir().unwrap();
        fs::create_dir(dir.path().join("real")).unwrap();
        fs::write(dir.path().join("real/data.csv"), "old").unwrap();
        std::os::unix::fs::symlink("real/data.csv", dir.path().join("l1")).unwrap();
        std::os::unix::fs::symlink("l1", dir.path().join("l2")).unwrap();
        write_atomic(&dir.path().join("l2"), b"new").unwrap();
        assert_eq!(fs::read(dir.path().join("real/data.csv")).unwrap(), b"new");
        assert!(fs::symlink_metadata(dir.path().join("l2"))
            .unwrap()
            .file_type()
            .is_symlink());
        // A dangling link creates the file it names.
        std::os::unix::fs::symlink("real/fresh.csv", dir.path().join("d")).unwrap();
        write_atomic(&dir.path().join("d"), b"f").unwrap();
        assert_eq!(fs::read(dir.path().join("real/fresh.csv")).unwrap(), b"f");
        assert_eq!(entries(&dir.path().join("real")), ["data.csv", "fresh.csv"]);
    }

    #[cfg(unix)]
    #[test]
    fn a_symlink_loop_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        std::os::unix::fs::symlink("b", dir.path().join("a")).unwrap();
        std::os::unix::fs::symlink("a", dir.path().join("b")).unwrap();
        let e = write_atomic(&dir.path().join("a"), b"x").unwrap_err();
        assert!(
            format!("{e:#}").contains("levels of symbolic links"),
            "{e:#}"
        );
    }

    #[cfg(unix)]
    #[test]
    fn messages_give_the_cause_once() {
        let e = fail_named(
            "f",
            "cannot write",
            io::Error::from_raw_os_error(libc::ENOSPC),
        );
        let msg = format!("{e:#}");
        assert_eq!(msg.matches("os error 28").count(), 1, "{msg}");
        assert!(msg.starts_with("f: cannot write: "), "{msg}");
    }
}
