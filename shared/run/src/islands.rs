//! The islands of a run as `ALGORITHM:COUNT,…`.

use skyisles_evolve::AlgorithmName;
use skyisles_transport::MAX_ISLANDS;

/// The islands of a run that names none: one per core (at least two, at most
/// [`MAX_ISLANDS`]); half of them memetic, the others GA and IPSO alternating
/// (`ga:1,memetic:1` on two cores).
pub fn default_island_spec() -> String {
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(2);
    island_spec_for(cores)
}

/// The default islands on a machine of `cores` cores.
pub fn island_spec_for(cores: usize) -> String {
    let cores = cores.clamp(2, MAX_ISLANDS as usize);
    let memetic = cores / 2;
    let others = cores - memetic;
    let counts = [("ga", others.div_ceil(2)), ("ipso", others / 2), ("memetic", memetic)];
    counts.iter().filter(|(_, n)| *n > 0).map(|(name, n)| format!("{name}:{n}")).collect::<Vec<_>>().join(",")
}

/// Parses `ga:2,ipso:2` (a bare name counts one) into algorithm names, in island order;
/// the error is the reason alone (the caller names the setting). The counts are added
/// up first: more than [`MAX_ISLANDS`] islands (the size of the shared-memory services)
/// is refused before any list is built.
pub fn parse_islands(spec: &str) -> Result<Vec<AlgorithmName>, String> {
    let too_many = |islands: String| {
        format!("{islands} islands; a run has at most {MAX_ISLANDS} (the size of its shared-memory services)")
    };
    let mut parts = Vec::new();
    let mut total: u64 = 0;
    for part in spec.split(',') {
        let part = part.trim();
        let (name, count) = match part.split_once(':') {
            Some((n, c)) => (n.trim(), c.trim()),
            None => (part, "1"),
        };
        let algorithm: AlgorithmName = name.parse().map_err(|e| format!("{e}, as ALGORITHM:COUNT"))?;
        let whole = !count.is_empty() && count.bytes().all(|b| b.is_ascii_digit());
        let count = match count.parse::<u64>() {
            Ok(c) if c >= 1 => c,
            // A whole number too large for u64 is still a count, just far too many.
            Err(_) if whole => return Err(too_many(format!("more than {}", u64::MAX))),
            _ => return Err(format!("{part:?}: the count must be a whole number of at least 1")),
        };
        total = total.checked_add(count).ok_or_else(|| too_many(format!("more than {}", u64::MAX)))?;
        if total > u64::from(MAX_ISLANDS) {
            return Err(too_many(total.to_string()));
        }
        parts.push((algorithm, count as usize));
    }
    Ok(parts.into_iter().flat_map(|(name, count)| std::iter::repeat_n(name, count)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn island_specs_parse_in_order_and_bad_ones_say_why() {
        use AlgorithmName::{Ga, Ipso, Pso};
        assert_eq!(parse_islands("ga:2,ipso:1").unwrap(), vec![Ga, Ga, Ipso]);
        assert_eq!(parse_islands("pso").unwrap(), vec![Pso]);
        let e = parse_islands("de:2").unwrap_err();
        assert!(e.contains("unknown algorithm"), "{e}");
        assert!(parse_islands("ga:0").is_err());
        assert!(parse_islands("ga:x").is_err());
        assert_eq!(parse_islands("ga:128,ipso:128").unwrap().len(), MAX_ISLANDS as usize);
        let e = parse_islands("ga:128,ipso:129").unwrap_err();
        assert!(e.contains("257 islands") && e.contains("at most 256"), "{e}");
        let e = parse_islands("ga:1000000000000").unwrap_err();
        assert!(e.contains("1000000000000 islands"), "{e}");
        let e = parse_islands("ga:1,pso:99999999999999999999").unwrap_err();
        assert!(e.contains("more than 18446744073709551615 islands"), "{e}");
        assert!(default_island_spec().starts_with("ga:"));
        assert_eq!(island_spec_for(1), "ga:1,memetic:1");
        assert_eq!(island_spec_for(2), "ga:1,memetic:1");
        assert_eq!(island_spec_for(3), "ga:1,ipso:1,memetic:1");
        assert_eq!(island_spec_for(8), "ga:2,ipso:2,memetic:4");
        assert_eq!(parse_islands(&island_spec_for(10_000)).unwrap().len(), MAX_ISLANDS as usize);
    }
}
