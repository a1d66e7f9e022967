//! Power values as scenario files write them: a number of watts, or a string with a
//! unit ("40 dBW", "16 dBm", "5 mW", "1e-6 W").

use serde::{Deserialize, Deserializer, de};

/// Parses a power written with a unit into watts.
///
/// Accepted units: `W`, `kW`, `mW`, `uW`/`µW`, `nW`, `pW`, `dBW`, `dBm`. A bare number
/// is watts. Unit names are case-sensitive only where case matters (`mW` vs `MW` is not
/// ambiguous here because megawatts are not accepted).
pub fn parse_power(text: &str) -> Result<f64, String> {
    let t = text.trim();
    let split = t
        .char_indices()
        .find(|&(_, c)| c.is_alphabetic() && c != 'e' && c != 'E' || c == 'µ')
        .map_or(t.len(), |(i, _)| i);
    // "1e-6 W": the exponent marker is part of the number, the unit starts later.
    let (number, unit) = t.split_at(split);
    let number = number.trim();
    let unit = unit.trim();
    let value: f64 = number.parse().map_err(|_| {
        format!("`{text}` is not a power: expected a number with an optional unit (W, mW, dBW, dBm, ...)")
    })?;
    if !value.is_finite() {
        return Err(format!("`{text}` is not a finite power"));
    }
    let watts = match unit {
        "" | "W" | "w" => value,
        "kW" => value * 1e3,
        "mW" => value * 1e-3,
        "uW" | "µW" => value * 1e-6,
        "nW" => value * 1e-9,
        "pW" => value * 1e-12,
        "dBW" | "dB" => 10f64.powf(value / 10.0),
        "dBm" => 10f64.powf(value / 10.0) * 1e-3,
        other => {
            return Err(format!(
                "`{text}`: unknown power unit `{other}` (use W, kW, mW, uW, nW, pW, dBW or dBm; dB is read as dBW, \
                 as the paper writes it)"
            ));
        }
    };
    Ok(watts)
}

/// Serde helper: a power field given as a number (watts) or a string with a unit.
pub fn power<'de, D: Deserializer<'de>>(deserializer: D) -> Result<f64, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Raw {
        Number(f64),
        Text(String),
    }
    match Raw::deserialize(deserializer)
        .map_err(|_| de::Error::custom("expected a power: a number of watts or a string such as \"40 dBW\""))?
    {
        Raw::Number(w) => Ok(w),
        Raw::Text(s) => parse_power(&s).map_err(de::Error::custom),
    }
}

#[cfg(test)]
mod tests {
    use super::parse_power;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1e-30)
    }

    #[test]
    fn units_convert_to_watts() {
        assert!(close(parse_power("40 dBW").unwrap(), 1e4));
        assert!(close(parse_power("30dBW").unwrap(), 1e3));
        assert!(close(parse_power("16 dBm").unwrap(), 0.039_810_717_055_349_72));
        assert!(close(parse_power("-60 dBm").unwrap(), 1e-9));
        assert!(close(parse_power("5 mW").unwrap(), 5e-3));
        assert!(close(parse_power("1e-6 W").unwrap(), 1e-6));
        assert!(close(parse_power("2.5").unwrap(), 2.5));
        assert!(close(parse_power("3 uW").unwrap(), 3e-6));
    }

    #[test]
    fn bad_powers_are_rejected_with_the_reason() {
        assert!(parse_power("40 dBx").unwrap_err().contains("unknown power unit"));
        assert!(parse_power("loud").unwrap_err().contains("not a power"));
        assert!(parse_power("").is_err());
        assert!(parse_power("inf W").is_err());
    }
}
