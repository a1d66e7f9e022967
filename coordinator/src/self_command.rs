//! How this program starts itself: the workers of a run (`skyisles worker`) and the runs
//! of an experiment (`skyisles run`) are this program again. Normally that is this very
//! executable; a front end that hosts the command elsewhere (the Python package's
//! `python -m skyisles`) says how it is started with [`set`], once, before
//! [`crate::main_with`].

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::Context;

static HOSTED: OnceLock<SelfCommand> = OnceLock::new();

/// A program and the arguments before its subcommand.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SelfCommand {
    /// The executable.
    pub program: PathBuf,
    /// The arguments before the subcommand (`-m skyisles` for the Python package).
    pub leading: Vec<OsString>,
}

/// Makes this program start itself as `program leading… SUBCOMMAND …`; false if it was
/// set already (the first setting stays).
pub fn set(program: PathBuf, leading: Vec<OsString>) -> bool {
    HOSTED.set(SelfCommand { program, leading }).is_ok()
}

impl SelfCommand {
    /// How this process starts itself: as [`set`], or this executable.
    pub fn current() -> anyhow::Result<Self> {
        if let Some(hosted) = HOSTED.get() {
            return Ok(hosted.clone());
        }
        let program = std::env::current_exe().context("cannot locate the skyisles executable")?;
        Ok(SelfCommand { program, leading: Vec::new() })
    }

    /// The file to execute: for this executable, `/proc/self/exe` where there is one (the
    /// very file this process runs, even if a rebuild or reinstall has replaced it on disk
    /// since); a hosting front end's program as it is given (an interpreter finds its
    /// environment from the path it is started by).
    pub fn image(&self) -> &Path {
        let own_image = Path::new("/proc/self/exe");
        if HOSTED.get().is_none() && own_image.exists() { own_image } else { &self.program }
    }

    /// The command line as a user would type it, for messages.
    pub fn display(&self) -> String {
        let mut words = vec![self.program.display().to_string()];
        words.extend(self.leading.iter().map(|a| a.to_string_lossy().into_owned()));
        words.join(" ")
    }
}
