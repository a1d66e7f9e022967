//! Input errors (exit code 2) and the reading of a run's inputs: bounded text files and
//! the scenario a run's settings name. Every failure here is an [`InputError`] that
//! names the file, the key and the reason.

use std::path::Path;

use skyisles_model::{Model, Scenario, ScenarioBuilder, ScenarioErrors};

use crate::settings::ScenarioRef;

/// A usage or input error: the user must change a flag, a setting or a file.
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

pub use skyisles_output::safety::MAX_INPUT_FILE;

/// Reads a text file of at most [`MAX_INPUT_FILE`] bytes, as an input error naming the
/// file when it cannot.
pub fn read_text(path: &Path) -> anyhow::Result<String> {
    skyisles_output::safety::read_bounded(path, MAX_INPUT_FILE)
        .map_err(|reason| input_error(format!("{}: {reason}", path.display())))
}

fn describe(errors: &ScenarioErrors, source: &str) -> String {
    let lines: Vec<String> = errors.0.iter().map(|e| format!("  {source}: {}: {}", e.key, e.reason)).collect();
    lines.join("\n")
}

/// The model of a scenario read from `source`, as an input error naming it when the
/// scenario is invalid.
pub fn model_of(scenario: &Scenario, source: &str) -> anyhow::Result<Model> {
    let model =
        Model::new(scenario).map_err(|e| input_error(format!("invalid scenario:\n{}", describe(&e, source))))?;
    if let Some(bad) = model.kernel_fallback() {
        tracing::warn!(
            "the {bad} build of the evaluation kernel disagreed with the portable one; running {}",
            model.simd()
        );
    }
    Ok(model)
}

impl ScenarioRef {
    /// A short name of the source, for messages and results.
    pub fn source(&self) -> String {
        match (&self.file, &self.preset) {
            (Some(path), _) => path.display().to_string(),
            (None, Some(name)) => format!("preset {name}"),
            (None, None) => "preset seed".to_string(),
        }
    }

    /// Whether any scenario is named (a preset, a file or an override).
    pub fn given(&self) -> bool {
        self.preset.is_some() || self.file.is_some() || !self.set.is_empty()
    }

    /// The validated scenario. Every problem of the file, the overrides and the values
    /// is reported at once, each with its source and key.
    pub fn load(&self) -> anyhow::Result<Scenario> {
        let mut problems = Vec::new();
        let mut builder = match (&self.file, &self.preset) {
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
        model_of(&self.load()?, &self.source())
    }
}
