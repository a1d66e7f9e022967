//! Measures the BCD baseline on the `seed` preset: P_WPT 30, 34, 40 dBW (T = 20 s) and
//! T = 20, 40, 70 s (40 dBW). Prints objective, iterations and wall time per case.
//!
//! `cargo run -p skyisles-bcd --release --example measure_bcd`

use skyisles_bcd::{BcdOptions, solve};
use skyisles_model::{Model, Scenario, ScenarioBuilder};

fn main() {
    let cases: [(&str, &[&str]); 5] = [
        ("P_WPT 30 dBW, T 20 s", &["power.p_wpt_w=\"30 dBW\""]),
        ("P_WPT 34 dBW, T 20 s", &["power.p_wpt_w=\"34 dBW\""]),
        ("P_WPT 40 dBW, T 20 s", &[]),
        ("P_WPT 40 dBW, T 40 s", &["time.flight_s=40.0"]),
        ("P_WPT 40 dBW, T 70 s", &["time.flight_s=70.0"]),
    ];
    println!(
        "| case | N | objective [Mbit] | feasible | iterations | feasibility rounds | stop | wall time [s] | LP [s] | SCA [s] | best start |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for (name, sets) in cases {
        let mut b = ScenarioBuilder::new(Scenario::default());
        for s in sets {
            b.set(s).expect("valid override");
        }
        let model = Model::new(&b.build().expect("valid scenario")).expect("valid model");
        match solve(&model, &BcdOptions::default()) {
            Ok(o) => println!(
                "| {name} | {} | {:.3} | {} | {} | {} | {:?} | {:.2} | {:.2} | {:.2} | {} |",
                model.slots(),
                o.report.delivered_mbit,
                o.report.feasible,
                o.iterations,
                o.feasibility_iterations,
                o.stop_reason,
                o.wall_time_s,
                o.lp_time_s,
                o.sca_time_s,
                ["V (Tran)", "GBS first"].get(o.start_index).copied().unwrap_or("?")
            ),
            Err(e) => println!("| {name} | {} | error: {e} | | | | | | | | |", model.slots()),
        }
    }
}
