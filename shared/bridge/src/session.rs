//! Opening the zenoh session of a bridge.

use std::path::PathBuf;

use zenoh::Wait;

use crate::{BridgeError, zenoh_error};

/// How a host reaches the others.
#[derive(Debug, Clone, Default)]
pub struct ZenohOptions {
    /// Endpoints to listen on (`tcp/0.0.0.0:7447`); none: zenoh's default for a peer.
    pub listen: Vec<String>,
    /// Endpoints to connect to (`tcp/host:7447`).
    pub connect: Vec<String>,
    /// A zenoh configuration file (JSON5) taken as the base: TLS, other endpoints,
    /// scouting. Without one: peer mode, multicast scouting off, a 3 s link lease.
    pub config_file: Option<PathBuf>,
}

/// The link lease without a configuration file: a host cut off is seen lost within it.
const LEASE_MS: u64 = 3000;

fn quoted_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|e| format!("{e:?}")).collect();
    format!("[{}]", quoted.join(","))
}

impl ZenohOptions {
    /// The zenoh configuration these options describe.
    pub fn config(&self) -> Result<zenoh::Config, BridgeError> {
        let mut config = match &self.config_file {
            Some(path) => zenoh::Config::from_file(path).map_err(|e| BridgeError::Input {
                field: "--zenoh-config",
                reason: format!("{}: {e}", path.display()),
            })?,
            None => {
                let mut c = zenoh::Config::default();
                let set = |c: &mut zenoh::Config, k: &str, v: &str| c.insert_json5(k, v).map_err(zenoh_error);
                set(&mut c, "mode", "\"peer\"")?;
                set(&mut c, "scouting/multicast/enabled", "false")?;
                set(&mut c, "transport/link/tx/lease", &LEASE_MS.to_string())?;
                c
            }
        };
        for (key, items, field) in
            [("listen/endpoints", &self.listen, "listen"), ("connect/endpoints", &self.connect, "endpoint")]
        {
            if items.is_empty() {
                continue;
            }
            for item in items {
                item.parse::<zenoh::config::EndPoint>().map_err(|e| BridgeError::Input {
                    field,
                    reason: format!(
                        "{item:?} is not a zenoh endpoint (e.g. tcp/0.0.0.0:7447): {}",
                        without_location(&e)
                    ),
                })?;
            }
            config
                .insert_json5(key, &quoted_list(items))
                .map_err(|e| BridgeError::Input { field, reason: e.to_string() })?;
        }
        Ok(config)
    }

    /// Opens the session (on a thread of its own: zenoh's blocking calls refuse a
    /// single-threaded tokio runtime, which the coordinator's loop is).
    pub fn open(&self) -> Result<zenoh::Session, BridgeError> {
        let config = self.config()?;
        off_runtime(move || zenoh::open(config).wait().map_err(zenoh_error))
    }
}

/// zenoh's error text without the source location it appends (" at /…/file.rs:line.").
fn without_location(e: &impl std::fmt::Display) -> String {
    let text = e.to_string();
    match text.find(" at /") {
        Some(at) => text[..at].to_owned(),
        None => text,
    }
}

/// Runs `f` on a thread outside any tokio runtime and returns its result.
pub(crate) fn off_runtime<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    std::thread::scope(|s| match s.spawn(f).join() {
        Ok(v) => v,
        Err(panic) => std::panic::resume_unwind(panic),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_checked_and_named() {
        let bad = ZenohOptions { listen: vec!["nonsense".into()], ..Default::default() };
        let e = bad.config().unwrap_err().to_string();
        assert!(e.starts_with("listen:"), "{e}");
        let good = ZenohOptions {
            listen: vec!["tcp/127.0.0.1:0".into()],
            connect: vec!["tcp/127.0.0.1:7447".into()],
            ..Default::default()
        };
        good.config().unwrap();
        let missing = ZenohOptions { config_file: Some("/nonexistent/z.json5".into()), ..Default::default() };
        let e = missing.config().unwrap_err().to_string();
        assert!(e.starts_with("--zenoh-config:"), "{e}");
    }
}
