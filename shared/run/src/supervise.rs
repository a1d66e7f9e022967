//! The coordinator of an island run.
//!
//! It writes the worker plan, opens the run's transport space, starts one
//! `skyisles worker` process per island (or waits for workers started by hand), and then runs
//! one loop on a single-threaded tokio runtime (iceoryx2 ports stay on the thread that
//! made them; children are spawned from the main thread, so their parent-death signal
//! fires only when the process dies). The loop sleeps on events ([`Events`]: a wake-up
//! on its listener, a child's exit, a signal, a hub's event, the next timed scan): on
//! each it drains
//! the progress reports, keeps
//! the global best (re-evaluated by the exact model, never taken on trust), checks its
//! children and the run's dead nodes, applies the global stop criteria, and redraws the
//! display. SIGINT, SIGTERM and SIGHUP (a dropped ssh session) stop the run the same
//! way as a criterion, marked interrupted: results are written and the shared memory
//! removed. At start, what other runs of this user left in shared memory (killed runs
//! whose ids nobody reuses) is removed when none of their nodes is alive.
//!
//! Joining: every island must send its first report within `--join-timeout` of being
//! started (or, with `--external-workers`, of the coordinator's start). A worker that
//! does not is killed (if the coordinator started it) and its island lost; when no
//! island ever joined, the run fails naming them. `--time-limit` counts from the
//! coordinator's start, so it covers the wait too; the generation criteria apply once
//! every island has joined or been lost.
//!
//! Stopping: the control state's `stop` flag goes out, every worker sends its final
//! report, the coordinator acknowledges each one, and the workers exit. A worker that
//! does not exit within its grace is killed: [`STOP_GRACE`], plus twice the longest
//! gap seen between its reports (a generation and a checkpoint of a large island
//! take long), extended for as long as it is visibly writing a checkpoint, at most
//! [`STOP_WAIT_MAX`] in all.
//!
//! Global stop criteria ([`StopTracker`] on the global best's score, Deb's order):
//! - asynchronous runs: the global generation is the generation of the slowest live
//!   island (never decreasing), observed on every event;
//! - synchronous runs: islands report once per epoch; the coordinator processes epoch
//!   `c` once every island that is waited for has reported it, in island order, and
//!   decides there — so the stop epoch, the best and the result do not depend on
//!   timing (except for `--time-limit`). Islands may run at most
//!   [`EPOCH_WINDOW`] epochs ahead of the slowest; what they do after the stop epoch is
//!   not part of the result.
//!
//! Remote islands (`--remote-islands K`): the last K islands run on other hosts, each
//! started there by `skyisles join`; a bridge (`skyisles_bridge::Hub`) carries the
//! run's services to them over zenoh. They join, report and stop like local ones; one
//! whose host dies or is cut off (its liveliness token goes) is lost like a dead
//! local worker and never respawned; after the stop, the coordinator waits (at most
//! [`UPLOAD_WAIT`]) for each finished remote island's files, so history.csv and
//! migrations.csv hold them.
//!
//! Faults: a worker that ends before the run does, for any reason but the
//! coordinator's stop, is lost: a dead one is seen at once through its exit status
//! (spawned workers) or by the dead-node scan (every [`REAP_EVERY`]); one that leaves
//! by itself (SIGTERM or SIGHUP to the worker) sends a final report before the
//! coordinator asked for one. The island is marked dead in the control state, so
//! synchronous neighbours stop waiting for it, and the loss is logged. With `--respawn`
//! it is restarted from its last checkpoint once its old process is gone (at most
//! [`MAX_RESPAWNS`] times); in synchronous runs the respawned island migrates
//! asynchronously and stays out of the barrier. A run whose every island was lost
//! ends with exit code 1 (its results still hold the best any island reported).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::remote::{Hub, HubEvent, start_hub};
use anyhow::Context;
use skyisles_evolve::{
    ConstraintHandling, Contender, Evaluation, IslandReport, Membership, Problem, Score, StopReason, Tally, UavProblem,
};
use skyisles_model::Model;
use skyisles_transport::{
    ControlSender, ControlState, EPOCH_WINDOW, Endpoint, PeerState, Progress, ProgressReceiver, Received, Role,
    Signals, WakeListener,
};
use skyisles_worker::WorkerPlan;
use tokio::io::Interest;
use tokio::io::unix::AsyncFd;
use tokio::process::{Child, Command};

use crate::config::RunConfig;
use crate::display::{Display, IslandLine};
use crate::outputs::{self, Summary};
use crate::polish::Polished;
use crate::process::{self, Interrupts, SelfCommand};
use skyisles_output::{IslandSummary, OutputDir, RunFacts, RunResult};

/// How often dead nodes are looked for.
const REAP_EVERY: Duration = Duration::from_millis(200);
/// How often the display is redrawn.
const DRAW_EVERY: Duration = Duration::from_millis(100);
/// How long workers have to send their final reports and exit once told to stop, at
/// least (see the module docs).
const STOP_GRACE: Duration = Duration::from_secs(5);
/// The longest the stop waits for any worker, however large its checkpoint.
const STOP_WAIT_MAX: Duration = Duration::from_secs(600);
/// How long the coordinator waits for the remote islands' files after the stop.
const UPLOAD_WAIT: Duration = Duration::from_secs(30);
/// How long a remote island's final report may trail its host's departure: zenoh
/// carries the liveliness token and the data separately, so a host that finished and
/// left can be seen gone before its last report is in.
const GONE_GRACE: Duration = Duration::from_secs(3);
/// Respawns per island at most.
const MAX_RESPAWNS: u32 = 3;

/// Where an island's worker is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Status {
    /// Started, no report yet.
    Starting,
    /// Reporting.
    Running,
    /// Sent its final report.
    Finished,
    /// Its worker died; not (or no longer) restarted.
    Died,
}

impl Status {
    fn word(self) -> &'static str {
        match self {
            Status::Starting => "starting",
            Status::Running => "running",
            Status::Finished => "finished",
            Status::Died => "died",
        }
    }
}

#[derive(Debug)]
struct Slot {
    id: u32,
    algorithm: &'static str,
    status: Status,
    child: Option<Child>,
    pid: Option<u32>,
    last: Option<Progress>,
    final_report: Option<Progress>,
    respawns: u32,
    /// Since when the island's current worker was started (or waited for).
    since: Instant,
    /// Whether any worker of the island ever reported.
    joined: bool,
    /// When its last report arrived, and the longest gap between two of them (or
    /// between a start and the first report).
    last_report_at: Option<Instant>,
    slowest_gap: Duration,
    /// Lost while its process still ran: respawn once that process has exited.
    respawn_pending: bool,
    /// When the host of this remote island was seen leaving: the island is lost if no
    /// final report follows within [`GONE_GRACE`].
    gone_since: Option<Instant>,
}

impl Slot {
    /// Reports, and is waited for in synchronous runs.
    fn active(&self) -> bool {
        matches!(self.status, Status::Starting | Status::Running)
    }
}

/// A report as the tally ranks it: by the exact evaluation of its best genome, in
/// Deb's order.
#[derive(Debug, Clone)]
struct Candidate {
    progress: Progress,
    evaluation: Evaluation,
}

impl Contender for Candidate {
    fn score(&self) -> Score {
        ConstraintHandling::Feasibility.score(&self.evaluation)
    }

    fn beats(&self, other: &Self) -> bool {
        ConstraintHandling::Feasibility.better(&self.evaluation, &other.evaluation)
    }
}

/// How the loop ended.
#[derive(Debug, Clone)]
enum LoopEnd {
    Criterion(StopReason),
    Interrupted,
    AllLost,
}

/// Everything the coordinator waits on, in one place: a wake-up on its listener (a
/// report, a peer's death), a child's exit (SIGCHLD), a termination signal, an event
/// of the hub (a join, a remote island gone, its files; notified from zenoh's
/// threads), a deadline. tokio's event loop waits on all of them at once; nothing polls.
struct Events<'w> {
    wake: &'w WakeListener,
    ready: AsyncFd<Socket<'w>>,
    exits: tokio::signal::unix::Signal,
    hub: Arc<tokio::sync::Notify>,
}

/// The wake-up listener's socket, borrowed for as long as it is waited on.
struct Socket<'w>(&'w WakeListener);

impl std::os::fd::AsRawFd for Socket<'_> {
    fn as_raw_fd(&self) -> std::os::fd::RawFd {
        self.0.as_raw_fd()
    }
}

impl<'w> Events<'w> {
    fn new(wake: &'w WakeListener, hub: Arc<tokio::sync::Notify>) -> anyhow::Result<Self> {
        // SAFETY: the descriptor is the listener's, which the borrow keeps open (and the
        // same) for the whole life of the AsyncFd; the AsyncFd only polls it.
        #[allow(unsafe_code)]
        let ready = unsafe { AsyncFd::register_with_interest(Socket(wake), Interest::READABLE) }
            .map_err(std::io::Error::from)
            .context("waiting on the wake-up listener")?;
        Ok(Events {
            wake,
            ready,
            exits: tokio::signal::unix::signal(tokio::signal::unix::SignalKind::child()).context("SIGCHLD handler")?,
            hub,
        })
    }

    /// Waits for the next event, or until `deadline`, and collects the pending wake-ups;
    /// the name of a termination signal that arrived, if one did.
    async fn next(&mut self, interrupts: &mut Interrupts, deadline: Instant) -> anyhow::Result<Option<&'static str>> {
        let signal = tokio::select! {
            biased;
            name = interrupts.recv() => Some(name),
            ready = self.ready.readable() => {
                // Cleared before the wake-ups are collected: one arriving after the
                // collection makes the socket readable again, so none is missed.
                ready.context("waiting on the wake-up listener")?.clear_ready();
                None
            }
            _ = self.exits.recv() => None,
            () = self.hub.notified() => None,
            () = tokio::time::sleep_until(deadline.into()) => None,
        };
        self.wake.try_wait()?;
        Ok(signal)
    }
}

struct Coordinator<'a> {
    config: &'a RunConfig,
    plan: WorkerPlan,
    plan_path: PathBuf,
    problem: UavProblem,
    worker_bin: SelfCommand,
    slots: Vec<Slot>,
    /// The reports, the global best and the stop decision.
    tally: Tally<Candidate>,
    /// When every island had joined or been lost (the generation criteria apply from then).
    joined_at: Option<Instant>,
    /// The coordinator's start (the clock of --time-limit and of external joins).
    started: Instant,
    /// The stop went out: final reports from now on are expected.
    stop_sent: bool,
    display: Display,
    /// The bridge to the hosts of `--remote-islands`.
    hub: Option<Hub>,
    /// Remote islands whose files arrived.
    uploaded: std::collections::BTreeSet<u32>,
    /// Notified by the hub after each of its events.
    hub_events: Arc<tokio::sync::Notify>,
}

/// Runs the islands and writes the output folder `out` (claimed by the caller).
pub fn run(
    config: &RunConfig,
    model: &Model,
    source: String,
    display: Display,
    out: &mut OutputDir,
) -> anyhow::Result<Summary> {
    let runtime =
        tokio::runtime::Builder::new_current_thread().enable_all().build().context("cannot start the tokio runtime")?;
    let summary = runtime.block_on(supervise(config, model, source, display, out));
    // A polish abandoned on a signal may still be running: do not wait for it.
    runtime.shutdown_background();
    summary
}

/// The program the workers run: this program again, as `skyisles worker` (so that
/// `cargo run --bin skyisles` and `cargo install` need no second binary beside it).
fn worker_command() -> anyhow::Result<SelfCommand> {
    SelfCommand::current().context("cannot start the workers")
}

async fn supervise(
    config: &RunConfig,
    model: &Model,
    source: String,
    display: Display,
    out: &mut OutputDir,
) -> anyhow::Result<Summary> {
    let started = Instant::now();
    let mut interrupts = Interrupts::new()?;
    let islands_dir = config.out.join("islands");
    let plan = WorkerPlan {
        run_id: config.run_id.clone(),
        secret: skyisles_transport::RunSecret::generate()?,
        scenario_toml: WorkerPlan::scenario_to_toml(model.scenario()).map_err(|e| anyhow::anyhow!(e))?,
        init: config.init,
        split: config.split,
        islands: config.islands.clone(),
        seed: config.seed,
        migration: config.migration.clone(),
        max_generations: config.stop.max_generations,
        bcd: config.bcd,
        started_unix_s: skyisles_output::stamp::unix_now_s(),
        dir: std::path::absolute(&islands_dir).unwrap_or(islands_dir),
    };
    // Recorded in the manifest first, so the next run here removes exactly these.
    let mut files = plan.files();
    if config.remote.is_some() {
        files.push(crate::remote::join_token_path(&plan));
    }
    out.will_write(&files)?;
    let problem = plan.problem().map_err(|e| anyhow::anyhow!(e))?;
    let genome_len = problem.dimension();
    let n = plan.island_count();
    let space = plan.space()?;
    let stale = skyisles_transport::remove_stale_runs(space.id());
    if !stale.is_empty() {
        tracing::debug!(runs = ?stale, "removed the shared memory other runs left behind");
    }

    let mut display = display;
    display.start(n as usize);
    // Once the coordinator's node is gone, the counter iceoryx2 keeps per prefix goes
    // too: after the run, or after an error that ends it while it starts.
    let residue = Residue(&space);
    let (ending, lost, summaries_source, coordinator) = {
        let endpoint = Endpoint::open_with(&space, Role::Coordinator, Signals::LeftToCaller)?;
        let mut progress = endpoint.progress_receiver(genome_len)?;
        let mut control = endpoint.control_sender(ControlState::default())?;
        let wake = endpoint.wake_listener()?;
        // The plan appears only once the coordinator's ports exist: a worker started as
        // soon as it appears (by hand, by a service manager) sends its ready report to a
        // subscriber that is listening. Sent earlier it was lost, and an asynchronous
        // island then waited for a start that waited for it, until the join timeout.
        let plan_path = plan.write()?;
        let hub_events = Arc::new(tokio::sync::Notify::new());
        let hub = match &config.remote {
            Some(remote) => {
                let notify = Arc::clone(&hub_events);
                Some(start_hub(config, remote, &plan, &space, genome_len, Arc::new(move || notify.notify_one()))?)
            }
            None => None,
        };
        let criteria = skyisles_evolve::StopCriteria { time_limit: None, ..config.stop.clone() };
        let mut c = Coordinator {
            config,
            plan,
            plan_path,
            problem,
            worker_bin: worker_command()?,
            slots: (0..n)
                .map(|id| Slot {
                    id,
                    algorithm: config.algorithm_of(id),
                    status: Status::Starting,
                    child: None,
                    pid: None,
                    last: None,
                    final_report: None,
                    respawns: 0,
                    since: started,
                    joined: false,
                    last_report_at: None,
                    slowest_gap: Duration::ZERO,
                    respawn_pending: false,
                    gone_since: None,
                })
                .collect(),
            tally: Tally::new(n as usize, criteria, config.migration.sync),
            joined_at: None,
            started,
            stop_sent: false,
            display,
            hub,
            uploaded: Default::default(),
            hub_events,
        };
        tracing::info!(
            run = %config.run_id,
            islands = %config.island_spec,
            topology = %config.migration.topology,
            sync = config.migration.sync,
            seed = config.seed,
            "run started"
        );
        if config.external_workers {
            // Printed whatever the log level: the person starting the workers needs it.
            let mut text = format!(
                "waiting for {n} workers (at most {:.0} s); start each island with:\n",
                config.join_timeout.as_secs_f64()
            );
            for id in 0..n {
                text +=
                    &format!("  {} worker --plan {} --island {id}\n", c.worker_bin.display(), c.plan_path.display());
            }
            crate::console::to_stderr(&text);
        } else {
            for id in config.local_islands() {
                c.spawn(id, false)?;
            }
        }
        let ending = c.main_loop(&endpoint, &wake, &mut progress, &mut control, &mut interrupts).await?;
        c.stop_workers(&endpoint, &wake, &mut progress, &mut control, &mut interrupts).await?;
        c.wait_for_uploads(&mut interrupts).await;
        if let Some(hub) = c.hub.take() {
            if hub.refused() > 0 {
                tracing::warn!(
                    refused = hub.refused(),
                    "samples not sealed with the run's token, replayed or out of order were dropped"
                );
            }
            hub.close();
        }
        if progress.rejected() > 0 {
            tracing::warn!(
                rejected = progress.rejected(),
                "progress reports rejected: not from this run's plan (a worker with another plan, or not of the run)"
            );
        }
        let lost: Vec<u32> = c.slots.iter().filter(|s| s.status == Status::Died).map(|s| s.id).collect();
        let summaries = c.island_summaries();
        for s in summaries.iter().filter(|s| s.duplicate_workers_refused > 0) {
            tracing::warn!(
                island = s.id,
                refused = s.duplicate_workers_refused,
                "a second worker for island {} was refused (one island, one process)",
                s.id
            );
        }
        // Clean what dead workers left before the endpoint goes.
        let _ = endpoint.reap_dead();
        (ending, lost, summaries, c)
    };
    coordinator.display.finish();
    drop(residue);
    let (ending, polished) = coordinator.final_polish(model, ending, &mut interrupts).await;
    coordinator.write_outputs(out, model, source, ending, polished, lost, summaries_source)
}

/// Removes the run's shared-memory residue when dropped (nothing while any node of the
/// run, alive or dead, remains).
struct Residue<'a>(&'a skyisles_transport::RunSpace);

/// How long the coordinator's last clean-up waits for the run's other nodes to go: a
/// worker that is leaving (or a last worker out that saw the coordinator's node and left
/// the counter to it) takes a moment; a dead node (a worker killed at the stop) is
/// cleaned up once no node is alive; one whose clean-up fails leaves its residue for the
/// next run to clean.
const RESIDUE_WAIT: Duration = Duration::from_millis(500);

impl Drop for Residue<'_> {
    fn drop(&mut self) {
        let until = Instant::now() + RESIDUE_WAIT;
        loop {
            match self.0.remove_residue_and_dead_nodes() {
                Ok(true) => return tracing::trace!("shared memory of the run removed"),
                Ok(false) if Instant::now() < until => std::thread::sleep(Duration::from_millis(25)),
                Ok(false) => {
                    return tracing::debug!("nodes of the run remain; shared memory left for the next run to clean");
                }
                Err(e) => return tracing::debug!("removing the run's shared memory: {e}"),
            }
        }
    }
}

impl Coordinator<'_> {
    fn spawn(&mut self, id: u32, resume: bool) -> anyhow::Result<()> {
        let cmd = process::worker(&self.worker_bin, &self.plan_path, id, resume, &self.plan.log_path(id))?;
        let mut cmd = Command::from(cmd);
        cmd.kill_on_drop(true);
        let child = cmd.spawn().with_context(|| format!("cannot start the worker {}", self.worker_bin.display()))?;
        let slot = &mut self.slots[id as usize];
        slot.pid = child.id();
        slot.child = Some(child);
        slot.status = Status::Starting;
        slot.since = Instant::now();
        slot.last_report_at = None;
        slot.respawn_pending = false;
        tracing::debug!(island = id, pid = ?slot.pid, resume, "worker started");
        Ok(())
    }

    async fn main_loop(
        &mut self,
        endpoint: &Endpoint,
        wake: &WakeListener,
        progress: &mut ProgressReceiver,
        control: &mut ControlSender,
        interrupts: &mut Interrupts,
    ) -> anyhow::Result<LoopEnd> {
        let mut events = Events::new(wake, Arc::clone(&self.hub_events))?;
        let mut last_reap = Instant::now();
        let mut last_draw = Instant::now() - DRAW_EVERY;
        loop {
            // Asleep until a report or a peer's death wakes the coordinator (a
            // synchronous epoch is decided as soon as its last report is in), a child
            // exits, a signal arrives, or the next scan, redraw or time limit is due.
            let mut deadline = (last_reap + REAP_EVERY).min(last_draw + DRAW_EVERY);
            if let Some(limit) = self.config.islands_time_limit() {
                deadline = deadline.min(self.started + limit);
            }
            if let Some(due) = self.tally.stall_due() {
                deadline = deadline.min(self.started + due);
            }
            if let Some(name) = events.next(interrupts, deadline).await? {
                tracing::warn!("interrupted ({name}): stopping the workers");
                return Ok(LoopEnd::Interrupted);
            }
            control.update_connections()?;
            self.drain(progress, control)?;
            self.check_children(control)?;
            self.hub_events()?;
            self.check_gone(control)?;
            self.check_joins(control)?;
            if last_reap.elapsed() >= REAP_EVERY {
                last_reap = Instant::now();
                self.reap(endpoint, control)?;
            }
            if last_draw.elapsed() >= DRAW_EVERY {
                last_draw = Instant::now();
                self.draw();
            }
            if self.slots.iter().all(|s| !s.active() && !s.respawn_pending) {
                return Ok(LoopEnd::AllLost);
            }
            if let Some(ending) = self.decide(control)? {
                return Ok(ending);
            }
        }
    }

    /// Handles every waiting progress report.
    fn drain(&mut self, progress: &mut ProgressReceiver, control: &mut ControlSender) -> anyhow::Result<()> {
        while let Some(received) = progress.receive()? {
            let report = match received {
                Received::Accepted(p) => p,
                Received::Rejected(r) => {
                    tracing::debug!(?r, "progress report rejected");
                    continue;
                }
            };
            let id = report.island;
            let stop_sent = self.stop_sent;
            let slot = &mut self.slots[id as usize];
            let now = Instant::now();
            // A spawned worker's first report comes after its first checkpoint; a worker
            // started by hand was waited for, which says nothing of its speed.
            let gap = match slot.last_report_at {
                Some(at) => now.duration_since(at),
                None if slot.child.is_some() => now.duration_since(slot.since),
                None => Duration::ZERO,
            };
            slot.slowest_gap = slot.slowest_gap.max(gap);
            slot.last_report_at = Some(now);
            slot.joined = true;
            if slot.status == Status::Died {
                // A report that was in flight when the worker died: its best still counts.
                tracing::debug!(island = id, "report of a dead worker");
            } else if slot.status == Status::Starting {
                slot.status = Status::Running;
            }
            slot.last = Some(report.clone());
            let mut left_early = false;
            if report.final_report {
                if stop_sent {
                    slot.final_report = Some(report.clone());
                    if slot.status != Status::Died {
                        slot.status = Status::Finished;
                    }
                } else {
                    // Nobody asked it to stop (a signal to the worker): the island is lost.
                    left_early = slot.status != Status::Died;
                }
                control.acknowledge_final(id)?;
            }
            if left_early {
                tracing::warn!(
                    island = id,
                    generation = report.generation,
                    "island {id} lost: its worker left before the run ended"
                );
                self.island_died(id, control)?;
            }
            let evaluation = self.problem.evaluate(&report.best_genome);
            self.tally.post(IslandReport {
                island: id,
                epoch: (!report.final_report).then_some(report.epoch),
                generation: report.generation,
                evaluations: report.evaluations,
                best: Candidate { progress: report, evaluation },
            });
        }
        if self.joined_at.is_none() && self.slots.iter().all(|s| s.last.is_some() || s.status == Status::Died) {
            self.joined_at = Some(Instant::now());
            tracing::debug!("every island has joined");
            if !self.config.migration.sync {
                // The start signal of asynchronous islands: nobody's first migrants are
                // sent before every neighbour is there to receive them.
                control.continue_to(u64::MAX)?;
            }
        }
        Ok(())
    }

    /// Spawned workers that exited.
    fn check_children(&mut self, control: &mut ControlSender) -> anyhow::Result<()> {
        for id in 0..self.slots.len() {
            let slot = &mut self.slots[id];
            let Some(child) = slot.child.as_mut() else { continue };
            let Some(status) = child.try_wait().context("waiting for a worker")? else { continue };
            slot.child = None;
            match slot.status {
                Status::Finished => tracing::debug!(island = id, %status, "worker exited"),
                Status::Died => {
                    // Already counted lost (it left by itself, or never joined).
                    tracing::debug!(island = id, %status, "worker of a lost island exited");
                    if std::mem::take(&mut slot.respawn_pending) && !self.stop_sent {
                        self.respawn(id as u32, control)?;
                    }
                }
                Status::Starting | Status::Running => {
                    let why = last_error(&self.plan.log_path(id as u32)).map_or(String::new(), |e| format!(": {e}"));
                    tracing::warn!(island = id, pid = ?slot.pid, %status, "island {id} lost: its worker died{why}");
                    self.island_died(id as u32, control)?;
                }
            }
        }
        Ok(())
    }

    /// Islands whose worker has not reported within the join timeout: a spawned one is
    /// killed (its exit then makes the island lost, and respawned if asked); one started
    /// by hand is lost at once.
    fn check_joins(&mut self, control: &mut ControlSender) -> anyhow::Result<()> {
        let timeout = self.config.join_timeout;
        for id in 0..self.slots.len() {
            let slot = &mut self.slots[id];
            if slot.status != Status::Starting || slot.since.elapsed() < timeout {
                continue;
            }
            let waited = timeout.as_secs_f64();
            match slot.child.as_mut() {
                Some(child) => {
                    tracing::warn!(island = id, pid = ?slot.pid, "island {id}: its worker did not join within {waited:.0} s; killing it");
                    let _ = child.start_kill();
                    // check_children sees the exit; ask again only after another timeout.
                    slot.since = Instant::now();
                }
                None => {
                    tracing::warn!(island = id, "island {id} lost: its worker never joined within {waited:.0} s");
                    self.island_died(id as u32, control)?;
                }
            }
        }
        Ok(())
    }

    /// Dead nodes of the run (workers started by hand, or not yet seen exiting).
    fn reap(&mut self, endpoint: &Endpoint, control: &mut ControlSender) -> anyhow::Result<()> {
        for dead in endpoint.reap_dead()? {
            if let Some(Role::Worker(id)) = dead.peer.role {
                let Some(slot) = self.slots.get(id as usize) else { continue };
                let same_process = slot.pid.is_none() || slot.pid.map(|p| p as i32) == dead.peer.pid;
                if slot.active() && same_process && slot.child.is_none() {
                    tracing::warn!(island = id, pid = ?dead.peer.pid, "island {id} lost: its worker's node is dead");
                    self.island_died(id, control)?;
                }
            }
        }
        Ok(())
    }

    fn island_died(&mut self, id: u32, control: &mut ControlSender) -> anyhow::Result<()> {
        let stopping = self.tally.stopping() || self.stop_sent;
        let local = self.config.local_islands().contains(&id);
        let respawn = self.config.respawn && !stopping && local;
        if let Some(hub) = self.hub.as_ref().filter(|_| !local) {
            hub.retire(id);
        }
        let slot = &mut self.slots[id as usize];
        slot.status = Status::Died;
        // Nobody waits for it any more (a respawned island stays out of the barrier).
        self.tally.lose(id);
        control.set_dead(id, true)?;
        if respawn && slot.respawns < MAX_RESPAWNS {
            if slot.child.is_some() {
                // Its process still runs (it is leaving): respawn once it has exited, so
                // that the checkpoint it wrote last is complete and the old worker is
                // never mistaken for the new one.
                slot.respawn_pending = true;
            } else {
                self.respawn(id, control)?;
            }
        }
        Ok(())
    }

    /// What the hosts of the remote islands did: a remote island whose liveliness token
    /// went and no final report followed within [`GONE_GRACE`] (its host died or was
    /// cut off, or its worker died) is lost, like a local worker that dies.
    fn hub_events(&mut self) -> anyhow::Result<()> {
        let Some(hub) = &self.hub else { return Ok(()) };
        for event in hub.events() {
            match event {
                HubEvent::Joined { islands, host } => {
                    tracing::info!("host {host} runs island(s) {islands:?}");
                    for i in islands {
                        // Its join timeout counts from now.
                        self.slots[i as usize].since = Instant::now();
                    }
                }
                HubEvent::Up(i) => {
                    tracing::debug!(island = i, "remote island's worker is up");
                    self.slots[i as usize].gone_since = None;
                }
                HubEvent::Gone(i) => {
                    // Its final report decides, if it comes within the grace.
                    tracing::debug!(island = i, "remote island's host left");
                    let slot = &mut self.slots[i as usize];
                    if slot.active() && slot.gone_since.is_none() {
                        slot.gone_since = Some(Instant::now());
                    }
                }
                HubEvent::Files(i) => {
                    self.uploaded.insert(i);
                }
                HubEvent::Refused { reason } => tracing::debug!("refused: {reason}"),
            }
        }
        Ok(())
    }

    /// Remote islands whose host left [`GONE_GRACE`] ago without a final report: lost.
    fn check_gone(&mut self, control: &mut ControlSender) -> anyhow::Result<()> {
        for id in 0..self.slots.len() {
            let slot = &self.slots[id];
            if slot.active() && slot.gone_since.is_some_and(|t| t.elapsed() >= GONE_GRACE) {
                tracing::warn!(island = id, "island {id} lost: its host went away (or its worker died there)");
                self.island_died(id as u32, control)?;
            }
        }
        Ok(())
    }

    /// Waits (at most [`UPLOAD_WAIT`]) for the files of the remote islands that finished,
    /// so the merged history and migrations include them.
    async fn wait_for_uploads(&mut self, interrupts: &mut Interrupts) {
        let Some(remote) = &self.config.remote else { return };
        let n = self.slots.len() as u32;
        let expected: Vec<u32> =
            (n - remote.islands..n).filter(|&i| self.slots[i as usize].status == Status::Finished).collect();
        let until = Instant::now() + UPLOAD_WAIT;
        loop {
            if let Some(hub) = &self.hub {
                for event in hub.events() {
                    if let HubEvent::Files(i) = event {
                        self.uploaded.insert(i);
                    }
                }
            }
            if expected.iter().all(|i| self.uploaded.contains(i)) {
                break;
            }
            tokio::select! {
                () = self.hub_events.notified() => {}
                () = tokio::time::sleep_until(until.into()) => break,
                _ = interrupts.recv() => break,
            }
        }
        let missing: Vec<u32> = expected.into_iter().filter(|i| !self.uploaded.contains(i)).collect();
        if !missing.is_empty() {
            tracing::warn!(
                ?missing,
                "the files of remote island(s) {missing:?} did not arrive; their history and migrations are missing"
            );
        }
    }

    /// Restarts island `id`'s worker from its checkpoint.
    fn respawn(&mut self, id: u32, control: &mut ControlSender) -> anyhow::Result<()> {
        let slot = &mut self.slots[id as usize];
        slot.respawns += 1;
        self.tally.detach(id);
        tracing::warn!(island = id, attempt = slot.respawns, "respawning island {id} from its checkpoint");
        // The old worker's final report may have been acknowledged: the new one must
        // wait for an acknowledgement of its own.
        let mut state = *control.state();
        if state.finals.remove(id) {
            control.set(state)?;
        }
        self.spawn(id, true)
    }

    /// Applies the stop criteria; `Some` ends the main loop. Synchronous runs let the
    /// islands run up to [`EPOCH_WINDOW`] epochs past the last decided one, once the
    /// first (every island's start: all its ports exist) is decided.
    fn decide(&mut self, control: &mut ControlSender) -> anyhow::Result<Option<LoopEnd>> {
        // A synchronous run's decisions must not depend on timing (its stop criteria
        // have no stall rule; the time limit is checked below).
        let elapsed = if self.config.migration.sync { Duration::ZERO } else { self.started.elapsed() };
        let due = self.tally.decide(elapsed);
        if self.config.migration.sync && !self.tally.stopping() && self.tally.next_epoch() > 0 {
            control.continue_to(self.tally.next_epoch() + EPOCH_WINDOW - 1)?;
        }
        if let Some(reason) = due {
            return Ok(Some(LoopEnd::Criterion(reason)));
        }
        // The time limit counts from the coordinator's start: it covers the wait for
        // workers that are slow to join (or never do); the polish has the rest.
        if let Some(limit) = self.config.islands_time_limit()
            && self.started.elapsed() >= limit
        {
            return Ok(Some(LoopEnd::Criterion(StopReason::TimeLimit {
                elapsed_s: self.started.elapsed().as_secs_f64(),
            })));
        }
        Ok(None)
    }

    /// Tells every worker to stop, gathers the final reports, waits for the exits.
    async fn stop_workers(
        &mut self,
        endpoint: &Endpoint,
        wake: &WakeListener,
        progress: &mut ProgressReceiver,
        control: &mut ControlSender,
        interrupts: &mut Interrupts,
    ) -> anyhow::Result<()> {
        self.tally.close();
        self.stop_sent = true;
        control.stop()?;
        let stopped = Instant::now();
        // Each worker's grace: a generation and a checkpoint of a large island take long,
        // and its reports show how long (a start's first report includes the first
        // checkpoint).
        let grace = |s: &Slot| STOP_GRACE + 2 * s.slowest_gap;
        let mut deadline = stopped + self.slots.iter().map(grace).max().unwrap_or(STOP_GRACE).min(STOP_WAIT_MAX);
        let mut events = Events::new(wake, Arc::clone(&self.hub_events))?;
        loop {
            // Final reports wake the coordinator, exits are SIGCHLD; the dead-node scan
            // (hand-started workers, remote ones) and the checkpoint check are timed.
            if events.next(interrupts, deadline.min(Instant::now() + REAP_EVERY)).await?.is_some() {
                tracing::warn!("interrupted again: killing the workers");
                break;
            }
            control.update_connections()?;
            self.drain(progress, control)?;
            self.check_children(control)?;
            self.hub_events()?;
            self.check_gone(control)?;
            self.reap(endpoint, control)?;
            let waited_for = |s: &Slot| s.child.is_some() || (s.active() && s.last.is_some());
            // A worker started by hand has no exit status to wait for: its node shows
            // whether it is still there (it leaves once it has seen its acknowledgement;
            // leaving first would make it think its coordinator died).
            let hand_started_left = || -> anyhow::Result<bool> {
                if !self.config.external_workers {
                    return Ok(true);
                }
                let peers = endpoint.peers()?;
                Ok(!peers.iter().any(|p| {
                    p.state == PeerState::Alive
                        && matches!(p.role, Some(Role::Worker(i)) if self.slots[i as usize].status == Status::Finished)
                }))
            };
            if !self.slots.iter().any(waited_for) && hand_started_left()? {
                break;
            }
            // A worker writing a checkpoint answers once it is written: wait for it.
            let checkpointing =
                self.slots.iter().filter(|s| waited_for(s)).any(|s| self.plan.checkpoint_tmp_path(s.id).exists());
            if checkpointing {
                deadline = deadline.max(Instant::now() + STOP_GRACE).min(stopped + STOP_WAIT_MAX);
            }
            if Instant::now() >= deadline {
                break;
            }
        }
        for slot in &mut self.slots {
            if let Some(mut child) = slot.child.take() {
                tracing::warn!(island = slot.id, "worker did not stop in time: killing it");
                let _ = child.start_kill();
                let _ = child.wait().await;
                if slot.status != Status::Finished {
                    slot.status = Status::Died;
                }
            }
            if slot.active() && slot.gone_since.is_some() {
                tracing::warn!(
                    island = slot.id,
                    "island {} lost: its host went away (or its worker died there)",
                    slot.id
                );
                slot.status = Status::Died;
            }
            if slot.status == Status::Starting {
                slot.status = Status::Died;
            }
        }
        Ok(())
    }

    fn draw(&self) {
        let best = self.tally.leader().map(|l| &l.best.evaluation).map(|e| (UavProblem::delivered_mbit(e), e.feasible));
        let best = match best {
            Some((m, true)) => format!("{m:.6} Mbit"),
            Some((_, false)) => "infeasible".to_string(),
            None => "-".to_string(),
        };
        let stop = &self.config.stop;
        let header = format!(
            "best {best} | slowest island at generation {}/{} | stagnation {}/{} | {:.1} s",
            self.tally.generation(),
            stop.max_generations,
            self.tally.generation().saturating_sub(self.tally.leader().map_or(0, |l| l.generation)),
            stop.stagnation,
            self.started.elapsed().as_secs_f64()
        );
        let lines: Vec<IslandLine> = self
            .slots
            .iter()
            .map(|s| {
                let p = s.last.as_ref();
                IslandLine {
                    id: s.id,
                    algorithm: s.algorithm,
                    generation: p.map_or(0, |p| p.generation),
                    best_mbit: p.filter(|p| p.best_feasible).map(|p| -p.best_objective),
                    feasible_fraction: p.map_or(0.0, |p| p.feasible_fraction),
                    migrants: p.map_or((0, 0), |p| (p.migrants_in, p.migrants_out)),
                    status: if s.respawns > 0 && s.active() { "respawned" } else { s.status.word() },
                }
            })
            .collect();
        self.display.update(header, &lines);
    }

    /// The report an island's summary is made of: in a synchronous run the one at the
    /// stop epoch (what it did after is not part of the result), else its last.
    fn island_report<'s>(&'s self, s: &'s Slot) -> Option<&'s Progress> {
        let waited = self.tally.membership(s.id) != Some(Membership::Detached);
        if self.config.migration.sync && waited {
            let at_stop = self.tally.at_stop(s.id).map(|r| &r.best.progress);
            at_stop.or(s.final_report.as_ref()).or(s.last.as_ref())
        } else {
            s.final_report.as_ref().or(s.last.as_ref())
        }
    }

    fn island_summaries(&self) -> Vec<IslandSummary> {
        self.slots
            .iter()
            .map(|s| {
                let report = self.island_report(s);
                let status = match (s.status, s.respawns) {
                    (Status::Died, _) if !s.joined => "never joined".to_string(),
                    (Status::Died, _) => "died".to_string(),
                    (_, 0) => "finished".to_string(),
                    (_, r) => format!("respawned ({r}×)"),
                };
                IslandSummary {
                    id: s.id,
                    algorithm: s.algorithm.to_string(),
                    generations: report.map_or(0, |p| p.generation),
                    evaluations: report.map_or(0, |p| p.evaluations),
                    best_mbit: report
                        .map_or(0.0, |p| UavProblem::delivered_mbit_or_zero(p.best_feasible, p.best_objective)),
                    best_feasible: report.is_some_and(|p| p.best_feasible),
                    migrants_in: report.map_or(0, |p| p.migrants_in),
                    migrants_out: report.map_or(0, |p| p.migrants_out),
                    migrants_rejected: report.map_or(0, |p| p.migrants_rejected),
                    status,
                    duplicate_workers_refused: self.plan.refused_workers(s.id),
                }
            })
            .collect()
    }

    /// The final polish (see [`crate::polish`]) of the islands' best, on a blocking
    /// thread so that a signal still ends the run at once: then the islands' best is
    /// reported as the run's, interrupted. None when the run was interrupted already or
    /// `--no-polish` was given. The polish ends at the run's time limit; it is returned
    /// with the second of the run at which it started.
    async fn final_polish(
        &self,
        model: &Model,
        ending: LoopEnd,
        interrupts: &mut Interrupts,
    ) -> (LoopEnd, Option<(Polished, f64)>) {
        let Some(best) = self.tally.leader().filter(|_| self.config.polish && !matches!(ending, LoopEnd::Interrupted))
        else {
            return (ending, None);
        };
        // Each island's own best too, as the summaries choose its report.
        let others: Vec<Vec<f64>> =
            self.slots.iter().filter_map(|s| self.island_report(s)).map(|p| p.best_genome.clone()).collect();
        let climbed = self.slots.iter().zip(&self.config.islands).any(|(s, island)| {
            let after = island.algorithm.own_starts_climbed_after();
            self.island_report(s).zip(after).is_some_and(|(p, after)| p.generation >= after)
        });
        let (start, model, options) = (model.decode(&best.best.progress.best_genome), model.clone(), self.config.bcd);
        let deadline = self.config.deadline(self.started);
        let offset_s = self.started.elapsed().as_secs_f64();
        let task = tokio::task::spawn_blocking(move || {
            crate::polish::final_polish(&model, start, &others, &options, climbed, deadline)
        });
        tokio::select! {
            done = task => match done {
                Ok(polished) => {
                    let summary = &polished.summary;
                    tracing::info!(applied = summary.applied, seconds = summary.wall_time_s, "final polish");
                    (ending, Some((polished, offset_s)))
                }
                Err(e) => {
                    tracing::warn!("the final polish failed ({e}); the islands' best is reported");
                    (ending, None)
                }
            },
            signal = interrupts.recv() => {
                tracing::warn!("{signal}: the final polish is abandoned; the islands' best is reported");
                (LoopEnd::Interrupted, None)
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn write_outputs(
        self,
        out: &OutputDir,
        model: &Model,
        source: String,
        ending: LoopEnd,
        polished: Option<(Polished, f64)>,
        lost: Vec<u32>,
        islands: Vec<IslandSummary>,
    ) -> anyhow::Result<Summary> {
        let Some(best) = self.tally.leader().cloned() else {
            let never: Vec<String> = self.slots.iter().filter(|s| !s.joined).map(|s| s.id.to_string()).collect();
            if !never.is_empty() {
                let waited = self.started.elapsed().as_secs_f64();
                let how = if self.config.external_workers {
                    format!("start them with `skyisles worker --plan {} --island I`", self.plan_path.display())
                } else {
                    format!("see the worker logs in {}", self.plan.dir.display())
                };
                // What the workers said last, when they ended on an error.
                let said: String = self
                    .slots
                    .iter()
                    .filter(|s| !s.joined)
                    .filter_map(|s| last_error(&self.plan.log_path(s.id)).map(|e| format!("; island {}: {e}", s.id)))
                    .collect();
                anyhow::bail!(
                    "no island reported a solution: island{} {} never joined (waited {waited:.1} s; {how}){said}",
                    if never.len() == 1 { "" } else { "s" },
                    never.join(", ")
                );
            }
            anyhow::bail!("no island reported a solution (see the worker logs in {})", self.plan.dir.display());
        };
        let (stop_reason, interrupted) = match &ending {
            LoopEnd::Criterion(r) => (r.of_maximization(), false),
            LoopEnd::Interrupted => ("interrupted".to_string(), true),
            LoopEnd::AllLost => ("every island was lost".to_string(), false),
        };
        // Synchronous runs end at the stop epoch; what islands did after it is not part
        // of the result.
        let deterministic = self.config.migration.sync
            && matches!(ending, LoopEnd::Criterion(ref r) if !matches!(r, StopReason::TimeLimit { .. }));
        let up_to = deterministic.then_some(self.tally.generation());
        let evaluations = if deterministic {
            islands.iter().map(|i| i.evaluations).sum()
        } else {
            self.slots.iter().filter_map(|s| s.final_report.as_ref().or(s.last.as_ref())).map(|p| p.evaluations).sum()
        };
        let run_config = serde_json::to_value(self.config).context("serializing the run config")?;
        let (solution, polish_rows, summary) = match polished {
            Some((p, offset_s)) => {
                let rows = p.rows(offset_s);
                (p.solution, rows, Some(p.summary))
            }
            None => (model.decode(&best.best.progress.best_genome), Vec::new(), None),
        };
        let mut result = RunResult::evaluated(
            model,
            solution,
            RunFacts {
                method: "islands",
                scenario_source: source,
                run_config,
                seed: self.config.seed,
                stop_reason,
                generations: self.tally.generation(),
                generations_to_best: best.generation,
                evaluations,
                wall_time_s: self.started.elapsed().as_secs_f64(),
            },
        );
        result.islands = islands;
        result.interrupted = interrupted;
        result.polish = summary;
        let config = self.config;
        let history = outputs::history_rows(&self.plan, up_to).map(|records| {
            let mut rows = outputs::rows(&records, |i| config.algorithm_of(i).to_string());
            rows.extend(polish_rows);
            rows
        });
        if let Ok(rows) = &history {
            result.time_from(rows);
        }
        let migrations = outputs::migration_rows(&self.plan, up_to);
        let failure = outputs::write(out, &result, history, Some(migrations));
        tracing::info!(
            island = best.island,
            mbit = result.delivered_mbit,
            feasible = result.feasible,
            "run finished: {}",
            result.stop_reason
        );
        let all_lost = matches!(ending, LoopEnd::AllLost);
        Ok(Summary { result, out: config.out.clone(), lost, all_lost, failure })
    }
}

/// The last `error: …` line of a worker's log (what a worker that ends on an error
/// prints last), from the log's last 4 KiB (a log can be long).
fn last_error(log: &Path) -> Option<String> {
    use std::io::{Read, Seek, SeekFrom};
    const TAIL: u64 = 4096;
    let mut file = std::fs::File::open(log).ok()?;
    let len = file.metadata().ok()?.len();
    file.seek(SeekFrom::Start(len.saturating_sub(TAIL))).ok()?;
    let mut tail = Vec::new();
    file.take(TAIL).read_to_end(&mut tail).ok()?;
    let text = String::from_utf8_lossy(&tail);
    text.lines().rev().find_map(|l| l.strip_prefix("error: ")).map(|e| e.trim().to_string())
}

#[cfg(test)]
mod tests {
    use super::last_error;

    #[test]
    fn a_workers_last_error_is_read_from_the_end_of_a_long_log() {
        let dir = std::env::temp_dir().join(format!("skyisles-last-error-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("worker.log");
        let mut text = b"error: an early one\n".to_vec();
        for i in 0..20_000 {
            text.extend_from_slice(format!("INFO generation {i}\n").as_bytes());
        }
        text.extend_from_slice(b"\xff\xfe not UTF-8\nerror: cannot write x: No space left on device\n");
        std::fs::write(&log, &text).unwrap();
        assert_eq!(last_error(&log).as_deref(), Some("cannot write x: No space left on device"));
        std::fs::write(&log, b"INFO all well\n").unwrap();
        assert_eq!(last_error(&log), None);
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(last_error(&log), None);
    }
}
