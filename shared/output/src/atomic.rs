//! The one atomic write: the bytes go to a temporary file beside the target, which is
//! flushed to disk (fsync), renamed over the target, and the directory is flushed too,
//! so that after a crash the target holds either its old or its new content, never a
//! part. A failed write removes its temporary file: nothing `.tmp` is left behind.
//!
//! Temporary names are `.<name>.<pid>-<16 hex digits>.tmp`, the digits unpredictable to
//! other processes, so [`remove_temporaries`] can tell the leftovers of a killed process
//! from anything else. A temporary is created new (`O_CREAT | O_EXCL`): a name someone
//! else planted, a symbolic link above all, is never opened, let alone truncated; the
//! write tries another name. Nothing here follows a link it did not make.

use std::fs::{self, File, OpenOptions};
use std::hash::{BuildHasher, Hasher};
use std::io::{self, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::OutputError;

/// Distinguishes the temporaries of one process's concurrent writes.
static NEXT: AtomicU64 = AtomicU64::new(0);

/// How many names a write tries before it gives up (each taken name is somebody
/// else's file: with 64 random bits, more than one in a row is an attack).
const NAME_ATTEMPTS: usize = 16;

/// The folder `path` is in (`.` for a bare file name).
pub(crate) fn parent(path: &Path) -> &Path {
    path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."))
}

fn file_name(path: &Path) -> io::Result<String> {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the path has no file name"))
}

/// 64 bits another process cannot predict: the standard library's per-process random
/// hash keys (drawn from the operating system), over a per-process counter.
fn unpredictable() -> u64 {
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(NEXT.fetch_add(1, Ordering::Relaxed));
    h.write_u32(std::process::id());
    h.finish()
}

/// Creates a new temporary beside `path` (never an existing name, never through a
/// link) and returns it with its name.
fn create_temporary(path: &Path) -> io::Result<(File, PathBuf)> {
    let name = file_name(path)?;
    let mut last = None;
    for _ in 0..NAME_ATTEMPTS {
        let tmp = parent(path).join(format!(".{name}.{}-{:016x}.tmp", std::process::id(), unpredictable()));
        match OpenOptions::new().write(true).create_new(true).custom_flags(libc::O_NOFOLLOW).open(&tmp) {
            Ok(file) => return Ok((file, tmp)),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => last = Some(e),
            Err(e) => return Err(e),
        }
    }
    Err(last.unwrap_or_else(|| io::Error::other("no temporary name left")))
}

/// Opens `path` for writing, truncated, refusing a symbolic link in its place (a fixed
/// name in a folder only its run writes: a checkpoint's temporary).
fn create_no_follow(path: &Path) -> io::Result<File> {
    OpenOptions::new().write(true).create(true).truncate(true).custom_flags(libc::O_NOFOLLOW).open(path)
}

/// fsync; a file that cannot be synchronized at all (EINVAL: a FIFO, a socket, some
/// file systems' folders) has nothing to flush.
fn sync(file: &File) -> io::Result<()> {
    match file.sync_all() {
        Err(e) if e.kind() == io::ErrorKind::InvalidInput => Ok(()),
        other => other,
    }
}

fn sync_dir(dir: &Path) -> io::Result<()> {
    sync(&File::open(dir)?)
}

fn finish(tmp: &Path, path: &Path, result: io::Result<()>) -> Result<(), OutputError> {
    let result = result.and_then(|()| fs::rename(tmp, path)).and_then(|()| sync_dir(parent(path)));
    if result.is_err() {
        let _ = fs::remove_file(tmp);
    }
    result.map_err(|error| OutputError::Write { path: path.to_path_buf(), error })
}

/// Writes `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    write_atomic_with(path, |f| f.write_all(bytes))
}

/// Writes `path` atomically with `fill`, which writes the content into the open file.
pub fn write_atomic_with(path: &Path, fill: impl FnOnce(&mut File) -> io::Result<()>) -> Result<(), OutputError> {
    let (mut file, tmp) =
        create_temporary(path).map_err(|error| OutputError::Write { path: path.to_path_buf(), error })?;
    let result = fill(&mut file).and_then(|()| sync(&file));
    finish(&tmp, path, result)
}

/// How far an atomic write goes before it returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    /// Flushed to disk (file and folder): survives a crash of the machine.
    Disk,
    /// Renamed into place, left in the page cache: survives the writer's death (a kill
    /// -9), not a power loss. For state rewritten every fraction of a second that is
    /// checked when read back (checkpoints), where an fsync would stall the writer.
    PageCache,
}

/// Writes `bytes` to `path` atomically through the temporary `tmp` (a sibling of a
/// name others look for: a checkpoint under way is seen by its temporary).
pub fn write_atomic_through(path: &Path, tmp: &Path, bytes: &[u8], durability: Durability) -> Result<(), OutputError> {
    let written = create_no_follow(tmp).and_then(|mut f| {
        f.write_all(bytes)?;
        if durability == Durability::Disk { sync(&f) } else { Ok(()) }
    });
    if durability == Durability::Disk {
        return finish(tmp, path, written);
    }
    let result = written.and_then(|()| fs::rename(tmp, path));
    if result.is_err() {
        let _ = fs::remove_file(tmp);
    }
    result.map_err(|error| OutputError::Write { path: path.to_path_buf(), error })
}

/// `value` as pretty JSON with a final newline, the form of every JSON file written.
pub fn json_bytes<T: serde::Serialize>(path: &Path, value: &T) -> Result<Vec<u8>, OutputError> {
    let mut bytes = serde_json::to_vec_pretty(value)
        .map_err(|e| OutputError::Encode { path: path.to_path_buf(), reason: e.to_string() })?;
    bytes.push(b'\n');
    Ok(bytes)
}

/// Writes `value` as pretty JSON to `path` atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), OutputError> {
    write_atomic(path, &json_bytes(path, value)?)
}

/// Puts the folder `from`, whose files are written and flushed, in place as `to` with
/// one rename (both in the same file system), and flushes both parent folders: a
/// reader finds `to` missing or whole, never a part of it. A folder `to` already there
/// (what an interrupted writer of an older layout left) is removed first; the caller
/// decides that nothing in it is worth keeping, and that no one else writes `to`.
pub fn replace_dir(from: &Path, to: &Path) -> Result<(), OutputError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |error| OutputError::Io { path, error }
    };
    match fs::remove_dir_all(to) {
        Err(e) if e.kind() != io::ErrorKind::NotFound => return Err(io(to)(e)),
        _ => {}
    }
    fs::rename(from, to).map_err(io(to))?;
    sync_dir(parent(to)).map_err(io(parent(to)))?;
    sync_dir(parent(from)).map_err(io(parent(from)))
}

/// Removes the temporaries an interrupted atomic write of `path` left beside it (by any
/// process); returns how many.
pub fn remove_temporaries(path: &Path) -> io::Result<usize> {
    let name = file_name(path)?;
    let prefix = format!(".{name}.");
    let entries = match fs::read_dir(parent(path)) {
        Ok(entries) => entries,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(e),
    };
    let mut removed = 0;
    for entry in entries {
        let entry = entry?;
        let n = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = n.strip_prefix(&prefix) else { continue };
        // <pid>-<hex digits>.tmp
        let ours = rest.strip_suffix(".tmp").and_then(|id| id.split_once('-')).is_some_and(|(p, k)| {
            !p.is_empty()
                && !k.is_empty()
                && p.bytes().all(|b| b.is_ascii_digit())
                && k.bytes().all(|b| b.is_ascii_hexdigit())
        });
        if ours && entry.file_type()?.is_file() {
            fs::remove_file(entry.path())?;
            removed += 1;
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_replace_whole_files_and_leave_no_temporaries() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.json");
        write_atomic(&path, b"one").unwrap();
        write_json(&path, &serde_json::json!({"x": 1})).unwrap();
        assert_eq!(fs::read_to_string(&path).unwrap(), "{\n  \"x\": 1\n}\n");
        // A failing writer leaves the old content and no temporary.
        let e = write_atomic_with(&path, |f| {
            f.write_all(b"half")?;
            Err(io::Error::other("disk full"))
        })
        .unwrap_err();
        assert!(e.to_string().contains("a.json") && e.to_string().contains("disk full"), "{e}");
        assert_eq!(fs::read_to_string(&path).unwrap(), "{\n  \"x\": 1\n}\n");
        let names: Vec<String> =
            fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }

    #[test]
    fn a_planted_link_is_never_written_through() {
        use std::os::unix::fs::symlink;
        let dir = tempfile::tempdir().unwrap();
        let victim = dir.path().join("victim");
        fs::write(&victim, b"keep").unwrap();
        // Links under every name of the old scheme (pid and counter) and the new one's
        // fixed part: none may be the temporary a write opens.
        let pid = std::process::id();
        for n in 0..64 {
            symlink(&victim, dir.path().join(format!(".plot.png.{pid}-{n}.tmp"))).unwrap();
            symlink(&victim, dir.path().join(format!(".plot.png.{pid}-{n}.tmp.png"))).unwrap();
        }
        write_atomic(&dir.path().join("plot.png"), b"png").unwrap();
        assert_eq!(fs::read(&victim).unwrap(), b"keep");
        assert_eq!(fs::read(dir.path().join("plot.png")).unwrap(), b"png");
        // A fixed temporary (a checkpoint's) that is a link fails instead of following it.
        let tmp = dir.path().join("checkpoint.bin.tmp");
        for durability in [Durability::Disk, Durability::PageCache] {
            symlink(&victim, &tmp).unwrap();
            assert!(write_atomic_through(&dir.path().join("checkpoint.bin"), &tmp, b"state", durability).is_err());
            assert_eq!(fs::read(&victim).unwrap(), b"keep");
            assert!(!tmp.exists(), "the link is removed, not its target");
        }
    }

    #[test]
    fn a_folder_replaces_another_whole() {
        let dir = tempfile::tempdir().unwrap();
        let (from, to) = (dir.path().join("work/run"), dir.path().join("run"));
        fs::create_dir_all(&from).unwrap();
        write_atomic(&from.join("result.json"), b"new").unwrap();
        // What an interrupted writer left in place.
        fs::create_dir_all(to.join("islands")).unwrap();
        fs::write(to.join("islands/plan.json"), b"old").unwrap();
        replace_dir(&from, &to).unwrap();
        assert!(!from.exists());
        assert_eq!(fs::read(to.join("result.json")).unwrap(), b"new");
        assert!(!to.join("islands").exists(), "the old folder's files are gone");
        // Into a new place, too; a missing source is an error naming the target.
        let again = dir.path().join("work/other");
        fs::create_dir_all(&again).unwrap();
        replace_dir(&again, &dir.path().join("fresh")).unwrap();
        assert!(dir.path().join("fresh").is_dir());
        let target = dir.path().join("x");
        let e = replace_dir(&dir.path().join("nothing"), &target).unwrap_err();
        assert!(e.to_string().contains(&target.display().to_string()), "{e}");
    }

    #[test]
    fn leftover_temporaries_are_found_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("history.csv");
        for n in [".history.csv.123-0.tmp", ".history.csv.9-00ff12ab34cd56ef.tmp", ".history.csv.notes", "history.csv"]
        {
            fs::write(dir.path().join(n), b"x").unwrap();
        }
        assert_eq!(remove_temporaries(&path).unwrap(), 2);
        assert!(dir.path().join(".history.csv.notes").exists());
        assert!(path.exists());
    }
}
