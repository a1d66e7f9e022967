//! Exclusive lock files (`flock` through fs4): held for as long as the [`LockFile`]
//! lives and released by the kernel when the process ends, however it ends, so a
//! killed run never leaves a stale lock. The holder's process id is written into the
//! file for the message of whoever is refused.
//!
//! The file is removed when the lock is dropped (while still held); a process that
//! opened it just before and locks it just after sees that the path no longer names
//! the file it locked, and starts over.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use fs4::TryLockError;

use crate::OutputError;

/// A held exclusive lock.
#[derive(Debug)]
pub struct LockFile {
    path: PathBuf,
    _file: File,
}

fn open(path: &Path) -> io::Result<File> {
    match OpenOptions::new().read(true).write(true).create(true).truncate(false).open(path) {
        // Someone else's lock file in a shared folder: a read-only descriptor locks too.
        Err(e) if e.kind() == io::ErrorKind::PermissionDenied => File::open(path),
        other => other,
    }
}

/// Whether `path` still names the file `file` is open on.
fn still_named(file: &File, path: &Path) -> io::Result<bool> {
    let open = file.metadata()?;
    match fs::metadata(path) {
        Ok(named) => Ok(named.dev() == open.dev() && named.ino() == open.ino()),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(e),
    }
}

impl LockFile {
    /// Takes the lock at `path` (creating the file), or says who holds it.
    pub fn acquire(path: &Path) -> Result<LockFile, OutputError> {
        let io_error = OutputError::io;
        for _ in 0..16 {
            let mut file = open(path).map_err(io_error(path))?;
            match fs4::FileExt::try_lock(&file) {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => {
                    let holder = fs::read_to_string(path).ok().and_then(|t| t.trim().parse().ok());
                    return Err(OutputError::Locked { path: path.to_path_buf(), holder });
                }
                Err(TryLockError::Error(e)) => return Err(io_error(path)(e)),
            }
            if !still_named(&file, path).map_err(io_error(path))? {
                continue;
            }
            // Best effort: a read-only descriptor cannot say who holds it.
            let _ = file.set_len(0).and_then(|()| writeln!(file, "{}", std::process::id()));
            return Ok(LockFile { path: path.to_path_buf(), _file: file });
        }
        Err(OutputError::Locked { path: path.to_path_buf(), holder: None })
    }

    /// Takes the lock at `path` (creating the file), waiting for as long as another
    /// process holds it.
    pub fn acquire_waiting(path: &Path) -> Result<LockFile, OutputError> {
        let io_error = OutputError::io;
        loop {
            let mut file = open(path).map_err(io_error(path))?;
            fs4::FileExt::lock(&file).map_err(io_error(path))?;
            // The holder removed the file on its way out: lock the one named now.
            if !still_named(&file, path).map_err(io_error(path))? {
                continue;
            }
            let _ = file.set_len(0).and_then(|()| writeln!(file, "{}", std::process::id()));
            return Ok(LockFile { path: path.to_path_buf(), _file: file });
        }
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Removes the lock files in `dir` named `<prefix>….lock` that no process holds (what
/// killed holders left behind); returns how many.
pub fn remove_unheld(dir: &Path, prefix: &str) -> usize {
    let Ok(entries) = fs::read_dir(dir) else { return 0 };
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if !name.starts_with(prefix) || !name.ends_with(".lock") {
            continue;
        }
        let path = entry.path();
        let Ok(file) = File::open(&path) else { continue };
        if fs4::FileExt::try_lock(&file).is_ok() && still_named(&file, &path).unwrap_or(false) {
            removed += usize::from(fs::remove_file(&path).is_ok());
        }
    }
    removed
}

impl Drop for LockFile {
    fn drop(&mut self) {
        // Removed while still held; closing the file then releases the lock.
        let _ = fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_holder_is_refused_with_the_first_ones_pid_and_the_lock_goes_with_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.lock");
        let first = LockFile::acquire(&path).unwrap();
        match LockFile::acquire(&path) {
            Err(OutputError::Locked { holder, .. }) => assert_eq!(holder, Some(std::process::id())),
            other => panic!("{other:?}"),
        }
        assert_eq!(remove_unheld(dir.path(), "x"), 0, "a held lock stays");
        drop(first);
        assert!(!path.exists());
        // What a killed holder leaves: the file, without the lock.
        fs::write(dir.path().join("x-dead.lock"), "1\n").unwrap();
        fs::write(dir.path().join("other.lock"), "1\n").unwrap();
        assert_eq!(remove_unheld(dir.path(), "x"), 1);
        assert!(dir.path().join("other.lock").exists());
        let again = LockFile::acquire(&path).unwrap();
        assert_eq!(again.path(), path);
    }

    #[test]
    fn a_waiting_holder_gets_the_lock_once_the_first_lets_go() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.lock");
        let first = LockFile::acquire(&path).unwrap();
        let order = std::sync::Mutex::new(Vec::new());
        std::thread::scope(|s| {
            let waiter = s.spawn(|| {
                let second = LockFile::acquire_waiting(&path).unwrap();
                order.lock().unwrap().push("second holds");
                // Held: nobody else gets it meanwhile.
                assert!(matches!(LockFile::acquire(&path), Err(OutputError::Locked { .. })));
                drop(second);
            });
            // The waiter cannot have it while the first holds it, however long it tries.
            std::thread::sleep(std::time::Duration::from_millis(50));
            order.lock().unwrap().push("first lets go");
            drop(first);
            waiter.join().unwrap();
        });
        assert_eq!(order.into_inner().unwrap(), ["first lets go", "second holds"]);
        assert!(!path.exists());
    }
}
