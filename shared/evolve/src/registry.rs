//! The built-in algorithms by name: the one place that lists them.
//!
//! [`AlgorithmConfig`] is how a configuration file or a worker plan names an algorithm
//! and its parameters (`{"ipso": {"population": 50}}`, `[algorithm.ipso]` in TOML,
//! externally tagged so that bincode carries it too). Everything else reaches the
//! algorithm through the [`Algorithm`] trait ([`AlgorithmConfig::algorithm`]); adding
//! an algorithm is one variant and one line in each of the three tables below.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::algorithm::Algorithm;
use crate::ga::GaConfig;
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
}

/// The names [`AlgorithmConfig::by_name`] knows, in the order help texts list them.
pub const NAMES: &[&str] = &["ga", "ipso", "pso"];

impl AlgorithmConfig {
    /// The algorithm with its defaults, by short name (case and spaces ignored).
    pub fn by_name(name: &str) -> Option<Self> {
        match name.trim().to_ascii_lowercase().as_str() {
            "ga" => Some(Self::Ga(GaConfig::default())),
            "ipso" => Some(Self::Ipso(IpsoConfig::default())),
            "pso" => Some(Self::Pso(PsoConfig::default())),
            _ => None,
        }
    }

    /// The parameters as an [`Algorithm`].
    pub fn algorithm(&self) -> &dyn Algorithm {
        match self {
            Self::Ga(c) => c,
            Self::Ipso(c) => c,
            Self::Pso(c) => c,
        }
    }

    /// The parameters as a mutable [`Algorithm`].
    pub fn algorithm_mut(&mut self) -> &mut dyn Algorithm {
        match self {
            Self::Ga(c) => c,
            Self::Ipso(c) => c,
            Self::Pso(c) => c,
        }
    }

    /// A shared copy of the parameters, for an island to hold.
    pub fn to_shared(&self) -> Arc<dyn Algorithm> {
        match self {
            Self::Ga(c) => Arc::new(c.clone()),
            Self::Ipso(c) => Arc::new(c.clone()),
            Self::Pso(c) => Arc::new(c.clone()),
        }
    }

    /// The algorithm's short name: `ga`, `ipso` or `pso`.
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

    /// The inertia horizon T of IPSO; `None` for the algorithms without one.
    pub fn horizon(&self) -> Option<u64> {
        self.algorithm().horizon()
    }

    /// Sets IPSO's inertia horizon T to `generations` (the seed's t/T runs over
    /// the generation budget); does nothing for the GA and the PSO baseline.
    pub fn set_horizon(&mut self, generations: u64) {
        self.algorithm_mut().set_horizon(generations);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_name_is_known_and_names_itself() {
        for name in NAMES {
            let config = AlgorithmConfig::by_name(name).unwrap();
            assert_eq!(config.name(), *name);
            assert_eq!(config.to_shared().name(), *name);
            config.validate().unwrap();
        }
        assert_eq!(AlgorithmConfig::by_name(" IPSO ").map(|c| c.name()), Some("ipso"));
        assert!(AlgorithmConfig::by_name("de").is_none());
    }
}
