//! Upper bounds of what one run may ask for, checked before anything is allocated:
//! the coordinator's run configuration, the worker plan and the experiment definitions
//! all refuse values beyond them (each naming its own flag, file key or field).
//!
//! - [`MAX_POPULATION`]: members (particles) of one island.
//! - [`MAX_POPULATION_GENES`]: population × genome length of one island. A worker holds
//!   several copies of its population's genes (a swarm: positions, velocities, personal
//!   bests, plus the checkpoint being written), measured at about 40 (GA) to 80 (IPSO)
//!   bytes per gene; the bound keeps one island's process under about 1 GB.
//! - [`MAX_GENERATIONS`]: the generation budget, the stagnation limit and the migration
//!   interval. Every island writes one history row per generation and the coordinator
//!   merges them in memory (about 60 bytes a row), so the budget also bounds the size
//!   of `history.csv`; 10⁶ is 160 times the seed's 6000.
//! - [`MAX_TIME_LIMIT`]: a run's time limit, one year (far below where adding it to a
//!   clock reading could overflow).

use std::time::Duration;

use crate::algorithm::ConfigError;

/// Most members (particles) one island may have.
pub const MAX_POPULATION: usize = 100_000;

/// Most genes (population × genome length) one island may hold.
pub const MAX_POPULATION_GENES: usize = 10_000_000;

/// Largest generation budget, stagnation limit and migration interval.
pub const MAX_GENERATIONS: u64 = 1_000_000;

/// Longest time limit of a run (365 days).
pub const MAX_TIME_LIMIT: Duration = Duration::from_secs(365 * 86_400);

/// Checks that an island of `population` members with genomes of `genome_len` genes
/// stays within [`MAX_POPULATION_GENES`]; `field` names the population in the error
/// (e.g. `ga.population`).
pub fn check_population_genes(field: &str, population: usize, genome_len: usize) -> Result<(), ConfigError> {
    match population.checked_mul(genome_len) {
        Some(genes) if genes <= MAX_POPULATION_GENES => Ok(()),
        genes => Err(ConfigError::new(
            field,
            format!(
                "{population} members × {genome_len} genes (the scenario's genome length 3N − 2) = {} genes; \
                 at most {MAX_POPULATION_GENES} genes per island (about 1 GB of worker memory)",
                genes.map_or_else(|| "more than 2^64".to_string(), |g| g.to_string())
            ),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn population_genes_are_bounded_without_overflow() {
        assert!(check_population_genes("ga.population", 100, 118).is_ok());
        assert!(check_population_genes("ga.population", MAX_POPULATION_GENES, 1).is_ok());
        let e = check_population_genes("ipso.population", 50_000, 1198).unwrap_err();
        assert_eq!(e.field, "ipso.population");
        assert!(e.reason.contains("59900000 genes") && e.reason.contains("at most 10000000"), "{}", e.reason);
        let e = check_population_genes("ga.population", usize::MAX, 3).unwrap_err();
        assert!(e.reason.contains("more than 2^64"), "{}", e.reason);
    }
}
