//! `skyisles join`: runs some islands of a run whose coordinator is on another host.
//!
//! It connects to the coordinator's `--listen` endpoint over zenoh, asks for islands
//! with the run's token, receives the plan (scenario, settings, which islands), starts
//! the bridge of this host and one `skyisles worker` per island, and exits when they
//! have: after each worker, its island's files (history, migrations, log) go back to the
//! coordinator. Exit codes: 0 every island finished; 1 a worker failed, the
//! coordinator's host went away, or no coordinator answered; 2 bad flags, a refused token, or nothing left to join;
//! 130 interrupted (the workers send their final reports first).

use std::path::PathBuf;
use std::process::{Child, ExitCode};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Context;
use skyisles_bridge::{BridgeError, MAX_UPLOAD_FILE, Spoke, Token, UPLOADED_FILES, Upload, ZenohOptions};
use skyisles_evolve::{MAX_TIME_LIMIT, Problem};
use skyisles_worker::WorkerPlan;

use crate::inputs::input_error;
use skyisles_run::process::{self, SelfCommand, on_interrupt};

/// Join a run started elsewhere with `skyisles run --remote-islands K --listen …`:
/// run some of its islands here.
#[derive(Debug, clap::Args)]
pub struct JoinArgs {
    /// The coordinator's zenoh endpoint, as its `run` printed it (e.g. tcp/HOST:7447).
    #[arg(value_name = "ENDPOINT")]
    endpoint: String,
    /// A file holding the run's token (a copy of the `join-token` file the coordinator
    /// wrote). Without it, the token is read from the SKYISLES_TOKEN environment variable.
    #[arg(long, value_name = "FILE", conflicts_with = "token")]
    token_file: Option<PathBuf>,
    /// The run's token itself. Avoid it: a command line is visible to every local user
    /// (`ps`); use --token-file or SKYISLES_TOKEN.
    #[arg(long, value_name = "T")]
    token: Option<String>,
    /// How many of the run's remote islands to run here [default: all that are left].
    #[arg(long, value_name = "K")]
    islands: Option<u32>,
    /// A zenoh configuration file (JSON5): TLS, other endpoints.
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// Folder of this host's island files [default: runs/<run id>-join].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Seconds to wait for the coordinator to answer.
    #[arg(long, value_name = "SECONDS", default_value_t = 60.0)]
    wait: f64,
}

/// The environment variable a token may come in.
const TOKEN_VARIABLE: &str = "SKYISLES_TOKEN";

/// The largest token file read (a token is 32 hexadecimal digits and a newline).
const MAX_TOKEN_FILE: u64 = 4096;

/// The run's token, from --token-file, SKYISLES_TOKEN or (with a warning) --token.
fn token(args: &JoinArgs) -> anyhow::Result<Token> {
    let parse = |source: &str, text: &str| {
        Token::parse(text.trim()).map_err(|e| match e {
            BridgeError::Input { reason, .. } => input_error(format!("{source}: {reason}")),
            e => input_error(format!("{source}: {e}")),
        })
    };
    if let Some(path) = &args.token_file {
        let source = format!("--token-file {}", path.display());
        let text = skyisles_output::safety::read_bounded(path, MAX_TOKEN_FILE)
            .map_err(|e| input_error(format!("{source}: {e}")))?;
        return parse(&source, &text);
    }
    if let Some(text) = &args.token {
        tracing::warn!(
            "--token: the token is visible to every user of this host (ps); use --token-file or {TOKEN_VARIABLE}"
        );
        return parse("--token", text);
    }
    match std::env::var(TOKEN_VARIABLE) {
        Ok(text) => parse(TOKEN_VARIABLE, &text),
        Err(std::env::VarError::NotPresent) => Err(input_error(format!(
            "the run's token is missing: give --token-file FILE (a copy of the coordinator's join-token file) or set {TOKEN_VARIABLE}"
        ))),
        Err(std::env::VarError::NotUnicode(_)) => {
            Err(input_error(format!("{TOKEN_VARIABLE}: not a token (not UTF-8)")))
        }
    }
}

/// How long an island's files may take to reach the coordinator.
const UPLOAD_TIMEOUT: Duration = Duration::from_secs(30);

/// Runs the subcommand.
pub fn run(args: JoinArgs) -> anyhow::Result<ExitCode> {
    skyisles_run::display::Display::new(false).init_logging(false);
    let token = token(&args)?;
    if args.islands == Some(0) {
        return Err(input_error("--islands 0: give at least 1 (or leave it out for all that are left)"));
    }
    let wait = match Duration::try_from_secs_f64(args.wait) {
        Ok(d) if !d.is_zero() && d <= MAX_TIME_LIMIT => d,
        _ => return Err(input_error(format!("--wait {}: must be a positive number of seconds", args.wait))),
    };
    let options =
        ZenohOptions { listen: Vec::new(), connect: vec![args.endpoint.clone()], config_file: args.zenoh_config };
    options.config().map_err(|e| input_error(e.to_string()))?;
    let host = skyisles_run::remote::host_name();
    let interrupted = Arc::new(AtomicBool::new(false));
    on_interrupt(interrupted.clone(), "stopping this host's islands")?;
    let (mut spoke, grant) = match Spoke::connect(&options, &token, args.islands.unwrap_or(0), host, wait) {
        Ok(joined) => joined,
        Err(BridgeError::Refused(reason)) => return Err(input_error(format!("{}: {reason}", args.endpoint))),
        Err(BridgeError::NoAnswer(reason)) => anyhow::bail!("{}: {reason}", args.endpoint),
        Err(e) => return Err(anyhow::Error::new(e).context(format!("cannot join {}", args.endpoint))),
    };
    let mut plan: WorkerPlan = serde_json::from_slice(&grant.plan_json).context("the coordinator's plan")?;
    let out = args.out.unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-join", grant.run_id)));
    let dir = out.join("islands");
    plan.dir = std::path::absolute(&dir).unwrap_or(dir);
    plan.check().map_err(|e| anyhow::anyhow!("the coordinator's plan: {e}"))?;
    let plan_path = plan.write()?;
    let space = plan.space()?;
    let genome_len = plan.problem().map_err(|e| anyhow::anyhow!(e))?.dimension();
    spoke.attach(&space, &grant.islands, genome_len).context("cannot attach the bridge to this host's islands")?;
    tracing::info!(run = %grant.run_id, islands = ?grant.islands, "joined; starting the workers");

    let program = SelfCommand::current()?;
    let mut workers: Vec<(u32, Option<Child>)> = Vec::new();
    for &island in &grant.islands {
        let mut cmd = process::worker(&program, &plan_path, island, false, &plan.log_path(island))?;
        let child = cmd.spawn().with_context(|| format!("cannot start {}", program.display()))?;
        workers.push((island, Some(child)));
    }

    let mut failed = false;
    let (mut told_to_stop, mut gone) = (false, false);
    while workers.iter().any(|(_, c)| c.is_some()) {
        std::thread::sleep(Duration::from_millis(50));
        let interrupt = interrupted.load(Ordering::Relaxed);
        if !gone && spoke.coordinator_gone() {
            tracing::error!("the coordinator's host went away; stopping this host's islands");
            gone = true;
        }
        if (interrupt || gone) && !told_to_stop {
            told_to_stop = true;
            for child in workers.iter().filter_map(|(_, c)| c.as_ref()) {
                process::terminate(child.id());
            }
        }
        for (island, slot) in &mut workers {
            let Some(child) = slot else { continue };
            let Some(status) = child.try_wait().context("waiting for a worker")? else { continue };
            *slot = None;
            if !status.success() {
                tracing::warn!(island = *island, %status, "island {island}'s worker failed (see {})", plan.log_path(*island).display());
                failed = true;
            }
            spoke.island_done(*island);
            if !gone {
                let upload = Upload { island: *island, files: island_files(&plan, *island) };
                if let Err(e) = spoke.upload(&upload, UPLOAD_TIMEOUT) {
                    tracing::warn!(island = *island, "island {island}'s files did not reach the coordinator: {e}");
                }
            }
        }
    }
    spoke.close();
    let _ = space.remove_residue();
    tracing::info!(out = %out.display(), "this host's islands are done");
    Ok(if interrupted.load(Ordering::Relaxed) {
        ExitCode::from(130)
    } else if failed || gone {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// The files of `island` that exist, each at most [`MAX_UPLOAD_FILE`] bytes (a larger
/// one stays here, with a warning).
fn island_files(plan: &WorkerPlan, island: u32) -> Vec<(String, Vec<u8>)> {
    let dir = plan.island_dir(island);
    let mut files = Vec::new();
    for name in UPLOADED_FILES {
        let path = dir.join(name);
        match std::fs::metadata(&path) {
            Ok(m) if m.len() as usize > MAX_UPLOAD_FILE => {
                tracing::warn!("{}: {} bytes, more than an upload carries; it stays here", path.display(), m.len());
            }
            Ok(_) => match std::fs::read(&path) {
                Ok(bytes) => files.push((name.to_owned(), bytes)),
                Err(e) => tracing::warn!("{}: {e}", path.display()),
            },
            Err(_) => {}
        }
    }
    files
}
