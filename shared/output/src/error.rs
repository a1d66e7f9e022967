//! The errors of this crate: each names the file and the reason.

use std::path::PathBuf;

/// Why an output file or folder cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// A file could not be written (the temporary file is already removed).
    #[error("cannot write {path}: {error}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What failed.
        error: std::io::Error,
    },
    /// A file or folder could not be read, created or removed.
    #[error("{path}: {error}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What failed.
        error: std::io::Error,
    },
    /// A value could not be encoded (JSON, CSV).
    #[error("cannot encode {path}: {reason}")]
    Encode {
        /// The file it was for.
        path: PathBuf,
        /// What failed.
        reason: String,
    },
    /// The output path exists and is not a folder.
    #[error("{path}: exists and is not a folder")]
    NotAFolder {
        /// The path.
        path: PathBuf,
    },
    /// The folder is not safe to write into on a shared host (another user's, open to
    /// everyone's writes, or reached through a link another user made).
    #[error("{path}: {reason}")]
    Unsafe {
        /// The folder.
        path: PathBuf,
        /// Why it is refused.
        reason: String,
    },
    /// The folder holds files that no skyisles run wrote.
    #[error(
        "{path}: the folder is not empty and holds no skyisles run (no manifest.json); choose another folder, \
         or pass --force to write into it (files of the names skyisles writes are replaced, nothing else is touched)"
    )]
    NotEmpty {
        /// The folder.
        path: PathBuf,
    },
    /// Another process holds the lock.
    #[error("{path}: in use by another skyisles process{}", holder.map(|p| format!(" (pid {p})")).unwrap_or_default())]
    Locked {
        /// The lock file.
        path: PathBuf,
        /// The holder's process id, when it wrote one.
        holder: Option<u32>,
    },
    /// The folder's outputs are not (or no longer) what its manifest says was written.
    #[error("{path}: incomplete run output: {reason}")]
    Incomplete {
        /// The folder or file.
        path: PathBuf,
        /// What is missing or different.
        reason: String,
    },
    /// A file's content is not what skyisles writes.
    #[error("{path}: {reason}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

impl OutputError {
    /// Whether the error is the user's to fix before the run (a wrong or busy folder),
    /// as opposed to a failure of the machine (a full disk, permissions).
    pub fn is_usage(&self) -> bool {
        matches!(
            self,
            OutputError::NotAFolder { .. }
                | OutputError::NotEmpty { .. }
                | OutputError::Locked { .. }
                | OutputError::Unsafe { .. }
        )
    }

    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> OutputError {
        let path = path.into();
        move |error| OutputError::Io { path, error }
    }
}
