//! Measures GA, IPSO and PSO on the `seed` preset: for each P_WPT, constraint
//! handling and algorithm, several seeds of one island with the seed's stop rule
//! (6000 generations at most, 200 without improvement). Prints one line per run
//! and a summary table in Markdown.
//!
//! Usage: `cargo run --release -p skyisles-evolve --example measure_islands -- [SEEDS] [REPAIR] [KEY=VALUE …]`
//! (defaults: 5 seeds, repair on; REPAIR is `repair` or `no-repair`). Keys, each
//! optional:
//! - `power=40,30` P_WPT values in dBW (default `40,30`);
//! - `handling=paper,feasibility`, `algorithms=ga,ipso,pso`;
//! - `init=seed|mixed|vshape|range`: the seed's heuristic (default), [`UavInit::mixed`],
//!   every member around the V-shaped path, or around the straight path with δ from
//!   `delta_range`; `delta_range=LO:HI` and `v_fraction=F` set those fields directly;
//! - `ga_u=U` (a number, or `dim` for the genome dimension); `ga_elite=K`;
//! - `vmax=V`: a velocity bound per gene for IPSO and PSO;
//! - `generations=G`, `stagnation=S`: the stop rule (IPSO's horizon follows G).

use std::time::Duration;

use skyisles_evolve::{
    AlgorithmConfig, ConstraintHandling, IslandConfig, Problem, StopCriteria, UavInit, UavProblem, run,
};
use skyisles_model::{Model, Scenario};

fn main() {
    let mut args = std::env::args().skip(1).peekable();
    let seeds: u64 =
        args.next_if(|s| s.parse::<u64>().is_ok()).map(|s| s.parse().expect("SEEDS is a number")).unwrap_or(5);
    let repair = args.next_if(|s| s == "repair" || s == "no-repair").is_none_or(|s| s == "repair");
    let mut powers = vec![40.0, 30.0];
    let mut handlings = vec![ConstraintHandling::Paper, ConstraintHandling::Feasibility];
    let mut algorithms = vec!["ga".to_string(), "ipso".to_string(), "pso".to_string()];
    let mut init = UavInit::default();
    let mut ga_u: Option<String> = None;
    let mut ga_elite: Option<usize> = None;
    let mut vmax: Option<f64> = None;
    let mut stop = StopCriteria::default();
    for arg in args {
        let (key, value) = arg.split_once('=').unwrap_or_else(|| panic!("`{arg}` is not KEY=VALUE"));
        let list = || value.split(',').map(str::trim).filter(|s| !s.is_empty());
        match key {
            "power" => powers = list().map(|p| p.parse().expect("power in dBW")).collect(),
            "handling" => {
                handlings = list()
                    .map(|h| match h {
                        "paper" => ConstraintHandling::Paper,
                        "feasibility" => ConstraintHandling::Feasibility,
                        _ => panic!("unknown handling `{h}`"),
                    })
                    .collect()
            }
            "algorithms" => algorithms = list().map(str::to_string).collect(),
            "init" => {
                init = match value {
                    "seed" => UavInit::default(),
                    "mixed" => UavInit::mixed(),
                    "vshape" => UavInit { v_shape_fraction: 1.0, ..UavInit::default() },
                    "range" => UavInit { delta_range: Some([0.1, 0.6]), ..UavInit::default() },
                    _ => panic!("unknown init `{value}`"),
                }
            }
            "delta_range" => {
                let (lo, hi) = value.split_once(':').expect("LO:HI");
                init.delta_range = Some([lo.parse().expect("LO"), hi.parse().expect("HI")]);
            }
            "v_fraction" => init.v_shape_fraction = value.parse().expect("a fraction"),
            "sigma" => init.sigma = value.parse().expect("a number"),
            "v_sigma" => init.v_shape_sigma = Some(value.parse().expect("a number")),
            "ga_u" => ga_u = Some(value.to_string()),
            "ga_elite" => ga_elite = Some(value.parse().expect("a count")),
            "vmax" => vmax = Some(value.parse().expect("a velocity bound")),
            "generations" => stop.max_generations = value.parse().expect("a count"),
            "stagnation" => stop.stagnation = value.parse().expect("a count"),
            _ => panic!("unknown key `{key}`"),
        }
    }
    let mut table = Vec::new();
    for &dbw in &powers {
        let label = format!("{dbw} dBW");
        let mut scenario = Scenario::default();
        scenario.power.p_wpt_w = 10f64.powf(dbw / 10.0);
        let model = Model::new(&scenario).expect("the seed preset is valid");
        let problem = UavProblem::from_model(model, init);
        for &constraints in &handlings {
            for name in &algorithms {
                let mut algorithm = AlgorithmConfig::by_name(name).expect("known algorithm");
                if let AlgorithmConfig::Ga(c) = &mut algorithm {
                    if let Some(u) = &ga_u {
                        c.mutation_u =
                            if u == "dim" { problem.dimension() as f64 } else { u.parse().expect("ga_u is a number") };
                    }
                    if let Some(k) = ga_elite {
                        c.elite = k;
                    }
                }
                match &mut algorithm {
                    AlgorithmConfig::Ipso(c) => c.velocity_limit = vmax.or(c.velocity_limit),
                    AlgorithmConfig::Pso(c) => c.velocity_limit = vmax.or(c.velocity_limit),
                    AlgorithmConfig::Ga(_) | AlgorithmConfig::Memetic(_) => {}
                }
                let config = IslandConfig { algorithm, constraints, repair };
                let mut mbit = Vec::new();
                let (mut gens, mut time, mut evals, mut feasible) = (0, Duration::ZERO, 0, 0);
                for seed in 0..seeds {
                    let o = run(&problem, &config, &stop, seed).expect("valid configuration");
                    let e = o.best.evaluation;
                    let delivered = if e.feasible { UavProblem::delivered_mbit(&e) } else { f64::NAN };
                    println!(
                        "{label} {constraints:?} {name} seed {seed}: {delivered:.3} Mbit feasible={} gens={} {:.2}s {:.0} eval/s ({})",
                        e.feasible,
                        o.generations,
                        o.elapsed.as_secs_f64(),
                        o.evaluations_per_second(),
                        o.stop
                    );
                    feasible += e.feasible as usize;
                    if e.feasible {
                        mbit.push(delivered);
                    }
                    gens += o.generations;
                    time += o.elapsed;
                    evals += o.evaluations;
                }
                let best = mbit.iter().copied().fold(f64::NAN, f64::max);
                let mean = mbit.iter().sum::<f64>() / mbit.len() as f64;
                table.push(format!(
                    "| {label} | {:?} | {name} | {best:.2} | {mean:.2} | {feasible}/{seeds} | {:.0} | {:.2} | {:.0} |",
                    constraints,
                    gens as f64 / seeds as f64,
                    time.as_secs_f64() / seeds as f64,
                    evals as f64 / time.as_secs_f64(),
                ));
            }
        }
    }
    println!(
        "\nrepair: {repair}, init: {init:?}, ga_u: {ga_u:?}, ga_elite: {ga_elite:?}, vmax: {vmax:?}, stop: {stop:?}\n"
    );
    println!(
        "| P_WPT | handling | algorithm | best Mbit | mean Mbit | feasible | mean generations | mean wall s | eval/s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for row in table {
        println!("{row}");
    }
}
