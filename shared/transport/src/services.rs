//! The one place each kind of service is opened, so every process of a run asks for the
//! same settings (iceoryx2 refuses an open that asks for more than the creator set up).
//!
//! | service | pattern | publishers → subscribers | buffer (per connection) | history | overflow |
//! |---|---|---|---|---|---|
//! | `migrants/<i>` | pub/sub `[f64]` + [`MigrantHeader`] | worker `i` → in-neighbours | k × ([`EPOCH_WINDOW`](crate::EPOCH_WINDOW) + 2) | 0 | safe (oldest dropped) |
//! | `progress` | pub/sub `[f64]` + [`ProgressHeader`] | every worker → coordinator | [`PROGRESS_BUFFER`] | 0 | safe (oldest dropped) |
//! | `control` | pub/sub [`ControlMessage`] | coordinator → every worker | 2 | 1 | safe (oldest dropped) |
//! | `wake/<role>` | event | anyone → that process | – | – | – |

use iceoryx2::node::Node;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::error::TransportError;
use crate::space::{Ipc, Role, RunSpace, names};
use crate::wire::{ControlMessage, MigrantHeader, ProgressHeader};

/// Progress reports buffered per worker connection. Reports are level-like (each carries
/// the island's totals and best so far) and the coordinator drains them every loop turn;
/// since a connection joins one publisher to one subscriber and safe overflow drops the
/// *oldest* sample, an island's final report, its newest, is never the one dropped.
pub const PROGRESS_BUFFER: usize = 16;

/// Samples a subscriber may hold at once; receivers copy out and release at once.
const BORROWED_SAMPLES: usize = 2;

/// Highest wake-up event id (see [`crate::endpoint::WakeReason`]).
pub(crate) const WAKE_EVENT_MAX: usize = 7;
/// Event id sent when a notifier's node died and was cleaned up.
pub(crate) const WAKE_NOTIFIER_DEAD: usize = 7;

pub(crate) type MigrantService = publish_subscribe::PortFactory<Ipc, [f64], MigrantHeader>;
pub(crate) type ProgressService = publish_subscribe::PortFactory<Ipc, [f64], ProgressHeader>;
pub(crate) type ControlService = publish_subscribe::PortFactory<Ipc, ControlMessage, ()>;
pub(crate) type WakeService = event::PortFactory<Ipc>;

fn service_error(name: &ServiceName, e: impl core::fmt::Debug) -> TransportError {
    TransportError::Service { service: name.as_str().to_owned(), reason: format!("{e:?}") }
}

/// The migrant service of source island `island`.
pub(crate) fn migrants(node: &Node<Ipc>, space: &RunSpace, island: u32) -> Result<MigrantService, TransportError> {
    space.check_island(island)?;
    let sizing = space.sizing();
    let name = names::migrants(island)?;
    node.service_builder(&name)
        .publish_subscribe::<[f64]>()
        .user_header::<MigrantHeader>()
        .max_publishers(2)
        .max_subscribers(sizing.migrant_subscribers())
        .max_nodes(sizing.max_nodes())
        .subscriber_max_buffer_size(sizing.migrant_buffer())
        .subscriber_max_borrowed_samples(BORROWED_SAMPLES)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| service_error(&name, e))
}

/// The progress service.
pub(crate) fn progress(node: &Node<Ipc>, space: &RunSpace) -> Result<ProgressService, TransportError> {
    let sizing = space.sizing();
    let name = names::progress()?;
    node.service_builder(&name)
        .publish_subscribe::<[f64]>()
        .user_header::<ProgressHeader>()
        .max_publishers(sizing.progress_publishers())
        .max_subscribers(2)
        .max_nodes(sizing.max_nodes())
        .subscriber_max_buffer_size(PROGRESS_BUFFER)
        .subscriber_max_borrowed_samples(BORROWED_SAMPLES)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| service_error(&name, e))
}

/// The control service. History 1: a worker that subscribes late still gets the current
/// state (on the coordinator's next send or `update_connections`).
pub(crate) fn control(node: &Node<Ipc>, space: &RunSpace) -> Result<ControlService, TransportError> {
    let sizing = space.sizing();
    let name = names::control()?;
    node.service_builder(&name)
        .publish_subscribe::<ControlMessage>()
        .max_publishers(2)
        .max_subscribers(sizing.max_nodes())
        .max_nodes(sizing.max_nodes())
        .subscriber_max_buffer_size(2)
        .subscriber_max_borrowed_samples(BORROWED_SAMPLES)
        .history_size(1)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| service_error(&name, e))
}

/// The wake-up event service of the process of `role`.
pub(crate) fn wake(node: &Node<Ipc>, space: &RunSpace, role: Role) -> Result<WakeService, TransportError> {
    if let Role::Worker(island) = role {
        space.check_island(island)?;
    }
    let sizing = space.sizing();
    let name = names::wake(role)?;
    node.service_builder(&name)
        .event()
        .max_notifiers(sizing.wake_notifiers())
        .max_listeners(2)
        .max_nodes(sizing.max_nodes())
        .event_id_max_value(WAKE_EVENT_MAX)
        .notifier_dead_event(EventId::new(WAKE_NOTIFIER_DEAD))
        .disable_notifier_created_event()
        .disable_notifier_dropped_event()
        .open_or_create()
        .map_err(|e| service_error(&name, e))
}
