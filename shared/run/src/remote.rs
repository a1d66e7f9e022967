//! The coordinator's side of `--remote-islands`: the bridge to the other hosts
//! ([`skyisles_bridge::Hub`]) and the command it prints for them. Builds without the
//! `hosts` feature (`--no-default-features`) have no bridge: their check refuses
//! `remote_islands`, so the stand-in here is never reached.

#[cfg(feature = "hosts")]
pub use bridge::*;
#[cfg(not(feature = "hosts"))]
pub(crate) use without::*;

/// Where a run with remote islands keeps its join token (in the plan's private folder,
/// mode 0600 like the plan).
pub(crate) fn join_token_path(plan: &skyisles_worker::WorkerPlan) -> std::path::PathBuf {
    plan.dir.join("join-token")
}

#[cfg(feature = "hosts")]
mod bridge {
    use anyhow::Context;
    pub(crate) use skyisles_bridge::{Hub, HubEvent};
    use skyisles_bridge::{HubSetup, Token};
    use skyisles_worker::WorkerPlan;

    use super::join_token_path;
    use crate::config::{Remote, RunConfig};

    /// The bridge's zenoh options for `remote`.
    fn options(remote: &Remote) -> skyisles_bridge::ZenohOptions {
        skyisles_bridge::ZenohOptions {
            listen: remote.listen.clone(),
            connect: Vec::new(),
            config_file: remote.zenoh_config.clone(),
        }
    }

    /// Whether zenoh takes the endpoints and the configuration file (an input error
    /// naming the setting when it does not).
    pub(crate) fn check_endpoints(remote: &Remote) -> anyhow::Result<()> {
        options(remote).config().map(drop).map_err(|e| crate::input::input_error(e.to_string()))
    }

    /// Starts the bridge to the other hosts and prints the command they run.
    pub(crate) fn start_hub(
        config: &RunConfig,
        remote: &Remote,
        plan: &WorkerPlan,
        space: &skyisles_transport::RunSpace,
        genome_len: usize,
        on_event: std::sync::Arc<dyn Fn() + Send + Sync>,
    ) -> anyhow::Result<Hub> {
        let token = Token::generate()?;
        let n = plan.island_count();
        let hub = Hub::start(HubSetup {
            options: options(remote),
            token: token.clone(),
            space: space.clone(),
            local: config.local_islands().collect(),
            remote: (n - remote.islands..n).collect(),
            genome_len,
            plan_json: serde_json::to_vec(plan).context("the plan")?,
            files_dir: plan.dir.clone(),
            on_event,
        })
        .context("cannot start the bridge to the other hosts")?;
        // The token goes to a file of the user's alone, never onto a command line
        // (where every local user sees it in `ps`).
        let token_path = join_token_path(plan);
        skyisles_output::write_atomic(&token_path, format!("{}\n", token.as_str()).as_bytes())
            .context("cannot write the run's join token")?;
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&token_path, std::fs::Permissions::from_mode(0o600))
            .context("cannot make the run's join token private")?;
        let host = host_name();
        let mut text = format!(
            "waiting for {} island(s) from other hosts (at most {:.0} s); the run's token is in {} \
             (copy it to each host, or set SKYISLES_TOKEN there); on each host run:\n",
            remote.islands,
            config.join_timeout.as_secs_f64(),
            token_path.display()
        );
        let endpoints: Vec<String> = if remote.listen.is_empty() {
            vec!["<an endpoint of your --zenoh-config>".into()]
        } else {
            remote.listen.iter().map(|e| e.replace("0.0.0.0", &host).replace("[::]", &host)).collect()
        };
        for e in endpoints {
            text += &format!("  skyisles join {e} --token-file TOKEN_FILE [--islands K]\n");
        }
        crate::console::to_stderr(&text);
        Ok(hub)
    }

    /// This machine's host name, for the printed join command and a join's request.
    pub fn host_name() -> String {
        std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map(|h| h.trim().to_owned())
            .unwrap_or_else(|_| "HOST".into())
    }
}

#[cfg(not(feature = "hosts"))]
mod without {
    use crate::config::{Remote, RunConfig};

    /// This build cannot reach other hosts.
    pub(crate) fn check_endpoints(_remote: &Remote) -> anyhow::Result<()> {
        Err(crate::input::input_error(
            "remote_islands: this build of skyisles has no cross-host support (the `hosts` feature)",
        ))
    }

    /// What a hub reports (the bridge's events, as without the feature they would be).
    #[allow(dead_code)]
    pub(crate) enum HubEvent {
        Joined { islands: Vec<u32>, host: String },
        Refused { reason: String },
        Up(u32),
        Gone(u32),
        Files(u32),
    }

    /// No hub can exist in this build.
    pub(crate) struct Hub(std::convert::Infallible);

    impl Hub {
        pub(crate) fn events(&self) -> Vec<HubEvent> {
            match self.0 {}
        }
        pub(crate) fn refused(&self) -> u64 {
            match self.0 {}
        }
        pub(crate) fn retire(&self, _island: u32) {
            match self.0 {}
        }
        pub(crate) fn close(self) {
            match self.0 {}
        }
    }

    pub(crate) fn start_hub(
        _config: &RunConfig,
        _remote: &Remote,
        _plan: &skyisles_worker::WorkerPlan,
        _space: &skyisles_transport::RunSpace,
        _genome_len: usize,
        _on_event: std::sync::Arc<dyn Fn() + Send + Sync>,
    ) -> anyhow::Result<Hub> {
        anyhow::bail!("--remote-islands: this skyisles was built without the `hosts` feature")
    }
}
