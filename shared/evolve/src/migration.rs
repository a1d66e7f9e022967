//! Migration policies of the island model, each a small pure piece (after pagmo2's
//! `s_policy`, `r_policy` and `topology`; F. Biscani, D. Izzo, "A parallel global
//! multiobjective framework for optimization: pagmo", JOSS 5(53), 2020,
//! doi 10.21105/joss.02338):
//!
//! - [`Selection`]: which members of an island emigrate;
//! - [`Replacement`]: which residents the immigrants replace;
//! - [`Topology`]: who sends to whom.
//!
//! None of them knows about processes or transport. Selection and replacement work
//! on slices of evaluations and return indices; the island applies them.

use std::fmt;
use std::str::FromStr;

use rand::RngCore;
use rand::seq::index::sample;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::problem::{ConstraintHandling, Evaluation};

/// How emigrants are chosen from an island's members.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Selection {
    /// The k best members.
    #[default]
    Best,
    /// k distinct members drawn uniformly.
    Random,
    /// k tournaments of `size` distinct members each among those not yet chosen;
    /// each tournament's best emigrates.
    Tournament {
        /// Members per tournament (at least 1).
        size: usize,
    },
}

impl Selection {
    /// Indices of up to `k` distinct members of `members` to send (fewer only when
    /// the island has fewer members), best first for [`Selection::Best`].
    pub fn select(
        self,
        members: &[Evaluation],
        k: usize,
        handling: ConstraintHandling,
        rng: &mut dyn RngCore,
    ) -> Vec<usize> {
        let n = members.len();
        let k = k.min(n);
        match self {
            Self::Best => ranked(members, handling).into_iter().take(k).collect(),
            Self::Random => sample(rng, n, k).into_vec(),
            Self::Tournament { size } => {
                let mut pool: Vec<usize> = (0..n).collect();
                let mut chosen = Vec::with_capacity(k);
                for _ in 0..k {
                    let entrants = sample(rng, pool.len(), size.clamp(1, pool.len()));
                    let winner = entrants
                        .iter()
                        .min_by(|&a, &b| handling.compare(&members[pool[a]], &members[pool[b]]).then(a.cmp(&b)))
                        .expect("a tournament has at least one entrant");
                    chosen.push(pool.swap_remove(winner));
                }
                chosen
            }
        }
    }
}

/// Member indices sorted best first (ties by index, so the order is deterministic).
fn ranked(members: &[Evaluation], handling: ConstraintHandling) -> Vec<usize> {
    let mut order: Vec<usize> = (0..members.len()).collect();
    order.sort_by(|&a, &b| handling.compare(&members[a], &members[b]));
    order
}

/// How immigrants take the place of residents.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Replacement {
    /// The best immigrant replaces the worst resident, the second best the second
    /// worst, and so on, unconditionally.
    Worst,
    /// Each immigrant replaces a distinct resident drawn uniformly, unconditionally.
    Random,
    /// As `Worst`, but an immigrant only enters if it is strictly better than the
    /// resident it would replace.
    #[default]
    Fair,
}

/// The outcome of planning a replacement.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ReplacementPlan {
    /// `(resident slot, immigrant index)` pairs to apply, in order.
    pub moves: Vec<(usize, usize)>,
    /// Immigrants that do not enter (not better than their resident under `Fair`, or
    /// more immigrants than residents).
    pub declined: usize,
}

impl Replacement {
    /// Plans which residents the `immigrants` replace.
    pub fn plan(
        self,
        residents: &[Evaluation],
        immigrants: &[Evaluation],
        handling: ConstraintHandling,
        rng: &mut dyn RngCore,
    ) -> ReplacementPlan {
        let m = immigrants.len().min(residents.len());
        let declined_excess = immigrants.len() - m;
        let best_immigrants = ranked(immigrants, handling);
        let moves: Vec<(usize, usize)> = match self {
            Self::Random => sample(rng, residents.len(), m).into_iter().zip(0..m).collect(),
            Self::Worst | Self::Fair => {
                let worst_residents = ranked(residents, handling).into_iter().rev();
                worst_residents
                    .zip(best_immigrants.iter().copied().take(m))
                    .filter(|&(r, i)| self == Self::Worst || handling.better(&immigrants[i], &residents[r]))
                    .collect()
            }
        };
        let declined = declined_excess + (m - moves.len());
        ReplacementPlan { moves, declined }
    }
}

/// Who sends migrants to whom among `n` islands numbered `0..n`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Topology {
    /// i → i + 1 (mod n).
    #[default]
    Ring,
    /// i → i ± 1 (mod n).
    BidirectionalRing,
    /// Everyone → everyone else.
    FullyConnected,
    /// Island 0 is the hub: 0 → every other island, every other island → 0.
    Star,
    /// No migration.
    None,
    /// Explicit directed edges `(from, to)`.
    Edges(Vec<(usize, usize)>),
}

/// Why a topology string or edge list is not acceptable.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum TopologyError {
    /// The string names no topology and is not an edge list.
    #[error("unknown topology {0:?}: expected ring, bi-ring, full, star, none, or an edge list like \"0-1,1-2\"")]
    Unknown(String),
    /// An edge of an edge list is not `from-to` with two island numbers.
    #[error("topology edge {edge:?} is not of the form FROM-TO with two island numbers")]
    BadEdge {
        /// The offending piece of the string.
        edge: String,
    },
    /// An edge connects an island to itself.
    #[error("topology edge {0}-{0} connects an island to itself")]
    SelfLoop(usize),
    /// An edge names an island that does not exist.
    #[error("topology edge {from}-{to} names island {bad}, but there are only {n} islands (0..{n})")]
    OutOfRange {
        /// Edge start.
        from: usize,
        /// Edge end.
        to: usize,
        /// The island number out of range.
        bad: usize,
        /// Number of islands.
        n: usize,
    },
}

impl Topology {
    /// The islands `from` sends to, ascending, never `from` itself.
    pub fn targets(&self, from: usize, n: usize) -> Vec<usize> {
        self.neighbours(from, n, true)
    }

    /// The islands that send to `to`, ascending, never `to` itself.
    pub fn sources(&self, to: usize, n: usize) -> Vec<usize> {
        self.neighbours(to, n, false)
    }

    /// Checks that an edge list fits `n` islands (the named topologies always do).
    pub fn validate(&self, n: usize) -> Result<(), TopologyError> {
        if let Self::Edges(edges) = self {
            for &(from, to) in edges {
                if let Some(bad) = [from, to].into_iter().find(|&i| i >= n) {
                    return Err(TopologyError::OutOfRange { from, to, bad, n });
                }
            }
        }
        Ok(())
    }

    /// One definition for both directions: `outgoing` asks for targets of `i`,
    /// otherwise for sources of `i`.
    fn neighbours(&self, i: usize, n: usize, outgoing: bool) -> Vec<usize> {
        if i >= n {
            return Vec::new();
        }
        let mut out: Vec<usize> = match self {
            Self::None => Vec::new(),
            Self::Ring if outgoing => vec![(i + 1) % n],
            Self::Ring => vec![(i + n - 1) % n],
            Self::BidirectionalRing => vec![(i + 1) % n, (i + n - 1) % n],
            Self::FullyConnected => (0..n).collect(),
            Self::Star if i == 0 => (1..n).collect(),
            Self::Star => vec![0],
            Self::Edges(edges) => edges
                .iter()
                .filter_map(|&(f, t)| match outgoing {
                    true if f == i => Some(t),
                    false if t == i => Some(f),
                    _ => None,
                })
                .filter(|&j| j < n)
                .collect(),
        };
        out.retain(|&j| j != i);
        out.sort_unstable();
        out.dedup();
        out
    }
}

impl fmt::Display for Topology {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Ring => f.write_str("ring"),
            Self::BidirectionalRing => f.write_str("bi-ring"),
            Self::FullyConnected => f.write_str("full"),
            Self::Star => f.write_str("star"),
            Self::None => f.write_str("none"),
            Self::Edges(edges) => {
                let parts: Vec<String> = edges.iter().map(|(a, b)| format!("{a}-{b}")).collect();
                f.write_str(&parts.join(","))
            }
        }
    }
}

impl FromStr for Topology {
    type Err = TopologyError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        Ok(match t.to_ascii_lowercase().as_str() {
            "ring" => Self::Ring,
            "bi-ring" | "biring" | "bidirectional-ring" | "bidirectional_ring" => Self::BidirectionalRing,
            "full" | "fully-connected" | "fully_connected" | "complete" => Self::FullyConnected,
            "star" => Self::Star,
            "none" => Self::None,
            _ if t.chars().next().is_some_and(|c| c.is_ascii_digit()) => {
                let edges = t
                    .split(',')
                    .map(|e| {
                        let bad = || TopologyError::BadEdge { edge: e.trim().to_string() };
                        let (a, b) = e.split_once('-').ok_or_else(bad)?;
                        let a: usize = a.trim().parse().map_err(|_| bad())?;
                        let b: usize = b.trim().parse().map_err(|_| bad())?;
                        if a == b {
                            return Err(TopologyError::SelfLoop(a));
                        }
                        Ok((a, b))
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                Self::Edges(edges)
            }
            _ => return Err(TopologyError::Unknown(t.to_string())),
        })
    }
}

impl TryFrom<String> for Topology {
    type Error = TopologyError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<Topology> for String {
    fn from(t: Topology) -> Self {
        t.to_string()
    }
}

/// Why a selection or replacement policy string is not acceptable.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("unknown {kind} policy {value:?}: expected {expected}")]
pub struct PolicyParseError {
    kind: &'static str,
    value: String,
    expected: &'static str,
}

impl FromStr for Selection {
    type Err = PolicyParseError;

    /// `best`, `random`, `tournament` (size 2) or `tournament:SIZE`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = || PolicyParseError {
            kind: "emigrant selection",
            value: s.to_string(),
            expected: "best, random, tournament or tournament:SIZE",
        };
        let t = s.trim().to_ascii_lowercase();
        match t.split_once(':') {
            None if t == "best" => Ok(Self::Best),
            None if t == "random" => Ok(Self::Random),
            None if t == "tournament" => Ok(Self::Tournament { size: 2 }),
            Some(("tournament", n)) => match n.trim().parse() {
                Ok(size) if size >= 1 => Ok(Self::Tournament { size }),
                _ => Err(err()),
            },
            _ => Err(err()),
        }
    }
}

impl FromStr for Replacement {
    type Err = PolicyParseError;

    /// `worst`, `random` or `fair`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "worst" => Ok(Self::Worst),
            "random" => Ok(Self::Random),
            "fair" => Ok(Self::Fair),
            _ => Err(PolicyParseError {
                kind: "immigrant replacement",
                value: s.to_string(),
                expected: "worst, random or fair",
            }),
        }
    }
}

/// How the islands of a run exchange migrants: the same settings in a worker plan,
/// the coordinator's configuration and the in-process archipelago.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Migration {
    /// Who sends migrants to whom.
    pub topology: Topology,
    /// Generations between migrations (one epoch).
    pub interval: u64,
    /// Migrants per batch (k).
    pub migrants: u32,
    /// Which members emigrate.
    pub selection: Selection,
    /// Which residents immigrants replace.
    pub replacement: Replacement,
    /// Synchronous migration (epoch barrier) instead of asynchronous.
    pub sync: bool,
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_pcg::Pcg64;

    fn evs(objectives: &[f64]) -> Vec<Evaluation> {
        objectives.iter().map(|&o| Evaluation::unconstrained(o)).collect()
    }

    const H: ConstraintHandling = ConstraintHandling::Paper;

    #[test]
    fn ring_of_four_sends_around() {
        let t = Topology::Ring;
        for (from, to) in [(0, 1), (1, 2), (2, 3), (3, 0)] {
            assert_eq!(t.targets(from, 4), vec![to]);
            assert_eq!(t.sources(to, 4), vec![from]);
        }
        assert!(t.targets(0, 1).is_empty(), "a lone island sends to nobody");
    }

    #[test]
    fn bidirectional_ring_full_star_none() {
        assert_eq!(Topology::BidirectionalRing.targets(0, 4), vec![1, 3]);
        assert_eq!(Topology::BidirectionalRing.sources(2, 4), vec![1, 3]);
        assert_eq!(Topology::BidirectionalRing.targets(0, 2), vec![1]);
        assert_eq!(Topology::FullyConnected.targets(2, 4), vec![0, 1, 3]);
        assert_eq!(Topology::FullyConnected.sources(2, 4), vec![0, 1, 3]);
        assert_eq!(Topology::Star.targets(0, 4), vec![1, 2, 3]);
        assert_eq!(Topology::Star.targets(3, 4), vec![0]);
        assert_eq!(Topology::Star.sources(0, 4), vec![1, 2, 3]);
        assert_eq!(Topology::Star.sources(2, 4), vec![0]);
        assert!(Topology::None.targets(0, 4).is_empty());
        assert!(Topology::Ring.targets(7, 4).is_empty());
    }

    #[test]
    fn edge_lists_parse_and_answer_both_ways() {
        let t: Topology = "0-1, 1-2,0-2".parse().unwrap();
        assert_eq!(t, Topology::Edges(vec![(0, 1), (1, 2), (0, 2)]));
        assert_eq!(t.targets(0, 3), vec![1, 2]);
        assert_eq!(t.sources(2, 3), vec![0, 1]);
        assert!(t.targets(2, 3).is_empty());
        assert!(t.validate(3).is_ok());
        assert_eq!(t.validate(2), Err(TopologyError::OutOfRange { from: 1, to: 2, bad: 2, n: 2 }));
    }

    #[test]
    fn topology_strings_round_trip_and_errors_are_clear() {
        for s in ["ring", "bi-ring", "full", "star", "none", "0-1,1-2"] {
            let t: Topology = s.parse().unwrap();
            assert_eq!(t.to_string(), s);
            let json = serde_json::to_string(&t).unwrap();
            assert_eq!(serde_json::from_str::<Topology>(&json).unwrap(), t);
        }
        assert!(matches!("torus".parse::<Topology>(), Err(TopologyError::Unknown(_))));
        let e = "0-1,1x2".parse::<Topology>().unwrap_err();
        assert_eq!(e, TopologyError::BadEdge { edge: "1x2".into() });
        assert!(e.to_string().contains("FROM-TO"));
        assert_eq!("3-3".parse::<Topology>(), Err(TopologyError::SelfLoop(3)));
        assert!(serde_json::from_str::<Topology>("\"mesh\"").is_err());
    }

    #[test]
    fn best_selection_takes_the_k_best() {
        let m = evs(&[5.0, 1.0, 3.0, 0.5, 9.0]);
        let mut rng = Pcg64::seed_from_u64(0);
        assert_eq!(Selection::Best.select(&m, 3, H, &mut rng), vec![3, 1, 2]);
        assert_eq!(Selection::Best.select(&m, 10, H, &mut rng).len(), 5);
    }

    #[test]
    fn random_selection_is_distinct_and_covers_everyone() {
        let m = evs(&[0.0; 10]);
        let mut rng = Pcg64::seed_from_u64(1);
        let mut seen = [0usize; 10];
        for _ in 0..1000 {
            let mut s = Selection::Random.select(&m, 3, H, &mut rng);
            s.sort_unstable();
            s.dedup();
            assert_eq!(s.len(), 3);
            for i in s {
                seen[i] += 1;
            }
        }
        // Each member is expected 300 times.
        assert!(seen.iter().all(|&c| (200..400).contains(&c)), "{seen:?}");
    }

    #[test]
    fn tournament_selection_prefers_the_better_and_never_repeats() {
        let m = evs(&[9.0, 8.0, 7.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0, 0.0]);
        let mut rng = Pcg64::seed_from_u64(2);
        let mut total = 0;
        for _ in 0..500 {
            let s = Selection::Tournament { size: 3 }.select(&m, 2, H, &mut rng);
            assert_eq!(s.len(), 2);
            assert_ne!(s[0], s[1]);
            total += s[0];
        }
        // Winner of 3 of 10 has expected index ≈ 6.9, far above the uniform 4.5.
        assert!(total as f64 / 500.0 > 6.0);
        // A tournament as large as the island is best selection.
        let s = Selection::Tournament { size: 10 }.select(&m, 3, H, &mut rng);
        assert_eq!(s, vec![9, 8, 7]);
    }

    #[test]
    fn worst_replacement_replaces_worst_by_best_unconditionally() {
        let residents = evs(&[1.0, 7.0, 3.0, 9.0]);
        let immigrants = evs(&[20.0, 8.0]);
        let mut rng = Pcg64::seed_from_u64(3);
        let plan = Replacement::Worst.plan(&residents, &immigrants, H, &mut rng);
        assert_eq!(plan.moves, vec![(3, 1), (1, 0)]);
        assert_eq!(plan.declined, 0);
    }

    #[test]
    fn fair_replacement_only_admits_improvements() {
        let residents = evs(&[1.0, 7.0, 3.0, 9.0]);
        let immigrants = evs(&[20.0, 8.0, 0.0]);
        let mut rng = Pcg64::seed_from_u64(4);
        let plan = Replacement::Fair.plan(&residents, &immigrants, H, &mut rng);
        // 0.0 replaces 9.0, 8.0 does not beat 7.0, 20.0 does not beat 3.0.
        assert_eq!(plan.moves, vec![(3, 2)]);
        assert_eq!(plan.declined, 2);
    }

    #[test]
    fn random_replacement_uses_distinct_slots_and_declines_the_excess() {
        let residents = evs(&[1.0, 2.0, 3.0]);
        let immigrants = evs(&[5.0, 5.0, 5.0, 5.0]);
        let mut rng = Pcg64::seed_from_u64(5);
        let plan = Replacement::Random.plan(&residents, &immigrants, H, &mut rng);
        let mut slots: Vec<usize> = plan.moves.iter().map(|m| m.0).collect();
        slots.sort_unstable();
        assert_eq!(slots, vec![0, 1, 2]);
        assert_eq!(plan.declined, 1);
    }

    #[test]
    fn policies_parse() {
        assert_eq!("best".parse::<Selection>().unwrap(), Selection::Best);
        assert_eq!("tournament:4".parse::<Selection>().unwrap(), Selection::Tournament { size: 4 });
        assert!("tournament:0".parse::<Selection>().is_err());
        assert_eq!("fair".parse::<Replacement>().unwrap(), Replacement::Fair);
        let e = "oldest".parse::<Replacement>().unwrap_err();
        assert!(e.to_string().contains("worst, random or fair"), "{e}");
    }

    mod properties {
        use super::*;
        use proptest::prelude::*;

        fn topology() -> impl Strategy<Value = Topology> {
            prop_oneof![
                Just(Topology::Ring),
                Just(Topology::BidirectionalRing),
                Just(Topology::FullyConnected),
                Just(Topology::Star),
                Just(Topology::None),
                proptest::collection::vec((0usize..12, 0usize..12), 0..20)
                    .prop_map(|e| Topology::Edges(e.into_iter().filter(|(a, b)| a != b).collect())),
            ]
        }

        proptest! {
            #[test]
            fn targets_and_sources_are_each_others_inverse(t in topology(), n in 1usize..12) {
                for i in 0..n {
                    let targets = t.targets(i, n);
                    prop_assert!(!targets.contains(&i));
                    prop_assert!(targets.iter().all(|&j| j < n));
                    for j in 0..n {
                        prop_assert_eq!(targets.contains(&j), t.sources(j, n).contains(&i));
                    }
                }
            }

            #[test]
            fn replacement_plans_are_consistent(
                residents in proptest::collection::vec(-10.0f64..10.0, 1..20),
                immigrants in proptest::collection::vec(-10.0f64..10.0, 0..25),
                policy in prop_oneof![Just(Replacement::Worst), Just(Replacement::Random), Just(Replacement::Fair)],
                seed in any::<u64>(),
            ) {
                let (r, m) = (evs(&residents), evs(&immigrants));
                let plan = policy.plan(&r, &m, H, &mut Pcg64::seed_from_u64(seed));
                prop_assert_eq!(plan.moves.len() + plan.declined, m.len());
                let mut slots: Vec<usize> = plan.moves.iter().map(|x| x.0).collect();
                let mut incoming: Vec<usize> = plan.moves.iter().map(|x| x.1).collect();
                slots.sort_unstable();
                slots.dedup();
                incoming.sort_unstable();
                incoming.dedup();
                prop_assert_eq!(slots.len(), plan.moves.len());
                prop_assert_eq!(incoming.len(), plan.moves.len());
                if policy == Replacement::Fair {
                    for &(slot, i) in &plan.moves {
                        prop_assert!(immigrants[i] < residents[slot]);
                    }
                }
            }
        }
    }
}
