//! Turning raw flags and files into checked values, in one place. Every failure here is
//! an [`InputError`] (exit code 2) that names the file, the key and the reason.

use clap::Args;
use std::path::{Path, PathBuf};

use skyisles_model::{Model, Scenario, ScenarioBuilder, ScenarioErrors, Solution};

/// A usage or input error: the user must change a flag or a file.
#[derive(Debug)]
pub struct InputError(pub String);

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InputError {}

/// Shorthand for an input error.
pub fn input_error(message: impl Into<String>) -> anyhow::Error {
    InputError(message.into()).into()
}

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

fn describe(errors: &ScenarioErrors, source: &str) -> String {
    let lines: Vec<String> = errors.0.iter().map(|e| format!("  {source}: {}: {}", e.key, e.reason)).collect();
    lines.join("\n")
}

impl ScenarioArgs {
    /// A short name of the source, for messages and results.
    pub fn source(&self) -> String {
        match (&self.scenario, &self.preset) {
            (Some(path), _) => path.display().to_string(),
            (None, Some(name)) => format!("preset {name}"),
            (None, None) => "preset seed".to_string(),
        }
    }

    /// The validated scenario. Every problem of the file, the overrides and the values
    /// is reported at once, each with its source and key.
    pub fn load(&self) -> anyhow::Result<Scenario> {
        let mut problems = Vec::new();
        let mut builder = match (&self.scenario, &self.preset) {
            (Some(path), _) => {
                let text = read_text(path)?;
                let mut b = ScenarioBuilder::new(Scenario::default());
                if let Err(e) = b.merge_toml_str(&text) {
                    problems.push(describe(&e, &path.display().to_string()));
                }
                b
            }
            (None, preset) => {
                let name = preset.as_deref().unwrap_or("seed");
                let base = Scenario::preset(name)
                    .map_err(|e| input_error(format!("invalid scenario:\n{}", describe(&e, "--preset"))))?;
                ScenarioBuilder::new(base)
            }
        };
        for assignment in &self.set {
            if let Err(e) = builder.set(assignment) {
                problems.push(describe(&e, "--set"));
            }
        }
        let source = if self.set.is_empty() { self.source() } else { format!("{} with --set", self.source()) };
        match builder.build() {
            Ok(scenario) if problems.is_empty() => Ok(scenario),
            Ok(_) => Err(input_error(format!("invalid scenario:\n{}", problems.join("\n")))),
            Err(e) => {
                problems.push(describe(&e, &source));
                Err(input_error(format!("invalid scenario:\n{}", problems.join("\n"))))
            }
        }
    }

    /// The validated scenario's model.
    pub fn model(&self) -> anyhow::Result<Model> {
        let scenario = self.load()?;
        Model::new(&scenario).map_err(|e| input_error(format!("invalid scenario:\n{}", describe(&e, &self.source()))))
    }
}

/// Reads a text file, as an input error naming the file when it cannot.
pub fn read_text(path: &Path) -> anyhow::Result<String> {
    std::fs::read_to_string(path).map_err(|e| input_error(format!("{}: cannot read: {e}", path.display())))
}

/// Reads a solution file and checks it against the model.
pub fn read_solution(path: &Path, model: &Model) -> anyhow::Result<Solution> {
    let text = read_text(path)?;
    let solution: Solution = serde_json::from_str(&text)
        .map_err(|e| input_error(format!("{}: not a valid solution file: {e}", path.display())))?;
    check_solution(model, &solution, &path.display().to_string())?;
    Ok(solution)
}

/// Checks a solution against the model ([`Model::check_solution`]), as an input error
/// that starts with `source` (the file, and where in it the solution is) and names the
/// field: `runs/a/result.json: solution: waypoints: has 200001 entries, …`.
pub fn check_solution(model: &Model, solution: &Solution, source: &str) -> anyhow::Result<()> {
    model.check_solution(solution).map_err(|e| input_error(format!("{source}: {e}")))
}
