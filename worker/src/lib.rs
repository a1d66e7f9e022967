//! The island worker of a skyisles run, as a library: the plan a coordinator hands its
//! workers ([`plan`]), the island loop ([`island`]), the memetic island's local search
//! ([`climb`]) and the command line ([`cli`]); the
//! per-island record files they leave behind are `skyisles-output`'s. `skyisles worker`
//! and the `skyisles-worker` binary are both thin wiring over [`cli::main`]; the
//! coordinator (`skyisles run`) writes the plan and reads the records back.
//!
//! Architecture invariant: this crate never names iceoryx2; everything that crosses
//! processes goes through `skyisles-transport`.

pub mod checkpoint;
pub mod cli;
pub mod climb;
pub mod island;
pub mod plan;

pub use plan::{Migration, PlanError, WorkerPlan};
