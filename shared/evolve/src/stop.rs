//! Composable stop criteria and the tracker that applies them, usable for one
//! island and, by a coordinator, for the global stop of an archipelago.
//!
//! The tracker follows the [`Score`] of the best solution (an island's
//! [`best_score`](crate::Island::best_score); a plain `f64` converts into a
//! feasible score) and stops at the first criterion
//! met, checked in this order: target, evaluation budget, wall-time budget,
//! maximum generations, stagnation, stall.
//!
//! **Stall** is stagnation measured in wall time and scaled to the run: it stops once
//! the last `stall` share of the elapsed time raised the best by no more than
//! `stall_tol` (relative). A run that found its best at 3 s stops at 4 s with
//! `stall = 0.25`, one that found it at 30 s at 40 s: the wait grows with what the
//! search has shown it needs, while a fixed number of generations would mean
//! milliseconds on a fast island and minutes on a slow one. It depends on timing, so
//! a run that must be reproducible (`--sync`) leaves it off.

use std::fmt;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::problem::Score;

/// When to stop. Defaults are the seed's: 6000 generations at most, or 200
/// generations without improvement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StopCriteria {
    /// Stop once this many generations are done.
    pub max_generations: u64,
    /// Stop after this many consecutive generations without improvement; 0 disables.
    pub stagnation: u64,
    /// An improvement must lower the best by more than `rel_tol × |best|` (or turn
    /// it feasible).
    pub rel_tol: f64,
    /// Stop once the best is feasible and at or below this value.
    pub target: Option<f64>,
    /// Stop once this much wall time has passed (serialized as seconds).
    #[serde(with = "opt_secs")]
    pub time_limit: Option<Duration>,
    /// Stop once this many evaluations are done.
    pub max_evaluations: Option<u64>,
    /// Stop once the last `stall` share of the elapsed time (0 to 1) brought no
    /// improvement of more than `stall_tol × |best|`; 0 disables.
    pub stall: f64,
    /// The relative improvement the stall rule counts.
    pub stall_tol: f64,
    /// No stop for lack of progress (stagnation, stall) before this many generations.
    pub min_generations: u64,
}

impl Default for StopCriteria {
    fn default() -> Self {
        Self {
            max_generations: 6000,
            stagnation: 200,
            rel_tol: 1e-6,
            target: None,
            time_limit: None,
            max_evaluations: None,
            stall: 0.0,
            stall_tol: 1e-5,
            min_generations: 0,
        }
    }
}

/// Why a run stopped. Its one written form is its [`Display`](fmt::Display) sentence
/// (`result.json`'s `stop_reason`, the experiments' `runs.csv`).
#[derive(Debug, Clone, PartialEq)]
pub enum StopReason {
    /// The best reached the target.
    Target {
        /// The target.
        target: f64,
        /// The best when it was reached.
        best: f64,
        /// At which generation.
        generation: u64,
    },
    /// The evaluation budget is spent.
    MaxEvaluations {
        /// Evaluations done.
        evaluations: u64,
    },
    /// The wall-time budget is spent.
    TimeLimit {
        /// Seconds elapsed.
        elapsed_s: f64,
    },
    /// The generation budget is spent.
    MaxGenerations {
        /// Generations done.
        generations: u64,
    },
    /// No improvement over the last share of the run's time.
    Stall {
        /// Seconds elapsed.
        elapsed_s: f64,
        /// When the best last improved by more than the tolerance.
        last_improvement_s: f64,
    },
    /// No improvement for the configured number of generations.
    Stagnation {
        /// Generations since the last improvement.
        generations: u64,
        /// The generation of the last improvement.
        last_improvement: u64,
    },
    /// The caller asked for the stop (a signal, a callback): the best so far is the
    /// answer.
    Interrupted,
}

impl StopReason {
    /// The sentence of a stop of a problem that maximizes by minimizing the negated
    /// objective (the UAV problem minimizes −Mbit): the target and the best are written in
    /// the maximized objective's sign, as the user gave the target.
    pub fn of_maximization(&self) -> String {
        match self {
            Self::Target { target, best, generation } => {
                Self::Target { target: -target, best: -best, generation: *generation }.to_string()
            }
            other => other.to_string(),
        }
    }
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Target { target, best, generation } => {
                write!(f, "target {target} reached (best {best}) at generation {generation}")
            }
            Self::MaxEvaluations { evaluations } => write!(f, "evaluation budget spent ({evaluations} evaluations)"),
            Self::TimeLimit { elapsed_s } => write!(f, "time limit reached after {elapsed_s:.3} s"),
            Self::MaxGenerations { generations } => write!(f, "maximum of {generations} generations reached"),
            Self::Stagnation { generations, last_improvement } => {
                write!(f, "no improvement for {generations} generations (last at generation {last_improvement})")
            }
            Self::Stall { elapsed_s, last_improvement_s } => write!(
                f,
                "no improvement since {last_improvement_s:.3} s, {:.0} % of the run's {elapsed_s:.3} s",
                100.0 * (elapsed_s - last_improvement_s) / elapsed_s
            ),
            Self::Interrupted => f.write_str("interrupted"),
        }
    }
}

/// Applies [`StopCriteria`] to a stream of observations. Serializable, so a
/// checkpoint can carry it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StopTracker {
    criteria: StopCriteria,
    /// Best finite score seen so far that counted as an improvement.
    reference: Option<Score>,
    /// Generation of the last improvement (or of the first observation).
    last_improvement: Option<u64>,
    /// The stall rule's: the best that counted as an improvement by `stall_tol`, and
    /// the elapsed seconds when it was seen.
    #[serde(default)]
    stall_reference: Option<(Score, f64)>,
}

impl StopTracker {
    /// A tracker that has seen nothing yet.
    pub fn new(criteria: StopCriteria) -> Self {
        Self { criteria, reference: None, last_improvement: None, stall_reference: None }
    }

    /// The criteria applied.
    pub fn criteria(&self) -> &StopCriteria {
        &self.criteria
    }

    /// The best score that counted as an improvement, if any finite one was seen.
    pub fn best(&self) -> Option<Score> {
        self.reference
    }

    /// When the stall rule would stop the run if nothing improves (elapsed time), once
    /// the generations it waits for are done.
    pub fn stall_due(&self, generation: u64) -> Option<Duration> {
        let (_, at) = self.stall_reference?;
        self.stall_judges(generation)
            .then(|| Duration::try_from_secs_f64(at / (1.0 - self.criteria.stall)).ok())
            .flatten()
    }

    /// Whether the stall rule is on and judges the run after `generation` generations
    /// (from `min_generations` and [`STALL_MIN_GENERATIONS`] on).
    fn stall_judges(&self, generation: u64) -> bool {
        let c = &self.criteria;
        c.stall > 0.0 && generation >= c.min_generations.max(STALL_MIN_GENERATIONS)
    }

    /// Records the state after `generation` completed generations (0 for the
    /// initial population) and says whether to stop. `best` is the score of the
    /// best solution; a non-finite value never counts as an improvement.
    pub fn observe(
        &mut self,
        generation: u64,
        best: impl Into<Score>,
        evaluations: u64,
        elapsed: Duration,
    ) -> Option<StopReason> {
        let best: Score = best.into();
        let c = &self.criteria;
        let improved = best.value.is_finite() && self.reference.is_none_or(|r| best.improves_on(r, c.rel_tol));
        if improved {
            self.reference = Some(best);
        }
        if improved || self.last_improvement.is_none() {
            self.last_improvement = Some(generation);
        }
        let last = self.last_improvement.unwrap_or(generation);
        let now = elapsed.as_secs_f64();
        if best.value.is_finite() && self.stall_reference.is_none_or(|(r, _)| best.improves_on(r, c.stall_tol)) {
            self.stall_reference = Some((best, now));
        }

        if let Some(target) = c.target
            && !best.infeasible
            && best.value <= target
        {
            return Some(StopReason::Target { target, best: best.value, generation });
        }
        if let Some(max) = c.max_evaluations
            && evaluations >= max
        {
            return Some(StopReason::MaxEvaluations { evaluations });
        }
        if let Some(limit) = c.time_limit
            && elapsed >= limit
        {
            return Some(StopReason::TimeLimit { elapsed_s: elapsed.as_secs_f64() });
        }
        if generation >= c.max_generations {
            return Some(StopReason::MaxGenerations { generations: generation });
        }
        if generation < c.min_generations {
            return None;
        }
        let since = generation.saturating_sub(last);
        if c.stagnation > 0 && since >= c.stagnation {
            return Some(StopReason::Stagnation { generations: since, last_improvement: last });
        }
        if let Some((_, at)) = self.stall_reference
            && self.stall_judges(generation)
            && now > 0.0
            && now - at >= c.stall * now
        {
            return Some(StopReason::Stall { elapsed_s: now, last_improvement_s: at });
        }
        None
    }
}

/// The stall rule judges a run's time from this many generations on: before, a pause
/// of a few milliseconds between two reports is no evidence that the run is done.
pub const STALL_MIN_GENERATIONS: u64 = 20;

/// Serializes an optional duration as seconds (a float), which reads well in
/// TOML and JSON.
mod opt_secs {
    use std::time::Duration;

    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(d: &Option<Duration>, s: S) -> Result<S::Ok, S::Error> {
        match d {
            Some(d) => s.serialize_some(&d.as_secs_f64()),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Duration>, D::Error> {
        Option::<f64>::deserialize(d)?
            .map(|s| Duration::try_from_secs_f64(s).map_err(serde::de::Error::custom))
            .transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NO_TIME: Duration = Duration::ZERO;

    fn run_constant(criteria: StopCriteria, value: f64) -> (u64, StopReason) {
        let mut t = StopTracker::new(criteria);
        for g in 0.. {
            if let Some(r) = t.observe(g, value, g * 100, NO_TIME) {
                return (g, r);
            }
        }
        unreachable!()
    }

    #[test]
    fn stagnation_stops_exactly_at_the_configured_count() {
        let c = StopCriteria { stagnation: 200, ..Default::default() };
        let (g, r) = run_constant(c, -5.0);
        assert_eq!(g, 200);
        assert_eq!(r, StopReason::Stagnation { generations: 200, last_improvement: 0 });

        // Improvements reset the count; one below the tolerance does not.
        let mut t = StopTracker::new(StopCriteria { stagnation: 10, rel_tol: 1e-3, ..Default::default() });
        assert_eq!(t.observe(0, -100.0, 0, NO_TIME), None);
        assert_eq!(t.observe(5, -101.0, 0, NO_TIME), None); // improvement at 5
        assert_eq!(t.observe(10, -101.05, 0, NO_TIME), None); // 0.05 < 0.101: no improvement
        assert_eq!(t.observe(14, -101.05, 0, NO_TIME), None);
        assert_eq!(
            t.observe(15, -101.05, 0, NO_TIME),
            Some(StopReason::Stagnation { generations: 10, last_improvement: 5 })
        );
    }

    #[test]
    fn max_generations_stops_at_the_budget() {
        let c = StopCriteria { max_generations: 37, stagnation: 0, ..Default::default() };
        let (g, r) = run_constant(c, 1.0);
        assert_eq!((g, r), (37, StopReason::MaxGenerations { generations: 37 }));
    }

    #[test]
    fn a_maximizations_target_is_written_in_its_sign() {
        let r = StopReason::Target { target: -70.0, best: -70.5, generation: 3 };
        assert_eq!(r.of_maximization(), "target 70 reached (best 70.5) at generation 3");
        assert_eq!(r.to_string(), "target -70 reached (best -70.5) at generation 3");
        assert_eq!(StopReason::Interrupted.of_maximization(), "interrupted");
    }

    #[test]
    fn target_evaluations_and_time() {
        let mut t = StopTracker::new(StopCriteria { target: Some(-70.0), ..Default::default() });
        assert_eq!(t.observe(0, -69.0, 0, NO_TIME), None);
        assert!(matches!(t.observe(1, -70.0, 0, NO_TIME), Some(StopReason::Target { generation: 1, .. })));

        let c = StopCriteria { max_evaluations: Some(1000), ..Default::default() };
        let (g, r) = run_constant(c, 1.0);
        assert_eq!((g, r), (10, StopReason::MaxEvaluations { evaluations: 1000 }));

        let mut t = StopTracker::new(StopCriteria { time_limit: Some(Duration::from_secs(2)), ..Default::default() });
        assert_eq!(t.observe(0, 1.0, 0, Duration::from_millis(1999)), None);
        let r = t.observe(1, 1.0, 0, Duration::from_secs(2)).unwrap();
        assert!(r.to_string().contains("time limit"), "{r}");
    }

    #[test]
    fn infeasible_progress_counts_and_non_finite_never_improves() {
        let infeasible = |v| Score { infeasible: true, value: v };
        let mut t = StopTracker::new(StopCriteria { stagnation: 3, target: Some(-100.0), ..Default::default() });
        assert_eq!(t.observe(0, f64::INFINITY, 0, NO_TIME), None);
        assert_eq!(t.observe(2, infeasible(0.5), 0, NO_TIME), None);
        assert_eq!(t.observe(4, infeasible(0.2), 0, NO_TIME), None, "less violation is progress");
        assert_eq!(t.observe(6, infeasible(0.1), 0, NO_TIME), None, "an infeasible score never meets the target");
        assert_eq!(t.observe(7, -1.0, 0, NO_TIME), None, "feasibility is progress");
        assert_eq!(t.best(), Some(Score::feasible(-1.0)));
        assert_eq!(t.observe(9, f64::INFINITY, 0, NO_TIME), None);
        assert!(t.observe(10, f64::NAN, 0, NO_TIME).is_some());
    }

    #[test]
    fn stall_stops_once_the_last_share_of_the_time_brought_nothing() {
        let secs = Duration::from_secs_f64;
        const G: u64 = STALL_MIN_GENERATIONS;
        let c =
            StopCriteria { stall: 0.25, stall_tol: 1e-3, stagnation: 0, min_generations: G + 3, ..Default::default() };
        let mut t = StopTracker::new(c);
        assert_eq!(t.observe(G, -100.0, 0, secs(0.1)), None);
        assert_eq!(t.observe(G + 1, -110.0, 0, secs(3.0)), None, "an improvement at 3 s");
        assert_eq!(t.observe(G + 2, -110.0, 0, secs(10.0)), None, "not before min_generations");
        assert_eq!(t.observe(G + 3, -110.05, 0, secs(3.9)), None, "3.9 − 3 < 0.25 × 3.9; below stall_tol");
        assert_eq!(
            t.observe(G + 4, -110.05, 0, secs(4.0)),
            Some(StopReason::Stall { elapsed_s: 4.0, last_improvement_s: 3.0 }),
            "the last quarter of 4 s brought 0.05 < 1e-3 × 110"
        );
        let r = t.observe(G + 5, -110.05, 0, secs(4.0)).unwrap().to_string();
        assert!(r.contains("since 3.000 s") && r.contains("25 %"), "{r}");
        // An improvement moves the reference; without the rule nothing stops.
        let mut t = StopTracker::new(StopCriteria { stall: 0.25, stagnation: 0, ..Default::default() });
        assert_eq!(t.observe(G, -100.0, 0, secs(3.0)), None);
        assert_eq!(t.observe(G + 1, -101.0, 0, secs(3.9)), None);
        assert_eq!(t.observe(G + 2, -101.0, 0, secs(5.1)), None);
        assert!(t.observe(G + 3, -101.0, 0, secs(5.2)).is_some());
        // The first generations come milliseconds apart: a pause between two of them is
        // no stall, whatever share of the run's time it is.
        let mut t = StopTracker::new(StopCriteria { stall: 0.25, stagnation: 0, ..Default::default() });
        assert_eq!(t.observe(0, -100.0, 0, secs(0.0001)), None);
        assert_eq!(t.observe(1, -100.0, 0, secs(0.001)), None, "before {G} generations");
        assert_eq!(t.stall_due(1), None);
        assert_eq!(t.stall_due(G), Some(secs(0.0001 / 0.75)));
        let mut t = StopTracker::new(StopCriteria { stagnation: 0, ..Default::default() });
        assert_eq!(t.observe(0, -100.0, 0, secs(0.1)), None);
        assert_eq!(t.observe(1, -100.0, 0, secs(1000.0)), None, "stall is off by default");
    }

    #[test]
    fn criteria_serialize() {
        let c = StopCriteria { time_limit: Some(Duration::from_millis(1500)), ..Default::default() };
        let json = serde_json::to_string(&c).unwrap();
        assert!(json.contains("\"time_limit\":1.5"), "{json}");
        assert_eq!(serde_json::from_str::<StopCriteria>(&json).unwrap(), c);
        assert_eq!(serde_json::from_str::<StopCriteria>("{}").unwrap(), StopCriteria::default());
        let config = bincode::config::standard();
        let bytes = bincode::serde::encode_to_vec(&c, config).unwrap();
        assert_eq!(bincode::serde::decode_from_slice::<StopCriteria, _>(&bytes, config).unwrap().0, c);
    }
}
