//! The shared-memory transport of a skyisles run: a coordinator and one worker process
//! per island exchanging migrants, progress reports, control state and wake-ups over
//! iceoryx2 zero-copy publish/subscribe and event services.
//!
//! Architecture invariant: this is the only crate that names iceoryx2. Its messages are
//! plain fixed-layout data ([`wire`]); callers see Rust values ([`Emigrant`],
//! [`Migrant`], [`Progress`], [`ControlState`]) and never an algorithm type.
//!
//! # A run's space
//! [`RunId`] (1–40 of `[A-Za-z0-9-]`) and [`Sizing`] (islands, migrants per batch) make a
//! [`RunSpace`]: every file of the run carries the prefix `sky_<run id>_`, so two runs
//! or two parallel tests never see each other, and every message carries the run's
//! tag. Each process opens one [`Endpoint`] (one iceoryx2 node, named after its
//! [`Role`]) and gets its ports from it; each service kind is opened by one function
//! with the same settings in every process (see the table in `services.rs`). All
//! processes of a run must build the same `Sizing`.
//!
//! # Services
//! - `migrants/<i>`: island `i`'s [`MigrantSender`] publishes batches of [`Emigrant`]s;
//!   each receiving island's [`MigrantReceiver`] subscribes to the sources the caller
//!   names (its in-neighbours). Every sample is validated on receipt (run tag, island,
//!   header vs. payload length, genome length, genes in `[0, 1]`, finite numbers,
//!   flags, batch position); a bad one comes back as [`Received::Rejected`] with a
//!   [`RejectReason`] and is counted, never trusted. Safe overflow: a lagging island
//!   only sees the newest elites.
//! - `progress`: every worker's [`ProgressSender`] → the coordinator's
//!   [`ProgressReceiver`]; the payload is the island's best genome, so the coordinator
//!   always holds the best solution it has been sent. Buffers are per connection (one
//!   worker, one coordinator) and safe overflow drops the *oldest* sample, so a
//!   worker's newest report, its final one, is never overwritten; reports are
//!   cumulative, so dropping old ones loses nothing. A non-overflowing strategy was not
//!   chosen on purpose: it would block a worker on a stalled coordinator.
//! - `control`: the coordinator's [`ControlSender`] publishes its whole
//!   [`ControlState`] (stop, epoch limit, dead islands, acknowledged final reports) on
//!   every change, with history 1: level-triggered, so a worker that missed messages or
//!   joined late needs only the newest one. The coordinator calls
//!   [`ControlSender::update_connections`] every loop turn so late subscribers receive
//!   the history sample.
//! - `wake/<role>`: one event service per process; senders wake the processes that
//!   must react ([`WakeListener::wait`] with a timeout), so nobody spins. A wake-up is
//!   only a hint: always drain the inputs first, then wait.
//!
//! # Flows
//! - **Asynchronous migration**: every migration interval a worker calls
//!   [`MigrantSender::send_batch`] (epoch = exchange number) and, between generations,
//!   drains its [`MigrantReceiver`]; it never waits.
//! - **Synchronous migration** (reproducible): at the end of epoch `e` a worker sends
//!   its batch tagged `e`, then loops: poll its [`EpochInbox`] and the control state
//!   (copy `dead` into the stash with [`EpochStash::set_dead_islands`]), and when
//!   [`EpochInbox::try_take`]`(e)` yields the batches *and* `epoch_limit > e + 1`, it
//!   replaces immigrants (the order is fixed: source island, then batch position) and
//!   starts epoch `e + 1`; otherwise it sleeps on its [`WakeListener`] (≤ 100 ms) and
//!   checks [`Endpoint::coordinator_status`] every few hundred ms. Before waiting it
//!   sends a [`Progress`] whose `epoch` is the number of epochs it completed (`e + 1`).
//!   The coordinator starts with `epoch_limit = 0` (no island starts before every
//!   island's first report says its ports exist) and then calls
//!   [`ControlSender::continue_to`]`(min over live islands of Progress::epoch +
//!   EPOCH_WINDOW)` — never more. That bounds how far any island runs ahead of its
//!   slowest neighbour, so the migrant buffers (k × ([`EPOCH_WINDOW`] + 2) per
//!   connection) never drop a batch; early batches wait in the stash.
//! - **Dead islands**: the coordinator calls [`Endpoint::reap_dead`] every loop turn
//!   (100–250 ms); a dead `Role::Worker(i)` is cleaned up at once and announced with
//!   [`ControlSender::set_dead`]`(i, true)`, so synchronous neighbours stop waiting for
//!   it. A respawned island opens the same services again and is announced with
//!   `set_dead(i, false)`; its receivers start at its checkpoint's epoch.
//! - **Stop**: the coordinator calls [`ControlSender::stop`]; each worker sends a last
//!   [`Progress`] with `final_report = true` and keeps its endpoint until the
//!   coordinator, holding that report, calls [`ControlSender::acknowledge_final`] (the
//!   worker sees its island in [`ControlState::finals`]) or a timeout of a couple of
//!   seconds passes. The wait matters: a publisher that goes away takes with it the
//!   samples a subscriber had not yet connected to.
//! - **Dead coordinator**: a worker checks [`Endpoint::coordinator_status`] every few
//!   hundred milliseconds and exits on `Dead` or `Missing`.
//! - **Signals**: with [`Signals::Caught`] iceoryx2 swallows SIGINT/SIGTERM and this
//!   crate SIGHUP; the worker loop must check [`Endpoint::termination_requested`]. A
//!   coordinator with its own (tokio) handlers opens with [`Signals::LeftToCaller`].
//! - **Clean-up**: a killed run leaves dead nodes behind; creating a node in the same
//!   space, and [`Endpoint::reap_dead`], remove them. When a run is over and every
//!   endpoint dropped, [`RunSpace::remove_residue`] removes the 16-byte node counter
//!   iceoryx2 keeps per prefix. Run ids are rarely reused, so a coordinator also calls
//!   [`remove_stale_runs`] at start: the residue of every other run of this user that
//!   has no live node goes.
//!
//! Ports stay on the thread that created them (`ipc::Service` ports are not `Send`).

mod endpoint;
mod epoch;
mod error;
mod link;
mod liveness;
mod message;
mod services;
mod space;
mod tap;
pub mod wire;

pub use endpoint::*;
pub use epoch::*;
pub use error::{RejectReason, TransportError};
pub use link::{FINAL_ACK_TIMEOUT, FinalAck, IpcLink, Ports, Recorder};
pub use liveness::*;
pub use message::*;
pub use services::PROGRESS_BUFFER;
pub use space::*;
pub use tap::{Frame, FrameKind, Inlet, Outlet, TapSide};

#[cfg(test)]
mod tests;
