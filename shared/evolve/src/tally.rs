//! The tally of a run of many islands: the islands' reports, the global best and the
//! global stop decision. One state machine for the coordinator of worker processes and
//! the in-process [`archipelago`](crate::archipelago), so the archipelago's unit tests
//! exercise the decisions the coordinator makes.
//!
//! - **Synchronous runs.** Each island that is waited for reports once per epoch. Epoch
//!   `e` is decided once every waited-for island has reported it: its reports are taken
//!   in island order, the run's generation is the largest of theirs, and the stop
//!   criteria see the global best, so the best, the generation and the stop do not
//!   depend on timing. After the stop epoch the best is frozen. A run that ends without
//!   a stop of the tally's (interrupted, or a time limit of the caller's) depends on
//!   timing anyway: it also takes the islands' final reports, so that what they found
//!   since their last decided epoch is not lost.
//! - **Asynchronous runs.** Every report counts at once; the run's generation is that
//!   of the slowest live island (never decreasing), and the criteria apply once every
//!   island has reported (or was lost) and a best exists.
//! - **Faults.** An island can be lost ([`Tally::lose`]: nobody waits for it, its
//!   queued reports are dropped) and come back detached ([`Tally::detach`]: respawned,
//!   it reports asynchronously and is never waited for again). A generation-budget stop
//!   is every island's own: it is due only once every detached island reached the
//!   budget too.

use std::collections::BTreeMap;
use std::time::Duration;

use crate::island::IslandId;
use crate::problem::Score;
use crate::stop::{StopCriteria, StopReason, StopTracker};

/// What a report carries about its island's best: something to rank.
pub trait Contender: Clone {
    /// The score the stop criteria follow.
    fn score(&self) -> Score;

    /// Whether `self` is strictly better than `other` (by default by [`Score::total_cmp`]).
    fn beats(&self, other: &Self) -> bool {
        self.score().total_cmp(&other.score()).is_lt()
    }
}

impl Contender for Score {
    fn score(&self) -> Score {
        *self
    }
}

/// One island's report.
#[derive(Debug, Clone)]
pub struct IslandReport<T> {
    /// The island.
    pub island: IslandId,
    /// Synchronous runs: the epoch this report completes. `None` for every other report
    /// (asynchronous reports, final reports).
    pub epoch: Option<u64>,
    /// Generations the island has done.
    pub generation: u64,
    /// Evaluations the island has done.
    pub evaluations: u64,
    /// The island's best.
    pub best: T,
}

/// The global best and where it came from.
#[derive(Debug, Clone)]
pub struct Leader<T> {
    /// It came from this island …
    pub island: IslandId,
    /// … and was taken at this run generation.
    pub generation: u64,
    /// The best.
    pub best: T,
}

/// An island's part in the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Membership {
    /// Synchronous runs wait for its epoch reports.
    Waited,
    /// Respawned: it reports asynchronously and nobody waits for it.
    Detached,
    /// Lost.
    Gone,
}

#[derive(Debug, Clone)]
struct Member<T> {
    membership: Membership,
    /// The generations and evaluations of its latest report.
    last: Option<(u64, u64)>,
    /// Synchronous runs: epoch reports not yet decided.
    epochs: BTreeMap<u64, IslandReport<T>>,
    /// Synchronous runs: its report of the stop epoch.
    at_stop: Option<IslandReport<T>>,
}

impl<T> Member<T> {
    fn live(&self) -> bool {
        self.membership != Membership::Gone
    }
}

/// The tally; see the [module documentation](self).
#[derive(Debug, Clone)]
pub struct Tally<T> {
    tracker: StopTracker,
    sync: bool,
    members: Vec<Member<T>>,
    next_epoch: u64,
    generation: u64,
    leader: Option<Leader<T>>,
    stop: Option<StopReason>,
    /// Synchronous runs: the stop was decided at an epoch; later reports do not count.
    frozen: bool,
    closed: bool,
}

impl<T: Contender> Tally<T> {
    /// A tally of `islands` islands, every one waited for, none reported yet.
    pub fn new(islands: usize, criteria: StopCriteria, sync: bool) -> Self {
        let member = Member { membership: Membership::Waited, last: None, epochs: BTreeMap::new(), at_stop: None };
        Self {
            tracker: StopTracker::new(criteria),
            sync,
            members: vec![member; islands],
            next_epoch: 0,
            generation: 0,
            leader: None,
            stop: None,
            frozen: false,
            closed: false,
        }
    }

    /// Takes a report. Synchronous runs queue a waited-for island's epoch reports until
    /// their epoch is decided and ignore its other reports (the stop epoch's report is
    /// its result), except when the run ends without a stop the tally decided
    /// (interrupted, or closed for a reason of the caller's, such as a time limit): such
    /// an end depends on timing anyway, and the islands' final reports hold what they
    /// found since their last decided epoch, so they count. Every other report counts at
    /// once, unless the best is frozen. Reports of unknown islands are ignored.
    pub fn post(&mut self, report: IslandReport<T>) {
        let undecided_end = match &self.stop {
            None => self.closed,
            Some(reason) => *reason == StopReason::Interrupted,
        };
        let Some(member) = self.members.get_mut(report.island as usize) else { return };
        member.last = Some((report.generation, report.evaluations));
        if self.sync && member.membership != Membership::Detached {
            if let (Membership::Waited, Some(epoch)) = (member.membership, report.epoch) {
                member.epochs.insert(epoch, report);
            } else if undecided_end {
                let generation = report.generation;
                self.generation = self.generation.max(generation);
                self.consider(report.island, report.best, generation);
            }
        } else if !self.frozen {
            let generation = self.generation;
            self.consider(report.island, report.best, generation);
        }
    }

    /// Island `island` is lost: nobody waits for it and its queued reports are dropped.
    pub fn lose(&mut self, island: IslandId) {
        if let Some(m) = self.members.get_mut(island as usize) {
            m.membership = Membership::Gone;
            m.epochs.clear();
        }
    }

    /// Island `island` is back (respawned): it reports asynchronously from now on.
    pub fn detach(&mut self, island: IslandId) {
        if let Some(m) = self.members.get_mut(island as usize) {
            m.membership = Membership::Detached;
            m.epochs.clear();
        }
    }

    /// The caller stops the run now ([`StopReason::Interrupted`]) unless a stop is
    /// decided already; the best is frozen as it is.
    pub fn interrupt(&mut self) {
        if self.stop.is_none() {
            self.stop = Some(StopReason::Interrupted);
            self.frozen = true;
        }
    }

    /// No more decisions: the run is ending for another reason. Reports that count at
    /// once still do.
    pub fn close(&mut self) {
        self.closed = true;
    }

    /// Decides what the reports so far allow and returns the stop once it is due.
    /// `elapsed` is what the criteria's time limit compares with (pass zero to keep the
    /// decision independent of timing).
    pub fn decide(&mut self, elapsed: Duration) -> Option<StopReason> {
        if !self.closed && self.stop.is_none() {
            if self.sync && self.members.iter().any(|m| m.membership == Membership::Waited) {
                self.decide_epochs(elapsed);
            } else {
                self.decide_now(elapsed);
            }
        }
        let reason = self.stop.as_ref()?;
        let budget = matches!(reason, StopReason::MaxGenerations { .. });
        if budget && self.detached_behind() { None } else { Some(reason.clone()) }
    }

    /// Synchronous: decides every epoch all waited-for islands have reported.
    fn decide_epochs(&mut self, elapsed: Duration) {
        while self.stop.is_none() {
            let epoch = self.next_epoch;
            let waited = || self.members.iter().filter(|m| m.membership == Membership::Waited);
            if !waited().all(|m| m.epochs.contains_key(&epoch)) {
                return;
            }
            let reports: Vec<IslandReport<T>> = self
                .members
                .iter_mut()
                .filter(|m| m.membership == Membership::Waited)
                .filter_map(|m| {
                    let rest = m.epochs.split_off(&(epoch + 1));
                    std::mem::replace(&mut m.epochs, rest).remove(&epoch)
                })
                .collect();
            let generation = reports.iter().map(|r| r.generation).max().unwrap_or(0);
            self.generation = generation;
            let evaluations = reports.iter().map(|r| r.evaluations).sum();
            for r in &reports {
                self.consider(r.island, r.best.clone(), generation);
            }
            let score = self.score();
            self.next_epoch = epoch + 1;
            if let Some(reason) = self.tracker.observe(generation, score, evaluations, elapsed) {
                for r in reports {
                    let island = r.island;
                    self.members[island as usize].at_stop = Some(r);
                }
                self.stop = Some(reason);
                self.frozen = true;
            }
        }
    }

    /// Asynchronous: the slowest live island's generation and the best now.
    fn decide_now(&mut self, elapsed: Duration) {
        if self.leader.is_none() || self.members.iter().any(|m| m.live() && m.last.is_none()) {
            return;
        }
        if let Some(slowest) = self.members.iter().filter(|m| m.live()).filter_map(|m| m.last.map(|l| l.0)).min() {
            self.generation = self.generation.max(slowest);
        }
        let evaluations = self.evaluations();
        self.stop = self.tracker.observe(self.generation, self.score(), evaluations, elapsed);
    }

    fn consider(&mut self, island: IslandId, best: T, generation: u64) {
        if self.leader.as_ref().is_none_or(|l| best.beats(&l.best)) {
            self.leader = Some(Leader { island, generation, best });
        }
    }

    /// Whether a detached island has not yet reached the generation budget.
    fn detached_behind(&self) -> bool {
        let budget = self.tracker.criteria().max_generations;
        self.members.iter().any(|m| m.membership == Membership::Detached && m.last.is_none_or(|(g, _)| g < budget))
    }

    /// When the stall rule would stop the run if nothing improves (see
    /// [`StopTracker::stall_due`]); a caller that waits for reports wakes then.
    pub fn stall_due(&self) -> Option<Duration> {
        if self.stopping() { None } else { self.tracker.stall_due(self.generation) }
    }

    /// The global best's score (infinitely infeasible before any report).
    pub fn score(&self) -> Score {
        self.leader.as_ref().map_or(Score { infeasible: true, value: f64::INFINITY }, |l| l.best.score())
    }

    /// The evaluations of every island's latest report.
    pub fn evaluations(&self) -> u64 {
        self.members.iter().filter_map(|m| m.last.map(|l| l.1)).sum()
    }

    /// The global best.
    pub fn leader(&self) -> Option<&Leader<T>> {
        self.leader.as_ref()
    }

    /// The run's generation (asynchronous: of the slowest live island; synchronous: of
    /// the last decided epoch).
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Synchronous runs: epochs below this one are decided.
    pub fn next_epoch(&self) -> u64 {
        self.next_epoch
    }

    /// The stop, once decided (even while it waits for detached islands).
    pub fn stop(&self) -> Option<&StopReason> {
        self.stop.as_ref()
    }

    /// Whether the run is ending: a stop was decided or the tally closed.
    pub fn stopping(&self) -> bool {
        self.closed || self.stop.is_some()
    }

    /// Synchronous runs: island `island`'s report of the stop epoch.
    pub fn at_stop(&self, island: IslandId) -> Option<&IslandReport<T>> {
        self.members.get(island as usize)?.at_stop.as_ref()
    }

    /// Island `island`'s part in the run.
    pub fn membership(&self, island: IslandId) -> Option<Membership> {
        self.members.get(island as usize).map(|m| m.membership)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn criteria(max_generations: u64, stagnation: u64) -> StopCriteria {
        StopCriteria { max_generations, stagnation, ..Default::default() }
    }

    fn epoch(island: IslandId, epoch: u64, generation: u64, value: f64) -> IslandReport<Score> {
        IslandReport {
            island,
            epoch: Some(epoch),
            generation,
            evaluations: 10 * generation,
            best: Score::feasible(value),
        }
    }

    fn any(island: IslandId, generation: u64, value: f64) -> IslandReport<Score> {
        IslandReport { epoch: None, ..epoch(island, 0, generation, value) }
    }

    #[test]
    fn a_synchronous_run_interrupted_takes_its_islands_final_reports() {
        for end in [Tally::interrupt as fn(&mut Tally<Score>), Tally::close] {
            // Before any epoch was decided, and after one.
            for decided in [false, true] {
                let mut t = Tally::new(2, criteria(100, 0), true);
                t.post(epoch(0, 0, 10, -1.0));
                if decided {
                    t.post(epoch(1, 0, 10, -0.5));
                    assert_eq!(t.decide(Duration::ZERO), None);
                }
                t.post(any(1, 14, -7.0));
                assert!(t.leader().is_none_or(|l| l.best == Score::feasible(-1.0)), "a running run ignores them");
                end(&mut t);
                t.post(any(0, 16, -2.0));
                t.post(any(1, 15, -3.0));
                assert_eq!(t.leader().map(|l| (l.island, l.best)), Some((1, Score::feasible(-3.0))));
                assert_eq!(t.generation(), 16);
            }
        }
        // A stop the tally decided keeps its epoch's result: the final reports stay out.
        let mut t = Tally::new(2, criteria(10, 0), true);
        t.post(epoch(0, 0, 10, -1.0));
        t.post(epoch(1, 0, 10, -2.0));
        assert_eq!(t.decide(Duration::ZERO), Some(StopReason::MaxGenerations { generations: 10 }));
        t.close();
        t.post(any(0, 12, -9.0));
        assert_eq!(t.leader().map(|l| l.best), Some(Score::feasible(-2.0)));
        assert_eq!(t.generation(), 10);
    }

    #[test]
    fn a_synchronous_epoch_is_decided_once_every_waited_island_reported_it() {
        let mut t = Tally::new(3, criteria(20, 0), true);
        t.post(epoch(0, 0, 10, -1.0));
        t.post(epoch(2, 0, 10, -3.0));
        assert_eq!(t.decide(Duration::ZERO), None);
        assert_eq!(t.next_epoch(), 0, "island 1 has not reported epoch 0");
        // Epoch 1 of island 0 arrives early: it waits for its epoch.
        t.post(epoch(0, 1, 20, -9.0));
        t.post(epoch(1, 0, 10, -2.0));
        assert_eq!(t.decide(Duration::ZERO), None);
        assert_eq!((t.next_epoch(), t.generation()), (1, 10));
        assert_eq!(t.leader().map(|l| (l.island, l.best.value)), Some((2, -3.0)));
        assert_eq!(t.evaluations(), 100 + 200 + 100, "the latest report of every island");
        t.post(epoch(1, 1, 20, -2.0));
        t.post(epoch(2, 1, 20, -3.0));
        assert_eq!(t.decide(Duration::ZERO), Some(StopReason::MaxGenerations { generations: 20 }));
        assert_eq!(t.leader().map(|l| (l.island, l.generation)), Some((0, 20)));
        assert_eq!(t.at_stop(1).map(|r| r.generation), Some(20));
        // Frozen: a later report changes nothing.
        t.post(any(1, 25, -100.0));
        assert_eq!(t.leader().map(|l| l.best.value), Some(-9.0));
    }

    #[test]
    fn ties_keep_the_first_island_in_island_order() {
        let mut t = Tally::new(2, criteria(100, 0), true);
        t.post(epoch(1, 0, 5, -4.0));
        t.post(epoch(0, 0, 5, -4.0));
        t.decide(Duration::ZERO);
        assert_eq!(t.leader().map(|l| l.island), Some(0), "decided in island order, not arrival order");
    }

    #[test]
    fn a_lost_island_is_not_waited_for_and_its_late_reports_are_dropped() {
        let mut t = Tally::new(2, criteria(100, 0), true);
        t.post(epoch(0, 0, 5, -1.0));
        t.lose(1);
        t.post(epoch(1, 0, 5, -50.0));
        t.decide(Duration::ZERO);
        assert_eq!(t.next_epoch(), 1);
        assert_eq!(t.leader().map(|l| l.best.value), Some(-1.0));
        assert_eq!(t.membership(1), Some(Membership::Gone));
    }

    #[test]
    fn a_detached_island_counts_at_once_and_the_budget_waits_for_it() {
        let mut t = Tally::new(2, criteria(20, 0), true);
        t.post(epoch(0, 0, 10, -1.0));
        t.post(epoch(1, 0, 10, -1.0));
        t.lose(1);
        t.detach(1);
        t.post(any(1, 12, -7.0));
        assert_eq!(t.leader().map(|l| (l.island, l.best.value)), Some((1, -7.0)), "not queued: counted at once");
        t.post(epoch(0, 1, 20, -2.0));
        assert_eq!(t.decide(Duration::ZERO), None, "the detached island is at 12 of 20");
        assert_eq!(t.stop(), Some(&StopReason::MaxGenerations { generations: 20 }));
        assert!(t.stopping());
        t.post(any(1, 20, -8.0));
        assert_eq!(t.decide(Duration::ZERO), Some(StopReason::MaxGenerations { generations: 20 }));
        assert_eq!(t.leader().map(|l| l.best.value), Some(-7.0), "the best froze at the stop epoch");
    }

    #[test]
    fn an_asynchronous_run_stalls_on_the_slowest_islands_generation_and_says_when() {
        let c = StopCriteria { stall: 0.25, stagnation: 0, min_generations: 21, ..criteria(6000, 0) };
        let mut t = Tally::new(2, c, false);
        let secs = Duration::from_secs_f64;
        t.post(any(0, 500, -10.0));
        t.post(any(1, 5, -12.0));
        assert_eq!(t.decide(secs(3.0)), None);
        assert_eq!(t.stall_due(), None, "island 1 has not done the 21 generations the rule waits for");
        t.post(any(0, 3000, -12.0));
        t.post(any(1, 21, -12.0));
        assert_eq!(t.decide(secs(3.5)), None);
        assert_eq!(t.stall_due(), Some(secs(4.0)), "the best of 3 s holds: due at 3 / 0.75 s");
        assert_eq!(t.decide(secs(3.9)), None);
        assert_eq!(t.decide(secs(4.0)), Some(StopReason::Stall { elapsed_s: 4.0, last_improvement_s: 3.0 }));
        assert_eq!(t.stall_due(), None, "decided");
    }

    #[test]
    fn other_stops_do_not_wait_for_a_detached_island() {
        let mut t = Tally::new(2, criteria(1000, 10), true);
        t.lose(1);
        t.detach(1);
        t.post(any(1, 3, -1.0));
        t.post(epoch(0, 0, 10, -1.0));
        assert_eq!(t.decide(Duration::ZERO), None, "generation 10 starts the count");
        t.post(epoch(0, 1, 20, -1.0));
        assert!(matches!(t.decide(Duration::ZERO), Some(StopReason::Stagnation { .. })));
    }

    #[test]
    fn asynchronous_runs_follow_the_slowest_live_island_and_never_go_back() {
        let mut t = Tally::new(3, criteria(50, 0), false);
        t.post(any(0, 40, -1.0));
        t.post(any(1, 10, -2.0));
        assert_eq!(t.decide(Duration::ZERO), None);
        assert_eq!(t.generation(), 0, "island 2 has not reported: no decision yet");
        t.post(any(2, 30, -3.0));
        t.decide(Duration::ZERO);
        assert_eq!(t.generation(), 10);
        t.lose(1);
        t.decide(Duration::ZERO);
        assert_eq!(t.generation(), 30, "the lost island no longer counts");
        t.detach(1);
        t.post(any(1, 12, -2.0));
        t.decide(Duration::ZERO);
        assert_eq!(t.generation(), 30, "never decreasing");
        t.post(any(1, 50, -2.0));
        t.post(any(2, 50, -3.0));
        assert_eq!(t.decide(Duration::ZERO), None, "island 0 at 40");
        t.post(any(0, 55, -3.5));
        assert_eq!(t.decide(Duration::ZERO), Some(StopReason::MaxGenerations { generations: 50 }));
        // Asynchronous bests are not frozen: a final report still counts.
        t.post(any(2, 51, -10.0));
        assert_eq!(t.leader().map(|l| l.best.value), Some(-10.0));
    }

    #[test]
    fn a_closed_tally_decides_nothing_more() {
        let mut t = Tally::new(1, criteria(10, 0), true);
        t.close();
        t.post(epoch(0, 0, 10, -1.0));
        assert_eq!(t.decide(Duration::ZERO), None);
        assert!(t.stopping());
        assert_eq!(t.next_epoch(), 0);
    }

    #[test]
    fn an_interrupt_stops_at_once_and_freezes_the_best() {
        let mut t = Tally::new(2, criteria(100, 0), true);
        t.post(epoch(0, 0, 10, -1.0));
        t.post(epoch(1, 0, 10, -2.0));
        assert_eq!(t.decide(Duration::ZERO), None);
        t.interrupt();
        assert_eq!(t.decide(Duration::ZERO), Some(StopReason::Interrupted));
        // Later reports do not count, and a later interrupt keeps the first stop.
        t.post(epoch(0, 1, 20, -9.0));
        t.interrupt();
        assert_eq!(t.decide(Duration::ZERO), Some(StopReason::Interrupted));
        assert_eq!(t.score().value, -2.0);
        // An interrupt after a decided stop does not replace it.
        let mut done = Tally::new(1, criteria(10, 0), false);
        done.post(any(0, 10, -1.0));
        assert!(done.decide(Duration::ZERO).is_some());
        done.interrupt();
        assert_eq!(done.stop(), Some(&StopReason::MaxGenerations { generations: 10 }));
    }

    #[test]
    fn reports_of_unknown_islands_are_ignored() {
        let mut t = Tally::new(1, criteria(10, 0), false);
        t.post(any(7, 10, -1.0));
        assert!(t.leader().is_none());
    }
}
