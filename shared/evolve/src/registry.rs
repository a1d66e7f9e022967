//! The built-in algorithms by name: the one place that lists them.
//!
//! [`AlgorithmConfig`] is how a configuration file or a worker plan names an algorithm
//! and its parameters (`{"ipso": {"population": 50}}`, `[algorithm.ipso]` in TOML,
//! externally tagged so that bincode carries it too). Everything else reaches the
//! algorithm through the [`Algorithm`] trait ([`AlgorithmConfig::algorithm`]); adding
//! a built-in algorithm is one variant of each enum and one line in each `match` below.

use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

use rand::RngCore;
use serde::{Deserialize, Serialize};

use crate::algorithm::{Algorithm, ConfigError, Population, StepContext};
use crate::ga::GaConfig;
use crate::limits::MAX_GENERATIONS;
use crate::memetic::MemeticPopulation;
use crate::problem::Problem;
use crate::swarm::{IpsoConfig, PsoConfig};

/// A built-in algorithm with its parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AlgorithmConfig {
    /// The seed's GA (Algorithm 1).
    Ga(GaConfig),
    /// The seed's improved PSO (Algorithm 2).
    Ipso(IpsoConfig),
    /// The standard global-best PSO baseline.
    Pso(PsoConfig),
    /// A base algorithm whose best plans the problem's local search climbs.
    Memetic(MemeticConfig),
}

/// The name of a built-in algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AlgorithmName {
    /// `ga`: the seed's GA.
    Ga,
    /// `ipso`: the seed's improved PSO.
    Ipso,
    /// `pso`: the PSO baseline.
    Pso,
    /// `memetic`: a base algorithm (the GA) with the problem's local search.
    Memetic,
}

impl AlgorithmName {
    /// Every built-in algorithm, in the order help texts list them.
    pub const ALL: [AlgorithmName; 4] = [Self::Ga, Self::Ipso, Self::Pso, Self::Memetic];

    /// The short name: `ga`, `ipso` or `pso`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ga => "ga",
            Self::Ipso => "ipso",
            Self::Pso => "pso",
            Self::Memetic => "memetic",
        }
    }

    /// The algorithm with its default parameters.
    pub fn defaults(self) -> AlgorithmConfig {
        match self {
            Self::Ga => AlgorithmConfig::Ga(GaConfig::default()),
            Self::Ipso => AlgorithmConfig::Ipso(IpsoConfig::default()),
            Self::Pso => AlgorithmConfig::Pso(PsoConfig::default()),
            Self::Memetic => AlgorithmConfig::Memetic(MemeticConfig::default()),
        }
    }
}

impl fmt::Display for AlgorithmName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A name that is not a built-in algorithm's.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown algorithm {0:?} (expected ga, ipso, pso or memetic)")]
pub struct UnknownAlgorithm(pub String);

impl FromStr for AlgorithmName {
    type Err = UnknownAlgorithm;

    /// Case and surrounding spaces are ignored.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let name = s.trim().to_ascii_lowercase();
        Self::ALL.into_iter().find(|a| a.as_str() == name).ok_or_else(|| UnknownAlgorithm(s.to_string()))
    }
}

impl AlgorithmConfig {
    /// The algorithm with its defaults, by short name (case and spaces ignored).
    pub fn by_name(name: &str) -> Option<Self> {
        name.parse::<AlgorithmName>().ok().map(AlgorithmName::defaults)
    }

    /// After how many generations an island of this algorithm has climbed its
    /// problem's own starts ([`LocalSearch::own_starts`](crate::LocalSearch::own_starts)):
    /// a memetic island climbs them in its first [`OWN_SEARCHES`](crate::memetic::OWN_SEARCHES)
    /// searches (the first started after generation 1), the last collected after
    /// generation `2 × every + 1`. `None`: the algorithm climbs nothing.
    pub fn own_starts_climbed_after(&self) -> Option<u64> {
        match self {
            Self::Memetic(c) => Some(c.every.saturating_mul(crate::memetic::OWN_SEARCHES).saturating_add(1)),
            _ => None,
        }
    }

    /// Which built-in algorithm this is.
    pub fn kind(&self) -> AlgorithmName {
        match self {
            Self::Ga(_) => AlgorithmName::Ga,
            Self::Ipso(_) => AlgorithmName::Ipso,
            Self::Pso(_) => AlgorithmName::Pso,
            Self::Memetic(_) => AlgorithmName::Memetic,
        }
    }

    /// The parameters as an [`Algorithm`].
    pub fn algorithm(&self) -> &dyn Algorithm {
        match self {
            Self::Ga(c) => c,
            Self::Ipso(c) => c,
            Self::Pso(c) => c,
            Self::Memetic(c) => c,
        }
    }

    /// The parameters as a mutable [`Algorithm`].
    pub fn algorithm_mut(&mut self) -> &mut dyn Algorithm {
        match self {
            Self::Ga(c) => c,
            Self::Ipso(c) => c,
            Self::Pso(c) => c,
            Self::Memetic(c) => c,
        }
    }

    /// A shared copy of the parameters, for an island to hold.
    pub fn to_shared(&self) -> Arc<dyn Algorithm> {
        match self {
            Self::Ga(c) => Arc::new(c.clone()),
            Self::Ipso(c) => Arc::new(c.clone()),
            Self::Pso(c) => Arc::new(c.clone()),
            Self::Memetic(c) => Arc::new(c.clone()),
        }
    }

    /// The algorithm's short name: `ga`, `ipso`, `pso` or `memetic`.
    pub fn name(&self) -> &'static str {
        self.algorithm().name()
    }

    /// Population (swarm) size.
    pub fn population(&self) -> usize {
        self.algorithm().population()
    }

    /// Sets the population (swarm) size; the GA keeps its elite's share.
    pub fn set_population(&mut self, population: usize) {
        self.algorithm_mut().set_population(population);
    }

    /// The inertia horizon T of IPSO (also as a memetic island's base); `None` for
    /// the algorithms without one.
    pub fn horizon(&self) -> Option<u64> {
        match self {
            Self::Ipso(c) => Some(c.horizon),
            Self::Memetic(c) => c.base.horizon(),
            Self::Ga(_) | Self::Pso(_) => None,
        }
    }

    /// Sets IPSO's inertia horizon T to `generations` (the seed's t/T runs over
    /// the generation budget); does nothing for the GA and the PSO baseline.
    pub fn set_horizon(&mut self, generations: u64) {
        match self {
            Self::Ipso(c) => c.horizon = generations,
            Self::Memetic(c) => c.base.set_horizon(generations),
            Self::Ga(_) | Self::Pso(_) => {}
        }
    }

    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), crate::ConfigError> {
        self.algorithm().validate()
    }
}

impl Default for AlgorithmConfig {
    fn default() -> Self {
        Self::Ga(GaConfig::default())
    }
}

/// The memetic island's parameters ([`memetic`](crate::memetic)). It lives here, beside
/// the enum it holds its base in, so that the memetic module does not import the registry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MemeticConfig {
    /// The algorithm that evolves the population (not itself memetic).
    pub base: Box<AlgorithmConfig>,
    /// Generations between the start of a local search and its collection (and so
    /// between two searches).
    pub every: u64,
}

impl Default for MemeticConfig {
    /// The GA with its defaults; a search every 20 generations (measured, see the
    /// README: at 40 and 100 generations a run's stagnation window of 200 holds too few
    /// fresh starts at N = 160).
    fn default() -> Self {
        Self { base: Box::new(AlgorithmName::Ga.defaults()), every: 20 }
    }
}

impl Algorithm for MemeticConfig {
    fn name(&self) -> &'static str {
        "memetic"
    }

    fn population(&self) -> usize {
        self.base.population()
    }

    fn set_population(&mut self, population: usize) {
        self.base.set_population(population);
    }

    fn validate(&self) -> Result<(), ConfigError> {
        if self.base.kind() == AlgorithmName::Memetic {
            return Err(ConfigError::new("memetic.base", "must be ga, ipso or pso, not memetic"));
        }
        if !(1..=MAX_GENERATIONS).contains(&self.every) {
            return Err(ConfigError::new("memetic.every", format!("must be 1 to {MAX_GENERATIONS} generations")));
        }
        self.base.validate()
    }

    fn init(&self, problem: &dyn Problem, ctx: &StepContext, rng: &mut dyn RngCore) -> Box<dyn Population> {
        Box::new(MemeticPopulation::new(self.base.algorithm().init(problem, ctx, rng), self.every))
    }

    fn restore(&self, saved: &[u8]) -> Result<Box<dyn Population>, ConfigError> {
        Ok(Box::new(MemeticPopulation::restore(self.base.algorithm(), self.every, saved)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_name_is_known_and_names_itself() {
        for kind in AlgorithmName::ALL {
            let config = kind.defaults();
            assert_eq!(config.kind(), kind);
            assert_eq!(config.name(), kind.as_str());
            assert_eq!(config.to_shared().name(), kind.as_str());
            assert_eq!(kind.to_string().parse::<AlgorithmName>(), Ok(kind));
            let json = serde_json::to_string(&kind).unwrap();
            assert_eq!(json, format!("\"{kind}\""));
            config.validate().unwrap();
        }
        assert_eq!(AlgorithmConfig::by_name(" IPSO ").map(|c| c.kind()), Some(AlgorithmName::Ipso));
        let unknown = "de".parse::<AlgorithmName>().unwrap_err();
        assert_eq!(unknown.to_string(), "unknown algorithm \"de\" (expected ga, ipso, pso or memetic)");
        assert!(AlgorithmConfig::by_name("de").is_none());
    }
}
