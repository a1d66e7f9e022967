//! Who is still there: the run's nodes, dead ones detected and cleaned.
//!
//! A process killed with `kill -9` leaves its node record behind; iceoryx2 sees that
//! the owning process is gone ([`PeerState::Dead`]) and anyone may clean the node up,
//! which removes its ports from every service (and wakes the listeners it was notifying).
//! Detection is a directory listing plus a lock probe per node, cheap enough for a
//! coordinator to run every loop turn (say every 100–250 ms, well within a second) and
//! for a worker to check its coordinator every few hundred milliseconds.

use core::time::Duration;

use iceoryx2::node::{Node, NodeDetails, NodeListFailure, NodeState, NodeView};
use iceoryx2::prelude::CallbackProgression;

use crate::endpoint::Endpoint;
use crate::error::TransportError;
use crate::space::Ipc;
use crate::space::Role;

/// Whether a peer's process is alive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerState {
    /// Its process runs.
    Alive,
    /// Its process is gone without cleaning up.
    Dead,
    /// Its state cannot be told (permissions, or a node half created or half removed).
    Unknown,
}

/// Another node of the run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Peer {
    /// Its role, when its node name is one of ours and readable.
    pub role: Option<Role>,
    /// Its process id, when known.
    pub pid: Option<i32>,
    /// Whether it is alive.
    pub state: PeerState,
}

/// A dead node found by [`Endpoint::reap_dead`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeadPeer {
    /// Who it was.
    pub peer: Peer,
    /// Whether its resources were removed by this call.
    pub cleaned: bool,
}

/// How long a clean-up waits for another process that is cleaning the same dead node.
const CLEANUP_TIMEOUT: Duration = Duration::from_millis(100);

fn peer_of(details: Option<&NodeDetails>, state: PeerState) -> Peer {
    Peer {
        role: details.and_then(|d| Role::from_node_name(d.name().as_str())),
        pid: details.map(|d| d.process_id().value()),
        state,
    }
}

fn list_error(e: NodeListFailure) -> TransportError {
    TransportError::NodeList { reason: format!("{e:?}") }
}

/// What a worker knows of its coordinator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoordinatorStatus {
    /// A live coordinator node exists.
    Alive,
    /// The coordinator died (its node was just cleaned up here).
    Dead,
    /// No coordinator node exists (it exited, or another process cleaned it up).
    Missing,
}

impl Endpoint {
    /// Every other node of the run, alive or not.
    pub fn peers(&self) -> Result<Vec<Peer>, TransportError> {
        let own = *self.node().id();
        let mut peers = Vec::new();
        Node::<Ipc>::list(self.space().config(), |node| {
            if *node.node_id() == own {
                return CallbackProgression::Continue;
            }
            peers.push(match &node {
                NodeState::Alive(view) => peer_of(view.details().as_ref(), PeerState::Alive),
                NodeState::Dead(view) => peer_of(view.details().as_ref(), PeerState::Dead),
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => peer_of(None, PeerState::Unknown),
            });
            CallbackProgression::Continue
        })
        .map_err(list_error)?;
        Ok(peers)
    }

    /// The dead nodes of the run, each cleaned up on the way (its ports leave every
    /// service, so a respawned worker can take its place, and its shared memory goes).
    /// The coordinator calls this every loop turn and reports `Role::Worker` entries as
    /// dead islands. A node whose clean-up failed (`cleaned == false`, e.g. another
    /// process was cleaning it at that moment) is reported again on the next call: key
    /// deaths by pid.
    pub fn reap_dead(&self) -> Result<Vec<DeadPeer>, TransportError> {
        let mut dead = Vec::new();
        Node::<Ipc>::list(self.space().config(), |node| {
            if let NodeState::Dead(view) = node {
                let details = view.details().clone();
                let cleaned = match view.blocking_remove_stale_resources(CLEANUP_TIMEOUT) {
                    Ok(()) => true,
                    Err(e) => {
                        tracing::debug!(error = ?e, "clean-up of a dead node failed");
                        false
                    }
                };
                dead.push(DeadPeer { peer: peer_of(details.as_ref(), PeerState::Dead), cleaned });
            }
            CallbackProgression::Continue
        })
        .map_err(list_error)?;
        if !dead.is_empty() {
            tracing::debug!(?dead, "dead nodes reaped");
        }
        Ok(dead)
    }

    /// Whether the run's coordinator is alive; cleans up a dead one. A worker that sees
    /// `Dead` or `Missing` should exit.
    pub fn coordinator_status(&self) -> Result<CoordinatorStatus, TransportError> {
        let mut dead = false;
        for peer in self.peers()? {
            if peer.role == Some(Role::Coordinator) {
                match peer.state {
                    PeerState::Alive | PeerState::Unknown => return Ok(CoordinatorStatus::Alive),
                    PeerState::Dead => dead = true,
                }
            }
        }
        if dead {
            self.reap_dead()?;
            Ok(CoordinatorStatus::Dead)
        } else {
            Ok(CoordinatorStatus::Missing)
        }
    }
}
