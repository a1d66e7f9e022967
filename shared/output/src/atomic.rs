//! The one atomic write: the bytes go to a temporary file beside the target, which is
//! flushed to disk (fsync), renamed over the target, and the directory is flushed too,
//! so that after a crash the target holds either its old or its new content, never a
//! part. A failed write removes its temporary file: nothing `.tmp` is left behind.
//!
//! Temporary names are `.<name>.<pid>-<n>.tmp` (plus the target's extension for
//! writers that choose the format by it), so [`remove_temporaries`] can tell the
//! leftovers of a killed process from anything else.

use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::OutputError;

/// Distinguishes the temporaries of one process's concurrent writes.
static NEXT: AtomicU64 = AtomicU64::new(0);

/// The folder `path` is in (`.` for a bare file name).
pub(crate) fn parent(path: &Path) -> &Path {
    path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."))
}

fn file_name(path: &Path) -> io::Result<String> {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the path has no file name"))
}

fn temp_path(path: &Path, keep_extension: bool) -> io::Result<PathBuf> {
    let name = file_name(path)?;
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let mut tmp = format!(".{name}.{}-{n}.tmp", std::process::id());
    if keep_extension && let Some(ext) = path.extension() {
        tmp.push('.');
        tmp.push_str(&ext.to_string_lossy());
    }
    Ok(parent(path).join(tmp))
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
    let tmp = temp_path(path, false).map_err(|error| OutputError::Write { path: path.to_path_buf(), error })?;
    write_via(&tmp, path, fill)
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
    if durability == Durability::Disk {
        return write_via(tmp, path, |f| f.write_all(bytes));
    }
    let result = fs::write(tmp, bytes).and_then(|()| fs::rename(tmp, path));
    if result.is_err() {
        let _ = fs::remove_file(tmp);
    }
    result.map_err(|error| OutputError::Write { path: path.to_path_buf(), error })
}

fn write_via(tmp: &Path, path: &Path, fill: impl FnOnce(&mut File) -> io::Result<()>) -> Result<(), OutputError> {
    let result = File::create(tmp).and_then(|mut f| {
        fill(&mut f)?;
        sync(&f)
    });
    finish(tmp, path, result)
}

/// Writes `path` atomically with `fill`, which writes the content to the file at the
/// path it is given (a temporary with the same extension as `path`, for writers that
/// pick the format by it).
pub fn write_atomic_by_path(path: &Path, fill: impl FnOnce(&Path) -> io::Result<()>) -> Result<(), OutputError> {
    let tmp = temp_path(path, true).map_err(|error| OutputError::Write { path: path.to_path_buf(), error })?;
    let result = fill(&tmp).and_then(|()| sync(&File::open(&tmp)?));
    finish(&tmp, path, result)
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
        // <pid>-<n>.tmp[.ext]
        let ours = rest.split_once(".tmp").is_some_and(|(id, ext)| {
            id.split_once('-').is_some_and(|(p, k)| {
                !p.is_empty()
                    && !k.is_empty()
                    && p.bytes().all(|b| b.is_ascii_digit())
                    && k.bytes().all(|b| b.is_ascii_digit())
            }) && (ext.is_empty() || ext.starts_with('.'))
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
        write_atomic_by_path(&dir.path().join("b.png"), |tmp| {
            assert_eq!(tmp.extension().unwrap(), "png");
            fs::write(tmp, b"png")
        })
        .unwrap();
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
        assert_eq!(names.len(), 2, "{names:?}");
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
        for n in [".history.csv.123-0.tmp", ".history.csv.9-12.tmp.csv", ".history.csv.notes", "history.csv"] {
            fs::write(dir.path().join(n), b"x").unwrap();
        }
        assert_eq!(remove_temporaries(&path).unwrap(), 2);
        assert!(dir.path().join(".history.csv.notes").exists());
        assert!(path.exists());
    }
}
