//! The output folder of a run, the same for every method (island runs, single
//! algorithms, BCD):
//!
//! - `solution.json`: the best solution in the solution format of docs/model.md §11;
//! - `result.json`: [`RunResult`];
//! - `history.csv`: one row per island and generation (BCD: per outer iteration);
//! - `migrations.csv`: one row per migrant batch delivered (island runs only);
//! - `manifest.json`: written first as "incomplete" when the folder is claimed, and
//!   again last: which outputs were written (size and SHA-256 of each), which could not
//!   be, and every other file the run wrote (`islands/…`);
//! - `.skyisles.lock`: held while a run writes into the folder.
//!
//! Rules:
//! - [`OutputDir::claim`] takes the lock (a second run into the same folder is refused)
//!   and refuses a path that is not a folder, and a non-empty folder without a
//!   manifest unless forced. From a folder an earlier skyisles run wrote (finished or
//!   not) it removes exactly the files that run's manifest lists; nothing else is
//!   touched, whether forced or not.
//! - [`OutputDir::write`] writes the solution and the result first (what a full disk
//!   must not take), then the tables, each atomically, and the manifest last. A file
//!   that cannot be written is named in the [`WriteFailure`]; the others are still
//!   written.
//! - Readers ([`OutputDir::read_result`], [`check_file`]) take a folder's outputs only
//!   when its manifest is complete and every file matches it, so a folder a crash or a
//!   kill left half written is recognised as such.

use std::collections::BTreeSet;
use std::fmt;
use std::fs;
use std::io;
use std::path::{Component, Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::atomic::{json_bytes, remove_temporaries, write_atomic};
use crate::lock::LockFile;
use crate::records::{HISTORY_HEADER, HistoryRow, MIGRATIONS_HEADER, MigrationRecord, MigrationRow};
use crate::safety;
use crate::{OutputError, RunResult, table};

/// The manifest's file name.
pub const MANIFEST: &str = "manifest.json";
/// The lock file's name.
pub const LOCK: &str = ".skyisles.lock";
/// The best solution.
pub const SOLUTION: &str = "solution.json";
/// The run's result.
pub const RESULT: &str = "result.json";
/// The merged history.
pub const HISTORY: &str = "history.csv";
/// The merged migrations (island runs).
pub const MIGRATIONS: &str = "migrations.csv";

/// The manifest's `format` value.
const FORMAT: &str = "skyisles-output/1";

/// Which result files a run writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Solution, result, history and migrations (island runs).
    Islands,
    /// Solution, result and history (one algorithm, BCD).
    Single,
}

impl Layout {
    /// The result files, in the order they are written.
    pub fn outputs(self) -> &'static [&'static str] {
        match self {
            Layout::Islands => &[SOLUTION, RESULT, HISTORY, MIGRATIONS],
            Layout::Single => &[SOLUTION, RESULT, HISTORY],
        }
    }
}

/// One written output: its path in the folder, size and SHA-256.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileEntry {
    /// Path relative to the folder.
    pub path: String,
    /// Size in bytes.
    pub bytes: u64,
    /// SHA-256 of the content, in hex.
    pub sha256: String,
}

impl FileEntry {
    fn of(path: &str, content: &[u8]) -> Self {
        FileEntry { path: path.to_string(), bytes: content.len() as u64, sha256: sha256(content) }
    }

    /// Why the file in `dir` is not the one written, if it is not.
    fn mismatch(&self, dir: &Path) -> Option<String> {
        match fs::read(dir.join(&self.path)) {
            Err(e) => Some(format!("{}: {e}", self.path)),
            Ok(content) if content.len() as u64 != self.bytes || sha256(&content) != self.sha256 => {
                Some(format!("{} is not the file the run wrote (size or checksum differs)", self.path))
            }
            Ok(_) => None,
        }
    }
}

fn sha256(content: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(content).iter().map(|b| format!("{b:02x}")).collect()
}

/// What `manifest.json` holds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// `skyisles-output/1`.
    pub format: String,
    /// Whether every output was written; false from the claim until the last write.
    pub complete: bool,
    /// The outputs written, with their sizes and checksums.
    pub outputs: Vec<FileEntry>,
    /// Outputs not written (yet, or because writing failed).
    pub pending: Vec<String>,
    /// Every other file the run writes (`islands/…`), paths relative to the folder.
    pub scratch: Vec<String>,
}

impl Manifest {
    /// The manifest of `dir`, if it has one; an unreadable or foreign one is an error.
    pub fn read(dir: &Path) -> Result<Option<Manifest>, OutputError> {
        let path = dir.join(MANIFEST);
        let text = match fs::read_to_string(&path) {
            Ok(text) => text,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(OutputError::Io { path, error: e }),
        };
        let invalid = |reason: String| OutputError::Invalid { path: path.clone(), reason };
        let manifest: Manifest =
            serde_json::from_str(&text).map_err(|e| invalid(format!("not a skyisles manifest: {e}")))?;
        if manifest.format != FORMAT {
            return Err(invalid(format!("format {:?}, expected {FORMAT:?}", manifest.format)));
        }
        Ok(Some(manifest))
    }

    /// Checks that the manifest is complete and every output in `dir` matches it.
    pub fn verify(&self, dir: &Path) -> Result<(), OutputError> {
        let incomplete = |reason: String| OutputError::Incomplete { path: dir.to_path_buf(), reason };
        if !self.complete {
            return Err(incomplete(if self.pending.is_empty() {
                "the run that writes it has not finished (or was killed)".to_string()
            } else {
                format!("not written: {} (the run did not finish, or writing failed)", self.pending.join(", "))
            }));
        }
        match self.outputs.iter().find_map(|f| f.mismatch(dir)) {
            Some(reason) => Err(incomplete(reason)),
            None => Ok(()),
        }
    }

    /// Every path the manifest says skyisles wrote or was going to write.
    fn owned(&self) -> impl Iterator<Item = &str> {
        self.outputs
            .iter()
            .map(|f| f.path.as_str())
            .chain(self.pending.iter().map(String::as_str))
            .chain(self.scratch.iter().map(String::as_str))
    }
}

/// Outputs that could not be written, and why.
#[derive(Debug, Clone)]
pub struct WriteFailure {
    /// The folder.
    pub dir: PathBuf,
    /// (file name, reason), in write order.
    pub failed: Vec<(String, String)>,
}

impl WriteFailure {
    /// Whether `name` is among the files not written.
    pub fn lost(&self, name: &str) -> bool {
        self.failed.iter().any(|(n, _)| n == name)
    }
}

impl fmt::Display for WriteFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: could not write ", self.dir.display())?;
        for (i, (name, reason)) in self.failed.iter().enumerate() {
            write!(f, "{}{name} ({reason})", if i > 0 { ", " } else { "" })?;
        }
        write!(f, "; the folder's outputs are incomplete")
    }
}

impl std::error::Error for WriteFailure {}

/// The data of a run's final writes.
#[derive(Debug)]
pub struct Outputs<'a> {
    /// The result (its solution goes to solution.json).
    pub result: &'a RunResult,
    /// The history rows, or why they could not be gathered.
    pub history: Result<&'a [HistoryRow], String>,
    /// The migration rows (island runs), or why they could not be gathered.
    pub migrations: Option<Result<&'a [MigrationRecord], String>>,
}

/// A claimed output folder: locked for this process, cleared of what an earlier run
/// wrote, with an incomplete manifest until [`OutputDir::write`] finishes.
#[derive(Debug)]
pub struct OutputDir {
    dir: PathBuf,
    absolute: PathBuf,
    layout: Layout,
    scratch: BTreeSet<String>,
    _lock: LockFile,
}

/// A path relative to the folder that stays inside it (what a manifest may name).
fn inside(path: &str) -> bool {
    let p = Path::new(path);
    !path.is_empty() && p.components().all(|c| matches!(c, Component::Normal(_)))
}

/// The manifest of an earlier skyisles run in `dir`, `None` for an empty, missing or
/// (with `force`) foreign folder; a foreign non-empty folder is refused.
fn inspect(dir: &Path, force: bool) -> Result<Option<Manifest>, OutputError> {
    let entries = match fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(OutputError::Io { path: dir.to_path_buf(), error: e }),
    };
    let mut foreign = false;
    for entry in entries {
        let entry = entry.map_err(OutputError::io(dir))?;
        if entry.file_name() != LOCK && entry.file_name() != MANIFEST {
            foreign = true;
            break;
        }
    }
    match Manifest::read(dir) {
        Ok(Some(m)) => return Ok(Some(m)),
        Ok(None) if !foreign => return Ok(None),
        Ok(None) | Err(OutputError::Invalid { .. }) => {}
        Err(e) => return Err(e),
    }
    if force { Ok(None) } else { Err(OutputError::NotEmpty { path: dir.to_path_buf() }) }
}

/// Removes the files `manifest` lists (and their temporaries), then the folders that
/// held only them. A listed file behind a link (`islands -> /elsewhere`) is not in the
/// folder and is left alone, whoever wrote the manifest.
fn remove_owned(dir: &Path, manifest: &Manifest) -> Result<(), OutputError> {
    let mut folders = BTreeSet::new();
    for rel in manifest.owned().filter(|p| inside(p) && safety::reached_without_links(dir, Path::new(p))) {
        let path = dir.join(rel);
        remove_file(&path)?;
        let mut parent = Path::new(rel).parent();
        while let Some(p) = parent.filter(|p| !p.as_os_str().is_empty()) {
            folders.insert(p.to_path_buf());
            parent = p.parent();
        }
    }
    // Deepest first; a folder that still holds anything (the user's files) stays.
    let mut folders: Vec<PathBuf> = folders.into_iter().collect();
    folders.sort_by_key(|p| std::cmp::Reverse(p.components().count()));
    for f in folders {
        let _ = fs::remove_dir(dir.join(f));
    }
    Ok(())
}

fn remove_file(path: &Path) -> Result<(), OutputError> {
    match fs::remove_file(path) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
        Err(e) => return Err(OutputError::Io { path: path.to_path_buf(), error: e }),
    }
    remove_temporaries(path).map(drop).map_err(OutputError::io(path))
}

impl OutputDir {
    /// Claims `dir` for a run that writes `layout`'s outputs: checks it before any work,
    /// locks it, removes what an earlier skyisles run there wrote, and marks it
    /// incomplete. `force` allows a non-empty folder that no skyisles run wrote.
    pub fn claim(dir: &Path, layout: Layout, force: bool) -> Result<OutputDir, OutputError> {
        // Refuse another user's folder, and a foreign one, before writing anything into it.
        safety::check_folder(dir)?;
        inspect(dir, force)?;
        fs::create_dir_all(dir).map_err(OutputError::io(dir))?;
        // What is there now is ours (another user may have made it meanwhile).
        safety::check_folder(dir)?;
        let lock = LockFile::acquire(&dir.join(LOCK))?;
        // Under the lock: what the folder holds now (a run may have finished meanwhile).
        if let Some(earlier) = inspect(dir, force)? {
            remove_owned(dir, &earlier)?;
        }
        for name in layout.outputs() {
            remove_temporaries(&dir.join(name)).map_err(OutputError::io(dir.join(name)))?;
        }
        let absolute = std::path::absolute(dir).map_err(OutputError::io(dir))?;
        let out = OutputDir { dir: dir.to_path_buf(), absolute, layout, scratch: BTreeSet::new(), _lock: lock };
        out.write_manifest(&out.pending_manifest())?;
        Ok(out)
    }

    /// The folder, as given.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Declares files the run is about to write besides its outputs (absolute, or
    /// relative to the folder), so that the next run here removes them; existing
    /// files of those names are removed now (they are appended to, not replaced).
    pub fn will_write(&mut self, files: &[PathBuf]) -> Result<(), OutputError> {
        for f in files {
            let rel = if f.is_absolute() { f.strip_prefix(&self.absolute).ok() } else { Some(f.as_path()) };
            let Some(rel) = rel.and_then(Path::to_str).filter(|r| inside(r)) else {
                return Err(OutputError::Invalid {
                    path: f.clone(),
                    reason: format!("not inside the output folder {}", self.dir.display()),
                });
            };
            if !safety::reached_without_links(&self.dir, Path::new(rel)) {
                return Err(OutputError::Unsafe {
                    path: f.clone(),
                    reason: "a folder on its way is a link or a file, not a folder of this run".into(),
                });
            }
            remove_file(&self.dir.join(rel))?;
            self.scratch.insert(rel.to_string());
        }
        self.write_manifest(&self.pending_manifest())
    }

    fn pending_manifest(&self) -> Manifest {
        Manifest {
            format: FORMAT.to_string(),
            complete: false,
            outputs: Vec::new(),
            pending: self.layout.outputs().iter().map(|s| s.to_string()).collect(),
            scratch: self.scratch.iter().cloned().collect(),
        }
    }

    fn write_manifest(&self, manifest: &Manifest) -> Result<(), OutputError> {
        let path = self.dir.join(MANIFEST);
        write_atomic(&path, &json_bytes(&path, manifest)?)
    }

    /// The final writes: solution.json and result.json first, then history.csv and
    /// migrations.csv, each atomically, then the manifest. Every file is attempted; the
    /// ones that could not be written are named in the error.
    pub fn write(&self, outputs: Outputs<'_>) -> Result<(), WriteFailure> {
        let mut written = Vec::new();
        let mut failed = Vec::new();
        let encode = |name: &str, content: Result<Vec<u8>, String>| (name.to_string(), content);
        let mut files = vec![
            encode(
                SOLUTION,
                json_bytes(
                    &self.dir.join(SOLUTION),
                    &skyisles_model::SolutionFile::new(&outputs.result.solution, &outputs.result.scenario),
                )
                .map_err(|e| e.to_string()),
            ),
            encode(RESULT, json_bytes(&self.dir.join(RESULT), outputs.result).map_err(|e| e.to_string())),
            encode(
                HISTORY,
                outputs.history.and_then(|rows| table::to_bytes(&HISTORY_HEADER, rows).map_err(|e| e.to_string())),
            ),
        ];
        if self.layout == Layout::Islands {
            let rows = outputs.migrations.unwrap_or_else(|| Err("no migration rows were given".to_string()));
            files.push(encode(
                MIGRATIONS,
                rows.and_then(|r| {
                    table::to_bytes(&MIGRATIONS_HEADER, r.iter().map(MigrationRow::from)).map_err(|e| e.to_string())
                }),
            ));
        }
        for (name, content) in files {
            let outcome = content.and_then(|bytes| {
                write_atomic(&self.dir.join(&name), &bytes).map_err(|e| source_of(&e)).map(|()| bytes)
            });
            match outcome {
                Ok(bytes) => written.push(FileEntry::of(&name, &bytes)),
                Err(reason) => failed.push((name, reason)),
            }
        }
        let manifest = Manifest {
            format: FORMAT.to_string(),
            complete: failed.is_empty(),
            outputs: written,
            pending: failed.iter().map(|(n, _)| n.clone()).collect(),
            scratch: self.scratch.iter().cloned().collect(),
        };
        if let Err(e) = self.write_manifest(&manifest) {
            failed.push((MANIFEST.to_string(), source_of(&e)));
        }
        if failed.is_empty() { Ok(()) } else { Err(WriteFailure { dir: self.dir.clone(), failed }) }
    }

    /// Reads `result.json` of a finished run's folder (complete manifest, every output
    /// as written): what a folder skyisles itself manages must be (experiment runs).
    pub fn read_result(dir: &Path) -> Result<RunResult, OutputError> {
        match Manifest::read(dir)? {
            None => Err(OutputError::Incomplete {
                path: dir.to_path_buf(),
                reason: format!("no {MANIFEST} (not a finished skyisles run)"),
            }),
            Some(m) => m.verify(dir),
        }?;
        parse_result(dir)
    }

    /// Reads `result.json` of a folder a user points a reader at (`skyisles plot DIR`):
    /// a folder with a manifest must be complete and as written (a run that was killed,
    /// failed to write, or was changed since is refused); one without is not a skyisles
    /// run's (every run writes its manifest before anything else), so its result.json
    /// is taken as the user's input, to be checked like any other.
    pub fn read_result_if_intact(dir: &Path) -> Result<RunResult, OutputError> {
        if let Some(m) = Manifest::read(dir)? {
            m.verify(dir)?;
        }
        parse_result(dir)
    }
}

fn parse_result(dir: &Path) -> Result<RunResult, OutputError> {
    let path = dir.join(RESULT);
    let text = safety::read_bounded(&path, safety::MAX_INPUT_FILE)
        .map_err(|reason| OutputError::Invalid { path: path.clone(), reason })?;
    serde_json::from_str(&text)
        .map_err(|e| OutputError::Invalid { path: path.clone(), reason: format!("not a skyisles result: {e}") })
}

/// The reason of a write error, without the path (the caller names the file).
fn source_of(e: &OutputError) -> String {
    match e {
        OutputError::Write { error, .. } | OutputError::Io { error, .. } => error.to_string(),
        other => other.to_string(),
    }
}

/// Checks a single file a reader was pointed at (e.g. `--solution DIR/solution.json`):
/// a file in a folder without a manifest, or one the manifest does not list, is the
/// user's and passes; an output the manifest lists must be there as written, and one it
/// lists as not written fails.
pub fn check_file(path: &Path) -> Result<(), OutputError> {
    let dir = crate::atomic::parent(path);
    let Some(name) = path.file_name().and_then(|n| n.to_str()) else { return Ok(()) };
    let Some(manifest) = Manifest::read(dir)? else { return Ok(()) };
    let incomplete = |reason: String| OutputError::Incomplete { path: path.to_path_buf(), reason };
    if let Some(entry) = manifest.outputs.iter().find(|f| f.path == name) {
        return entry.mismatch(dir).map_or(Ok(()), |r| Err(incomplete(r)));
    }
    if manifest.pending.iter().any(|p| p == name) {
        return Err(incomplete(format!(
            "{} says {name} was not written (the run did not finish, or writing failed)",
            dir.join(MANIFEST).display()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RunFacts;
    use skyisles_model::{Model, Scenario};

    fn result() -> RunResult {
        let model = Model::new(&Scenario::preset("seed").unwrap()).unwrap();
        let solution = model.straight_solution(0.5);
        RunResult::evaluated(
            &model,
            solution,
            RunFacts {
                method: "ga",
                scenario_source: "test".into(),
                run_config: serde_json::json!({}),
                seed: 1,
                stop_reason: "done".into(),
                generations: 1,
                generations_to_best: 1,
                evaluations: 1,
                wall_time_s: 0.1,
            },
        )
    }

    fn names(dir: &Path) -> BTreeSet<String> {
        let mut out = BTreeSet::new();
        for e in walk(dir) {
            out.insert(e.strip_prefix(dir).unwrap().to_string_lossy().into_owned());
        }
        out
    }

    fn walk(dir: &Path) -> Vec<PathBuf> {
        let mut out = Vec::new();
        for e in fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                out.extend(walk(&p));
            }
            out.push(p);
        }
        out
    }

    #[test]
    fn a_claimed_folder_is_incomplete_until_written_and_a_changed_file_is_noticed() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("out");
        let mut out = OutputDir::claim(&dir, Layout::Islands, false).unwrap();
        out.will_write(&[dir.join("islands/plan.json"), PathBuf::from("islands/island-0/history.csv")]).unwrap();
        assert!(matches!(OutputDir::read_result(&dir), Err(OutputError::Incomplete { .. })));
        // A second claim of the same folder is refused while the first holds it.
        assert!(matches!(OutputDir::claim(&dir, Layout::Single, false), Err(OutputError::Locked { .. })));
        fs::create_dir_all(dir.join("islands/island-0")).unwrap();
        fs::write(dir.join("islands/plan.json"), "{}").unwrap();
        fs::write(dir.join("islands/island-0/history.csv"), "0,0\n").unwrap();
        let r = result();
        out.write(Outputs { result: &r, history: Ok(&[]), migrations: Some(Ok(&[])) }).unwrap();
        assert_eq!(OutputDir::read_result(&dir).unwrap().method, "ga");
        check_file(&dir.join(SOLUTION)).unwrap();
        check_file(&root.path().join("elsewhere.json")).unwrap();
        assert_eq!(fs::read_to_string(dir.join(HISTORY)).unwrap(), HISTORY_HEADER.join(",") + "\n");
        drop(out);
        // The user adds a file; a changed output makes the folder incomplete.
        fs::write(dir.join("notes.txt"), "mine").unwrap();
        fs::write(dir.join(HISTORY), "changed\n").unwrap();
        let e = OutputDir::read_result(&dir).unwrap_err().to_string();
        assert!(e.contains("history.csv") && e.contains("incomplete"), "{e}");
        assert!(OutputDir::read_result_if_intact(&dir).is_err());
        // A result.json in a folder no run wrote is the user's: read as given.
        let user = root.path().join("user");
        fs::create_dir(&user).unwrap();
        fs::copy(dir.join(RESULT), user.join(RESULT)).unwrap();
        assert!(OutputDir::read_result(&user).is_err());
        assert_eq!(OutputDir::read_result_if_intact(&user).unwrap().method, "ga");
        // The next run (BCD: no migrations) removes what the earlier one wrote, only that.
        let out = OutputDir::claim(&dir, Layout::Single, false).unwrap();
        assert_eq!(names(&dir), BTreeSet::from([LOCK.into(), MANIFEST.into(), "notes.txt".into()]));
        assert!(check_file(&dir.join(SOLUTION)).is_err());
        drop(out);
        assert!(!dir.join(LOCK).exists());
    }

    #[test]
    fn foreign_folders_and_files_are_refused_unless_forced_and_never_cleared() {
        let root = tempfile::tempdir().unwrap();
        let file = root.path().join("file");
        fs::write(&file, "x").unwrap();
        assert!(matches!(OutputDir::claim(&file, Layout::Single, true), Err(OutputError::NotAFolder { .. })));
        let dir = root.path().join("mine");
        fs::create_dir_all(dir.join("islands")).unwrap();
        fs::write(dir.join("islands/keep.txt"), "mine").unwrap();
        let e = OutputDir::claim(&dir, Layout::Islands, false).unwrap_err();
        assert!(matches!(e, OutputError::NotEmpty { .. }) && e.is_usage(), "{e}");
        assert_eq!(names(&dir), BTreeSet::from(["islands".into(), "islands/keep.txt".into()]), "nothing written");
        let mut out = OutputDir::claim(&dir, Layout::Islands, true).unwrap();
        out.will_write(&[PathBuf::from("islands/plan.json")]).unwrap();
        fs::write(dir.join("islands/plan.json"), "{}").unwrap();
        drop(out);
        // Killed before its final writes: the next run may reuse the folder unforced,
        // and removes the plan it wrote, not the user's file.
        let _again = OutputDir::claim(&dir, Layout::Islands, false).unwrap();
        assert!(dir.join("islands/keep.txt").exists() && !dir.join("islands/plan.json").exists());
    }

    #[test]
    fn a_failed_write_names_the_file_and_keeps_the_others() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("out");
        let out = OutputDir::claim(&dir, Layout::Islands, false).unwrap();
        let r = result();
        let e = out
            .write(Outputs { result: &r, history: Err("islands unreadable".into()), migrations: Some(Ok(&[])) })
            .unwrap_err();
        assert!(e.lost(HISTORY) && !e.lost(SOLUTION) && !e.lost(RESULT), "{e}");
        assert!(e.to_string().contains("history.csv (islands unreadable)"), "{e}");
        check_file(&dir.join(SOLUTION)).unwrap();
        assert!(check_file(&dir.join(HISTORY)).is_err());
        assert!(OutputDir::read_result(&dir).is_err());
    }
}
