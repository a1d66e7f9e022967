//! The crate's error type.

use core::fmt;

/// What can go wrong in the transport; every variant names what it was doing and why it
/// failed (iceoryx2's own error, as text).
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The run id cannot name a run.
    #[error("run id {id:?}: {reason}")]
    InvalidRunId {
        /// The id given.
        id: String,
        /// Why it is not accepted.
        reason: &'static str,
    },
    /// The per-user directory of the runs cannot be used safely.
    #[error("{path}: {reason}")]
    UnsafeRoot {
        /// The directory.
        path: String,
        /// What is wrong with it.
        reason: String,
    },
    /// No run secret could be drawn or read.
    #[error("run secret: {reason}")]
    Secret {
        /// Why.
        reason: String,
    },
    /// A sizing value is out of range.
    #[error("transport sizing, {field}: {reason}")]
    InvalidSizing {
        /// The field.
        field: &'static str,
        /// Why.
        reason: String,
    },
    /// An island id beyond the run's islands.
    #[error("island {island} is not in the run (it has {islands} islands)")]
    IslandOutOfRange {
        /// The id.
        island: u32,
        /// Islands of the run.
        islands: u32,
    },
    /// The process's node could not be created.
    #[error("creating node {name:?}: {reason}")]
    Node {
        /// Node name.
        name: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// Listing or cleaning nodes failed.
    #[error("listing the run's nodes: {reason}")]
    NodeList {
        /// iceoryx2's reason.
        reason: String,
    },
    /// A service could not be opened or created.
    #[error("opening service {service:?}: {reason}")]
    Service {
        /// Service name.
        service: String,
        /// iceoryx2's reason (e.g. another process opened it with other settings).
        reason: String,
    },
    /// A port could not be created.
    #[error("creating a {port} on {service:?}: {reason}")]
    Port {
        /// Kind of port.
        port: &'static str,
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// A frame carried between hosts cannot be used here (see `tap`).
    #[error("bridged frame: {reason}")]
    Frame {
        /// What is wrong with it.
        reason: String,
    },
    /// Loaning or sending a sample, or notifying, failed.
    #[error("sending on {service:?}: {reason}")]
    Send {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// Receiving a sample or waiting for an event failed.
    #[error("receiving on {service:?}: {reason}")]
    Receive {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// The caller tried to send a message a receiver would reject.
    #[error("refusing to send on {service:?}: {reason}")]
    InvalidOutgoing {
        /// Service name.
        service: String,
        /// What is wrong with it.
        reason: RejectReason,
    },
    /// A migrant batch must hold at least one migrant (an empty one would never complete).
    #[error("a migrant batch must hold 1..={max} migrants, got {len}")]
    BatchSize {
        /// Migrants given.
        len: usize,
        /// Most allowed.
        max: u32,
    },
}

/// Why a received message was not trusted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RejectReason {
    /// The run tag is not this run's.
    WrongRunTag {
        /// Tag found.
        found: u64,
    },
    /// The header names another island than the service's source.
    WrongIsland {
        /// Island the service belongs to.
        expected: u32,
        /// Island in the header.
        found: u32,
    },
    /// The island id is not in the run.
    IslandOutOfRange {
        /// Island in the header.
        found: u32,
    },
    /// Header and payload disagree on the genome length.
    LengthMismatch {
        /// Length in the header.
        header: u32,
        /// Length of the payload.
        payload: usize,
    },
    /// The genome length is not the run's.
    WrongGenomeLength {
        /// Length of the run's genomes.
        expected: usize,
        /// Length received.
        found: usize,
    },
    /// A gene is NaN or outside `[0, 1]`.
    GeneOutOfRange {
        /// Index of the first bad gene.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// A number field is NaN or infinite (or negative, for violations and counts).
    BadNumber {
        /// Field name.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A boolean field is neither 0 nor 1.
    BadFlag {
        /// Field name.
        field: &'static str,
        /// Its value.
        value: u8,
    },
    /// Batch position outside the batch, or an empty batch.
    BadBatch {
        /// Position.
        index: u32,
        /// Batch size.
        len: u32,
    },
}

impl fmt::Display for RejectReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::WrongRunTag { found } => write!(f, "run tag {found:#x} is not this run's"),
            Self::WrongIsland { expected, found } => {
                write!(f, "island {found} on the service of island {expected}")
            }
            Self::IslandOutOfRange { found } => write!(f, "island {found} is not in the run"),
            Self::LengthMismatch { header, payload } => {
                write!(f, "header says {header} genes, payload has {payload}")
            }
            Self::WrongGenomeLength { expected, found } => {
                write!(f, "genome has {found} genes, the run's have {expected}")
            }
            Self::GeneOutOfRange { index, value } => {
                write!(f, "gene {index} is {value}, not in [0, 1]")
            }
            Self::BadNumber { field, value } => write!(f, "{field} is {value}"),
            Self::BadFlag { field, value } => write!(f, "{field} is {value}, not 0 or 1"),
            Self::BadBatch { index, len } => write!(f, "batch position {index} of {len}"),
        }
    }
}
