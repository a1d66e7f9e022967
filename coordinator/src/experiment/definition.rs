//! Experiment definitions: the TOML files of `deploy/experiments/`, read and checked
//! in one place. A definition names the swept scenario key and its values, the methods,
//! the run settings of each profile, the plots and the seed's claims to check; a file
//! may instead `include` other definitions (`all.toml`).
//!
//! Everything is checked here (keys, sweep values through the scenario builder, the
//! profile, plot and claim references), so that the runner never meets a bad value.
//!
//! Sizes are bounded before anything is expanded from them: at most [`MAX_POINTS`]
//! sweep values and [`MAX_SEEDS`] seeds per experiment, the run limits of
//! `skyisles run` for the profile (population, population × genome length at every
//! point, generations, stagnation, the hybrid's islands), and [`MAX_RUNS`] runs per
//! invocation ([`planned_runs`]); beyond [`CONFIRM_RUNS`] runs to do, `skyisles
//! experiment` asks for `--yes`.

use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use skyisles_evolve::{ConstraintHandling, MAX_GENERATIONS, MAX_POPULATION, UavInit, check_population_genes};
use skyisles_model::{Model, Scenario, ScenarioBuilder};

use crate::inputs::{input_error, read_text};

/// Most values one sweep may have.
pub const MAX_POINTS: usize = 1000;

/// Most seeds one profile may ask for.
pub const MAX_SEEDS: u64 = 1000;

/// Most runs one invocation may plan, over all its experiments (counted before
/// experiments that share runs are merged). Beyond it nothing is expanded, even with
/// `--yes`: the run list alone would take hundreds of megabytes.
pub const MAX_RUNS: u64 = 100_000;

/// Runs to do beyond which `skyisles experiment` refuses to start without `--yes`
/// (the shipped `all.toml` has 1144 at `--profile full`).
pub const CONFIRM_RUNS: usize = 2000;

/// One method of a comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The seed's GA, one island in-process.
    Ga,
    /// The seed's improved PSO, one island in-process.
    Ipso,
    /// The global-best PSO baseline, one island in-process.
    Pso,
    /// Our block coordinate descent (Tran's blocks with the joint δ step, LP re-scoring
    /// and a second start), in-process.
    Bcd,
    /// Tran et al.'s block coordinate descent as published (V-shaped start, exact δ LP
    /// alternating with the SCA trajectory block, their stopping rule), in-process.
    BcdTran,
    /// The seed's algorithms as islands: `skyisles run` with worker processes, δ as
    /// genes, no polish (not in the seed).
    Hybrid,
    /// `skyisles run`'s default island model: the exact split, Deb's rules and the final
    /// polish (not in the seed).
    Islands,
    /// `skyisles run --algorithm multistart`: our BCD's blocks from the run's random
    /// starts (16 by default), in-process (not in the seed).
    Multistart,
}

impl Method {
    /// Whether the method is a `skyisles run` with worker processes.
    pub fn is_run(self) -> bool {
        matches!(self, Method::Hybrid | Method::Islands)
    }

    /// Whether the method is one of the BCDs.
    pub fn is_bcd(self) -> bool {
        matches!(self, Method::Bcd | Method::BcdTran)
    }

    /// The seeds the method runs with, of a profile's `seeds` (BCD is deterministic:
    /// one run).
    pub fn seeds(self, seeds: u64) -> std::ops::Range<u64> {
        if self.is_bcd() { 0..1 } else { 0..seeds }
    }

    /// Every method; a method's place here is its colour in the figures (Tran's BCD
    /// last, so that the other methods keep theirs).
    pub const ALL: [Method; 8] = [
        Method::Ga,
        Method::Ipso,
        Method::Pso,
        Method::Bcd,
        Method::Hybrid,
        Method::Islands,
        Method::BcdTran,
        Method::Multistart,
    ];

    /// The short name used in files.
    pub fn name(self) -> &'static str {
        match self {
            Method::Ga => "ga",
            Method::Ipso => "ipso",
            Method::Pso => "pso",
            Method::Bcd => "bcd",
            Method::BcdTran => "bcd-tran",
            Method::Hybrid => "hybrid",
            Method::Islands => "islands",
            Method::Multistart => "multistart",
        }
    }

    /// The name in figures and the report.
    pub fn label(self) -> &'static str {
        match self {
            Method::Ga => "GA",
            Method::Ipso => "IPSO",
            Method::Pso => "PSO",
            Method::Bcd => "BCD (ours)",
            Method::BcdTran => "BCD (Tran)",
            Method::Hybrid => "Islands (GA+IPSO)",
            Method::Islands => "Islands (default)",
            Method::Multistart => "Multi-start BCD",
        }
    }
}

/// What a plot shows on its y axis, per run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// Σ D_d of the best solution [Mbit]; an infeasible result delivers nothing (0).
    DeliveredMbit,
    /// Wall time of the run [s].
    WallTimeS,
    /// Delivered Mbit divided by the generations (BCD: outer iterations) needed to
    /// reach the final best (at least 1): the seed's Fig. 4b.
    MbitPerGeneration,
}

impl Metric {
    /// The axis label, with its unit.
    pub fn axis_label(self) -> &'static str {
        match self {
            Metric::DeliveredMbit => "Delivered data Σ D_d [Mbit]",
            Metric::WallTimeS => "Computation time [s]",
            Metric::MbitPerGeneration => "Delivered data per generation to converge [Mbit]",
        }
    }

    /// How a run's value is computed, as the report states it.
    pub fn definition(self) -> &'static str {
        match self {
            Metric::DeliveredMbit => "Σ D_d of the run's best plan; an infeasible plan delivers 0",
            Metric::WallTimeS => "the run's wall time, measured while the pool runs other runs beside it",
            Metric::MbitPerGeneration => {
                "the seed's Fig. 4b: the achievable rate (the delivered Mbit of the run's best plan, 0 when \
                 infeasible) divided by the generations needed to converge, the generation at which the run \
                 first reached its final best (BCD: outer iterations; at least 1)"
            }
        }
    }

    /// The short column name.
    pub fn name(self) -> &'static str {
        match self {
            Metric::DeliveredMbit => "delivered_mbit",
            Metric::WallTimeS => "wall_time_s",
            Metric::MbitPerGeneration => "mbit_per_generation",
        }
    }
}

/// The base scenario of an experiment.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// A preset name (default `seed`).
    #[serde(default)]
    pub preset: Option<String>,
    /// Fixed `KEY=VALUE` overrides applied before the swept key.
    #[serde(default)]
    pub set: Vec<String>,
}

/// The swept scenario key.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sweep {
    /// A scenario key, e.g. `power.p_wpt_w`.
    pub key: String,
    /// The values, as numbers in `unit`.
    pub values: Vec<f64>,
    /// A unit the scenario parser understands (`dBW`, `dBm`, `mW`); empty: the key's
    /// own SI unit.
    #[serde(default)]
    pub unit: String,
    /// The x-axis label, with its unit.
    pub label: String,
}

impl Sweep {
    /// The `KEY=VALUE` override of one value, e.g. `power.p_wpt_w="30 dBW"`.
    pub fn assignment(&self, value: f64) -> String {
        if self.unit.is_empty() {
            format!("{}={value}", self.key)
        } else {
            format!("{}=\"{value} {}\"", self.key, self.unit)
        }
    }

    /// The point's name in tables, e.g. `30 dBW`.
    pub fn point_label(&self, value: f64) -> String {
        if self.unit.is_empty() { format!("{value}") } else { format!("{value} {}", self.unit) }
    }
}

/// Run settings of one profile.
#[derive(Debug, Clone, Deserialize, serde::Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Repetitions: run seeds 0 … seeds − 1 (the same seeds at every point and method).
    pub seeds: u64,
    /// At most this many generations (BCD: its own iteration limit).
    pub generations: u64,
    /// Stop after this many generations without improvement (0: never).
    pub stagnation: u64,
    /// Population (swarm) size of every island.
    pub population: usize,
    /// How GA, IPSO and PSO rank infeasible solutions: `paper` (the seed's fitness −1
    /// for every infeasible one) or `feasibility` (Deb's rules: less violation is
    /// better). Under `paper` a population that starts wholly infeasible (the `seed`
    /// preset at 30 dBW) sees no difference between its members and cannot move
    /// towards feasibility.
    pub constraints: ConstraintHandling,
    /// The island hybrid's islands, in `skyisles run --islands` form.
    #[serde(default = "default_islands")]
    pub islands: String,
    /// Where every island method's populations start (BCD has its own start).
    #[serde(default)]
    pub init: Start,
}

/// The initial populations of an experiment's island methods.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Start {
    /// The seed's heuristic: every member around the straight path (`UavInit::default`).
    #[default]
    Seed,
    /// Half the members around Tran's V, every member's mean δ drawn from a range
    /// (`UavInit::mixed`): feasible starts where the straight path's are not.
    Mixed,
}

impl Start {
    /// The islands' initialization.
    pub fn init(self) -> UavInit {
        match self {
            Start::Seed => UavInit::default(),
            Start::Mixed => UavInit::mixed(),
        }
    }
}

fn default_islands() -> String {
    "ga:1,ipso:1".to_string()
}

/// Cores an island hybrid occupies: one per island of an `--islands` list
/// (`ga:2,ipso:1` → 3; a name without a count is one island).
pub fn hybrid_cores(islands: &str) -> usize {
    islands
        .split(',')
        .map(|part| part.split_once(':').map_or(1, |(_, n)| n.trim().parse::<usize>().unwrap_or(1)))
        .sum::<usize>()
        .max(1)
}

/// One figure drawn from the experiment's runs.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlotSpec {
    /// File stem and name in the report, e.g. `fig2a`.
    pub id: String,
    /// Its title.
    pub title: String,
    /// The y quantity.
    pub metric: Metric,
    /// The methods shown (default: all of the experiment's).
    #[serde(default)]
    pub methods: Vec<Method>,
    /// A logarithmic y axis.
    #[serde(default)]
    pub log_y: bool,
}

/// Which points of the sweep a comparison looks at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Points {
    /// Every point.
    #[default]
    All,
    /// The lowest third of the swept values (at least one point).
    Low,
    /// The highest third of the swept values (at least one point).
    High,
}

/// The direction of a trend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Increasing with the swept value.
    Rising,
    /// Decreasing with the swept value.
    Falling,
}

/// How a claim is checked against the summaries.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "check", rename_all = "snake_case", deny_unknown_fields)]
pub enum Check {
    /// Each method's mean moves in `direction`: the last point beyond the first and at
    /// least 2/3 of the steps that way; with `linear`, a least-squares line explains at
    /// least 90 % of the variance (R² ≥ 0.9).
    Trend {
        /// The methods.
        methods: Vec<Method>,
        /// Rising or falling.
        direction: Direction,
        /// Also require near-linearity.
        #[serde(default)]
        linear: bool,
    },
    /// The mean of every method of `a`, averaged over `points`, exceeds that of every
    /// method of `b`.
    Greater {
        /// The methods claimed larger.
        a: Vec<Method>,
        /// The methods claimed smaller.
        b: Vec<Method>,
        /// Which points.
        #[serde(default)]
        points: Points,
    },
    /// `method` has the largest mean among `among` at at least half the points.
    Highest {
        /// The method claimed best.
        method: Method,
        /// The competitors (default: the plot's methods).
        #[serde(default)]
        among: Vec<Method>,
    },
    /// In the best run of each point, the mean δ over the slots nearer the user than the
    /// GBS exceeds the mean δ over the slots nearer the GBS (transmit near the user,
    /// harvest near the GBS).
    TransmitsNearUser {
        /// The methods whose best runs are looked at (default: all).
        #[serde(default)]
        methods: Vec<Method>,
    },
}

impl Check {
    /// Every method the check names.
    pub fn methods(&self) -> Vec<Method> {
        match self {
            Check::Trend { methods, .. } | Check::TransmitsNearUser { methods } => methods.clone(),
            Check::Greater { a, b, .. } => a.iter().chain(b).copied().collect(),
            Check::Highest { method, among } => std::iter::once(*method).chain(among.iter().copied()).collect(),
        }
    }

    /// The same check with `from` replaced by `to` wherever it is named.
    pub fn replacing(&self, from: Method, to: Method) -> Check {
        let swap = |m: &Method| if *m == from { to } else { *m };
        let all = |v: &[Method]| v.iter().map(swap).collect::<Vec<_>>();
        match self {
            Check::Trend { methods, direction, linear } => {
                Check::Trend { methods: all(methods), direction: *direction, linear: *linear }
            }
            Check::Greater { a, b, points } => Check::Greater { a: all(a), b: all(b), points: *points },
            Check::Highest { method, among } => Check::Highest { method: swap(method), among: all(among) },
            Check::TransmitsNearUser { methods } => Check::TransmitsNearUser { methods: all(methods) },
        }
    }
}

/// A statement of the seed to check. (No `deny_unknown_fields` here: serde does not
/// support it with `flatten`; [`Check`] rejects unknown fields instead.)
#[derive(Debug, Clone, Deserialize)]
pub struct Claim {
    /// The statement, as the seed makes it.
    pub text: String,
    /// The plot whose metric it is about (default: the first plot).
    #[serde(default)]
    pub plot: Option<String>,
    /// How it is checked.
    #[serde(flatten)]
    pub check: Check,
}

/// What kind of figure an experiment draws besides its plots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Line plots of metrics against the swept value.
    #[default]
    Sweep,
    /// The best run's trajectory and time splitting at each point (Fig. 5), besides the
    /// plots.
    Trajectory,
}

/// One experiment file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExperimentFile {
    #[serde(default)]
    include: Vec<PathBuf>,
    id: Option<String>,
    title: Option<String>,
    #[serde(default)]
    kind: Kind,
    #[serde(default)]
    of_seed: bool,
    #[serde(default)]
    scenario: ScenarioSpec,
    sweep: Option<Sweep>,
    #[serde(default)]
    methods: Vec<Method>,
    #[serde(default)]
    profile: BTreeMap<String, Profile>,
    #[serde(default)]
    plot: Vec<PlotSpec>,
    #[serde(default)]
    claim: Vec<Claim>,
}

/// A checked experiment with its profile chosen.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// Directory name and report heading, e.g. `fig2a`.
    pub id: String,
    /// Title in the report.
    pub title: String,
    /// Plain sweep or trajectory figure.
    pub kind: Kind,
    /// Whether it reproduces a figure of the seed (`of_seed = true`): its claims are the
    /// seed's, and the report is the seed's reproduction. Any other experiment's claims
    /// are its author's.
    pub of_seed: bool,
    /// The base scenario.
    pub scenario: ScenarioSpec,
    /// The swept key.
    pub sweep: Sweep,
    /// The methods compared.
    pub methods: Vec<Method>,
    /// The chosen profile's name.
    pub profile_name: String,
    /// The chosen profile.
    pub profile: Profile,
    /// The plots.
    pub plots: Vec<PlotSpec>,
    /// The claims.
    pub claims: Vec<Claim>,
}

impl Experiment {
    /// The fixed overrides then the swept one, for point `index`.
    pub fn assignments(&self, index: usize) -> Vec<String> {
        let mut set = self.scenario.set.clone();
        set.push(self.sweep.assignment(self.sweep.values[index]));
        set
    }

    /// The plot of an id.
    pub fn plot(&self, id: Option<&str>) -> &PlotSpec {
        id.and_then(|id| self.plots.iter().find(|p| p.id == id)).unwrap_or(&self.plots[0])
    }

    /// The methods a plot shows.
    pub fn plot_methods(&self, plot: &PlotSpec) -> Vec<Method> {
        if plot.methods.is_empty() { self.methods.clone() } else { plot.methods.clone() }
    }
}

/// The runs the experiments ask for, counted without building any (experiments that
/// share runs count them twice, so this bounds the runs to do from above); `None`
/// beyond `u64`.
pub fn planned_runs(experiments: &[Experiment]) -> Option<u64> {
    experiments.iter().try_fold(0u64, |total, e| {
        let per_point = e.methods.iter().try_fold(0u64, |n, &m| {
            let seeds = m.seeds(e.profile.seeds);
            n.checked_add(seeds.end - seeds.start)
        })?;
        total.checked_add(per_point.checked_mul(e.sweep.values.len() as u64)?)
    })
}

/// Reads experiment files, following `include`s, and checks each with the profile.
pub fn load(files: &[PathBuf], profile: &str) -> anyhow::Result<Vec<Experiment>> {
    let mut out = Vec::new();
    for file in files {
        load_into(file, profile, &mut out, 0)?;
    }
    let mut seen = std::collections::BTreeSet::new();
    for e in &out {
        if !seen.insert(e.id.clone()) {
            return Err(input_error(format!("experiment id `{}` appears twice", e.id)));
        }
    }
    Ok(out)
}

fn load_into(file: &Path, profile: &str, out: &mut Vec<Experiment>, depth: usize) -> anyhow::Result<()> {
    if depth > 8 {
        return Err(input_error(format!("{}: includes nest too deep (a cycle?)", file.display())));
    }
    let text = read_text(file)?;
    let parsed: ExperimentFile = toml::from_str(&text).map_err(|e| {
        // The place as FILE:LINE:COLUMN (the parser's own text spans several lines).
        let at = e.span().map_or(String::new(), |span| {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            format!(":{line}:{column}")
        });
        input_error(format!("{}{at}: {}", file.display(), e.message()))
    })?;
    let base = file.parent().unwrap_or(Path::new("."));
    for inc in &parsed.include {
        load_into(&base.join(inc), profile, out, depth + 1)?;
    }
    if parsed.sweep.is_none() && parsed.id.is_none() && !parsed.include.is_empty() {
        return Ok(());
    }
    out.push(check(file, parsed, profile)?);
    Ok(())
}

fn check(file: &Path, f: ExperimentFile, profile_name: &str) -> anyhow::Result<Experiment> {
    let at = |msg: String| input_error(format!("{}: {msg}", file.display()));
    let id = f.id.ok_or_else(|| at("missing `id`".into()))?;
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
        return Err(at(format!("id `{id}`: use letters, digits, - and _")));
    }
    let sweep = f.sweep.ok_or_else(|| at("missing [sweep]".into()))?;
    if sweep.values.is_empty() || sweep.values.iter().any(|v| !v.is_finite()) {
        return Err(at("sweep.values: give at least one finite number".into()));
    }
    if sweep.values.len() > MAX_POINTS {
        return Err(at(format!("sweep.values: {} points; at most {MAX_POINTS}", sweep.values.len())));
    }
    if f.methods.is_empty() {
        return Err(at("methods: name at least one of ga, ipso, pso, bcd, bcd-tran, hybrid, islands".into()));
    }
    let profile = f.profile.get(profile_name).cloned().ok_or_else(|| {
        let known: Vec<&str> = f.profile.keys().map(String::as_str).collect();
        at(format!("no profile `{profile_name}` (defined: {})", known.join(", ")))
    })?;
    let key = |field: &str| format!("profile.{profile_name}.{field}");
    if !(1..=MAX_SEEDS).contains(&profile.seeds) {
        return Err(at(format!("{}: {} is not in 1..={MAX_SEEDS}", key("seeds"), profile.seeds)));
    }
    if !(1..=MAX_GENERATIONS).contains(&profile.generations) {
        return Err(at(format!("{}: {} is not in 1..={MAX_GENERATIONS}", key("generations"), profile.generations)));
    }
    if profile.stagnation > MAX_GENERATIONS {
        return Err(at(format!(
            "{}: {} is more than {MAX_GENERATIONS} (0 disables it)",
            key("stagnation"),
            profile.stagnation
        )));
    }
    if !(2..=MAX_POPULATION).contains(&profile.population) {
        return Err(at(format!("{}: {} is not in 2..={MAX_POPULATION}", key("population"), profile.population)));
    }
    skyisles_run::parse_islands(&profile.islands)
        .map_err(|e| at(format!("{}: {:?}: {e}", key("islands"), profile.islands)))?;
    let base = Scenario::preset(f.scenario.preset.as_deref().unwrap_or("seed"))
        .map_err(|e| at(format!("scenario.preset: {e}")))?;
    // Every point's scenario is built once here, so a bad key or value is an input
    // error before anything runs.
    for &value in &sweep.values {
        let mut builder = ScenarioBuilder::new(base.clone());
        for assignment in f.scenario.set.iter().chain(std::iter::once(&sweep.assignment(value))) {
            builder.set(assignment).map_err(|e| at(format!("`{assignment}`: {e}")))?;
        }
        let scenario = builder.build().map_err(|e| at(format!("sweep value {value}: {e}")))?;
        let model = Model::new(&scenario).map_err(|e| at(format!("sweep value {value}: {e}")))?;
        check_population_genes(&key("population"), profile.population, model.genome_len())
            .map_err(|e| at(format!("sweep value {value}: {}: {}", e.field, e.reason)))?;
    }
    let plots = if f.plot.is_empty() {
        vec![PlotSpec {
            id: id.clone(),
            title: f.title.clone().unwrap_or_else(|| id.clone()),
            metric: Metric::DeliveredMbit,
            methods: vec![],
            log_y: false,
        }]
    } else {
        f.plot
    };
    for p in &plots {
        if let Some(m) = p.methods.iter().find(|m| !f.methods.contains(m)) {
            return Err(at(format!("plot {}: method {} is not among the experiment's methods", p.id, m.name())));
        }
    }
    for c in &f.claim {
        if let Some(p) = &c.plot
            && !plots.iter().any(|q| &q.id == p)
        {
            return Err(at(format!("claim \"{}\": no plot `{p}`", c.text)));
        }
    }
    Ok(Experiment {
        title: f.title.unwrap_or_else(|| id.clone()),
        id,
        kind: f.kind,
        of_seed: f.of_seed,
        scenario: f.scenario,
        sweep,
        methods: f.methods,
        profile_name: profile_name.to_string(),
        profile,
        plots,
        claims: f.claim,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweep_assignments_use_the_unit() {
        let s = Sweep { key: "power.p_wpt_w".into(), values: vec![30.0], unit: "dBW".into(), label: String::new() };
        assert_eq!(s.assignment(30.0), "power.p_wpt_w=\"30 dBW\"");
        let s = Sweep { key: "time.flight_s".into(), values: vec![20.0], unit: String::new(), label: String::new() };
        assert_eq!(s.assignment(20.0), "time.flight_s=20");
    }

    #[test]
    fn hybrid_cores_count_islands() {
        assert_eq!(hybrid_cores("ga:2,ipso:1"), 3);
        assert_eq!(hybrid_cores("ga"), 1);
        assert_eq!(hybrid_cores("ga,pso:2"), 3);
    }

    #[test]
    fn a_bad_value_is_named_with_its_line_and_column() {
        let dir = std::env::temp_dir().join(format!("skyisles-definition-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("bad.toml");
        let text = "id = \"x\"\ntitle = \"t\"\n\n[profile.quick]\nseeds = 1\ninit = \"bogus\"\n";
        std::fs::write(&file, text).unwrap();
        let e = load(std::slice::from_ref(&file), "quick").unwrap_err().to_string();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(e.contains("bad.toml:6:8: unknown variant `bogus`, expected `seed` or `mixed`"), "{e}");
    }
}
