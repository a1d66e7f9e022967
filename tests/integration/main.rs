//! End-to-end tests: one binary, one module per command, each test in its own sandbox.

mod cli;
mod deploy;
mod experiment;
mod hostile;
mod hosts;
mod reproduction;
mod run;
mod shard;
