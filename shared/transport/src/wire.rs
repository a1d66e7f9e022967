//! The fixed-layout messages as they lie in shared memory.
//!
//! Plain `#[repr(C)]` data, no pointers, explicit padding; the `type_name` is what other
//! processes match, so a layout change must change the name's version suffix. Nothing
//! outside this crate builds these: the crate converts them to and from Rust
//! values and validates them on receipt.

use iceoryx2::prelude::*;

/// Most islands a run may have; the control message's dead-island set is a bitset of
/// this size.
pub const MAX_ISLANDS: u32 = 256;

/// Most migrants one batch (one island, one epoch) may carry.
pub const MAX_MIGRANTS_PER_BATCH: u32 = 1024;

/// User header of a migrant sample; the sample's payload is the genome (`[f64]`).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("skyisles::MigrantHeader/1")]
pub struct MigrantHeader {
    /// [`RunId::tag`](crate::RunId::tag) of the sending run.
    pub run_tag: u64,
    /// Generation of the source island when the migrant left.
    pub generation: u64,
    /// Migration epoch (number of the exchange) the migrant belongs to.
    pub epoch: u64,
    /// Objective of the migrant (larger is better or not: the algorithm's business).
    pub objective: f64,
    /// Total constraint violation, `>= 0`.
    pub violation: f64,
    /// Source island.
    pub island: u32,
    /// Number of genes in the payload.
    pub genome_len: u32,
    /// Position of this migrant in its batch, `< batch_len`.
    pub batch_index: u32,
    /// Number of migrants the batch of (island, epoch) holds.
    pub batch_len: u32,
    /// 1 when the migrant is feasible, else 0.
    pub feasible: u8,
    /// Explicit padding, zero.
    pub reserved: [u8; 7],
}

/// User header of a progress sample; the sample's payload is the island's best genome.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("skyisles::ProgressHeader/1")]
pub struct ProgressHeader {
    /// [`RunId::tag`](crate::RunId::tag) of the sending run.
    pub run_tag: u64,
    /// Report number of this island's sender, counting from 0.
    pub seq: u64,
    /// Current generation of the island.
    pub generation: u64,
    /// Current migration epoch of the island (epochs completed).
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
    /// Mean objective of the population.
    pub mean_objective: f64,
    /// Share of feasible individuals, in `[0, 1]`.
    pub feasible_fraction: f64,
    /// Island id.
    pub island: u32,
    /// Genes of the best genome in the payload.
    pub genome_len: u32,
    /// 1 when the island's best is feasible, else 0.
    pub best_feasible: u8,
    /// 1 for the island's last report of the run, else 0.
    pub final_report: u8,
    /// Explicit padding, zero.
    pub reserved: [u8; 6],
}

/// Words of the dead-island bitset.
pub const ISLAND_WORDS: usize = (crate::space::MAX_ISLANDS as usize).div_ceil(64);

/// The coordinator's whole control state; each message replaces the previous one.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("skyisles::ControlMessage/1")]
pub struct ControlMessage {
    /// [`RunId::tag`](crate::RunId::tag) of the sending run.
    pub run_tag: u64,
    /// Increases with every published state.
    pub seq: u64,
    /// Synchronous mode: islands may start epochs `< epoch_limit`.
    pub epoch_limit: u64,
    /// Bit `i` set: island `i` is dead, nobody waits for it.
    pub dead: [u64; ISLAND_WORDS],
    /// Bit `i` set: the coordinator holds island `i`'s final report; its worker may exit.
    pub finals: [u64; ISLAND_WORDS],
    /// 1: every worker sends its final report and exits.
    pub stop: u8,
    /// Explicit padding, zero.
    pub reserved: [u8; 7],
}
