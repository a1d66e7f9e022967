//! The system model of a UAV that carries a backscatter device and a cache, relaying a
//! ground base station (which also charges it wirelessly) to an end user.
//!
//! This crate is the single source of every formula of `docs/model.md`: the scenario and its
//! presets ([`Scenario`]), the exact evaluation of a solution ([`Model::evaluate`],
//! [`Model::fitness`]), the genome view the algorithms search in ([`Model::encode`],
//! [`Model::decode`]), the speed repair ([`Model::repair`]) and the feasibility diagnosis
//! ([`Model::diagnose`]). It is pure: no I/O, no randomness, no global state, no IPC.
//!
//! References: Chien, Quan, Shin, Nguyen, "Metaheuristic Optimization of Trajectory and
//! Dynamic Time Splitting for UAV Communication Systems", arXiv 2504.20425 (the seed);
//! Tran et al., IEEE TVT 2022, doi 10.1109/TVT.2022.3155190; Zeng, Xu, Zhang, IEEE TWC
//! 2019, doi 10.1109/TWC.2019.2902559.

pub mod bessel;
pub mod diagnose;
pub mod fastmath;
pub mod genome;
pub mod keepout;
pub mod model;
pub mod propulsion;
pub mod repair;
pub mod scenario;
pub mod simd;
pub mod solution;
pub mod split;
pub mod units;

pub use diagnose::Impossibility;
pub use model::{FEASIBILITY_TOLERANCE, Fitness, Model, Report, Slacks, Slot, SlotTable, Totals};
pub use propulsion::RotorPower;
pub use scenario::{
    Doppler, EnergyForm, KeepOut, Lambda1, MAX_KEEP_OUT, PRESETS, Scenario, ScenarioBuilder, ScenarioError,
    ScenarioErrors,
};
pub use simd::{Simd, Unsupported};
pub use solution::{Solution, SolutionError, SolutionFile};
pub use split::{SplitStatus, SplitTerms};
