//! One-way migrant latency between two processes, measured as half a round trip: this
//! process (island 0) sends one migrant to a child process (island 1) which sends it
//! straight back. Two ways to wait: spinning on `receive` ("poll"), and sleeping on the
//! wake-up listener ("wake", as the runtime does).
//!
//! `cargo run --release -p skyisles-transport --example latency [-- ROUNDS GENES]`

use std::process::Command;
use std::time::{Duration, Instant};

use skyisles_transport::*;

const QUIT_EPOCH: u64 = u64::MAX;
const CONNECT_EPOCH: u64 = u64::MAX - 1;

fn space(id: &str) -> RunSpace {
    RunSpace::new(RunId::new(id).unwrap(), &RunSecret::from_bytes([7; 16]), Sizing::new(2, 1).unwrap()).unwrap()
}

fn emigrant(genome: &[f64]) -> Emigrant<'_> {
    Emigrant { genome, objective: 1.0, violation: 0.0, feasible: true }
}

/// Receives one accepted migrant, spinning or sleeping on the listener.
fn next(rx: &mut MigrantReceiver, wake: Option<&WakeListener>, deadline: Instant) -> Option<Migrant> {
    while Instant::now() < deadline {
        match rx.receive().unwrap() {
            Some(Received::Accepted(m)) => return Some(m),
            Some(Received::Rejected(r)) => panic!("rejected: {r:?}"),
            None => {
                if let Some(wake) = wake {
                    wake.wait(Duration::from_millis(100)).unwrap();
                } else {
                    std::hint::spin_loop();
                }
            }
        }
    }
    None
}

fn echo(run_id: &str, genes: usize, use_wake: bool) {
    let space = space(run_id);
    let endpoint = Endpoint::open(&space, Role::Worker(1)).unwrap();
    let wake = endpoint.wake_listener().unwrap();
    let mut rx = endpoint.migrant_receiver(&[0], genes).unwrap();
    let mut tx = endpoint.migrant_sender(1, genes, &[0]).unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    while let Some(m) = next(&mut rx, use_wake.then_some(&wake), deadline) {
        if m.epoch == QUIT_EPOCH {
            break;
        }
        tx.send_batch(m.epoch, m.generation, &[emigrant(&m.genome)]).unwrap();
    }
}

fn measure(rounds: usize, genes: usize, use_wake: bool) -> Vec<Duration> {
    let run_id = format!("lat{}-{}", std::process::id(), if use_wake { "wake" } else { "poll" });
    let space = space(&run_id);
    let endpoint = Endpoint::open(&space, Role::Worker(0)).unwrap();
    let wake = endpoint.wake_listener().unwrap();
    let mut rx = endpoint.migrant_receiver(&[1], genes).unwrap();
    let mut tx = endpoint.migrant_sender(0, genes, &[1]).unwrap();
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--echo", &run_id, &genes.to_string(), if use_wake { "wake" } else { "poll" }])
        .spawn()
        .unwrap();
    let genome: Vec<f64> = (0..genes).map(|i| i as f64 / genes as f64).collect();
    // Until the child has subscribed, migrants go nowhere: ping until one comes back.
    let connected = Instant::now() + Duration::from_secs(10);
    loop {
        tx.send_batch(CONNECT_EPOCH, 0, &[emigrant(&genome)]).unwrap();
        if next(&mut rx, None, Instant::now() + Duration::from_millis(20)).is_some() {
            break;
        }
        assert!(Instant::now() < connected, "the echo process never connected");
    }
    while next(&mut rx, None, Instant::now() + Duration::from_millis(50)).is_some() {}
    let mut half_trips = Vec::with_capacity(rounds);
    let warmup = rounds / 10;
    for round in 0..rounds + warmup {
        let start = Instant::now();
        tx.send_batch(round as u64, 0, &[emigrant(&genome)]).unwrap();
        let back = next(&mut rx, use_wake.then_some(&wake), start + Duration::from_secs(10))
            .expect("the echo process did not answer");
        assert_eq!(back.epoch, round as u64);
        if round >= warmup {
            half_trips.push(start.elapsed() / 2);
        }
    }
    tx.send_batch(QUIT_EPOCH, 0, &[emigrant(&genome)]).unwrap();
    child.wait().unwrap();
    drop((rx, tx, wake, endpoint));
    space.remove_residue().unwrap();
    half_trips.sort();
    half_trips
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("--echo") {
        echo(&args[2], args[3].parse().unwrap(), args[4] == "wake");
        return;
    }
    let rounds: usize = args.get(1).map_or(2000, |a| a.parse().unwrap());
    let genes: usize = args.get(2).map_or(128, |a| a.parse().unwrap());
    for use_wake in [false, true] {
        let t = measure(rounds, genes, use_wake);
        let pct = |p: f64| t[((t.len() - 1) as f64 * p) as usize];
        println!(
            "{:>4}: one-way migrant latency ({genes} genes, {rounds} round trips): median {:.2?}, p90 {:.2?}, p99 {:.2?}",
            if use_wake { "wake" } else { "poll" },
            pct(0.5),
            pct(0.9),
            pct(0.99)
        );
    }
}
