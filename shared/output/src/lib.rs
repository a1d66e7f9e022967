//! skyisles-output: every file skyisles writes, in one place.
//!
//! - [`atomic`]: the one atomic write (temporary file, fsync, rename, fsync of the
//!   directory); temporaries are removed on failure; a finished folder put in place
//!   with one rename ([`replace_dir`]);
//! - [`table`]: CSV through the `csv` crate with serde rows, and the number formats the
//!   files have always had;
//! - [`records`]: the per-island record files workers append to, and the rows of
//!   `history.csv` and `migrations.csv`;
//! - [`result`]: `result.json` ([`RunResult`]);
//! - [`dir`]: the output folder of a run ([`OutputDir`]): its lock, its manifest, what
//!   it may remove, the order of the final writes, and the checks readers make;
//! - [`lock`]: exclusive lock files (flock), released when the process ends;
//! - [`safety`]: what a folder must be before skyisles writes into it on a shared host;
//! - [`stamp`]: UTC time stamps for run ids.
//!
//! Architecture invariant: no other crate writes a result file by hand; a folder's
//! outputs count only once its manifest, written last, says they are complete.

pub mod atomic;
pub mod dir;
mod error;
pub mod lock;
pub mod records;
pub mod result;
pub mod safety;
pub mod stamp;
pub mod table;

pub use atomic::{replace_dir, write_atomic, write_json};
pub use dir::{Manifest, OutputDir, WriteFailure};
pub use error::OutputError;
pub use records::{HistoryRecord, MigrationRecord, RecordWriter, read_history, read_records};
pub use result::{IslandSummary, RunFacts, RunResult};
