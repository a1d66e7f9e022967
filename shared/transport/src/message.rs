//! Messages as plain Rust values, and the checks every received message passes.
//!
//! These are transport values, not algorithm types: the worker converts its
//! individuals to [`Emigrant`]s and [`Migrant`]s back to individuals.
use crate::error::RejectReason;
use crate::wire::{ControlMessage, ISLAND_WORDS, MAX_ISLANDS, MigrantHeader, ProgressHeader};

/// An elite leaving its island, borrowed from the sender's population.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Emigrant<'a> {
    /// Genes, each in `[0, 1]`.
    pub genome: &'a [f64],
    /// Objective value.
    pub objective: f64,
    /// Total constraint violation, `>= 0`.
    pub violation: f64,
    /// Whether the individual is feasible.
    pub feasible: bool,
}

/// A received, validated migrant.
#[derive(Debug, Clone, PartialEq)]
pub struct Migrant {
    /// Source island.
    pub island: u32,
    /// Generation of the source island when it left.
    pub generation: u64,
    /// Migration epoch it belongs to.
    pub epoch: u64,
    /// Position in its batch.
    pub batch_index: u32,
    /// Size of its batch.
    pub batch_len: u32,
    /// Objective value.
    pub objective: f64,
    /// Total constraint violation.
    pub violation: f64,
    /// Whether it is feasible.
    pub feasible: bool,
    /// Genes, each in `[0, 1]`.
    pub genome: Vec<f64>,
}

/// A worker's progress report; the coordinator keeps the best genome it has been sent, so
/// a dead worker loses nothing that was reported.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Progress {
    /// Island id.
    pub island: u32,
    /// Report number; set by the sender.
    pub seq: u64,
    /// Current generation.
    pub generation: u64,
    /// Epochs completed.
    pub epoch: u64,
    /// Objective evaluations so far.
    pub evaluations: u64,
    /// Immigrants accepted so far.
    pub migrants_in: u64,
    /// Emigrants sent so far.
    pub migrants_out: u64,
    /// Incoming messages rejected so far.
    pub migrants_rejected: u64,
    /// Objective of the island's best.
    pub best_objective: f64,
    /// Violation of the island's best.
    pub best_violation: f64,
    /// Whether the island's best is feasible.
    pub best_feasible: bool,
    /// Mean objective of the population.
    pub mean_objective: f64,
    /// Share of feasible individuals, in `[0, 1]`.
    pub feasible_fraction: f64,
    /// The island's last report of the run.
    pub final_report: bool,
    /// Genes of the island's best.
    pub best_genome: Vec<f64>,
}

/// A set of island ids below [`MAX_ISLANDS`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct IslandSet([u64; ISLAND_WORDS]);

impl IslandSet {
    /// The empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `island`; returns whether it was new. Ids `>= MAX_ISLANDS` are ignored.
    pub fn insert(&mut self, island: u32) -> bool {
        if island >= MAX_ISLANDS {
            return false;
        }
        let (word, bit) = (island as usize / 64, island % 64);
        let new = self.0[word] & (1 << bit) == 0;
        self.0[word] |= 1 << bit;
        new
    }

    /// Removes `island`; returns whether it was there.
    pub fn remove(&mut self, island: u32) -> bool {
        let was = self.contains(island);
        if was {
            self.0[island as usize / 64] &= !(1 << (island % 64));
        }
        was
    }

    /// Whether `island` is in the set.
    pub fn contains(&self, island: u32) -> bool {
        island < MAX_ISLANDS && self.0[island as usize / 64] & (1 << (island % 64)) != 0
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.0.iter().all(|w| *w == 0)
    }

    /// The ids in increasing order.
    pub fn iter(&self) -> impl Iterator<Item = u32> + '_ {
        (0..MAX_ISLANDS).filter(|i| self.contains(*i))
    }
}

/// The coordinator's instructions to every worker, as one state: a worker that joins late
/// or misses messages only needs the newest one.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ControlState {
    /// Increases with every published state; 0 means "nothing received yet".
    pub seq: u64,
    /// Stop now: send the final report and exit.
    pub stop: bool,
    /// Synchronous mode: islands may start epochs `< epoch_limit`.
    pub epoch_limit: u64,
    /// Islands known dead; synchronous neighbours stop waiting for them.
    pub dead: IslandSet,
    /// Islands whose final report the coordinator holds: their workers may exit.
    pub finals: IslandSet,
}

/// A message that failed validation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rejection {
    /// Island whose service delivered it, when the service belongs to one.
    pub source: Option<u32>,
    /// What was wrong.
    pub reason: RejectReason,
}

/// The outcome of receiving one message: accepted and converted, or rejected.
#[derive(Debug, Clone, PartialEq)]
pub enum Received<T> {
    /// A valid message.
    Accepted(T),
    /// A message that was counted and dropped.
    Rejected(Rejection),
}

/// What a receiver knows a valid message must look like.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Expect {
    pub(crate) run_tag: u64,
    pub(crate) islands: u32,
    pub(crate) genome_len: usize,
}

fn check_finite(field: &'static str, value: f64) -> Result<(), RejectReason> {
    if value.is_finite() { Ok(()) } else { Err(RejectReason::BadNumber { field, value }) }
}

fn check_violation(field: &'static str, value: f64) -> Result<(), RejectReason> {
    if value.is_finite() && value >= 0.0 { Ok(()) } else { Err(RejectReason::BadNumber { field, value }) }
}

fn check_flag(field: &'static str, value: u8) -> Result<bool, RejectReason> {
    match value {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err(RejectReason::BadFlag { field, value }),
    }
}

/// The genome checks shared by senders and receivers.
pub(crate) fn check_genome(genome: &[f64], genome_len: usize) -> Result<(), RejectReason> {
    if genome.len() != genome_len {
        return Err(RejectReason::WrongGenomeLength { expected: genome_len, found: genome.len() });
    }
    // `contains` is false for NaN, so NaN is rejected too.
    match genome.iter().position(|g| !(0.0..=1.0).contains(g)) {
        Some(index) => Err(RejectReason::GeneOutOfRange { index, value: genome[index] }),
        None => Ok(()),
    }
}

fn check_header_common(
    expect: &Expect,
    run_tag: u64,
    island: u32,
    header_len: u32,
    payload: &[f64],
) -> Result<(), RejectReason> {
    if run_tag != expect.run_tag {
        return Err(RejectReason::WrongRunTag { found: run_tag });
    }
    if island >= expect.islands {
        return Err(RejectReason::IslandOutOfRange { found: island });
    }
    if header_len as usize != payload.len() {
        return Err(RejectReason::LengthMismatch { header: header_len, payload: payload.len() });
    }
    check_genome(payload, expect.genome_len)
}

impl Emigrant<'_> {
    /// The checks a migrant must pass, applied before sending so a bug shows at its
    /// source.
    pub(crate) fn check(&self, genome_len: usize) -> Result<(), RejectReason> {
        check_genome(self.genome, genome_len)?;
        check_finite("objective", self.objective)?;
        check_violation("violation", self.violation)
    }
}

/// Validates a migrant sample from the service of island `source` and converts it.
pub(crate) fn migrant_from_wire(
    expect: &Expect,
    source: u32,
    header: &MigrantHeader,
    genes: &[f64],
) -> Result<Migrant, RejectReason> {
    check_header_common(expect, header.run_tag, header.island, header.genome_len, genes)?;
    if header.island != source {
        return Err(RejectReason::WrongIsland { expected: source, found: header.island });
    }
    if header.batch_len == 0 || header.batch_index >= header.batch_len {
        return Err(RejectReason::BadBatch { index: header.batch_index, len: header.batch_len });
    }
    check_finite("objective", header.objective)?;
    check_violation("violation", header.violation)?;
    let feasible = check_flag("feasible", header.feasible)?;
    Ok(Migrant {
        island: header.island,
        generation: header.generation,
        epoch: header.epoch,
        batch_index: header.batch_index,
        batch_len: header.batch_len,
        objective: header.objective,
        violation: header.violation,
        feasible,
        genome: genes.to_vec(),
    })
}

impl Progress {
    /// The checks a report must pass, before sending and after receipt.
    pub(crate) fn check(&self, genome_len: usize) -> Result<(), RejectReason> {
        check_genome(&self.best_genome, genome_len)?;
        check_finite("best_objective", self.best_objective)?;
        check_violation("best_violation", self.best_violation)?;
        // An island whose population is all infeasible may have no finite mean.
        if self.mean_objective.is_nan() {
            return Err(RejectReason::BadNumber { field: "mean_objective", value: self.mean_objective });
        }
        if !(0.0..=1.0).contains(&self.feasible_fraction) {
            return Err(RejectReason::BadNumber { field: "feasible_fraction", value: self.feasible_fraction });
        }
        Ok(())
    }

    pub(crate) fn to_wire(&self, run_tag: u64) -> ProgressHeader {
        ProgressHeader {
            run_tag,
            seq: self.seq,
            generation: self.generation,
            epoch: self.epoch,
            evaluations: self.evaluations,
            migrants_in: self.migrants_in,
            migrants_out: self.migrants_out,
            migrants_rejected: self.migrants_rejected,
            best_objective: self.best_objective,
            best_violation: self.best_violation,
            mean_objective: self.mean_objective,
            feasible_fraction: self.feasible_fraction,
            island: self.island,
            genome_len: self.best_genome.len() as u32,
            best_feasible: u8::from(self.best_feasible),
            final_report: u8::from(self.final_report),
            reserved: [0; 6],
        }
    }
}

/// Validates a progress sample and converts it.
pub(crate) fn progress_from_wire(
    expect: &Expect,
    header: &ProgressHeader,
    genes: &[f64],
) -> Result<Progress, RejectReason> {
    check_header_common(expect, header.run_tag, header.island, header.genome_len, genes)?;
    let progress = Progress {
        island: header.island,
        seq: header.seq,
        generation: header.generation,
        epoch: header.epoch,
        evaluations: header.evaluations,
        migrants_in: header.migrants_in,
        migrants_out: header.migrants_out,
        migrants_rejected: header.migrants_rejected,
        best_objective: header.best_objective,
        best_violation: header.best_violation,
        best_feasible: check_flag("best_feasible", header.best_feasible)?,
        mean_objective: header.mean_objective,
        feasible_fraction: header.feasible_fraction,
        final_report: check_flag("final_report", header.final_report)?,
        best_genome: genes.to_vec(),
    };
    progress.check(expect.genome_len)?;
    Ok(progress)
}

impl ControlState {
    pub(crate) fn to_wire(self, run_tag: u64) -> ControlMessage {
        ControlMessage {
            run_tag,
            seq: self.seq,
            epoch_limit: self.epoch_limit,
            dead: self.dead.0,
            finals: self.finals.0,
            stop: u8::from(self.stop),
            reserved: [0; 7],
        }
    }
}

/// Validates a control sample and converts it.
pub(crate) fn control_from_wire(run_tag: u64, message: &ControlMessage) -> Result<ControlState, RejectReason> {
    if message.run_tag != run_tag {
        return Err(RejectReason::WrongRunTag { found: message.run_tag });
    }
    Ok(ControlState {
        seq: message.seq,
        stop: check_flag("stop", message.stop)?,
        epoch_limit: message.epoch_limit,
        dead: IslandSet(message.dead),
        finals: IslandSet(message.finals),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXPECT: Expect = Expect { run_tag: 7, islands: 4, genome_len: 3 };

    fn header() -> MigrantHeader {
        MigrantHeader {
            run_tag: 7,
            generation: 10,
            epoch: 1,
            objective: 5.0,
            violation: 0.0,
            island: 2,
            genome_len: 3,
            batch_index: 0,
            batch_len: 1,
            feasible: 1,
            reserved: [0; 7],
        }
    }

    fn reason(h: MigrantHeader, genes: &[f64]) -> RejectReason {
        migrant_from_wire(&EXPECT, 2, &h, genes).unwrap_err()
    }

    #[test]
    fn a_good_migrant_converts() {
        let m = migrant_from_wire(&EXPECT, 2, &header(), &[0.0, 0.5, 1.0]).unwrap();
        assert_eq!(m.island, 2);
        assert!(m.feasible);
        assert_eq!(m.genome, vec![0.0, 0.5, 1.0]);
    }

    #[test]
    fn malformed_migrants_are_rejected() {
        let genes = [0.1, 0.2, 0.3];
        let h = header();
        assert_eq!(reason(MigrantHeader { run_tag: 8, ..h }, &genes), RejectReason::WrongRunTag { found: 8 });
        assert_eq!(
            reason(MigrantHeader { island: 1, ..h }, &genes),
            RejectReason::WrongIsland { expected: 2, found: 1 }
        );
        assert_eq!(reason(MigrantHeader { island: 9, ..h }, &genes), RejectReason::IslandOutOfRange { found: 9 });
        assert_eq!(
            reason(MigrantHeader { genome_len: 2, ..h }, &genes),
            RejectReason::LengthMismatch { header: 2, payload: 3 }
        );
        assert_eq!(
            reason(MigrantHeader { genome_len: 2, ..h }, &genes[..2]),
            RejectReason::WrongGenomeLength { expected: 3, found: 2 }
        );
        assert!(matches!(reason(h, &[0.1, f64::NAN, 0.3]), RejectReason::GeneOutOfRange { index: 1, .. }));
        assert!(matches!(reason(h, &[0.1, 0.2, 1.5]), RejectReason::GeneOutOfRange { index: 2, .. }));
        assert!(matches!(
            reason(MigrantHeader { objective: f64::INFINITY, ..h }, &genes),
            RejectReason::BadNumber { field: "objective", .. }
        ));
        assert!(matches!(
            reason(MigrantHeader { violation: -1.0, ..h }, &genes),
            RejectReason::BadNumber { field: "violation", .. }
        ));
        assert_eq!(
            reason(MigrantHeader { feasible: 2, ..h }, &genes),
            RejectReason::BadFlag { field: "feasible", value: 2 }
        );
        assert_eq!(reason(MigrantHeader { batch_index: 1, ..h }, &genes), RejectReason::BadBatch { index: 1, len: 1 });
        assert_eq!(reason(MigrantHeader { batch_len: 0, ..h }, &genes), RejectReason::BadBatch { index: 0, len: 0 });
    }

    #[test]
    fn progress_round_trips_through_the_wire_header() {
        let p = Progress {
            island: 3,
            seq: 4,
            generation: 100,
            epoch: 9,
            evaluations: 5000,
            best_objective: 1.5,
            best_feasible: true,
            mean_objective: f64::NEG_INFINITY,
            feasible_fraction: 0.25,
            final_report: true,
            best_genome: vec![0.25, 0.75, 1.0],
            ..Progress::default()
        };
        let h = p.to_wire(7);
        assert_eq!(progress_from_wire(&EXPECT, &h, &p.best_genome).unwrap(), p);
        let bad = ProgressHeader { feasible_fraction: 1.5, ..h };
        assert!(progress_from_wire(&EXPECT, &bad, &p.best_genome).is_err());
    }

    #[test]
    fn control_round_trips_and_checks_the_tag() {
        let mut dead = IslandSet::new();
        dead.insert(0);
        dead.insert(200);
        let s = ControlState { seq: 3, stop: true, epoch_limit: 12, dead, finals: dead };
        assert_eq!(control_from_wire(7, &s.to_wire(7)).unwrap(), s);
        assert!(control_from_wire(8, &s.to_wire(7)).is_err());
    }

    #[test]
    fn island_sets_behave_as_sets() {
        let mut s = IslandSet::new();
        assert!(s.is_empty());
        assert!(s.insert(5));
        assert!(!s.insert(5));
        assert!(s.insert(255));
        assert!(!s.insert(256));
        assert_eq!(s.iter().collect::<Vec<_>>(), vec![5, 255]);
        assert!(s.remove(5));
        assert!(!s.contains(5));
    }
}
