//! Turning raw flags and files into checked values, in one place. Every failure here is
//! an [`InputError`] (exit code 2) that names the file, the key and the reason.

use clap::Args;
use std::path::{Path, PathBuf};

use skyisles_model::{Model, Scenario, Solution, SolutionFile};

pub use skyisles_run::input::{input_error, read_text};

/// Where a scenario comes from: a preset or a file, then overrides.
#[derive(Debug, Clone, Args)]
pub struct ScenarioArgs {
    /// Built-in scenario: `seed` (default) or `zeng-physical`.
    #[arg(long, value_name = "NAME", conflicts_with = "scenario")]
    pub preset: Option<String>,
    /// Scenario file (TOML); keys it does not name keep the `seed` preset's values.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Override one scenario key, e.g. --set power.p_wpt_w="30 dBW" (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl ScenarioArgs {
    /// These flags over a run's settings: a preset or a file given replaces the
    /// settings' source, overrides are added after the settings'.
    pub fn lay_over(&self, scenario: &mut skyisles_run::ScenarioRef) {
        if self.preset.is_some() || self.scenario.is_some() {
            scenario.preset = self.preset.clone();
            scenario.file = self.scenario.clone();
        }
        scenario.set.extend(self.set.iter().cloned());
    }

    /// These flags as a scenario reference.
    pub fn to_ref(&self) -> skyisles_run::ScenarioRef {
        skyisles_run::ScenarioRef { preset: self.preset.clone(), file: self.scenario.clone(), set: self.set.clone() }
    }

    /// A short name of the source, for messages and results.
    pub fn source(&self) -> String {
        self.to_ref().source()
    }

    /// Whether any scenario flag was given (a preset, a file or an override).
    pub fn given(&self) -> bool {
        self.to_ref().given()
    }

    /// The validated scenario.
    pub fn load(&self) -> anyhow::Result<Scenario> {
        self.to_ref().load()
    }

    /// The validated scenario's model.
    pub fn model(&self) -> anyhow::Result<Model> {
        self.to_ref().model()
    }
}

/// Reads a solution file (or a run folder's `solution.json`) and the model to score it
/// with, and checks the solution against it. A file a run wrote names its scenario: that
/// scenario is used when no scenario flag was given, and flags that give another one are
/// refused, naming the keys that differ. A file without a scenario (written by hand) is
/// scored against the flags' scenario (the `seed` preset without flags).
pub fn read_solution(path: &Path, flags: &ScenarioArgs) -> anyhow::Result<(Solution, Model)> {
    let file = if path.is_dir() { path.join(skyisles_output::dir::SOLUTION) } else { path.to_path_buf() };
    let name = file.display().to_string();
    // A solution.json of a run that did not finish (or was changed since) is refused.
    skyisles_output::dir::check_file(&file).map_err(|e| input_error(format!("--solution: {e}")))?;
    let text = read_text(&file)?;
    let parsed: SolutionFile =
        serde_json::from_str(&text).map_err(|e| input_error(format!("{name}: not a valid solution file: {e}")))?;
    let (solution, own) = parsed.into_parts();
    let model = match own {
        Some(own) if !flags.given() => skyisles_run::input::model_of(&own, &format!("{name}: scenario"))?,
        Some(own) => {
            let model = flags.model()?;
            let differ = differences(&own, model.scenario());
            if !differ.is_empty() {
                return Err(input_error(format!(
                    "{name} was made for another scenario than {}{} gives ({}); leave out the scenario flags \
                     to score it against its own",
                    flags.source(),
                    if flags.set.is_empty() { "" } else { " with --set" },
                    differ.join(", ")
                )));
            }
            model
        }
        None => flags.model()?,
    };
    check_solution(&model, &solution, &name)?;
    Ok((solution, model))
}

/// The keys whose values differ between two scenarios, as `key: mine (theirs)`, in the
/// order of the scenario's fields.
fn differences(file: &Scenario, given: &Scenario) -> Vec<String> {
    fn walk(prefix: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
        match (a, b) {
            (serde_json::Value::Object(a), serde_json::Value::Object(b)) => {
                for (key, value) in a {
                    let path = if prefix.is_empty() { key.clone() } else { format!("{prefix}.{key}") };
                    walk(&path, value, b.get(key).unwrap_or(&serde_json::Value::Null), out);
                }
            }
            _ if a != b => out.push(format!("{prefix}: the file's {a}, the flags' {b}")),
            _ => {}
        }
    }
    let (Ok(a), Ok(b)) = (serde_json::to_value(file), serde_json::to_value(given)) else {
        return vec!["the scenario".to_string()];
    };
    let mut out = Vec::new();
    walk("", &a, &b, &mut out);
    if out.is_empty() && file != given {
        out.push("the scenario".to_string());
    }
    out
}

/// Checks a solution against the model ([`Model::check_solution`]), as an input error
/// that starts with `source` (the file, and where in it the solution is) and names the
/// field: `runs/a/result.json: solution: waypoints: has 200001 entries, …`.
pub fn check_solution(model: &Model, solution: &Solution, source: &str) -> anyhow::Result<()> {
    model.check_solution(solution).map_err(|e| input_error(format!("{source}: {e}")))
}

/// How the genes of a genome line are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum GeneFormat {
    /// Decimal numbers (`0.25`, `1e-3`).
    Decimal,
    /// The 16 hexadecimal digits of the number's IEEE-754 bits (`f64::to_bits`, most
    /// significant first: `3fd0000000000000` is 0.25), exact and cheap to write.
    Bits,
}

impl GeneFormat {
    /// Writes one gene in this format.
    pub fn write(self, out: &mut String, value: f64) {
        use std::fmt::Write;
        // `{:?}` prints the shortest decimal that reads back as the same f64.
        let _ = match self {
            GeneFormat::Decimal => write!(out, "{value:?}"),
            GeneFormat::Bits => write!(out, "{:016x}", value.to_bits()),
        };
    }

    fn parse(self, word: &str) -> Option<f64> {
        match self {
            GeneFormat::Decimal => word.parse().ok(),
            GeneFormat::Bits => {
                let digits: &[u8; 16] = word.as_bytes().try_into().ok()?;
                let (mut bits, mut bad) = (0u64, 0u8);
                for &b in digits {
                    let digit = HEX_DIGIT[usize::from(b)];
                    bad |= digit;
                    bits = bits << 4 | u64::from(digit & 0xf);
                }
                (bad & 0x80 == 0).then(|| f64::from_bits(bits))
            }
        }
    }
}

/// The value of each byte as a hexadecimal digit, 0xff for the bytes that are not one.
const HEX_DIGIT: [u8; 256] = {
    let mut table = [0xff; 256];
    let mut b = 0;
    while b < 256 {
        table[b] = match b as u8 {
            c @ b'0'..=b'9' => c - b'0',
            c @ b'a'..=b'f' => c - b'a' + 10,
            c @ b'A'..=b'F' => c - b'A' + 10,
            _ => 0xff,
        };
        b += 1;
    }
    table
};

/// Reads genomes one line at a time (`skyisles evaluate --genomes`): each line holds
/// exactly `len` whitespace-separated finite numbers in [0, 1], written in `format`.
/// The buffers are reused, and a line is read only up to a bound (so a stream without
/// newlines cannot exhaust memory).
pub struct GenomeLine {
    len: usize,
    format: GeneFormat,
    max_bytes: usize,
    bytes: Vec<u8>,
    genome: Vec<f64>,
}

impl GenomeLine {
    /// A reader of genomes of `len` values.
    pub fn new(len: usize, format: GeneFormat) -> Self {
        GenomeLine { len, format, max_bytes: 64 * len + 1024, bytes: Vec::new(), genome: Vec::with_capacity(len) }
    }

    /// The next line's genome, `None` at the end of the input; an error says what is
    /// wrong with the line (the caller adds where it is).
    pub fn next(&mut self, input: &mut impl std::io::BufRead) -> Result<Option<&mut [f64]>, String> {
        use std::io::{BufRead, Read};
        self.bytes.clear();
        let limit = self.max_bytes as u64 + 1;
        let read = input.take(limit).read_until(b'\n', &mut self.bytes).map_err(|e| format!("cannot read: {e}"))?;
        if read == 0 {
            return Ok(None);
        }
        if self.bytes.last() != Some(&b'\n') && self.bytes.len() > self.max_bytes {
            return Err(format!("longer than {} bytes (the bound for {} values)", self.max_bytes, self.len));
        }
        let text = std::str::from_utf8(&self.bytes).map_err(|_| "is not UTF-8 text".to_string())?;
        self.genome.clear();
        // Words are separated by ASCII whitespace (spaces, tabs, a final CR).
        let mut words = text.split_ascii_whitespace();
        for (index, word) in words.by_ref().take(self.len).enumerate() {
            let value = self.format.parse(word).ok_or_else(|| match self.format {
                GeneFormat::Decimal => format!("gene g_{index}: `{word}` is not a number"),
                GeneFormat::Bits => format!("gene g_{index}: `{word}` is not 16 hexadecimal digits"),
            })?;
            if !(0.0..=1.0).contains(&value) {
                // `{:?}`: shortest round-trip digits, and an exponent for huge or tiny
                // values (1e308, not its 309 digits).
                return Err(format!("gene g_{index}: {value:?} lies outside [0, 1]"));
            }
            self.genome.push(value);
        }
        let found = self.genome.len() + words.count();
        if found != self.len {
            return Err(format!("expected {} values (3N − 2), found {found}", self.len));
        }
        Ok(Some(&mut self.genome))
    }
}

#[cfg(test)]
mod tests {
    use super::{GeneFormat, GenomeLine};

    fn read_all(len: usize, text: &str) -> Vec<Result<Vec<f64>, String>> {
        read_as(len, GeneFormat::Decimal, text)
    }

    fn read_as(len: usize, format: GeneFormat, text: &str) -> Vec<Result<Vec<f64>, String>> {
        let mut reader = GenomeLine::new(len, format);
        let mut input = text.as_bytes();
        let mut out = Vec::new();
        loop {
            match reader.next(&mut input) {
                Ok(Some(g)) => out.push(Ok(g.to_vec())),
                Ok(None) => return out,
                Err(e) => {
                    out.push(Err(e));
                    return out;
                }
            }
        }
    }

    #[test]
    fn genome_lines_are_read_exactly_and_the_last_may_lack_a_newline() {
        let got = read_all(3, "0 0.5 1\n  0.25\t1e-3 0.125 \r\n0.1 0.2 0.3");
        assert_eq!(got, vec![Ok(vec![0.0, 0.5, 1.0]), Ok(vec![0.25, 1e-3, 0.125]), Ok(vec![0.1, 0.2, 0.3])]);
        assert!(read_all(3, "").is_empty());
    }

    #[test]
    fn bad_genome_lines_say_why() {
        let last = |len, text| read_all(len, text).pop().unwrap().unwrap_err();
        assert_eq!(last(3, "0 0.5\n"), "expected 3 values (3N − 2), found 2");
        assert_eq!(last(3, "0 0.5 1 1\n"), "expected 3 values (3N − 2), found 4");
        assert_eq!(last(3, "\n"), "expected 3 values (3N − 2), found 0");
        assert_eq!(last(3, "0 x 1\n"), "gene g_1: `x` is not a number");
        assert_eq!(last(3, "0 0.5 1.5\n"), "gene g_2: 1.5 lies outside [0, 1]");
        assert_eq!(last(3, "0 NaN 1\n"), "gene g_1: NaN lies outside [0, 1]");
        assert_eq!(last(3, "0 -inf 1\n"), "gene g_1: -inf lies outside [0, 1]");
        assert_eq!(last(3, "0 1e308 1\n"), "gene g_1: 1e308 lies outside [0, 1]");
        assert_eq!(last(3, "0 -2.5e-300 1\n"), "gene g_1: -2.5e-300 lies outside [0, 1]");
        assert_eq!(last(1, &"0".repeat(5000)), "longer than 1088 bytes (the bound for 1 values)");
        let mut bytes = b"0 1 ".to_vec();
        bytes.push(0xff);
        let mut reader = GenomeLine::new(3, GeneFormat::Decimal);
        assert_eq!(reader.next(&mut bytes.as_slice()).unwrap_err(), "is not UTF-8 text");
    }

    #[test]
    fn bits_genes_are_exact_and_checked() {
        let values = [0.25, 1.0 / 3.0, 0.0, 1.0, 5e-324];
        let mut line = String::new();
        for v in values {
            GeneFormat::Bits.write(&mut line, v);
            line.push(' ');
        }
        assert!(line.starts_with("3fd0000000000000 3fd5555555555555 "), "{line}");
        assert_eq!(read_as(5, GeneFormat::Bits, &line), vec![Ok(values.to_vec())]);
        assert_eq!(read_as(1, GeneFormat::Bits, "3FD0000000000000"), vec![Ok(vec![0.25])]);
        let last = |text| read_as(2, GeneFormat::Bits, text).pop().unwrap().unwrap_err();
        assert_eq!(last("3fd0000000000000 0.5\n"), "gene g_1: `0.5` is not 16 hexadecimal digits");
        assert_eq!(
            last("3fd0000000000000 3fd000000000000g\n"),
            "gene g_1: `3fd000000000000g` is not 16 hexadecimal digits"
        );
        assert_eq!(last("3fd00000000000000 0\n"), "gene g_0: `3fd00000000000000` is not 16 hexadecimal digits");
        assert_eq!(
            last("3fd0000000000000 +fd000000000000\n"),
            "gene g_1: `+fd000000000000` is not 16 hexadecimal digits"
        );
        assert_eq!(last("3fd0000000000000 3ff0000000000001\n"), "gene g_1: 1.0000000000000002 lies outside [0, 1]");
        assert_eq!(last("3fd0000000000000 7ff8000000000000\n"), "gene g_1: NaN lies outside [0, 1]");
    }
}
