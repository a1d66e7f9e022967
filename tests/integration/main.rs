//! End-to-end tests of the `skyisles` executable: one test binary, one module per command,
//! each test in its own sandbox ([`support`]).

mod cli;
mod deploy;
mod experiment;
mod hostile;
mod hosts;
mod reproduction;
mod run;
mod shard;
mod support;
