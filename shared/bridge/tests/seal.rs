//! A peer without the run's token reaches no island: its samples on the run's keys are
//! dropped and counted by the hub, while the same frame sealed with the token is
//! delivered to the coordinator's progress receiver.

use std::time::{Duration, Instant};

use skyisles_bridge::{Hub, HubEvent, HubSetup, Keys, Seal, Stream, Token, ZenohOptions};
use skyisles_transport::{
    Endpoint, FrameKind, Progress, Received, Role, RunId, RunSecret, RunSpace, Signals, Sizing, TapSide,
};
use zenoh::Wait;

const GENES: usize = 4;

fn until(timeout: Duration, mut done: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        if done() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    done()
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

#[test]
fn samples_sealed_with_another_token_reach_no_island() {
    let id = format!("b{}-seal", std::process::id());
    let space =
        RunSpace::new(RunId::new(&id).unwrap(), &RunSecret::from_bytes([3; 16]), Sizing::new(2, 1).unwrap()).unwrap();
    // A real progress frame of island 1, as its host's outlet takes it.
    let frame = {
        let worker = Endpoint::open_with(&space, Role::Worker(1), Signals::LeftToCaller).unwrap();
        let mut outlet = worker.outlet(&TapSide::Remote { local: vec![1] }).unwrap();
        let mut sender = worker.progress_sender(1, GENES).unwrap();
        let report = Progress {
            island: 1,
            seq: 0,
            generation: 5,
            epoch: 0,
            evaluations: 500,
            migrants_in: 0,
            migrants_out: 0,
            migrants_rejected: 0,
            best_objective: -1.5,
            best_violation: 0.0,
            best_feasible: true,
            mean_objective: -1.0,
            feasible_fraction: 1.0,
            final_report: false,
            best_genome: vec![0.25; GENES],
        };
        sender.send(&report).unwrap();
        let mut frames = Vec::new();
        outlet.drain(&mut frames).unwrap();
        frames.into_iter().find(|f| f.kind == FrameKind::Progress).expect("the report's frame")
    };

    let coordinator = Endpoint::open_with(&space, Role::Coordinator, Signals::LeftToCaller).unwrap();
    let mut progress = coordinator.progress_receiver(GENES).unwrap();
    let token = Token::generate().unwrap();
    let port = free_port();
    let files = tempfile::tempdir().unwrap();
    let woken = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let wakes = std::sync::Arc::clone(&woken);
    let hub = Hub::start(HubSetup {
        options: ZenohOptions { listen: vec![format!("tcp/127.0.0.1:{port}")], ..Default::default() },
        token: token.clone(),
        space: space.clone(),
        local: vec![0],
        remote: vec![1],
        genome_len: GENES,
        plan_json: b"{}".to_vec(),
        files_dir: files.path().to_path_buf(),
        on_event: std::sync::Arc::new(move || {
            wakes.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }),
    })
    .unwrap();

    let peer = ZenohOptions { connect: vec![format!("tcp/127.0.0.1:{port}")], ..Default::default() }.open().unwrap();
    let keys = Keys::new(&id);
    // A liveliness token without the run's proof counts for nothing.
    let forged = peer.liveliness().declare_token(keys.island_alive(1)).wait().unwrap();
    let mut events = Vec::new();
    assert!(
        !until(Duration::from_secs(1), || {
            events.extend(hub.events());
            !events.is_empty()
        }),
        "a forged token made {events:?}"
    );
    drop(forged);
    // The run's own (its key carries the token's proof) is seen.
    let proven = Seal::new(&token).prove(&keys.island_alive(1));
    let _alive = peer.liveliness().declare_token(proven.clone()).wait().unwrap();
    assert!(until(Duration::from_secs(10), || {
        events.extend(hub.events());
        events.contains(&HubEvent::Up(1))
    }));
    // Each event woke whoever waits on the hub, once: nothing needs to poll it.
    assert_eq!(woken.load(std::sync::atomic::Ordering::Relaxed), events.len() as u64, "{events:?}");
    // Someone who saw the key declares it too and lets it go: the island is not lost
    // while its own token is held.
    let other = ZenohOptions { connect: vec![format!("tcp/127.0.0.1:{port}")], ..Default::default() }.open().unwrap();
    let copy = other.liveliness().declare_token(proven).wait().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    drop(copy);
    let _ = other.close().wait();
    assert!(
        !until(Duration::from_secs(2), || {
            events.extend(hub.events());
            events.contains(&HubEvent::Gone(1))
        }),
        "a copied token's end made the island lost: {events:?}"
    );

    let key = keys.data(FrameKind::Progress);
    let rogue = Seal::new(&Token::generate().unwrap());
    for _ in 0..20 {
        peer.put(&key, rogue.seal(&key, &frame.bytes)).wait().unwrap();
    }
    // Unsealed bytes and a tag for another key are refused too.
    peer.put(&key, frame.bytes.clone()).wait().unwrap();
    peer.put(&key, Seal::new(&token).seal(&keys.data(FrameKind::Migrant(1)), &frame.bytes)).wait().unwrap();
    assert!(until(Duration::from_secs(10), || hub.refused() == 22), "refused {}", hub.refused());
    std::thread::sleep(Duration::from_millis(200));
    assert!(progress.receive().unwrap().is_none(), "a sample without the token reached the coordinator");

    // With the token, as a frame of a stream: taken once.
    let sealed = Stream::new().unwrap().seal(&Seal::new(&token), &key, &frame.bytes);
    peer.put(&key, sealed.clone()).wait().unwrap();
    let mut got = None;
    assert!(until(Duration::from_secs(10), || {
        got = got.take().or_else(|| progress.receive().unwrap());
        got.is_some()
    }));
    match got {
        Some(Received::Accepted(p)) => assert_eq!((p.island, p.generation, p.best_genome), (1, 5, vec![0.25; GENES])),
        other => panic!("the sealed report was not accepted: {other:?}"),
    }
    assert_eq!(hub.refused(), 22);
    // The same frame again (a replay, sealed as it is) is refused and counted.
    peer.put(&key, sealed).wait().unwrap();
    assert!(until(Duration::from_secs(10), || hub.refused() == 23), "refused {}", hub.refused());
    std::thread::sleep(Duration::from_millis(200));
    assert!(progress.receive().unwrap().is_none(), "a replayed sample reached the coordinator");
    let _ = peer.close().wait();
    hub.close();
    drop(progress);
    drop(coordinator);
    space.remove_residue().unwrap();
}
