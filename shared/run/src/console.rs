//! Console output that never panics: a full or closed stdout or stderr is handled, not
//! a reason to abort. (Files are written by `skyisles-output`.)

use std::io::Write;

/// Writes `text` on stderr. A full or closed stderr loses the text and nothing else:
/// unlike `eprintln!`, this never panics.
pub fn to_stderr(text: &str) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_all(text.as_bytes()).and_then(|()| err.flush());
}

/// Writes `text` on stdout; unlike `println!`, a full or closed stdout is an error to
/// handle, not a panic.
pub fn to_stdout(text: &str) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())?;
    out.flush()
}
