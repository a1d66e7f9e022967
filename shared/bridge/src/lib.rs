//! A run's services between hosts, over zenoh.
//!
//! Workers stay iceoryx2-only. On each host a bridge taps the run's local services
//! ([`skyisles_transport::Outlet`], [`skyisles_transport::Inlet`]) and carries them as
//! zenoh samples, so islands on several hosts migrate as if they shared one host's
//! memory. It has the shape of iceoryx2's own zenoh gateway (publish-subscribe and
//! events forwarded by service), small on purpose so that gateway can replace it.
//!
//! - The coordinator's host runs a [`Hub`]: it answers join requests with the run's
//!   plan and the islands the joining host is to run, receives the remote islands'
//!   files when they finish, and tells the coordinator which remote islands joined and
//!   which were lost (their liveliness token went: the host died, or the network cut).
//! - Every other host runs a [`Spoke`], started by `skyisles join`.
//!
//! # Keys
//! | key | what |
//! |---|---|
//! | `skyisles/join` | queryable: a sealed [`JoinRequest`] → a sealed [`JoinGrant`] |
//! | `skyisles/run/<id>/d/m/<i>` | island `i`'s migrants, one frame per sample |
//! | `skyisles/run/<id>/d/p` | progress reports |
//! | `skyisles/run/<id>/d/c` | the control state (resent every [`CONTROL_RESEND`]) |
//! | `skyisles/run/<id>/files` | queryable: a sealed [`Upload`] of an island's files |
//! | `skyisles/run/<id>/alive/coordinator/<proof>` | liveliness token of the coordinator's host |
//! | `skyisles/run/<id>/alive/island/<i>/<proof>` | liveliness token of island `i`'s worker |
//!
//! # Trust
//! Every payload is sealed: an HMAC-SHA-256, keyed by the run's token, over the key
//! and the body ([`Seal`]). A join request with another token is refused (and
//! logged), and so is one of another skyisles version (naming both). Data samples are
//! frames of a [`Stream`] (a random stream id and a sequence number under the seal): one
//! that does not verify, or that its stream has had already or older (a replay, or out
//! of order), is dropped (and counted, and logged), so nothing a peer without the token
//! sends, nor anything it records and sends again, reaches an island. What gets through
//! is validated again by the receiving process like any local sample. A liveliness
//! token has no payload to seal: its key ends in a proof of the token
//! ([`Seal::prove`]), and a token without it counts for nothing; one who saw a key and
//! declares it too cannot end it for its owner (zenoh keeps a key alive while anyone
//! holds it), so a forged token makes no island look lost. Not covered: the payloads
//! are not encrypted (use TLS through a zenoh configuration for that, which
//! tests/integration/hosts.rs runs with certificates), and a peer that saw a key can
//! keep it alive after its owner is gone (the island is then lost only at the run's
//! end or time limit).

mod hub;
mod keys;
mod pump;
mod seal;
mod session;
mod spoke;

use std::time::Duration;

pub use hub::{Hub, HubEvent, HubSetup};
pub use keys::Keys;
pub use seal::{Dropped, Replays, Seal, Stream, Token};
pub use session::ZenohOptions;
pub use spoke::{Grant, Spoke};

/// How often the coordinator's host resends the control state.
pub const CONTROL_RESEND: Duration = Duration::from_millis(250);

/// The largest file an island may upload (history, migrations, log).
pub const MAX_UPLOAD_FILE: usize = 256 << 20;

/// The files of an island a remote host sends back, by name.
pub const UPLOADED_FILES: [&str; 3] = ["history.csv", "migrations.csv", "worker.log"];

/// What can go wrong in a bridge.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// zenoh failed (configuration, session, declaration).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A value given by the user is not usable; names the flag.
    #[error("{field}: {reason}")]
    Input {
        /// The flag or field.
        field: &'static str,
        /// Why.
        reason: String,
    },
    /// The coordinator refused (another run's token, no island left).
    #[error("{0}")]
    Refused(String),
    /// No coordinator answered.
    #[error("{0}")]
    NoAnswer(String),
    /// The local side of the run (iceoryx2).
    #[error(transparent)]
    Transport(#[from] skyisles_transport::TransportError),
}

fn zenoh_error(e: impl std::fmt::Display) -> BridgeError {
    BridgeError::Zenoh(e.to_string())
}

/// This build's version, which a joining host must share with the coordinator (the
/// plan, the frames and the keys are this build's).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// A host's request to join a run (sealed on the wire).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct JoinRequest {
    /// The joining host's skyisles version ([`VERSION`]). First, so that a coordinator
    /// of any version reads it before the rest, whose layout may differ.
    pub version: String,
    /// The joining session's zenoh id.
    pub zid: String,
    /// Islands it offers to run (0: as many as are left).
    pub islands: u32,
    /// Its host name, for the coordinator's log.
    pub host: String,
}

/// The coordinator's answer to a join (sealed on the wire).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct JoinGrant {
    /// The run id (names the data keys).
    pub run_id: String,
    /// The worker plan, as the coordinator wrote it (JSON).
    pub plan_json: Vec<u8>,
    /// The islands the joining host runs.
    pub islands: Vec<u32>,
}

/// An island's files, sent by its host when its worker is done (sealed on the wire).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Upload {
    /// The island.
    pub island: u32,
    /// File name (one of [`UPLOADED_FILES`]) and content.
    pub files: Vec<(String, Vec<u8>)>,
}

/// Why a coordinator refuses a join request of another version, if it is one.
pub fn version_mismatch(request_body: &[u8]) -> Option<String> {
    #[derive(serde::Deserialize)]
    struct Version {
        version: String,
    }
    let theirs = decode::<Version>(request_body, 1 << 16).map(|v| v.version).unwrap_or_else(|_| "unknown".into());
    (theirs != VERSION).then(|| {
        format!(
            "the joining host runs skyisles {}, this run's coordinator {VERSION}: install the same version on both",
            theirs.chars().take(40).collect::<String>()
        )
    })
}

fn encode<T: serde::Serialize>(value: &T) -> Vec<u8> {
    bincode::serde::encode_to_vec(value, bincode::config::standard()).unwrap_or_default()
}

fn decode<T: serde::de::DeserializeOwned>(bytes: &[u8], limit: usize) -> Result<T, String> {
    if bytes.len() > limit {
        return Err(format!("{} bytes; at most {limit}", bytes.len()));
    }
    bincode::serde::decode_from_slice(bytes, bincode::config::standard().with_limit::<{ 1 << 31 }>())
        .map(|(v, _)| v)
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_join_of_another_version_is_refused_naming_both() {
        let request =
            |version: &str| JoinRequest { version: version.into(), zid: "z".into(), islands: 1, host: "h".into() };
        assert_eq!(version_mismatch(&encode(&request(VERSION))), None);
        let why = version_mismatch(&encode(&request("9.9.9"))).unwrap();
        assert!(why.contains("skyisles 9.9.9") && why.contains(&format!("coordinator {VERSION}")), "{why}");
        // A request of a layout without the version (an older build) is refused too.
        let old = encode(&("zid-of-an-old-build", 1u32, "host"));
        assert!(version_mismatch(&old).is_some());
        assert!(version_mismatch(b"").unwrap().contains("skyisles unknown"));
    }
}
