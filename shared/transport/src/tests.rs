//! In-process tests of the services over real shared memory. Each test has its own run
//! id, so they run in parallel without seeing each other.

use core::time::Duration;
use std::time::Instant;

use crate::*;

fn space(test: &str, islands: u32, k: u32) -> Residue {
    let id = RunId::new(&format!("u{}-{test}", std::process::id())).unwrap();
    Residue(RunSpace::new(id, &RunSecret::from_bytes([7; 16]), Sizing::new(islands, k).unwrap()).unwrap())
}

/// A test's run space, whose shared-memory residue goes when the test ends; declared
/// first, it drops after every endpoint of the test.
struct Residue(RunSpace);

impl core::ops::Deref for Residue {
    type Target = RunSpace;
    fn deref(&self) -> &RunSpace {
        &self.0
    }
}

impl Drop for Residue {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            assert!(self.0.remove_residue().unwrap(), "nodes of {} outlive the test", self.0.id());
        }
    }
}

fn emigrant(genome: &[f64], objective: f64) -> Emigrant<'_> {
    Emigrant { genome, objective, violation: 0.0, feasible: true }
}

fn accepted<T: core::fmt::Debug>(r: Option<Received<T>>) -> T {
    match r {
        Some(Received::Accepted(v)) => v,
        other => panic!("expected an accepted message, got {other:?}"),
    }
}

#[test]
fn migrants_round_trip_and_wake_the_receiver() {
    let space = space("roundtrip", 3, 2);
    let a = Endpoint::open(&space, Role::Worker(0)).unwrap();
    let b = Endpoint::open(&space, Role::Worker(1)).unwrap();
    let wake_b = b.wake_listener().unwrap();
    let mut rx = b.migrant_receiver(&[0, 2], 3).unwrap();
    let mut tx = a.migrant_sender(0, 3, &[1]).unwrap();

    assert!(rx.receive().unwrap().is_none());
    let g1 = [0.0, 0.5, 1.0];
    let g2 = [0.25, 0.25, 0.25];
    let delivered = tx
        .send_batch(4, 40, &[emigrant(&g1, 9.0), Emigrant { feasible: false, violation: 0.5, ..emigrant(&g2, 3.0) }])
        .unwrap();
    assert_eq!(delivered, 2);
    assert!(wake_b.wait(Duration::from_secs(1)).unwrap().contains(WakeReason::Migrants));

    let m1 = accepted(rx.receive().unwrap());
    let m2 = accepted(rx.receive().unwrap());
    assert!(rx.receive().unwrap().is_none());
    assert_eq!((m1.island, m1.epoch, m1.generation, m1.batch_index, m1.batch_len), (0, 4, 40, 0, 2));
    assert_eq!(m1.genome, g1);
    assert!(m1.feasible);
    assert_eq!((m2.batch_index, m2.objective, m2.violation, m2.feasible), (1, 3.0, 0.5, false));
    assert_eq!(rx.accepted(), 2);
    assert_eq!(tx.sent(), 2);
    // Nothing more pending: the wait times out.
    assert!(!wake_b.wait(Duration::from_millis(10)).unwrap().any());
}

#[test]
fn invalid_emigrants_are_refused_before_sending() {
    let space = space("refuse", 2, 1);
    let a = Endpoint::open(&space, Role::Worker(0)).unwrap();
    let mut tx = a.migrant_sender(0, 2, &[]).unwrap();
    assert!(matches!(
        tx.send_batch(0, 0, &[emigrant(&[0.5, f64::NAN], 1.0)]),
        Err(TransportError::InvalidOutgoing { .. })
    ));
    assert!(matches!(tx.send_batch(0, 0, &[]), Err(TransportError::BatchSize { .. })));
    assert!(matches!(tx.send_batch(0, 0, &[emigrant(&[0.5], 1.0)]), Err(TransportError::InvalidOutgoing { .. })));
    assert!(matches!(a.migrant_sender(5, 2, &[]), Err(TransportError::IslandOutOfRange { .. })));
}

#[test]
fn malformed_migrants_on_the_wire_are_rejected_and_counted() {
    let space = space("reject", 2, 1);
    let rogue = Endpoint::open(&space, Role::Observer).unwrap();
    let b = Endpoint::open(&space, Role::Worker(1)).unwrap();
    let mut rx = b.migrant_receiver(&[0], 2).unwrap();

    // A raw publisher on island 0's service, writing headers no MigrantSender would.
    let service = crate::services::migrants(rogue.node(), &space, 0).unwrap();
    let publisher = service.publisher_builder().initial_max_slice_len(3).create().unwrap();
    let good =
        wire::MigrantHeader { run_tag: space.tag(), island: 0, genome_len: 2, batch_len: 1, ..Default::default() };
    type Case<'a> = (wire::MigrantHeader, &'a [f64], fn(&RejectReason) -> bool);
    let cases: [Case; 5] = [
        (wire::MigrantHeader { run_tag: 1, ..good }, &[0.1, 0.2], |r| matches!(r, RejectReason::WrongRunTag { .. })),
        (wire::MigrantHeader { genome_len: 3, ..good }, &[0.1, 0.2], |r| {
            matches!(r, RejectReason::LengthMismatch { .. })
        }),
        (wire::MigrantHeader { genome_len: 3, ..good }, &[0.1, 0.2, 0.3], |r| {
            matches!(r, RejectReason::WrongGenomeLength { .. })
        }),
        (good, &[0.1, f64::NAN], |r| matches!(r, RejectReason::GeneOutOfRange { index: 1, .. })),
        (wire::MigrantHeader { island: 1, ..good }, &[0.1, 0.2], |r| matches!(r, RejectReason::WrongIsland { .. })),
    ];
    for (header, genes, _) in &cases {
        let mut sample = publisher.loan_slice_uninit(genes.len()).unwrap();
        *sample.user_header_mut() = *header;
        sample.write_from_slice(genes).send().unwrap();
    }
    for (_, _, is_expected) in &cases {
        match rx.receive().unwrap() {
            Some(Received::Rejected(rejection)) => {
                assert_eq!(rejection.source, Some(0));
                assert!(is_expected(&rejection.reason), "{:?}", rejection.reason);
            }
            other => panic!("expected a rejection, got {other:?}"),
        }
    }
    assert_eq!((rx.rejected(), rx.accepted()), (5, 0));
}

#[test]
fn two_runs_see_nothing_of_each_other() {
    let one = space("iso-one", 2, 1);
    let two = space("iso-two", 2, 1);
    let a1 = Endpoint::open(&one, Role::Worker(0)).unwrap();
    let b1 = Endpoint::open(&one, Role::Worker(1)).unwrap();
    let a2 = Endpoint::open(&two, Role::Worker(0)).unwrap();
    let b2 = Endpoint::open(&two, Role::Worker(1)).unwrap();
    let mut rx1 = b1.migrant_receiver(&[0], 1).unwrap();
    let mut rx2 = b2.migrant_receiver(&[0], 1).unwrap();
    let mut tx1 = a1.migrant_sender(0, 1, &[1]).unwrap();
    let _tx2 = a2.migrant_sender(0, 1, &[1]).unwrap();
    tx1.send_batch(0, 0, &[emigrant(&[0.5], 1.0)]).unwrap();
    assert_eq!(accepted(rx1.receive().unwrap()).genome, vec![0.5]);
    assert!(rx2.receive().unwrap().is_none());
    // Each run sees only its own nodes.
    let peers = b2.peers().unwrap();
    assert_eq!(peers.len(), 1);
    assert_eq!(peers[0].role, Some(Role::Worker(0)));
}

#[test]
fn the_final_progress_report_survives_the_worker_leaving() {
    let space = space("progress", 2, 1);
    let coordinator = Endpoint::open(&space, Role::Coordinator).unwrap();
    let wake = coordinator.wake_listener().unwrap();
    let mut rx = coordinator.progress_receiver(2).unwrap();
    {
        let worker = Endpoint::open(&space, Role::Worker(1)).unwrap();
        let mut tx = worker.progress_sender(1, 2).unwrap();
        let mut report = Progress {
            island: 1,
            best_objective: 1.0,
            feasible_fraction: 0.5,
            best_genome: vec![0.1, 0.2],
            ..Progress::default()
        };
        tx.send(&report).unwrap();
        // The coordinator's loop has connected to this worker before it finishes.
        assert_eq!(accepted(rx.receive().unwrap()).seq, 0);
        // More reports than the buffer holds: the oldest are dropped, the newest kept.
        for generation in 0..(PROGRESS_BUFFER as u64 + 10) {
            report.generation = generation;
            assert!(tx.send(&report).unwrap());
        }
        report.final_report = true;
        report.best_objective = 2.0;
        tx.send(&report).unwrap();
        let mut wrong_island = report.clone();
        wrong_island.island = 0;
        assert!(tx.send(&wrong_island).is_err());
        // The worker's ports and node are gone after this block.
    }
    assert!(wake.wait(Duration::from_secs(1)).unwrap().contains(WakeReason::Progress));
    let mut last = None;
    let mut count = 0;
    while let Some(received) = rx.receive().unwrap() {
        last = Some(accepted(Some(received)));
        count += 1;
    }
    let last = last.expect("reports survive the publisher");
    assert_eq!(count, PROGRESS_BUFFER);
    assert!(last.final_report);
    assert_eq!(last.best_objective, 2.0);
    assert_eq!(last.seq, PROGRESS_BUFFER as u64 + 11);
}

#[test]
fn a_late_worker_gets_the_current_control_state() {
    let space = space("control", 3, 1);
    let coordinator = Endpoint::open(&space, Role::Coordinator).unwrap();
    let mut control = coordinator.control_sender(ControlState { epoch_limit: 2, ..Default::default() }).unwrap();
    let early = Endpoint::open(&space, Role::Worker(0)).unwrap();
    let mut early_rx = early.control_receiver().unwrap();
    let early_wake = early.wake_listener().unwrap();
    control.continue_to(3).unwrap();
    control.set_dead(2, true).unwrap();
    assert!(early_wake.wait(Duration::from_secs(1)).unwrap().contains(WakeReason::Control));
    let seen = *early_rx.poll().unwrap();
    assert_eq!(seen.epoch_limit, 3);
    assert!(seen.dead.contains(2));

    let late = Endpoint::open(&space, Role::Worker(1)).unwrap();
    let mut late_rx = late.control_receiver().unwrap();
    control.update_connections().unwrap();
    let state = *late_rx.poll().unwrap();
    assert_eq!(state, *control.state());
    assert!(!state.stop);

    control.stop().unwrap();
    assert!(late_rx.poll().unwrap().stop);
    assert!(early_rx.poll().unwrap().stop);
    control.acknowledge_final(0).unwrap();
    assert!(early_rx.poll().unwrap().finals.contains(0));
    assert!(!early_rx.state().finals.contains(1));
    assert_eq!(early_rx.state().seq, control.state().seq);
}

#[test]
fn a_synchronous_epoch_completes_in_a_fixed_order() {
    let space = space("sync", 3, 2);
    let w0 = Endpoint::open(&space, Role::Worker(0)).unwrap();
    let w1 = Endpoint::open(&space, Role::Worker(1)).unwrap();
    let w2 = Endpoint::open(&space, Role::Worker(2)).unwrap();
    let wake = w2.wake_listener().unwrap();
    let mut inbox = EpochInbox::new(w2.migrant_receiver(&[1, 0], 1).unwrap(), 0);
    let mut tx0 = w0.migrant_sender(0, 1, &[2]).unwrap();
    let mut tx1 = w1.migrant_sender(1, 1, &[2]).unwrap();
    // Island 1 runs ahead: epochs 0..=EPOCH_WINDOW before island 0 sends epoch 0.
    for epoch in 0..=EPOCH_WINDOW {
        tx1.send_batch(epoch, epoch, &[emigrant(&[0.1], 1.0), emigrant(&[0.2], 2.0)]).unwrap();
    }
    assert!(inbox.try_take(0).unwrap().is_none());
    assert_eq!(inbox.stash().missing(0), vec![0]);
    tx0.send_batch(0, 0, &[emigrant(&[0.3], 3.0), emigrant(&[0.4], 4.0)]).unwrap();
    let deadline = Instant::now() + Duration::from_secs(2);
    let taken = loop {
        if let Some(taken) = inbox.try_take(0).unwrap() {
            break taken;
        }
        assert!(Instant::now() < deadline, "epoch 0 never completed");
        wake.wait(Duration::from_millis(100)).unwrap();
    };
    let order: Vec<(u32, u32)> = taken.iter().map(|m| (m.island, m.batch_index)).collect();
    assert_eq!(order, vec![(0, 0), (0, 1), (1, 0), (1, 1)]);
    // Island 0 dies: later epochs complete with island 1's batches alone, none lost.
    inbox.stash().set_dead(0, true);
    for epoch in 1..=EPOCH_WINDOW {
        assert_eq!(inbox.try_take(epoch).unwrap().unwrap().len(), 2, "epoch {epoch}");
    }
}

#[test]
fn a_second_sizing_that_asks_for_more_is_refused() {
    let small = space("sizing", 2, 1);
    let big = RunSpace::new(small.id().clone(), &RunSecret::from_bytes([7; 16]), Sizing::new(2, 8).unwrap()).unwrap();
    let a = Endpoint::open(&small, Role::Worker(0)).unwrap();
    let _rx = a.migrant_receiver(&[1], 1).unwrap();
    let b = Endpoint::open(&big, Role::Worker(1)).unwrap();
    assert!(matches!(b.migrant_sender(1, 1, &[]), Err(TransportError::Service { .. })));
}

#[test]
fn tapped_samples_are_delivered_again_unchanged() {
    let space = space("tap", 2, 2);
    let host = Endpoint::open(&space, Role::Worker(0)).unwrap();
    // The coordinator's host exports island 0's migrants and the control state…
    let outlet_end = Endpoint::open(&space, Role::Observer).unwrap();
    let mut outlet = outlet_end.outlet(&TapSide::Coordinator { local: vec![0] }).unwrap();
    // …which a remote host (island 1 there) imports: here the same space plays it.
    let inlet_end = Endpoint::open(&space, Role::Observer).unwrap();
    let mut inlet = inlet_end.inlet(&TapSide::Remote { local: vec![1] }, 3).unwrap();
    let receiver = Endpoint::open(&space, Role::Worker(1)).unwrap();
    let wake = receiver.wake_listener().unwrap();
    let mut rx = receiver.migrant_receiver(&[0], 3).unwrap();
    let mut tx = host.migrant_sender(0, 3, &[]).unwrap();
    let g = [0.125, 0.5, 1.0];
    tx.send_batch(2, 20, &[Emigrant { feasible: false, violation: 0.25, ..emigrant(&g, -4.5) }]).unwrap();
    let mut control = outlet_end.control_sender(ControlState { epoch_limit: 9, ..Default::default() }).unwrap();
    control.set_dead(1, true).unwrap();

    // The outlet was woken (island 1 is elsewhere) and takes both services' samples.
    outlet.wait(Duration::from_secs(1)).unwrap();
    let mut frames = Vec::new();
    outlet.drain(&mut frames).unwrap();
    let kinds: Vec<FrameKind> = frames.iter().map(|f| f.kind).collect();
    assert_eq!(kinds, [FrameKind::Migrant(0), FrameKind::Control, FrameKind::Control]);
    assert_eq!(frames[0].island(), Some(0));
    assert_eq!(outlet.last_control(), Some(frames[2].clone()));

    let direct = accepted(rx.receive().unwrap());
    while wake.try_wait().unwrap().any() {}
    inlet.deliver(&frames[0]).unwrap();
    assert!(wake.wait(Duration::from_secs(1)).unwrap().contains(WakeReason::Migrants));
    let again = accepted(rx.receive().unwrap());
    assert_eq!(again, direct, "a migrant carried through a tap is the one sent");
    assert_eq!((again.epoch, again.generation, again.violation, again.feasible), (2, 20, 0.25, false));

    // Frames of the wrong shape or of a service not imported are refused.
    let mut short = frames[0].clone();
    short.bytes.pop();
    assert!(matches!(inlet.deliver(&short), Err(TransportError::Frame { .. })));
    let foreign = Frame { kind: FrameKind::Migrant(1), bytes: frames[0].bytes.clone() };
    assert!(matches!(inlet.deliver(&foreign), Err(TransportError::Frame { .. })));
    let progress = Frame { kind: FrameKind::Progress, bytes: frames[0].bytes.clone() };
    assert!(matches!(inlet.deliver(&progress), Err(TransportError::Frame { .. })));

    // The control state arrives whole: a worker that subscribes after the delivery
    // gets it from the history.
    drop(control);
    drop(outlet);
    drop(outlet_end);
    inlet.deliver(&frames[2]).unwrap();
    let mut worker_control = receiver.control_receiver().unwrap();
    inlet.update_connections().unwrap();
    let state = *worker_control.poll().unwrap();
    assert_eq!(state.epoch_limit, 9);
    assert!(state.dead.contains(1));
    assert_eq!(state.seq, 2);
}
