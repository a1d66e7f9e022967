//! The record files a worker appends to while its island runs, one folder per island:
//! `history.csv` (one line per generation) and `migrations.csv` (one line per migrant
//! batch received), headerless CSV. They are append-only, so a worker killed mid-run
//! loses at most its unflushed tail, and a respawned worker continues the same files;
//! readers skip a torn last line and keep, for a generation written twice (after a
//! respawn from an older checkpoint), the line written last.
//!
//! Also the rows of the run's merged `history.csv` and `migrations.csv`
//! ([`HistoryRow`], [`MIGRATIONS_HEADER`]).

use std::fs::{File, OpenOptions};
use std::io;
use std::path::Path;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::table::{self, display, fixed6, one_zero};

/// One generation of one island (a line of the island's own history file).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HistoryRecord {
    /// Island id.
    pub island: u32,
    /// Generations completed.
    pub generation: u64,
    /// Seconds since the run started (the coordinator's clock at the start, this
    /// host's now), never less than the island's previous record's.
    #[serde(serialize_with = "display")]
    pub time_s: f64,
    /// Σ D_d of the island's best [Mbit], 0 while it is infeasible.
    #[serde(serialize_with = "display")]
    pub best_mbit: f64,
    /// Whether the island's best is feasible.
    #[serde(with = "one_zero")]
    pub best_feasible: bool,
    /// Mean seed fitness of the population (NaN when undefined).
    #[serde(serialize_with = "display")]
    pub mean_fitness: f64,
    /// Share of feasible members.
    #[serde(serialize_with = "display")]
    pub feasible_fraction: f64,
    /// Evaluations so far.
    pub evaluations: u64,
}

/// One migrant batch received by an island (a line of the island's own migrations
/// file, and of the run's `migrations.csv`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MigrationRecord {
    /// Seconds since the run started.
    #[serde(serialize_with = "display")]
    pub time_s: f64,
    /// Sending island.
    pub from: u32,
    /// Receiving island.
    pub to: u32,
    /// The sender's generation when it sent.
    pub generation: u64,
    /// Objective of the best migrant of the batch, as the receiver evaluated it.
    #[serde(serialize_with = "display")]
    pub objective: f64,
    /// Migrants of the batch the receiver accepted.
    pub accepted: u32,
}

/// One row of the run's `history.csv`: an island's generation and its algorithm, or a
/// step of the final polish (no island; algorithm `polish`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HistoryRow {
    /// Island id (empty for the polish).
    pub island: Option<u32>,
    /// `ga`, `ipso`, `pso`, `memetic`, `bcd`, `multistart` or `polish`.
    pub algorithm: String,
    /// Generations completed (BCD: outer iterations; multi-start: starts climbed;
    /// polish: plans polished).
    pub generation: u64,
    /// Seconds since the run started (ascending per island).
    #[serde(serialize_with = "fixed6")]
    pub time_s: f64,
    /// Σ D_d of the island's best [Mbit], 0 while it is infeasible.
    #[serde(serialize_with = "display")]
    pub best_mbit: f64,
    /// Whether the island's best is feasible.
    pub best_feasible: bool,
    /// Mean seed fitness of the population (NaN when undefined).
    #[serde(serialize_with = "display")]
    pub mean_fitness: f64,
    /// Share of feasible members.
    #[serde(serialize_with = "display")]
    pub feasible_fraction: f64,
    /// Evaluations so far.
    pub evaluations: u64,
}

impl HistoryRow {
    /// The row of `record`, whose island runs `algorithm`.
    pub fn new(record: &HistoryRecord, algorithm: &str) -> Self {
        HistoryRow {
            island: Some(record.island),
            algorithm: algorithm.to_string(),
            generation: record.generation,
            time_s: record.time_s,
            best_mbit: record.best_mbit,
            best_feasible: record.best_feasible,
            mean_fitness: record.mean_fitness,
            feasible_fraction: record.feasible_fraction,
            evaluations: record.evaluations,
        }
    }
}

/// `history.csv`'s header.
pub const HISTORY_HEADER: [&str; 9] = [
    "island",
    "algorithm",
    "generation",
    "time_s",
    "best_mbit",
    "best_feasible",
    "mean_fitness",
    "feasible_fraction",
    "evaluations",
];

/// `migrations.csv`'s header.
pub const MIGRATIONS_HEADER: [&str; 6] = ["time_s", "from", "to", "generation", "objective", "accepted"];

/// A row of the run's `migrations.csv`: times with six decimals.
#[derive(Serialize)]
pub(crate) struct MigrationRow {
    #[serde(serialize_with = "fixed6")]
    time_s: f64,
    from: u32,
    to: u32,
    generation: u64,
    #[serde(serialize_with = "display")]
    objective: f64,
    accepted: u32,
}

impl From<&MigrationRecord> for MigrationRow {
    fn from(r: &MigrationRecord) -> Self {
        MigrationRow {
            time_s: r.time_s,
            from: r.from,
            to: r.to,
            generation: r.generation,
            objective: r.objective,
            accepted: r.accepted,
        }
    }
}

/// An append-only record file.
#[derive(Debug)]
pub struct RecordWriter {
    out: csv::Writer<File>,
}

impl RecordWriter {
    /// Opens `path` for appending (creating it).
    pub fn append(path: &Path) -> io::Result<Self> {
        let file = OpenOptions::new().create(true).append(true).open(path)?;
        Ok(Self { out: table::writer(file, 64 * 1024) })
    }

    /// Appends one record (buffered).
    pub fn write<R: Serialize>(&mut self, record: &R) -> io::Result<()> {
        Ok(self.out.serialize(record)?)
    }

    /// Pushes buffered records to the file.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

/// Every well-formed record of a file, in file order; a missing file has none.
pub fn read_records<R: DeserializeOwned>(path: &Path) -> io::Result<Vec<R>> {
    match std::fs::read(path) {
        Ok(bytes) => Ok(table::reader(bytes.as_slice()).deserialize().filter_map(Result::ok).collect()),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(e),
    }
}

/// An island's history, one record per generation (the last written wins), ascending.
pub fn read_history(path: &Path) -> io::Result<Vec<HistoryRecord>> {
    let mut by_generation = std::collections::BTreeMap::new();
    for r in read_records::<HistoryRecord>(path)? {
        by_generation.insert(r.generation, r);
    }
    Ok(by_generation.into_values().collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn sample() -> HistoryRecord {
        HistoryRecord {
            island: 1,
            generation: 0,
            time_s: 0.5,
            best_mbit: 28.812_345_678_901_23,
            best_feasible: true,
            mean_fitness: f64::NAN,
            feasible_fraction: 0.25,
            evaluations: 100,
        }
    }

    #[test]
    fn records_round_trip_and_torn_lines_are_skipped() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("history.csv");
        let a = sample();
        let b = HistoryRecord { generation: 1, best_mbit: 29.0, ..a };
        let mut w = RecordWriter::append(&path).unwrap();
        w.write(&a).unwrap();
        w.write(&b).unwrap();
        w.flush().unwrap();
        drop(w);
        // The line format of the island files: Display floats, the flag as 1/0.
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, format!("1,0,0.5,{},1,NaN,0.25,100\n1,1,0.5,29,1,NaN,0.25,100\n", a.best_mbit));
        // A respawned worker rewrites generation 1, then is killed mid-line.
        let mut w = RecordWriter::append(&path).unwrap();
        w.write(&HistoryRecord { best_mbit: 29.5, ..b }).unwrap();
        w.flush().unwrap();
        std::fs::OpenOptions::new().append(true).open(&path).unwrap().write_all(b"1,2,29").unwrap();
        let back = read_history(&path).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[0].best_mbit, a.best_mbit);
        assert!(back[0].mean_fitness.is_nan());
        assert_eq!(back[1].best_mbit, 29.5);
        let m = MigrationRecord { time_s: 0.125, from: 2, to: 0, generation: 40, objective: -29.25, accepted: 1 };
        let path = dir.path().join("migrations.csv");
        let mut w = RecordWriter::append(&path).unwrap();
        w.write(&m).unwrap();
        w.flush().unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "0.125,2,0,40,-29.25,1\n");
        assert_eq!(read_records::<MigrationRecord>(&path).unwrap(), vec![m]);
        assert!(read_records::<MigrationRecord>(&dir.path().join("none.csv")).unwrap().is_empty());
    }

    #[test]
    fn merged_rows_have_the_headers_and_formats_of_the_run_files() {
        let row = HistoryRow::new(&HistoryRecord { best_mbit: 29.0, ..sample() }, "ipso");
        assert_eq!(table::header_of(&row).unwrap(), HISTORY_HEADER.join(","));
        let text = String::from_utf8(table::to_bytes(&HISTORY_HEADER, [&row]).unwrap()).unwrap();
        assert_eq!(text, format!("{}\n1,ipso,0,0.500000,29,true,NaN,0.25,100\n", HISTORY_HEADER.join(",")));
        let polish = HistoryRow { island: None, algorithm: "polish".into(), ..row };
        let text = String::from_utf8(table::to_bytes(&HISTORY_HEADER, [&polish]).unwrap()).unwrap();
        assert!(text.ends_with("\n,polish,0,0.500000,29,true,NaN,0.25,100\n"), "{text}");
        let m = MigrationRecord { time_s: 1.0 / 3.0, from: 2, to: 0, generation: 40, objective: -29.25, accepted: 1 };
        assert_eq!(table::header_of(&MigrationRow::from(&m)).unwrap(), MIGRATIONS_HEADER.join(","));
        let text = String::from_utf8(table::to_bytes(&MIGRATIONS_HEADER, [MigrationRow::from(&m)]).unwrap()).unwrap();
        assert_eq!(text, "time_s,from,to,generation,objective,accepted\n0.333333,2,0,40,-29.25,1\n");
    }
}
