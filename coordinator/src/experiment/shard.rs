//! Splitting an experiment over processes and hosts: the numbered run list
//! (`--list`), and which of its runs one shard does (`--task I --tasks N`, or a
//! cluster's array variables).
//!
//! The list is every run of the invocation once, in the order of the files, then of
//! each experiment's points, methods and seeds; a run several experiments ask for
//! (Figs. 3a and 4) is listed where it first appears, under every experiment that
//! asks for it. It depends on the files and the profile only, never on what is
//! finished, so shards started at different times agree on it. Shard `I` of `N` does
//! the runs whose index is `I` modulo `N`.
//!
//! Where the shard comes from, first match wins:
//! - `--task I --tasks N`;
//! - Slurm's job arrays: `SLURM_ARRAY_TASK_ID`, less `SLURM_ARRAY_TASK_MIN` (0 if
//!   unset), divided by `SLURM_ARRAY_TASK_STEP` (1 if unset), of
//!   `SLURM_ARRAY_TASK_COUNT` shards (or `--tasks`); an array that is not a range
//!   (`--array=1,4,9`) is refused, as its tasks cannot be numbered 0 … N − 1;
//! - Kubernetes' Indexed Jobs: `JOB_COMPLETION_INDEX`, with `--tasks` (the Job's
//!   `completions`, which the pod's environment does not hold).
//!
//! One shard of one is no shard: the invocation is the whole experiment (and writes
//! the tables). An empty variable counts as unset; a malformed one, an index out of range and
//! `--tasks 0` are input errors naming the flag or the variable.

use std::collections::BTreeMap;
use std::path::Path;

use super::definition::{Experiment, Method};
use super::runner::{RunSpec, Task};
use crate::inputs::input_error;

/// The Slurm array index.
pub const SLURM_ID: &str = "SLURM_ARRAY_TASK_ID";
/// The number of tasks of the Slurm array.
pub const SLURM_COUNT: &str = "SLURM_ARRAY_TASK_COUNT";
/// The Slurm array's first index.
pub const SLURM_MIN: &str = "SLURM_ARRAY_TASK_MIN";
/// The Slurm array's last index.
pub const SLURM_MAX: &str = "SLURM_ARRAY_TASK_MAX";
/// The Slurm array's step.
pub const SLURM_STEP: &str = "SLURM_ARRAY_TASK_STEP";
/// The completion index of a Kubernetes Indexed Job's pod.
pub const K8S_INDEX: &str = "JOB_COMPLETION_INDEX";

/// One run of the invocation, at its place in the list.
#[derive(Debug, Clone)]
pub struct Planned {
    /// Its index in the list.
    pub index: usize,
    /// The experiments that ask for it, in file order.
    pub experiments: Vec<String>,
    /// The point's label, e.g. `30 dBW`.
    pub point: String,
    /// The method.
    pub method: Method,
    /// The run seed.
    pub seed: u64,
    /// What to run, and where.
    pub task: Task,
}

impl Planned {
    /// Its `--list` line: index, experiments, point, method, seed and run directory,
    /// separated by tabs.
    pub fn line(&self) -> String {
        format!(
            "{}\t{}\t{}\t{}\t{}\t{}",
            self.index,
            self.experiments.join(","),
            self.point,
            self.method.name(),
            self.seed,
            self.task.spec.key()
        )
    }

    /// How a missing run is named: `#12 (30 dBW, ga, seed 1)`.
    pub fn short(&self) -> String {
        format!("#{} ({}, {}, seed {})", self.index, self.point, self.method.name(), self.seed)
    }
}

/// Every run of `experiments` once, numbered (see the module's documentation), each in
/// its directory under `runs_dir`.
pub fn plan(experiments: &[Experiment], runs_dir: &Path) -> Vec<Planned> {
    let mut list: Vec<Planned> = Vec::new();
    let mut at: BTreeMap<String, usize> = BTreeMap::new();
    for e in experiments {
        for (point, &x) in e.sweep.values.iter().enumerate() {
            for &method in &e.methods {
                for seed in method.seeds(e.profile.seeds) {
                    let spec = RunSpec::new(e, point, method, seed);
                    let key = spec.key();
                    if let Some(&i) = at.get(&key) {
                        if !list[i].experiments.contains(&e.id) {
                            list[i].experiments.push(e.id.clone());
                        }
                        continue;
                    }
                    let label = format!("{} {} {} seed {seed}", e.id, e.sweep.point_label(x), method.name());
                    at.insert(key.clone(), list.len());
                    list.push(Planned {
                        index: list.len(),
                        experiments: vec![e.id.clone()],
                        point: e.sweep.point_label(x),
                        method,
                        seed,
                        task: Task { dir: runs_dir.join(&key), work: spec.work(), spec, label },
                    });
                }
            }
        }
    }
    list
}

/// Shard `index` of `count`: the runs whose list index is `index` modulo `count`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Shard {
    /// 0 … count − 1.
    pub index: usize,
    /// At least 1.
    pub count: usize,
    /// Where it was given, for messages: `--task 1 --tasks 4`, `SLURM_ARRAY_TASK_ID=5 …`.
    pub source: String,
}

impl Shard {
    /// Whether the run at list index `run` is this shard's.
    pub fn selects(&self, run: usize) -> bool {
        run % self.count == self.index
    }
}

/// A variable's value as a number, `None` when unset or empty.
fn number(env: &impl Fn(&str) -> Option<String>, name: &str) -> anyhow::Result<Option<usize>> {
    match env(name).filter(|v| !v.is_empty()) {
        None => Ok(None),
        Some(v) => v.trim().parse::<usize>().map(Some).map_err(|_| {
            input_error(format!("{name}={v:?} in the environment: not a whole number (0 or more); a shard's index and count are whole numbers"))
        }),
    }
}

/// The shard of this process from `--task` and `--tasks` and, without `--task`, the
/// environment `env` reads (see the module's documentation); `None`: every run.
pub fn resolve(
    task: Option<usize>,
    tasks: Option<usize>,
    env: impl Fn(&str) -> Option<String>,
) -> anyhow::Result<Option<Shard>> {
    if tasks == Some(0) {
        return Err(input_error("--tasks 0: there is at least one shard (--tasks 1 runs everything)"));
    }
    if let Some(i) = task {
        let Some(n) = tasks else {
            return Err(input_error(format!("--task {i} needs --tasks N, the number of shards")));
        };
        if i >= n {
            return Err(input_error(format!("--task {i}: not below --tasks {n} (shards are numbered 0 to {})", n - 1)));
        }
        return Ok(Some(Shard { index: i, count: n, source: format!("--task {i} --tasks {n}") }));
    }
    if let Some(id) = number(&env, SLURM_ID)? {
        let min = number(&env, SLURM_MIN)?.unwrap_or(0);
        let step = number(&env, SLURM_STEP)?.unwrap_or(1);
        let count = match tasks {
            Some(n) => n,
            None => number(&env, SLURM_COUNT)?.ok_or_else(|| {
                input_error(format!("{SLURM_ID}={id} is set but {SLURM_COUNT} is not: give --tasks N"))
            })?,
        };
        if count == 0 {
            return Err(input_error(format!("{SLURM_COUNT}=0: there is at least one shard")));
        }
        if step == 0 {
            return Err(input_error(format!("{SLURM_STEP}=0: an array's step is at least 1")));
        }
        let source = format!("{SLURM_ID}={id}, {SLURM_MIN}={min}, {SLURM_STEP}={step}, {count} shards");
        let offset = id.checked_sub(min).filter(|o| o % step == 0).ok_or_else(|| {
            input_error(format!("{SLURM_ID}={id} is not {SLURM_MIN}={min} plus a multiple of {SLURM_STEP}={step}"))
        })?;
        let index = offset / step;
        if index >= count {
            return Err(input_error(format!(
                "{SLURM_ID}={id}: shard {index} ({SLURM_ID} − {SLURM_MIN}) / {SLURM_STEP}, not below {count} \
                 ({}); give --task and --tasks for an array that is not a range",
                if tasks.is_some() { "--tasks" } else { SLURM_COUNT }
            )));
        }
        if tasks.is_none()
            && let Some(max) = number(&env, SLURM_MAX)?
            && min.checked_add((count - 1).saturating_mul(step)) != Some(max)
        {
            return Err(input_error(format!(
                "{SLURM_COUNT}={count} tasks from {SLURM_MIN}={min} to {SLURM_MAX}={max} by {step} are not a range \
                 (--array=1,4,9?): give --task I --tasks N instead"
            )));
        }
        return Ok(Some(Shard { index, count, source }));
    }
    if let Some(index) = number(&env, K8S_INDEX)? {
        let Some(count) = tasks else {
            return Err(input_error(format!(
                "{K8S_INDEX}={index} is set (a Kubernetes Indexed Job): give --tasks N, the Job's completions"
            )));
        };
        if index >= count {
            return Err(input_error(format!("{K8S_INDEX}={index}: not below --tasks {count}")));
        }
        return Ok(Some(Shard { index, count, source: format!("{K8S_INDEX}={index}, --tasks {count}") }));
    }
    match tasks {
        Some(n) => {
            Err(input_error(format!("--tasks {n} needs --task I, or {SLURM_ID} or {K8S_INDEX} in the environment")))
        }
        None => Ok(None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(vars: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let vars: BTreeMap<String, String> = vars.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        move |k| vars.get(k).cloned()
    }

    fn shard(task: Option<usize>, tasks: Option<usize>, vars: &[(&str, &str)]) -> Option<(usize, usize)> {
        resolve(task, tasks, env(vars)).unwrap().map(|s| (s.index, s.count))
    }

    fn refused(task: Option<usize>, tasks: Option<usize>, vars: &[(&str, &str)]) -> String {
        let e = resolve(task, tasks, env(vars)).unwrap_err();
        assert!(e.downcast_ref::<skyisles_run::InputError>().is_some(), "not an input error: {e}");
        e.to_string()
    }

    #[test]
    fn flags_win_over_the_environment() {
        let slurm = [(SLURM_ID, "3"), (SLURM_COUNT, "4")];
        assert_eq!(shard(None, None, &[]), None);
        assert_eq!(shard(Some(1), Some(2), &slurm), Some((1, 2)));
        assert_eq!(shard(Some(0), Some(1), &[(K8S_INDEX, "7")]), Some((0, 1)));
        assert_eq!(shard(None, None, &slurm), Some((3, 4)));
    }

    #[test]
    fn slurm_indices_start_at_the_array_minimum_and_follow_its_step() {
        let at = |id: &str, min: &str, max: &str, step: &str, count: &str| {
            shard(
                None,
                None,
                &[(SLURM_ID, id), (SLURM_MIN, min), (SLURM_MAX, max), (SLURM_STEP, step), (SLURM_COUNT, count)],
            )
        };
        // --array=1-8
        assert_eq!(at("1", "1", "8", "1", "8"), Some((0, 8)));
        assert_eq!(at("8", "1", "8", "1", "8"), Some((7, 8)));
        // --array=10-16:3 → 10, 13, 16
        assert_eq!(at("13", "10", "16", "3", "3"), Some((1, 3)));
        // --array=0-3%2 (at most 2 at once): as 0-3.
        assert_eq!(at("2", "0", "3", "1", "4"), Some((2, 4)));
        // Without MIN and STEP (older Slurm, or set by hand): from 0 by 1.
        assert_eq!(shard(None, None, &[(SLURM_ID, "2"), (SLURM_COUNT, "3")]), Some((2, 3)));
        // --tasks instead of the count.
        assert_eq!(shard(None, Some(5), &[(SLURM_ID, "4"), (SLURM_MIN, "0")]), Some((4, 5)));
        // --array=1,4,9: no numbering 0 … N − 1.
        assert!(
            refused(None, None, &[(SLURM_ID, "4"), (SLURM_MIN, "1"), (SLURM_MAX, "9"), (SLURM_COUNT, "3")])
                .contains("not a range")
        );
        assert!(
            refused(None, None, &[(SLURM_ID, "12"), (SLURM_MIN, "10"), (SLURM_STEP, "3"), (SLURM_COUNT, "3")])
                .contains(
                    "SLURM_ARRAY_TASK_ID=12 is not SLURM_ARRAY_TASK_MIN=10 plus a multiple of SLURM_ARRAY_TASK_STEP=3"
                )
        );
    }

    #[test]
    fn bad_values_are_input_errors_naming_the_flag_or_variable() {
        assert!(refused(None, Some(0), &[]).contains("--tasks 0"));
        assert!(refused(Some(4), Some(4), &[]).contains("--task 4: not below --tasks 4 (shards are numbered 0 to 3)"));
        assert!(refused(Some(1), None, &[]).contains("--task 1 needs --tasks"));
        assert!(refused(None, Some(3), &[]).contains("--tasks 3 needs --task I"));
        assert!(refused(None, None, &[(SLURM_ID, "x1"), (SLURM_COUNT, "2")]).contains("SLURM_ARRAY_TASK_ID=\"x1\""));
        assert!(refused(None, None, &[(SLURM_ID, "-1"), (SLURM_COUNT, "2")]).contains("SLURM_ARRAY_TASK_ID=\"-1\""));
        assert!(
            refused(None, None, &[(SLURM_ID, "1"), (SLURM_COUNT, "two")]).contains("SLURM_ARRAY_TASK_COUNT=\"two\"")
        );
        assert!(refused(None, None, &[(SLURM_ID, "1")]).contains("SLURM_ARRAY_TASK_COUNT is not"));
        assert!(
            refused(None, None, &[(SLURM_ID, "2"), (SLURM_COUNT, "2")])
                .contains("not below 2 (SLURM_ARRAY_TASK_COUNT)")
        );
        assert!(
            refused(None, None, &[(SLURM_ID, "0"), (SLURM_MIN, "1"), (SLURM_COUNT, "2")])
                .contains("SLURM_ARRAY_TASK_MIN=1")
        );
        assert!(
            refused(None, None, &[(SLURM_ID, "0"), (SLURM_STEP, "0"), (SLURM_COUNT, "2")])
                .contains("SLURM_ARRAY_TASK_STEP=0")
        );
        assert!(refused(None, None, &[(K8S_INDEX, "1")]).contains("JOB_COMPLETION_INDEX=1 is set"));
        assert!(refused(None, Some(2), &[(K8S_INDEX, "2")]).contains("JOB_COMPLETION_INDEX=2: not below --tasks 2"));
        assert!(refused(None, Some(2), &[(K8S_INDEX, "one")]).contains("JOB_COMPLETION_INDEX=\"one\""));
        // Empty is unset.
        assert_eq!(shard(None, None, &[(SLURM_ID, ""), (K8S_INDEX, "")]), None);
        assert_eq!(shard(None, Some(2), &[(K8S_INDEX, "1")]), Some((1, 2)));
    }

    #[test]
    fn every_run_belongs_to_exactly_one_shard() {
        for count in 1..6 {
            for run in 0..20 {
                let owners =
                    (0..count).filter(|&index| Shard { index, count, source: String::new() }.selects(run)).count();
                assert_eq!(owners, 1, "run {run} of {count} shards");
            }
        }
    }

    #[test]
    fn the_list_numbers_each_run_once_in_definition_order() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/experiments");
        let experiments =
            super::super::definition::load(&[dir.join("fig3a.toml"), dir.join("fig4.toml")], "quick").unwrap();
        let list = plan(&experiments, Path::new("runs"));
        let keys: std::collections::BTreeSet<String> = list.iter().map(|p| p.task.spec.key()).collect();
        assert_eq!(keys.len(), list.len(), "a run listed twice");
        assert!(list.iter().enumerate().all(|(i, p)| p.index == i));
        // Fig. 4 sweeps the T of Fig. 3a: their shared runs are listed once, under both.
        assert!(list.iter().any(|p| p.experiments == ["fig3a", "fig4"]), "no run shared");
        assert_eq!(list[0].experiments[0], "fig3a");
        let again = plan(&experiments, Path::new("runs"));
        assert_eq!(
            list.iter().map(Planned::line).collect::<Vec<_>>(),
            again.iter().map(Planned::line).collect::<Vec<_>>()
        );
        let first = &list[0];
        assert_eq!(first.line().split('\t').count(), 6);
        assert_eq!(first.task.dir, Path::new("runs").join(first.task.spec.key()));
    }
}
