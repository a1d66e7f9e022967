//! The zenoh leg of a migrant between two hosts: round trips of a sealed payload the
//! size of one migrant frame at N = 40 (57 header bytes + 118 genes), echoed back.
//!
//!   ping serve tcp/0.0.0.0:7448          # on one host
//!   ping tcp/HOST:7448 [COUNT]           # on another: prints the round trips
//!
//! Each sample is sealed and opened like the bridge's (`deploy/hosts/measure.sh` runs it
//! between two network namespaces).

use std::time::{Duration, Instant};

use skyisles_bridge::{Seal, Token, ZenohOptions};
use zenoh::Wait;

const PING: &str = "skyisles/ping/ping";
const PONG: &str = "skyisles/ping/pong";
const FRAME: usize = 57 + 8 * 118;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seal = Seal::new(&Token::parse("00112233445566778899aabbccddeeff").expect("token"));
    match args.as_slice() {
        [serve, endpoint] if serve == "serve" => {
            let session = ZenohOptions { listen: vec![endpoint.clone()], ..Default::default() }.open().expect("open");
            let replier = session.clone();
            let _echo = session
                .declare_subscriber(PING)
                .callback(move |sample| {
                    if let Some(body) = seal.open(PING, &sample.payload().to_bytes()) {
                        let _ = replier.put(PONG, seal.seal(PONG, body)).wait();
                    }
                })
                .wait()
                .expect("subscriber");
            loop {
                std::thread::sleep(Duration::from_secs(60));
            }
        }
        [endpoint, rest @ ..] => {
            let count: usize = rest.first().and_then(|c| c.parse().ok()).unwrap_or(2000);
            let session = ZenohOptions { connect: vec![endpoint.clone()], ..Default::default() }.open().expect("open");
            let (tx, rx) = std::sync::mpsc::channel::<()>();
            let opener = seal.clone();
            let _pong = session
                .declare_subscriber(PONG)
                .callback(move |sample| {
                    if opener.open(PONG, &sample.payload().to_bytes()).is_some() {
                        let _ = tx.send(());
                    }
                })
                .wait()
                .expect("subscriber");
            let publisher = session.declare_publisher(PING).wait().expect("publisher");
            let until = Instant::now() + Duration::from_secs(10);
            while !publisher.matching_status().wait().is_ok_and(|m| m.matching()) && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(10));
            }
            let body = vec![0x5a_u8; FRAME];
            let mut rtt = Vec::with_capacity(count);
            for i in 0..count + 100 {
                let start = Instant::now();
                publisher.put(seal.seal(PING, &body)).wait().expect("put");
                if rx.recv_timeout(Duration::from_secs(5)).is_err() {
                    eprintln!("no answer to ping {i}");
                    std::process::exit(1);
                }
                if i >= 100 {
                    rtt.push(start.elapsed().as_secs_f64() * 1e6);
                }
            }
            rtt.sort_by(f64::total_cmp);
            let q = |p: f64| rtt[((rtt.len() - 1) as f64 * p) as usize];
            println!(
                "{count} round trips of {FRAME} bytes: min {:.0} µs, median {:.0} µs, p90 {:.0} µs, p99 {:.0} µs",
                q(0.0),
                q(0.5),
                q(0.9),
                q(0.99)
            );
        }
        _ => {
            eprintln!("usage: ping serve ENDPOINT | ping ENDPOINT [COUNT]");
            std::process::exit(2);
        }
    }
}
