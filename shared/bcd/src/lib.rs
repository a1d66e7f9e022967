//! The block coordinate descent (BCD) baseline of Tran et al., "Throughput Maximization
//! for Backscatter- and Cache-Assisted Wireless Powered UAV Technology", IEEE TVT 2022
//! (doi 10.1109/TVT.2022.3155190), on the model of `skyisles-model`.
//!
//! BCD alternates two blocks until the relative improvement of the delivered bits falls
//! below a tolerance:
//! - the time-splitting block ([`split`]): with the trajectory fixed every rate is a
//!   constant, the problem in δ is a linear program, solved exactly by clarabel;
//! - the trajectory block ([`trajectory`]): successive convex approximation over the
//!   free waypoints (with δ fixed as Tran, or jointly with δ) (concave lower bounds of the rates, a convex restriction of
//!   the energy constraint with Zeng's induced-power slack, speed limits as second-order
//!   cones, area bounds), inside a trust region whose steps are accepted only when the
//!   true model finds them feasible and not worse.
//!
//! Two additions make it a strong baseline rather than a stalled one (each can be
//! switched off in [`BcdOptions`], which gives Tran's plain scheme):
//! - `joint_delta`: δ is also a variable of every SCA step (concave product minorants,
//!   derived in [`trajectory`]), and `lp_rescore`: each SCA candidate is scored with the
//!   exact LP-optimal δ too. With δ fixed, the LP has spent all the energy, so the
//!   trajectory block cannot trade energy for bits and the blocks stall.
//! - `multi_start`: [`solve`] also starts from a path that visits ψ_s, then ψ_d
//!   ([`start`]), and keeps the better result; from Tran's V alone, BCD ends in a path
//!   that reaches the user first and doubles back to harvest.
//!
//! [`BcdOptions::tran`] is the plain scheme, Tran's as published (all three off).
//!
//! Every accepted change keeps the true problem feasible and never decreases the
//! objective. Each start is run as it comes; Tran's is a V-shaped path through the
//! midpoint of ψ_s and ψ_d with δ = 0.5; if a start is infeasible, a feasibility phase
//! (maximize the smallest normalized slack in both blocks) runs first. [`polish`] runs
//! the same loop from any solution, e.g. an island run's best.
//!
//! The model is the single source of the formulas: every coefficient here is read off
//! [`Model::slot`], [`Model::snrs`], [`Model::bits_per_slot`], [`Model::zeta`] and
//! [`Model::rotor`].

mod conic;
pub mod delta;
pub mod retime;
pub mod sqp;
pub mod start;
pub mod trajectory;

pub use retime::{Refined, RetimeOutcome, refine, retime};
pub use sqp::{Smooth, SqpOutcome, slsqp, sqp_polish};
pub use start::{VisitOrder, own_starts, starts, v_shape, visit_path};

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use skyisles_model::{Model, Report, Solution, SolutionError};
use thiserror::Error;

use delta::{Goal, SplitLp, best_split};
use trajectory::{BlockSettings, merit, sca_block};

/// The relative fall of the violation over [`BcdOptions::feasibility_patience`] rounds
/// below which the feasibility phase gives up: at that pace its 50 rounds would not
/// reach a feasible point (a start that crosses a keep-out zone BCD cannot push it
/// out of, a power level at which nothing is feasible: both stall within 5 rounds).
pub const FEASIBILITY_PROGRESS: f64 = 1e-4;

/// Settings of a BCD run; every field has a default, so a config names only what it
/// changes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BcdOptions {
    /// Stop when an outer iteration improves the delivered bits by less than this
    /// fraction.
    pub tolerance: f64,
    /// The most outer iterations (each: one LP, one SCA block).
    pub max_iterations: usize,
    /// The most accepted SCA steps per trajectory block.
    pub sca_steps: usize,
    /// The initial trust radius of the trajectory block \[m\].
    pub trust_radius_m: f64,
    /// The trust radius below which a trajectory block gives up \[m\].
    pub min_trust_radius_m: f64,
    /// The relative margin each convex block keeps from its constraints, so that the
    /// solver's tolerance never makes a result infeasible for the exact check.
    pub margin: f64,
    /// The most rounds of the feasibility phase.
    pub feasibility_iterations: usize,
    /// The feasibility phase gives up once this many rounds in a row lowered the
    /// violation by less than [`FEASIBILITY_PROGRESS`] of it in all (0: never, only
    /// `feasibility_iterations` ends it).
    pub feasibility_patience: usize,
    /// δ of the initial solution.
    pub start_delta: f64,
    /// Make δ a variable of every SCA step too (product minorants, see
    /// [`trajectory`]), so the trajectory block can trade energy for bits.
    pub joint_delta: bool,
    /// Score every SCA candidate's waypoints also with the LP-optimal δ and keep the
    /// better of the two.
    pub lp_rescore: bool,
    /// [`solve`] runs from every start of [`starts`] (Tran's V first) and keeps the best;
    /// otherwise from the V alone. [`polish`] always runs from the solution it is given.
    pub multi_start: bool,
}

impl Default for BcdOptions {
    fn default() -> Self {
        BcdOptions {
            tolerance: 1e-4,
            max_iterations: 200,
            sca_steps: 20,
            trust_radius_m: 2.0,
            min_trust_radius_m: 1e-6,
            margin: 1e-7,
            feasibility_iterations: 50,
            feasibility_patience: 5,
            start_delta: 0.5,
            joint_delta: true,
            lp_rescore: true,
            multi_start: true,
        }
    }
}

impl BcdOptions {
    /// Tran et al.'s scheme as published: from the V-shaped start alone, the exact δ LP
    /// and the SCA trajectory block with δ fixed, alternated until an outer iteration
    /// improves by less than `tolerance` (no joint δ step, no LP re-scoring of SCA
    /// candidates, no second start). Every other setting is the default's.
    pub fn tran() -> Self {
        BcdOptions { joint_delta: false, lp_rescore: false, multi_start: false, ..BcdOptions::default() }
    }

    /// Checks every field; the first problem found.
    pub fn validate(&self) -> Result<(), BcdError> {
        let bad = |field: &'static str, reason: String| Err(BcdError::Option { field, reason });
        if !(self.tolerance >= 0.0 && self.tolerance.is_finite()) {
            return bad("tolerance", format!("{} is not a finite number ≥ 0", self.tolerance));
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", "must be at least 1".into());
        }
        if self.sca_steps == 0 {
            return bad("sca_steps", "must be at least 1".into());
        }
        if !(self.trust_radius_m > 0.0 && self.trust_radius_m.is_finite()) {
            return bad("trust_radius_m", format!("{} is not a finite number > 0", self.trust_radius_m));
        }
        if !(self.min_trust_radius_m > 0.0 && self.min_trust_radius_m <= self.trust_radius_m) {
            return bad("min_trust_radius_m", format!("{} is not in (0, trust_radius_m]", self.min_trust_radius_m));
        }
        if !(0.0..1e-3).contains(&self.margin) {
            return bad("margin", format!("{} is not in [0, 1e-3)", self.margin));
        }
        if !(0.0..=1.0).contains(&self.start_delta) {
            return bad("start_delta", format!("{} is not in [0, 1]", self.start_delta));
        }
        Ok(())
    }
}

/// Why a run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BcdStop {
    /// An outer iteration improved by less than the tolerance.
    Converged,
    /// `max_iterations` outer iterations ran.
    IterationLimit,
}

impl std::fmt::Display for BcdStop {
    /// In the words of the islands' stop reasons (`result.json`'s `stop_reason`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Converged => "converged: an outer iteration improved by less than the tolerance",
            Self::IterationLimit => "maximum of outer iterations reached",
        })
    }
}

/// Which part of the run an iteration belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// The start point, before any block.
    Start,
    /// Searching for a feasible point.
    Feasibility,
    /// Maximizing the delivered bits.
    Optimize,
}

/// One outer iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// 0 for the start, then 1, 2, … (feasibility rounds count too).
    pub iteration: usize,
    /// Start, feasibility or optimize.
    pub phase: Phase,
    /// Seconds since the run started (for [`solve`], since its first start began).
    #[serde(default)]
    pub time_s: f64,
    /// Σ D_d after the iteration \[bit\].
    pub objective_bits: f64,
    /// Whether the solution is feasible.
    pub feasible: bool,
    /// Normalized violation (0 when feasible).
    pub violation: f64,
    /// Time in the time-splitting LP \[s\].
    pub lp_time_s: f64,
    /// Time in the trajectory block \[s\].
    pub sca_time_s: f64,
    /// SCA steps accepted.
    pub sca_accepted: usize,
    /// SCA candidates rejected by the true check.
    pub sca_rejected: usize,
    /// Trust radius after the iteration \[m\].
    pub trust_radius_m: f64,
}

/// The result of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BcdOutcome {
    /// The final solution (feasible).
    pub solution: Solution,
    /// Its evaluation by the model.
    pub report: Report,
    /// Outer iterations of the optimize phase.
    pub iterations: usize,
    /// Rounds of the feasibility phase (0 when the start was feasible).
    pub feasibility_iterations: usize,
    /// Every iteration, the start first.
    pub history: Vec<IterationRecord>,
    /// Total time in LPs \[s\].
    pub lp_time_s: f64,
    /// Total time in the trajectory blocks \[s\].
    pub sca_time_s: f64,
    /// Wall time of the run \[s\].
    pub wall_time_s: f64,
    /// Why it stopped.
    pub stop_reason: BcdStop,
    /// Which of [`starts`] the result came from (0, Tran's V, for [`polish`]).
    #[serde(default)]
    pub start_index: usize,
}

/// Why a run could not produce a feasible solution.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum BcdError {
    /// An option is out of range.
    #[error("bcd option `{field}`: {reason}")]
    Option {
        /// The field.
        field: &'static str,
        /// Why.
        reason: String,
    },
    /// The start solution does not fit the scenario.
    #[error("start solution: {0}")]
    Start(#[from] SolutionError),
    /// The feasibility phase ended without a feasible point.
    #[error(
        "no feasible point found after {rounds} feasibility rounds (normalized violation {violation:.3e}){}",
        if diagnosis.is_empty() { String::new() } else { format!("; {}", diagnosis.join("; ")) }
    )]
    Infeasible {
        /// Rounds run.
        rounds: usize,
        /// The smallest normalized violation reached.
        violation: f64,
        /// The model's impossibility diagnosis, if it proves one.
        diagnosis: Vec<String>,
    },
}

/// Runs BCD from Tran's V-shaped start and, with `multi_start`, from every other start
/// of [`starts`]; the best feasible result wins (ties: the earlier start). Its history
/// is that start's; the times and `wall_time_s` cover all starts.
pub fn solve(model: &Model, options: &BcdOptions) -> Result<BcdOutcome, BcdError> {
    options.validate()?;
    let started = Instant::now();
    let all = own_starts(model, options);
    let (mut best, mut first_error): (Option<BcdOutcome>, Option<BcdError>) = (None, None);
    let (mut lp, mut sca) = (0.0, 0.0);
    for (index, start) in all.into_iter().enumerate() {
        let offset = started.elapsed().as_secs_f64();
        match run(model, start, options) {
            Ok(mut o) => {
                o.history.iter_mut().for_each(|r| r.time_s += offset);
                lp += o.lp_time_s;
                sca += o.sca_time_s;
                tracing::debug!(start = index, mbit = o.report.delivered_mbit, "bcd start finished");
                if best.as_ref().is_none_or(|b| o.report.delivered_bits > b.report.delivered_bits) {
                    o.start_index = index;
                    best = Some(o);
                }
            }
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    let mut best = best.ok_or_else(|| first_error.expect("at least one start ran"))?;
    best.lp_time_s = lp;
    best.sca_time_s = sca;
    best.wall_time_s = started.elapsed().as_secs_f64();
    Ok(best)
}

/// Runs BCD from `start` (e.g. an island run's best). An infeasible start goes through
/// the feasibility phase first.
pub fn polish(model: &Model, start: &Solution, options: &BcdOptions) -> Result<BcdOutcome, BcdError> {
    let never = AtomicBool::new(false);
    Ok(polish_until(model, start, options, &never)?.expect("a polish nobody cancels runs to its end"))
}

/// [`polish`] that gives up, with `Ok(None)`, once `cancel` is set: it is read before
/// the start, between two feasibility rounds and between two outer iterations (a
/// multi-start interrupted, a memetic island's climb no longer wanted).
pub fn polish_until(
    model: &Model,
    start: &Solution,
    options: &BcdOptions,
    cancel: &AtomicBool,
) -> Result<Option<BcdOutcome>, BcdError> {
    options.validate()?;
    model.check_solution(start)?;
    run_until(model, start.clone(), options, cancel)
}

/// [`polish`] within a budget: once `give_up` says so (read as [`polish_until`] reads
/// its flag), the plan reached so far, feasible, with the iteration limit as its stop
/// reason; `Ok(None)` when that happens before a feasible point was found.
pub fn polish_within(
    model: &Model,
    start: &Solution,
    options: &BcdOptions,
    give_up: &dyn Fn() -> bool,
) -> Result<Option<BcdOutcome>, BcdError> {
    options.validate()?;
    model.check_solution(start)?;
    let Some(mut bcd) = Bcd::init_until(model, start.clone(), options, give_up)? else { return Ok(None) };
    while !give_up() && bcd.step_until(give_up).is_none() {}
    Ok(Some(bcd.finish()))
}

/// Time-splitting block: the LP's δ replaces the current one when it is better for
/// `goal` under the exact check.
fn split_block(model: &Model, sol: &mut Solution, goal: Goal, margin: f64) {
    let current = merit(model, sol, goal);
    let delta = match goal {
        Goal::Bits => best_split(model, &sol.waypoints, margin),
        Goal::Feasibility => SplitLp::new(model, &sol.waypoints).solve(goal, 0.0),
    };
    if let Some(delta) = delta {
        let trial = Solution { waypoints: sol.waypoints.clone(), delta };
        if merit(model, &trial, goal) >= current {
            *sol = trial;
        }
    }
}

fn run(model: &Model, start: Solution, options: &BcdOptions) -> Result<BcdOutcome, BcdError> {
    let never = AtomicBool::new(false);
    Ok(run_until(model, start, options, &never)?.expect("a run nobody cancels runs to its end"))
}

/// The one loop over [`Bcd`]: `None` once `cancel` is set.
fn run_until(
    model: &Model,
    start: Solution,
    options: &BcdOptions,
    cancel: &AtomicBool,
) -> Result<Option<BcdOutcome>, BcdError> {
    let cancelled = || cancel.load(Ordering::Relaxed);
    let Some(mut bcd) = Bcd::init_until(model, start, options, &cancelled)? else { return Ok(None) };
    while bcd.step().is_none() {
        if cancelled() {
            return Ok(None);
        }
    }
    Ok(Some(bcd.finish()))
}

/// A BCD run as a state machine, in the shape of the islands' algorithms (argmin's
/// `Solver`): [`Bcd::init`] takes a start (through the feasibility phase if it is
/// infeasible), then each [`Bcd::step`] is one outer iteration (the time-splitting
/// block, then the trajectory block) until the stop criterion is met. [`solve`] and
/// [`polish`] are loops over it.
#[derive(Debug)]
pub struct Bcd<'m> {
    model: &'m Model,
    options: BcdOptions,
    solution: Solution,
    /// The trust radius of the trajectory block \[m\], and its largest value.
    radius: f64,
    diagonal: f64,
    history: Vec<IterationRecord>,
    lp_time_s: f64,
    sca_time_s: f64,
    feasibility_iterations: usize,
    iterations: usize,
    /// Σ D_d after the last iteration \[bit\].
    previous: f64,
    stop: Option<BcdStop>,
    started: Instant,
}

impl<'m> Bcd<'m> {
    /// Starts from `start`; an infeasible start goes through the feasibility phase
    /// first (an error if no feasible point is found).
    pub fn init(model: &'m Model, start: Solution, options: &BcdOptions) -> Result<Self, BcdError> {
        Ok(Self::init_until(model, start, options, &|| false)?.expect("an init nobody cancels runs to its end"))
    }

    /// [`Bcd::init`] that gives up, with `Ok(None)`, when `give_up` says so: before the
    /// start and between two feasibility rounds.
    pub fn init_until(
        model: &'m Model,
        start: Solution,
        options: &BcdOptions,
        give_up: &dyn Fn() -> bool,
    ) -> Result<Option<Self>, BcdError> {
        if give_up() {
            return Ok(None);
        }
        let g = &model.scenario().geometry;
        let diagonal = ((g.area_x[1] - g.area_x[0]).powi(2) + (g.area_y[1] - g.area_y[0]).powi(2))
            .sqrt()
            .max(options.min_trust_radius_m);
        let mut bcd = Bcd {
            model,
            options: *options,
            solution: start,
            radius: options.trust_radius_m.min(diagonal),
            diagonal,
            history: Vec::new(),
            lp_time_s: 0.0,
            sca_time_s: 0.0,
            feasibility_iterations: 0,
            iterations: 0,
            previous: 0.0,
            stop: None,
            started: Instant::now(),
        };
        bcd.record(Phase::Start, 0.0, 0.0, Default::default());
        // A start that enters a keep-out zone is pushed out first (the model's repair):
        // the SCA's half-planes keep clear what is clear, but from deep inside a zone the
        // segments on either side of a waypoint can ask for half-planes that exclude
        // each other.
        if model.fitness_of(&bcd.solution).slack.keep_out < 0.0 {
            model.repair(&mut bcd.solution);
        }
        if !bcd.make_feasible(give_up)? {
            return Ok(None);
        }
        bcd.previous = model.fitness_of(&bcd.solution).delivered_bits;
        Ok(Some(bcd))
    }

    /// The trajectory block's settings for `goal`.
    fn block(&self, goal: Goal) -> BlockSettings {
        let o = &self.options;
        BlockSettings {
            goal,
            max_steps: o.sca_steps,
            min_radius: o.min_trust_radius_m,
            max_radius: self.diagonal,
            margin: 0.1 * o.margin,
            tolerance: o.tolerance,
            joint: o.joint_delta && goal == Goal::Bits,
            rescore: (o.lp_rescore && goal == Goal::Bits).then_some(o.margin),
        }
    }

    /// Appends the current solution to the history.
    fn record(&mut self, phase: Phase, lp: f64, sca: f64, st: trajectory::BlockStats) -> skyisles_model::Fitness {
        let f = self.model.fitness_of(&self.solution);
        self.history.push(IterationRecord {
            iteration: self.history.len(),
            phase,
            time_s: self.started.elapsed().as_secs_f64(),
            objective_bits: f.delivered_bits,
            feasible: f.feasible,
            violation: f.violation,
            lp_time_s: lp,
            sca_time_s: sca,
            sca_accepted: st.accepted,
            sca_rejected: st.rejected,
            trust_radius_m: self.radius,
        });
        self.lp_time_s += lp;
        self.sca_time_s += sca;
        f
    }

    /// The feasibility phase: maximizes the smallest normalized slack in both blocks;
    /// false when `give_up` ended it first.
    fn make_feasible(&mut self, give_up: &dyn Fn() -> bool) -> Result<bool, BcdError> {
        let (model, o) = (self.model, self.options);
        // The violation after each round (before the first: the start's).
        let mut violations = vec![model.fitness_of(&self.solution).violation];
        while !model.fitness_of(&self.solution).feasible {
            if give_up() {
                return Ok(false);
            }
            let rounds = self.feasibility_iterations;
            let stalled = o.feasibility_patience > 0
                && rounds >= o.feasibility_patience
                && violations[rounds] > violations[rounds - o.feasibility_patience] * (1.0 - FEASIBILITY_PROGRESS);
            if rounds == o.feasibility_iterations || stalled {
                let f = model.fitness_of(&self.solution);
                return Err(BcdError::Infeasible {
                    rounds,
                    violation: f.violation,
                    diagnosis: model.diagnose().iter().map(|d| d.to_string()).collect(),
                });
            }
            self.feasibility_iterations += 1;
            let t = Instant::now();
            split_block(model, &mut self.solution, Goal::Feasibility, o.margin);
            let lp = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let st = if model.fitness_of(&self.solution).feasible {
                Default::default()
            } else {
                let block = self.block(Goal::Feasibility);
                sca_block(model, &mut self.solution, &mut self.radius, &block, give_up)
            };
            let sca = t.elapsed().as_secs_f64();
            let f = self.record(Phase::Feasibility, lp, sca, st);
            violations.push(f.violation);
            tracing::debug!(round = rounds + 1, violation = f.violation, "bcd feasibility round");
            if !f.feasible && st.accepted == 0 && self.radius < o.min_trust_radius_m {
                // Neither block can reduce the violation any further.
                self.radius = o.trust_radius_m.min(self.diagonal);
            }
        }
        Ok(true)
    }

    /// One outer iteration; the stop reason once the run is over (further calls do
    /// nothing and return it again).
    pub fn step(&mut self) -> Option<BcdStop> {
        self.step_until(&|| false)
    }

    /// [`Bcd::step`] whose trajectory block ends early (after a whole SCA step) once
    /// `give_up` says so.
    pub fn step_until(&mut self, give_up: &dyn Fn() -> bool) -> Option<BcdStop> {
        if self.stop.is_some() {
            return self.stop;
        }
        let (model, o) = (self.model, self.options);
        if self.iterations == o.max_iterations {
            self.stop = Some(BcdStop::IterationLimit);
            return self.stop;
        }
        self.iterations += 1;
        let t = Instant::now();
        split_block(model, &mut self.solution, Goal::Bits, o.margin);
        let lp = t.elapsed().as_secs_f64();
        let t = Instant::now();
        if self.radius < o.min_trust_radius_m {
            // A new δ changes the surrogate: give the trajectory block room again.
            self.radius = o.min_trust_radius_m * 1e3;
        }
        let block = self.block(Goal::Bits);
        let st = sca_block(model, &mut self.solution, &mut self.radius, &block, give_up);
        let sca = t.elapsed().as_secs_f64();
        let f = self.record(Phase::Optimize, lp, sca, st);
        debug_assert!(f.feasible && f.delivered_bits >= self.previous);
        tracing::debug!(
            iteration = self.iterations,
            mbit = f.delivered_bits * 1e-6,
            radius = self.radius,
            accepted = st.accepted,
            "bcd iteration"
        );
        let gain = (f.delivered_bits - self.previous) / self.previous.abs().max(1.0);
        self.previous = f.delivered_bits;
        if gain < o.tolerance {
            self.stop = Some(BcdStop::Converged);
        } else if self.iterations == o.max_iterations {
            self.stop = Some(BcdStop::IterationLimit);
        }
        self.stop
    }

    /// The current solution (feasible).
    pub fn solution(&self) -> &Solution {
        &self.solution
    }

    /// Outer iterations done.
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// The outcome so far (the stop reason of a run cut short is the iteration limit).
    pub fn finish(self) -> BcdOutcome {
        let report = self.model.evaluate(&self.solution);
        let stop = self.stop.unwrap_or(BcdStop::IterationLimit);
        tracing::debug!(mbit = report.delivered_mbit, iterations = self.iterations, ?stop, "bcd finished");
        BcdOutcome {
            solution: self.solution,
            report,
            iterations: self.iterations,
            feasibility_iterations: self.feasibility_iterations,
            history: self.history,
            lp_time_s: self.lp_time_s,
            sca_time_s: self.sca_time_s,
            wall_time_s: self.started.elapsed().as_secs_f64(),
            stop_reason: stop,
            start_index: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(sets: &[&str]) -> Model {
        Model::seed_with(sets).unwrap()
    }

    /// A zone on BCD's straight start and on its V start's way down: every iterate from
    /// either start, the feasibility rounds' included once the start is pushed out, keeps
    /// every segment clear, and the answer is feasible and clear.
    #[test]
    fn the_iterates_stay_clear_of_the_keep_out_zones() {
        for (zone, on) in
            [("{center = [10, 9], radius_m = 1.5}", "straight"), ("{center = [10, 2], radius_m = 3}", "V")]
        {
            let m = model(&[&format!("geometry.keep_out=[{zone}]")]);
            let options = BcdOptions::default();
            let straight = m.straight_solution(0.5);
            let crossed = if on == "V" { start::v_shape(&m, 0.5) } else { straight.clone() };
            assert!(m.fitness_of(&crossed).slack.keep_out < 0.0, "{zone}: the {on} start crosses the zone");
            let mut climbed = 0;
            for start in [straight, start::v_shape(&m, 0.5)] {
                let Ok(mut bcd) = Bcd::init(&m, start, &options) else { continue };
                assert!(m.fitness_of(bcd.solution()).slack.keep_out >= 0.0, "{zone}: after the feasibility phase");
                while bcd.step().is_none() {
                    let clear = m.fitness_of(bcd.solution()).slack.keep_out;
                    assert!(clear >= 0.0, "{zone}: iteration {} enters the zone by {clear} m", bcd.iterations());
                }
                let o = bcd.finish();
                check_run(&o, &m);
                assert!(o.report.slack.keep_out >= 0.0);
                climbed += 1;
            }
            assert!(climbed >= 1, "{zone}: no start reached a feasible point");
        }
    }

    fn check_run(o: &BcdOutcome, m: &Model) {
        assert!(o.report.feasible, "final solution infeasible: {:?}", o.report.slack);
        assert!(m.check_solution(&o.solution).is_ok());
        let opt: Vec<&IterationRecord> = o.history.iter().filter(|r| r.phase == Phase::Optimize).collect();
        assert_eq!(opt.len(), o.iterations);
        for w in opt.windows(2) {
            assert!(w[1].feasible && w[1].objective_bits >= w[0].objective_bits, "objective decreased: {:?}", w);
        }
    }

    /// The best values the project knows (a multi-start local optimizer, T = 20 s):
    /// 73.1 Mbit at 40 dBW and 37.4 Mbit at 30 dBW. The stated margins are 1 % and 3 %
    /// (measured: 73.05 and 37.40).
    #[test]
    fn seed_preset_is_feasible_and_near_the_best_known() {
        for (sets, best, margin) in [(&[][..], 73.1, 0.01), (&["power.p_wpt_w=\"30 dBW\""][..], 37.4, 0.03)] {
            let m = model(sets);
            let o = solve(&m, &BcdOptions::default()).unwrap();
            check_run(&o, &m);
            let mbit = o.report.delivered_mbit;
            assert!(mbit >= (1.0 - margin) * best, "{sets:?}: {mbit:.3} Mbit, best known {best}");
            assert!(
                mbit <= best * 1.02,
                "{sets:?}: {mbit:.3} Mbit beats the best known {best} by > 2 %: check the model"
            );
            assert_eq!(o.stop_reason, BcdStop::Converged);
            let start = o.history[0].objective_bits;
            assert!(o.report.delivered_bits > start, "no progress from the start");
        }
    }

    /// Tran's scheme as published ([`BcdOptions::tran`]) on the `seed` preset, against
    /// the values measured for it (71.288 Mbit at 40 dBW, 34.254 at 30 dBW, December
    /// 2026) within a stated margin of 1 %, and below our BCD's on the same scenario.
    #[test]
    fn tran_scheme_reproduces_its_measured_values_and_stays_below_ours() {
        for (sets, measured) in [(&[][..], 71.288), (&["power.p_wpt_w=\"30 dBW\""][..], 34.254)] {
            let m = model(sets);
            let tran = solve(&m, &BcdOptions::tran()).unwrap();
            check_run(&tran, &m);
            assert_eq!((tran.start_index, tran.stop_reason), (0, BcdStop::Converged));
            let mbit = tran.report.delivered_mbit;
            assert!((mbit - measured).abs() <= 0.01 * measured, "{sets:?}: {mbit:.3} Mbit, measured {measured}");
            let ours = solve(&m, &BcdOptions::default()).unwrap().report.delivered_mbit;
            assert!(mbit < ours, "{sets:?}: Tran's {mbit:.3} Mbit is not below ours {ours:.3}");
        }
        let t = BcdOptions::tran();
        assert!(!t.joint_delta && !t.lp_rescore && !t.multi_start);
        assert_eq!(BcdOptions { joint_delta: true, lp_rescore: true, multi_start: true, ..t }, BcdOptions::default());
    }

    #[test]
    fn polish_never_loses_and_repairs_an_infeasible_start() {
        let m = model(&["power.p_wpt_w=\"30 dBW\""]);
        // The straight path at δ = 0.5 violates the energy constraint at 30 dBW.
        let start = m.straight_solution(0.5);
        assert!(!m.fitness_of(&start).feasible);
        let o = polish(&m, &start, &BcdOptions::default()).unwrap();
        assert!(o.feasibility_iterations >= 1);
        check_run(&o, &m);
        // Polishing a BCD result keeps (at least) its value.
        let again = polish(&m, &o.solution, &BcdOptions { max_iterations: 3, ..BcdOptions::default() }).unwrap();
        assert!(again.report.delivered_bits >= o.report.delivered_bits);
        check_run(&again, &m);
    }

    #[test]
    fn errors_name_the_field() {
        let m = model(&[]);
        let e = solve(&m, &BcdOptions { tolerance: -1.0, ..BcdOptions::default() }).unwrap_err();
        assert!(e.to_string().contains("tolerance"), "{e}");
        let mut bad = m.straight_solution(0.5);
        bad.delta.pop();
        assert!(matches!(polish(&m, &bad, &BcdOptions::default()), Err(BcdError::Start(_))));
        // An impossible demand: the feasibility phase gives up and says why.
        let m = model(&["link.demand_bits=1e10"]);
        let e = solve(&m, &BcdOptions { feasibility_iterations: 3, ..BcdOptions::default() }).unwrap_err();
        assert!(matches!(e, BcdError::Infeasible { .. }), "{e}");
        assert!(e.to_string().contains("demand"), "{e}");
    }

    #[test]
    fn a_feasibility_phase_that_stalls_gives_up_before_its_round_limit() {
        // At 20 dBW nothing is feasible; the violation stops falling after 4 rounds.
        let m = model(&["power.p_wpt_w=\"20 dBW\""]);
        let options = BcdOptions { multi_start: false, feasibility_iterations: 10, ..BcdOptions::default() };
        let rounds = |patience| match solve(&m, &BcdOptions { feasibility_patience: patience, ..options }) {
            Err(BcdError::Infeasible { rounds, .. }) => rounds,
            other => panic!("{other:?}"),
        };
        let patient = rounds(3);
        assert!((3..10).contains(&patient), "gave up after {patient} rounds");
        assert_eq!(rounds(0), 10, "without patience, the round limit");
    }

    #[test]
    fn options_and_outcome_serialize() {
        let o: BcdOptions = serde_json::from_str(r#"{"tolerance": 1e-3}"#).unwrap();
        assert_eq!(o, BcdOptions { tolerance: 1e-3, ..BcdOptions::default() });
        assert!(serde_json::from_str::<BcdOptions>(r#"{"nope": 1}"#).is_err());
        let m = model(&["time.flight_s=5.0", "link.demand_bits=5e6"]);
        let out = solve(&m, &BcdOptions { max_iterations: 2, ..BcdOptions::default() }).unwrap();
        let text = serde_json::to_string(&out).unwrap();
        let back: BcdOutcome = serde_json::from_str(&text).unwrap();
        assert_eq!(back.solution, out.solution);
        assert_eq!(back.history.len(), out.history.len());
    }

    #[test]
    fn visit_paths_hover_above_the_nodes_within_the_speed_limit() {
        for (p_wpt, hover_at_gbs) in [("40 dBW", 2..=6), ("30 dBW", 12..=24)] {
            let m = model(&[&format!("power.p_wpt_w=\"{p_wpt}\"")]);
            for order in [VisitOrder::GbsFirst, VisitOrder::UserFirst] {
                let s = visit_path(&m, order, 0.5).unwrap();
                assert!(m.check_solution(&s).is_ok());
                assert!(m.fitness_of(&s).slack.speed >= 0.0, "{order:?}: too fast");
                let at = |node: [f64; 2]| s.waypoints.iter().filter(|w| **w == node).count();
                let g = &m.scenario().geometry;
                // The energy balance puts a few slots above ψ_s at 40 dBW, half the flight at 30.
                assert!(
                    hover_at_gbs.contains(&at([g.gbs[0], g.gbs[1]])),
                    "{p_wpt} {order:?}: {} at the GBS",
                    at([g.gbs[0], g.gbs[1]])
                );
                assert!(at([g.user[0], g.user[1]]) >= 10, "{p_wpt} {order:?}");
            }
        }
        // Legs longer than the flight: no such path.
        assert!(visit_path(&model(&["time.flight_s=1.0"]), VisitOrder::GbsFirst, 0.5).is_none());
        assert_eq!(starts(&model(&[]), 0.5).len(), 2);
    }

    #[test]
    fn multi_start_is_never_worse_than_the_v_alone() {
        let m = model(&["time.flight_s=8.0", "link.demand_bits=5e6"]);
        let v = solve(&m, &BcdOptions { multi_start: false, ..BcdOptions::default() }).unwrap();
        let all = solve(&m, &BcdOptions::default()).unwrap();
        check_run(&all, &m);
        assert!(all.report.delivered_bits >= v.report.delivered_bits);
        assert_eq!(v.start_index, 0);
    }

    #[test]
    fn v_shape_passes_the_midpoint() {
        let m = model(&[]);
        let s = v_shape(&m, 0.5);
        assert!(m.check_solution(&s).is_ok());
        assert_eq!(s.waypoints[20], [10.0, 0.0]);
        assert!(m.fitness_of(&s).slack.speed > 0.0);
    }

    #[test]
    fn a_polish_within_a_budget_keeps_the_feasible_plan_it_reached() {
        // Given up after `calls` questions (before the start, before each outer
        // iteration and each SCA step): a feasible plan no worse than its start and no
        // better than the whole polish, one outer iteration in, cut inside its trajectory
        // block; given up at once: nothing.
        let m = model(&[]);
        let options = BcdOptions::default();
        let start = v_shape(&m, 0.5);
        let within = |calls: u32| {
            let asked = std::cell::Cell::new(0);
            let give_up = || {
                asked.set(asked.get() + 1);
                asked.get() > calls
            };
            polish_within(&m, &start, &options, &give_up).unwrap().unwrap()
        };
        let whole = polish(&m, &start, &options).unwrap();
        let cut = within(3);
        assert!(cut.report.feasible && cut.iterations == 1, "{} iterations", cut.iterations);
        assert_eq!(cut.history.last().unwrap().sca_accepted + cut.history.last().unwrap().sca_rejected, 1);
        assert!(cut.report.delivered_bits >= m.fitness_of(&start).delivered_bits);
        assert!(cut.report.delivered_bits <= whole.report.delivered_bits);
        assert!(whole.iterations > 1 && whole.history.windows(2).all(|w| w[0].time_s <= w[1].time_s));
        assert!(polish_within(&m, &start, &options, &|| true).unwrap().is_none());
    }
}
