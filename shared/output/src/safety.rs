//! What a folder must be before skyisles writes into it or removes from it, on a host
//! shared with other users: the calling user's own, closed to writes by others, reached
//! without a symbolic link someone else made. Everything below a checked folder is
//! walked without following links: a link where a folder of ours should be is refused,
//! never followed (it may point anywhere: `/etc`, another user's files).

use std::fs;
use std::io;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Component, Path};

use crate::OutputError;

/// The calling process's effective user.
pub fn euid() -> u32 {
    // SAFETY: geteuid(2) cannot fail and has no memory-safety requirements.
    #[allow(unsafe_code)]
    unsafe {
        libc::geteuid()
    }
}

fn unsafe_folder(path: &Path, reason: String) -> OutputError {
    OutputError::Unsafe { path: path.to_path_buf(), reason }
}

/// Checks that `dir`, if it exists, is a folder skyisles may write into: a folder (or
/// the user's own link to one, never a link another user made, nor one to nothing)
/// that belongs to the calling user and that other users cannot write to.
pub fn check_folder(dir: &Path) -> Result<(), OutputError> {
    let me = euid();
    let link = match fs::symlink_metadata(dir) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(OutputError::Io { path: dir.to_path_buf(), error: e }),
    };
    if link.file_type().is_symlink() {
        if link.uid() != me {
            return Err(unsafe_folder(
                dir,
                format!("a symbolic link made by user {}, not by this user ({me}); give the folder itself", link.uid()),
            ));
        }
        match fs::metadata(dir) {
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                return Err(unsafe_folder(dir, "a symbolic link to nothing (a dangling link)".into()));
            }
            Err(e) => return Err(OutputError::Io { path: dir.to_path_buf(), error: e }),
            Ok(_) => {}
        }
    }
    let meta = fs::metadata(dir).map_err(OutputError::io(dir))?;
    if !meta.is_dir() {
        return Err(OutputError::NotAFolder { path: dir.to_path_buf() });
    }
    if meta.uid() != me {
        return Err(unsafe_folder(dir, format!("belongs to user {}, not to this user ({me})", meta.uid())));
    }
    if meta.permissions().mode() & 0o002 != 0 {
        return Err(unsafe_folder(
            dir,
            format!("mode {:o}: any user may write into it (chmod o-w it)", meta.permissions().mode() & 0o7777),
        ));
    }
    Ok(())
}

/// Whether every folder between `dir` and the file `rel` names (relative, inside `dir`)
/// is a real folder or missing (to be made), so that the file is inside `dir` and not
/// behind a link.
pub fn reached_without_links(dir: &Path, rel: &Path) -> bool {
    let mut at = dir.to_path_buf();
    let Some(parent) = rel.parent() else { return true };
    for c in parent.components() {
        let Component::Normal(name) = c else { return false };
        at.push(name);
        match fs::symlink_metadata(&at) {
            Ok(m) if m.file_type().is_dir() => {}
            Err(e) if e.kind() == io::ErrorKind::NotFound => return true,
            _ => return false,
        }
    }
    true
}

/// Makes `dir` a folder of the calling user's alone (mode 0700): created if missing
/// (with its missing parents), otherwise it must be a real folder of this user (a link
/// or another user's folder is refused, never followed or changed).
pub fn private_dir(dir: &Path) -> io::Result<()> {
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent)?;
    }
    match fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(e),
    }
    let meta = fs::symlink_metadata(dir)?;
    if !meta.file_type().is_dir() {
        return Err(io::Error::other(format!(
            "{}: is not a folder (a link or a file there is never followed or replaced)",
            dir.display()
        )));
    }
    if meta.uid() != euid() {
        return Err(io::Error::other(format!("{}: belongs to user {}, not to this user", dir.display(), meta.uid())));
    }
    if meta.permissions().mode() & 0o7777 != 0o700 {
        fs::set_permissions(dir, fs::Permissions::from_mode(0o700))?;
    }
    Ok(())
}

/// The largest input file read (scenarios, run configs, experiments, solutions, plans,
/// results): far above any real one (a solution of the largest N allowed is a few MiB),
/// and a stop for `/dev/zero`, a FIFO that never ends, or a file that grows while read.
pub const MAX_INPUT_FILE: u64 = 64 << 20;

/// Reads at most `limit` bytes of UTF-8 text from `path`; a longer input is refused
/// (the reason says the limit), never read to its end.
pub fn read_bounded(path: &Path, limit: u64) -> Result<String, String> {
    use std::io::Read;
    let file = fs::File::open(path).map_err(|e| format!("cannot read: {e}"))?;
    let mut bytes = Vec::new();
    file.take(limit + 1).read_to_end(&mut bytes).map_err(|e| format!("cannot read: {e}"))?;
    if bytes.len() as u64 > limit {
        return Err(format!("larger than {limit} bytes, the most an input file may hold"));
    }
    String::from_utf8(bytes).map_err(|e| format!("not UTF-8 text ({e})"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::symlink;

    #[test]
    fn reads_stop_at_the_limit() {
        let e = read_bounded(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert!(e.contains("larger than 1048576 bytes"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.toml");
        fs::write(&path, "x = 1\n").unwrap();
        assert_eq!(read_bounded(&path, 6).unwrap(), "x = 1\n");
        assert!(read_bounded(&path, 5).is_err());
        fs::write(&path, [0xff, 0xfe]).unwrap();
        assert!(read_bounded(&path, 5).unwrap_err().contains("UTF-8"));
    }

    #[test]
    fn links_and_open_folders_are_refused() {
        let root = tempfile::tempdir().unwrap();
        let mine = root.path().join("mine");
        fs::create_dir(&mine).unwrap();
        check_folder(&mine).unwrap();
        check_folder(&root.path().join("missing")).unwrap();
        // The user's own link to a folder is followed; one to nothing is refused.
        symlink(&mine, root.path().join("link")).unwrap();
        check_folder(&root.path().join("link")).unwrap();
        symlink(root.path().join("nothing"), root.path().join("dangling")).unwrap();
        let e = check_folder(&root.path().join("dangling")).unwrap_err();
        assert!(e.is_usage() && e.to_string().contains("dangling"), "{e}");
        fs::set_permissions(&mine, fs::Permissions::from_mode(0o777)).unwrap();
        let e = check_folder(&mine).unwrap_err();
        assert!(e.is_usage() && e.to_string().contains("any user may write"), "{e}");
        // Below a folder: a link on the way is not a way in.
        fs::create_dir(mine.join("islands")).unwrap();
        assert!(reached_without_links(&mine, Path::new("islands/keep.txt")));
        symlink(root.path(), mine.join("other")).unwrap();
        assert!(!reached_without_links(&mine, Path::new("other/keep.txt")));
        assert!(reached_without_links(&mine, Path::new("other")), "the link itself is inside");
        assert!(reached_without_links(&mine, Path::new("new/deeper/file")), "to be made");
        // A private folder: made 0700, a link in its place refused and left alone.
        private_dir(&mine.join("islands")).unwrap();
        assert_eq!(fs::metadata(mine.join("islands")).unwrap().permissions().mode() & 0o7777, 0o700);
        let before = fs::metadata(root.path()).unwrap().permissions().mode();
        assert!(private_dir(&mine.join("other")).is_err());
        assert_eq!(fs::metadata(root.path()).unwrap().permissions().mode(), before, "the link's target unchanged");
    }
}
