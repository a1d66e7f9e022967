//! Multi-process tests: a child process (this test binary, re-executed with
//! `SKYISLES_TRANSPORT_CHILD` set) attaches to a run, is killed with SIGKILL, and the
//! parent must notice within a second and clean up so the run's space is reusable.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use skyisles_transport::*;

const CHILD_ENV: &str = "SKYISLES_TRANSPORT_CHILD";
/// A child ends by itself after this long, whatever happens to its parent.
const CHILD_LIFETIME: Duration = Duration::from_secs(30);

fn space(id: &str) -> RunSpace {
    RunSpace::new(RunId::new(id).unwrap(), &RunSecret::from_bytes([7; 16]), Sizing::new(2, 1).unwrap()).unwrap()
}

/// Kills the child on drop, so a failing test leaves no process behind.
struct ChildGuard(Child);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn_child(role: &str, run_id: &str) -> ChildGuard {
    let child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "child_process", "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, format!("{role}:{run_id}"))
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    ChildGuard(child)
}

/// The child's body; a no-op in the normal test run.
#[test]
fn child_process() {
    let Ok(spec) = std::env::var(CHILD_ENV) else {
        return;
    };
    let (role, run_id) = spec.split_once(':').unwrap();
    let space = space(run_id);
    let started = Instant::now();
    match role {
        "worker" => {
            let endpoint = Endpoint::open(&space, Role::Worker(0)).unwrap();
            let mut sender = endpoint.migrant_sender(0, 2, &[1]).unwrap();
            let genome = [0.5, 0.5];
            let emigrant = Emigrant { genome: &genome, objective: 1.0, violation: 0.0, feasible: true };
            for epoch in 0.. {
                if started.elapsed() > CHILD_LIFETIME {
                    break;
                }
                sender.send_batch(epoch, epoch, &[emigrant]).unwrap();
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        "coordinator" => {
            let endpoint = Endpoint::open(&space, Role::Coordinator).unwrap();
            let control = endpoint.control_sender(ControlState::default()).unwrap();
            while started.elapsed() < CHILD_LIFETIME {
                // As the coordinator's loop does: hand late workers the current state.
                control.update_connections().unwrap();
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        other => panic!("unknown child role {other}"),
    }
}

/// Files of the run left in shared memory or iceoryx2's directory.
fn leftovers(space: &RunSpace) -> Vec<String> {
    let prefix = format!("sky_{}_", space.id());
    let mut found = Vec::new();
    let mut stack = vec![Path::new("/dev/shm").to_path_buf(), Path::new("/tmp/iceoryx2").to_path_buf()];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                stack.push(path);
            } else if entry.file_name().to_string_lossy().starts_with(&prefix) {
                found.push(path.display().to_string());
            }
        }
    }
    found
}

fn wait_until<T>(limit: Duration, mut f: impl FnMut() -> Option<T>) -> Option<(T, Duration)> {
    let start = Instant::now();
    while start.elapsed() < limit {
        if let Some(v) = f() {
            return Some((v, start.elapsed()));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

#[test]
fn a_killed_worker_is_detected_within_a_second_and_cleaned_up() {
    let run_id = format!("p{}-worker", std::process::id());
    let space = space(&run_id);
    {
        let coordinator = Endpoint::open(&space, Role::Coordinator).unwrap();
        let receiver_end = Endpoint::open(&space, Role::Worker(1)).unwrap();
        let mut migrants = receiver_end.migrant_receiver(&[0], 2).unwrap();
        let mut child = spawn_child("worker", &run_id);

        // The child publishes: wait for its first migrant.
        let got = wait_until(Duration::from_secs(10), || match migrants.receive().unwrap() {
            Some(Received::Accepted(m)) => Some(m),
            _ => None,
        });
        assert!(got.is_some(), "no migrant from the child");
        assert!(
            coordinator.peers().unwrap().iter().any(|p| p.role == Some(Role::Worker(0)) && p.state == PeerState::Alive)
        );

        child.0.kill().unwrap(); // SIGKILL
        child.0.wait().unwrap();
        let (dead, took) = wait_until(Duration::from_secs(5), || {
            let dead = coordinator.reap_dead().unwrap();
            (!dead.is_empty()).then_some(dead)
        })
        .expect("the dead worker was never detected");
        eprintln!("dead worker detected and cleaned after {took:?}");
        assert!(took < Duration::from_secs(1), "detection took {took:?}");
        assert_eq!(dead.len(), 1);
        assert_eq!(dead[0].peer.role, Some(Role::Worker(0)));
        assert_eq!(dead[0].peer.pid, Some(child.0.id() as i32));
        assert!(dead[0].cleaned);
        assert!(coordinator.peers().unwrap().iter().all(|p| p.state == PeerState::Alive));

        // The island comes back in the same run: its service takes the new publisher.
        let respawned = Endpoint::open(&space, Role::Worker(0)).unwrap();
        let mut sender = respawned.migrant_sender(0, 2, &[1]).unwrap();
        let genome = [0.25, 0.75];
        let emigrant = Emigrant { genome: &genome, objective: 2.0, violation: 0.0, feasible: true };
        sender.send_batch(1000, 0, &[emigrant]).unwrap();
        let fresh = wait_until(Duration::from_secs(2), || match migrants.receive().unwrap() {
            Some(Received::Accepted(m)) if m.epoch == 1000 => Some(m),
            _ => None,
        });
        assert!(fresh.is_some(), "no migrant from the respawned island");
    }
    assert!(space.remove_residue().unwrap());
    assert_eq!(leftovers(&space), Vec::<String>::new());
}

#[test]
fn a_killed_coordinator_is_noticed_by_its_workers() {
    let run_id = format!("p{}-coord", std::process::id());
    let space = space(&run_id);
    {
        let worker = Endpoint::open(&space, Role::Worker(0)).unwrap();
        assert_eq!(worker.coordinator_status().unwrap(), CoordinatorStatus::Missing);
        let mut child = spawn_child("coordinator", &run_id);
        let mut control = worker.control_receiver().unwrap();
        let alive = wait_until(Duration::from_secs(10), || {
            (worker.coordinator_status().unwrap() == CoordinatorStatus::Alive && control.poll().unwrap().seq > 0)
                .then_some(())
        });
        assert!(alive.is_some(), "the coordinator never came up");

        child.0.kill().unwrap();
        child.0.wait().unwrap();
        let (status, took) = wait_until(Duration::from_secs(5), || {
            let status = worker.coordinator_status().unwrap();
            (status != CoordinatorStatus::Alive).then_some(status)
        })
        .expect("the dead coordinator was never noticed");
        eprintln!("dead coordinator noticed after {took:?}");
        assert_eq!(status, CoordinatorStatus::Dead);
        assert!(took < Duration::from_secs(1), "noticing took {took:?}");
        assert_eq!(worker.coordinator_status().unwrap(), CoordinatorStatus::Missing);

        // A new coordinator in the same space starts cleanly despite the killed one.
        let coordinator = Endpoint::open(&space, Role::Coordinator).unwrap();
        let mut sender = coordinator.control_sender(ControlState::default()).unwrap();
        sender.stop().unwrap();
        let stopped = wait_until(Duration::from_secs(2), || control.poll().unwrap().stop.then_some(()));
        assert!(stopped.is_some());
    }
    assert!(space.remove_residue().unwrap());
    assert_eq!(leftovers(&space), Vec::<String>::new());
}
