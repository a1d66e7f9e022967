//! Several hosts on one machine: network namespaces joined by veth pairs, each process
//! in a mount namespace of its own with a private `/dev/shm` and its own temporary
//! folder, so each "host" has its own iceoryx2 shared memory. The coordinator runs in
//! one, with `--remote-islands`, and `skyisles join` in the others; only zenoh
//! connects them.
//!
//! Needs root (or CAP_NET_ADMIN and CAP_SYS_ADMIN), `ip` and `unshare`; where the
//! namespaces cannot be created the tests say so on stderr and pass without running.

use std::path::Path;
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use crate::support::{Finished, Sandbox, Spawned, kill9, run, skyisles_bin, wait_until};

const PORT: u16 = 7447;

/// Namespaces `<tag>a`, `<tag>b`, …: host a is the coordinator's, and every other host
/// has a veth pair to it (host k's subnet is 10.77.(k − 1).0/24, a is .1 there, k is
/// .2), routed through a so the joined hosts reach each other too. Removed when
/// dropped (every process still in them is killed first).
struct Hosts {
    tag: String,
    count: u8,
}

fn ip(args: &[&str]) -> bool {
    Command::new("ip").args(args).output().map(|o| o.status.success()).unwrap_or(false)
}

impl Hosts {
    /// `count` hosts, or `None` (with the reason on stderr) where they cannot be made.
    fn new(count: u8) -> Option<Self> {
        static N: AtomicU32 = AtomicU32::new(0);
        let tag = format!("sk{}x{}", std::process::id() % 100_000, N.fetch_add(1, Ordering::Relaxed));
        let hosts = Hosts { tag, count };
        let a = hosts.ns('a');
        let mut made = ip(&["netns", "add", &a]) && ip(&["-n", &a, "link", "set", "lo", "up"]);
        made = made
            && Command::new("ip")
                .args(["netns", "exec", &a, "sysctl", "-qw", "net.ipv4.ip_forward=1"])
                .status()
                .is_ok_and(|s| s.success());
        for host in hosts.others() {
            let (ns, k) = (hosts.ns(host), host as u8 - b'b');
            let (near, far) = (format!("{}a{k}", hosts.tag), hosts.link(host));
            made = made
                && ip(&["netns", "add", &ns])
                && ip(&["link", "add", &near, "type", "veth", "peer", "name", &far])
                && ip(&["link", "set", &near, "netns", &a])
                && ip(&["link", "set", &far, "netns", &ns])
                && ip(&["-n", &a, "addr", "add", &format!("10.77.{k}.1/24"), "dev", &near])
                && ip(&["-n", &ns, "addr", "add", &format!("10.77.{k}.2/24"), "dev", &far])
                && ip(&["-n", &a, "link", "set", &near, "up"])
                && ip(&["-n", &ns, "link", "set", &far, "up"])
                && ip(&["-n", &ns, "link", "set", "lo", "up"])
                && ip(&["-n", &ns, "route", "add", "default", "via", &format!("10.77.{k}.1")]);
        }
        let private_mounts = Command::new("unshare")
            .args(["-m", "--propagation", "private", "true"])
            .status()
            .is_ok_and(|s| s.success());
        if !made || !private_mounts {
            eprintln!(
                "SKIPPED: network and mount namespaces cannot be created here (needs root, `ip` and `unshare`); the multi-host tests did not run"
            );
            return None;
        }
        Some(hosts)
    }

    /// The hosts other than the coordinator's.
    fn others(&self) -> impl Iterator<Item = char> + use<> {
        (b'b'..b'a' + self.count).map(char::from)
    }

    /// Host `host`'s end of its link to host a.
    fn link(&self, host: char) -> String {
        format!("{}{host}", self.tag)
    }

    /// The coordinator's endpoint as host `host` reaches it.
    fn endpoint(&self, host: char) -> String {
        format!("tcp/10.77.{}.1:{PORT}", host as u8 - b'b')
    }

    fn ns(&self, host: char) -> String {
        format!("{}{host}", self.tag)
    }

    /// The host's temporary folder (short: iceoryx2's socket paths must fit 108 bytes).
    fn tmp(&self, host: char) -> std::path::PathBuf {
        std::env::temp_dir().join(self.ns(host))
    }

    /// `skyisles args…` on `host`, in `dir`, with a private `/dev/shm` and temporary folder.
    fn skyisles(&self, host: char, dir: &Path, args: &[&str]) -> Command {
        let tmp = self.tmp(host);
        std::fs::create_dir_all(&tmp).expect("host tmp");
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.ns(host), "unshare", "-m", "--propagation", "private", "sh", "-c"]);
        c.arg("mount -t tmpfs tmpfs /dev/shm && exec \"$0\" \"$@\"");
        c.arg(skyisles_bin()).args(args);
        c.current_dir(dir).env("TMPDIR", &tmp).env("NO_COLOR", "1").env_remove("RUST_LOG");
        c
    }

    /// Kills every process in `host` with SIGKILL: the host dies.
    fn kill_host(&self, host: char) {
        let out = Command::new("ip").args(["netns", "pids", &self.ns(host)]).output().expect("ip netns pids");
        for pid in String::from_utf8_lossy(&out.stdout).split_whitespace().filter_map(|p| p.parse().ok()) {
            kill9(pid);
        }
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for host in std::iter::once('a').chain(self.others()) {
            self.kill_host(host);
            ip(&["netns", "del", &self.ns(host)]);
            let _ = std::fs::remove_dir_all(self.tmp(host));
        }
    }
}

/// The run's token, from the file the coordinator (out folder `a`) names in its printed
/// join command; the command itself never shows the token (a command line is visible to
/// every local user).
fn token_of(coordinator: &Spawned, dir: &Path) -> String {
    let file = dir.join("a/islands/join-token");
    let mut token = String::new();
    let found = wait_until(Duration::from_secs(30), || {
        let printed = coordinator.stderr_so_far().contains("--token-file TOKEN_FILE");
        token = std::fs::read_to_string(&file).unwrap_or_default().trim().to_owned();
        printed && token.len() == 32
    });
    assert!(found, "no join command printed, or no token in {}:\n{}", file.display(), coordinator.stderr_so_far());
    assert!(!coordinator.stderr_so_far().contains(&token), "the token was printed");
    use std::os::unix::fs::PermissionsExt;
    assert_eq!(std::fs::metadata(&file).unwrap().permissions().mode() & 0o777, 0o600);
    token
}

/// A copy of `token` in a file of the sandbox, as a joining host would hold it.
fn token_file(dir: &Path, token: &str) -> String {
    let path = dir.join(format!("token-{token}"));
    std::fs::write(&path, format!("{token}\n")).unwrap();
    path.display().to_string()
}

/// What the coordinator listens on (every address of its host).
fn listen() -> String {
    format!("tcp/0.0.0.0:{PORT}")
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        .expect("json")
}

/// Edges (from, to) of a migrations.csv.
fn edges(path: &Path) -> Vec<(u32, u32)> {
    let text = std::fs::read_to_string(path).expect("migrations.csv");
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[1].parse().expect("from"), f[2].parse().expect("to"))
        })
        .collect()
}

const SYNC_RUN: [&str; 12] = [
    "run",
    "--islands",
    "ga:1,ipso:1",
    "--sync",
    "--seed",
    "11",
    "--max-generations",
    "300",
    "--stagnation",
    "0",
    "--no-polish",
    "--quiet",
];

#[test]
fn islands_on_two_hosts_migrate_both_ways_and_match_the_one_host_run() {
    let Some(hosts) = Hosts::new(2) else { return };
    let sb = Sandbox::new();
    let dir = sb.path();
    let coordinator = Spawned::start(
        hosts.skyisles('a', dir, &SYNC_RUN).args(["--remote-islands", "1", "--listen", &listen(), "--out", "a"]),
        dir,
        "coordinator",
    );
    let token = token_file(dir, &token_of(&coordinator, dir));
    // A zenoh configuration file passes through (here: what the defaults would be).
    let config = sb.write("zenoh.json5", "{ mode: \"peer\", scouting: { multicast: { enabled: false } } }");
    let join = Spawned::start(
        hosts
            .skyisles('b', dir, &["join", &hosts.endpoint('b'), "--token-file", &token, "--out", "b", "--zenoh-config"])
            .arg(&config),
        dir,
        "join",
    );
    let joined = join.wait(Duration::from_secs(120));
    assert_eq!(joined.code, Some(0), "join:\n{}", joined.stderr);
    let finished = coordinator.wait(Duration::from_secs(120)).expect_code(0);
    assert!(finished.stderr.contains("skyisles join tcp/"), "{}", finished.stderr);

    let result = json(&dir.join("a/result.json"));
    let islands = result["islands"].as_array().expect("islands");
    assert!(islands.iter().all(|i| i["status"] == "finished"), "{islands:?}");
    let e = edges(&dir.join("a/migrations.csv"));
    assert!(e.contains(&(0, 1)) && e.contains(&(1, 0)), "migrants in both directions: {e:?}");
    // The remote island's own files came back.
    assert!(dir.join("a/islands/island-1/history.csv").exists());

    // The result is what `evaluate` computes of the solution written.
    let evaluated = run(Command::new(skyisles_bin()).current_dir(dir).args([
        "evaluate",
        "--json",
        "--solution",
        "a/solution.json",
    ]))
    .expect_code(0);
    let report: serde_json::Value = serde_json::from_str(&evaluated.stdout).expect("evaluate --json");
    let (again, mbit) = (report["delivered_mbit"].as_f64().unwrap(), result["delivered_mbit"].as_f64().unwrap());
    assert!((again - mbit).abs() <= 1e-9 * mbit, "evaluate says {again}, the run {mbit}");

    // --sync is bit-identical to the same run on one host.
    let one_host =
        run(Command::new(skyisles_bin()).current_dir(dir).env("TMPDIR", dir).args(SYNC_RUN).args(["--out", "one"]))
            .expect_code(0);
    drop(one_host);
    let (two, one) =
        (std::fs::read(dir.join("a/solution.json")).unwrap(), std::fs::read(dir.join("one/solution.json")).unwrap());
    assert_eq!(two, one, "the two-host --sync run's solution differs from the one-host run's");
    let single = json(&dir.join("one/result.json"));
    for key in ["generations", "evaluations", "stop_reason"] {
        assert_eq!(result[key], single[key], "{key}");
    }
    for (a, b) in islands.iter().zip(single["islands"].as_array().unwrap()) {
        assert_eq!(a["migrants_in"], b["migrants_in"]);
        assert_eq!(a["evaluations"], b["evaluations"]);
    }
}

#[test]
fn a_remote_host_that_dies_counts_as_lost_and_the_run_completes() {
    let Some(hosts) = Hosts::new(2) else { return };
    let sb = Sandbox::new();
    let dir = sb.path();
    let (coordinator, join) = timed_run_with_its_remote_island_running(&hosts, dir);
    hosts.kill_host('b');
    drop(join);
    let finished = coordinator.wait(Duration::from_secs(60));
    let finished: Finished = finished.expect_code(0);
    assert!(finished.stderr.contains("island 1 lost"), "{}", finished.stderr);
    let result = json(&dir.join("a/result.json"));
    assert_eq!(result["islands"][1]["status"], "died", "{}", result["islands"]);
    assert_eq!(result["islands"][0]["status"], "finished", "{}", result["islands"]);
    assert_eq!(result["feasible"], true);
}

#[test]
fn a_peer_with_another_token_is_refused() {
    let Some(hosts) = Hosts::new(2) else { return };
    let sb = Sandbox::new();
    let dir = sb.path();
    let coordinator = coordinator(&hosts, dir, &["--join-timeout", "6", "--max-generations", "50"]);
    let token = token_of(&coordinator, dir);
    let wrong = token_file(dir, &token.chars().map(|c| if c == '0' { '1' } else { '0' }).collect::<String>());
    let refused = run(&mut hosts.skyisles(
        'b',
        dir,
        &["join", &hosts.endpoint('b'), "--token-file", &wrong, "--out", "b", "--wait", "20"],
    ))
    .expect_code(2);
    assert!(refused.stderr.contains("refused"), "{}", refused.stderr);
    assert!(!dir.join("b/islands/plan.json").exists(), "a refused host got the plan");
    // The coordinator logged the refusal; its remote island never joined.
    let finished = coordinator.wait(Duration::from_secs(60)).expect_code(0);
    assert!(finished.stderr.contains("refused a join request"), "{}", finished.stderr);
    let result = json(&dir.join("a/result.json"));
    assert_eq!(result["islands"][1]["status"], "never joined", "{}", result["islands"]);
}

/// The coordinator on host a of a two-island run whose island 1 is remote, with `extra` flags.
fn coordinator(hosts: &Hosts, dir: &Path, extra: &[&str]) -> Spawned {
    let mut args = vec!["run", "--islands", "ga:1,ga:1", "--remote-islands", "1", "--no-polish", "--quiet"];
    args.extend(["--out", "a"]);
    args.extend(extra);
    let listen = listen();
    Spawned::start(hosts.skyisles('a', dir, &args).args(["--listen", &listen]), dir, "coordinator")
}

/// The coordinator of a run whose last island is remote, stopped by `--time-limit 10`.
fn timed_run(hosts: &Hosts, dir: &Path) -> Spawned {
    coordinator(hosts, dir, &["--seed", "4", "--time-limit", "10", "--max-generations", "1000000", "--stagnation", "0"])
}

/// [`timed_run`] and host b's `join`, once the remote island has written a few generations.
fn timed_run_with_its_remote_island_running(hosts: &Hosts, dir: &Path) -> (Spawned, Spawned) {
    let coordinator = timed_run(hosts, dir);
    let token = token_file(dir, &token_of(&coordinator, dir));
    let join = Spawned::start(
        &mut hosts.skyisles('b', dir, &["join", &hosts.endpoint('b'), "--token-file", &token, "--out", "b"]),
        dir,
        "join",
    );
    let running = wait_until(Duration::from_secs(30), || {
        std::fs::read_to_string(dir.join("b/islands/island-1/history.csv")).is_ok_and(|h| h.lines().count() > 3)
    });
    assert!(running, "the remote island never ran:\n{}", join.stderr_so_far());
    (coordinator, join)
}

#[test]
fn a_network_cut_is_seen_on_both_sides() {
    let Some(hosts) = Hosts::new(2) else { return };
    let sb = Sandbox::new();
    let dir = sb.path();
    let (coordinator, join) = timed_run_with_its_remote_island_running(&hosts, dir);
    // The cable is cut: no packet passes, no connection is closed.
    assert!(ip(&["-n", &hosts.ns('b'), "link", "set", &hosts.link('b'), "down"]));
    // The joined host stops its islands once the coordinator's lease runs out.
    let joined = join.wait(Duration::from_secs(40));
    assert_eq!(joined.code, Some(1), "join:\n{}", joined.stderr);
    assert!(joined.stderr.contains("the coordinator's host went away"), "{}", joined.stderr);
    let finished = coordinator.wait(Duration::from_secs(40)).expect_code(0);
    assert!(finished.stderr.contains("island 1 lost: its host went away"), "{}", finished.stderr);
    let result = json(&dir.join("a/result.json"));
    assert_eq!(result["islands"][1]["status"], "died", "{}", result["islands"]);
    assert_eq!(result["islands"][0]["status"], "finished", "{}", result["islands"]);
}

#[test]
fn a_joined_host_ends_when_the_coordinators_host_dies() {
    let Some(hosts) = Hosts::new(2) else { return };
    let sb = Sandbox::new();
    let dir = sb.path();
    let (coordinator, join) = timed_run_with_its_remote_island_running(&hosts, dir);
    hosts.kill_host('a');
    drop(coordinator);
    let joined = join.wait(Duration::from_secs(40));
    assert_eq!(joined.code, Some(1), "join:\n{}", joined.stderr);
    assert!(joined.stderr.contains("the coordinator's host went away"), "{}", joined.stderr);
    // Its worker is gone too.
    assert!(crate::support::processes_with(&["worker", &dir.join("b").display().to_string()]).is_empty());
}

#[test]
fn bad_remote_flags_are_named() {
    let sb = Sandbox::new();
    let cases: [(&[&str], &str); 9] = [
        (
            &["run", "--islands", "ga:2", "--remote-islands", "3", "--listen", "tcp/127.0.0.1:0"],
            "remote_islands = 3: must be in 1..=2",
        ),
        (&["run", "--islands", "ga:2", "--remote-islands", "1"], "remote_islands = 1: give listen endpoints"),
        (
            &["run", "--islands", "ga:2", "--listen", "tcp/127.0.0.1:0"],
            "listen, zenoh_config: only with remote_islands",
        ),
        (
            &["run", "--islands", "ga:2", "--remote-islands", "1", "--listen", "nonsense"],
            "listen: \"nonsense\" is not a zenoh endpoint",
        ),
        (&["join", "tcp/127.0.0.1:7447", "--token", "abc"], "--token: must be the 32 hexadecimal digits"),
        (&["join", "tcp/127.0.0.1:7447"], "the run's token is missing: give --token-file FILE"),
        (
            &["join", "tcp/127.0.0.1:7447", "--token-file", "/dev/zero"],
            "--token-file /dev/zero: larger than 4096 bytes",
        ),
        (&["join", "tcp/127.0.0.1:7447", "--token-file", "/nonexistent"], "--token-file /nonexistent: cannot read"),
        (
            &["join", "nowhere", "--token", "0123456789abcdef0123456789abcdef"],
            "endpoint: \"nowhere\" is not a zenoh endpoint",
        ),
    ];
    for (args, message) in cases {
        let out = run(sb
            .skyisles()
            .args(args)
            .args(["--quiet"].iter().filter(|_| args[0] == "run"))
            .env_remove("SKYISLES_TOKEN"));
        let out = out.expect_code(2);
        assert!(out.stderr.contains(message), "{args:?}: {}", out.stderr);
    }
}

#[test]
fn a_host_that_comes_after_its_island_was_lost_gets_nothing() {
    let Some(hosts) = Hosts::new(2) else { return };
    let sb = Sandbox::new();
    let dir = sb.path();
    let coordinator = coordinator(
        &hosts,
        dir,
        &["--join-timeout", "1", "--time-limit", "6", "--max-generations", "1000000", "--stagnation", "0"],
    );
    let token = token_of(&coordinator, dir);
    assert!(
        wait_until(Duration::from_secs(20), || coordinator.stderr_so_far().contains("island 1 lost")),
        "{}",
        coordinator.stderr_so_far()
    );
    // The token from the environment this time.
    let late =
        run(hosts.skyisles('b', dir, &["join", &hosts.endpoint('b'), "--out", "b"]).env("SKYISLES_TOKEN", &token))
            .expect_code(2);
    assert!(late.stderr.contains("no remote island of the run is left to join"), "{}", late.stderr);
    coordinator.wait(Duration::from_secs(30)).expect_code(0);
    let result = json(&dir.join("a/result.json"));
    assert_eq!(result["islands"][1]["status"], "never joined", "{}", result["islands"]);
}

#[test]
fn three_hosts_share_a_run_and_the_joined_hosts_migrate_to_each_other() {
    let Some(hosts) = Hosts::new(3) else { return };
    let sb = Sandbox::new();
    let dir = sb.path();
    let coordinator = Spawned::start(
        hosts
            .skyisles(
                'a',
                dir,
                &[
                    "run",
                    "--islands",
                    "ga:1,ga:1,ipso:1",
                    "--remote-islands",
                    "2",
                    "--sync",
                    "--seed",
                    "5",
                    "--max-generations",
                    "200",
                    "--stagnation",
                    "0",
                    "--no-polish",
                    "--quiet",
                    "--out",
                    "a",
                ],
            )
            .args(["--listen", &listen()]),
        dir,
        "coordinator",
    );
    let token = token_file(dir, &token_of(&coordinator, dir));
    let joins: Vec<(char, Spawned)> = hosts
        .others()
        .map(|h| {
            let (endpoint, out) = (hosts.endpoint(h), h.to_string());
            let args = ["join", &endpoint, "--token-file", &token, "--islands", "1", "--out", &out];
            (h, Spawned::start(&mut hosts.skyisles(h, dir, &args), dir, &format!("join-{h}")))
        })
        .collect();
    let mut ran = Vec::new();
    for (h, join) in joins {
        let joined = join.wait(Duration::from_secs(120));
        assert_eq!(joined.code, Some(0), "join on {h}:\n{}", joined.stderr);
        // Each joined host ran exactly one of the two remote islands.
        let mine: Vec<u32> =
            (1..3).filter(|i| dir.join(format!("{h}/islands/island-{i}/history.csv")).exists()).collect();
        assert_eq!(mine.len(), 1, "host {h} ran islands {mine:?}");
        ran.extend(mine);
    }
    ran.sort_unstable();
    assert_eq!(ran, [1, 2]);
    coordinator.wait(Duration::from_secs(120)).expect_code(0);
    let result = json(&dir.join("a/result.json"));
    assert!(result["islands"].as_array().unwrap().iter().all(|i| i["status"] == "finished"), "{}", result["islands"]);
    // The ring 0 → 1 → 2 → 0: 1 → 2 goes from one joined host to the other.
    let e = edges(&dir.join("a/migrations.csv"));
    for edge in [(0, 1), (1, 2), (2, 0)] {
        assert!(e.contains(&edge), "no migrants on {edge:?}: {e:?}");
    }
}

/// Runs `openssl args…` in `dir`, failing the test when it fails.
fn openssl(dir: &Path, args: &[&str]) {
    let out = Command::new("openssl").args(args).current_dir(dir).output().expect("openssl");
    assert!(out.status.success(), "openssl {args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

/// A CA made here, a certificate for each side signed by it (the coordinator's for its
/// address on host b's link), and the zenoh configurations of both sides (mutual TLS).
fn tls_files(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let key = |name: &str| {
        openssl(dir, &["genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:P-256", "-out", name])
    };
    key("ca.key");
    openssl(
        dir,
        &["req", "-x509", "-new", "-key", "ca.key", "-days", "2", "-subj", "/CN=skyisles test CA", "-out", "ca.pem"],
    );
    for (side, san) in [("server", "IP:10.77.0.1"), ("client", "DNS:joining-host")] {
        key(&format!("{side}.key"));
        openssl(
            dir,
            &[
                "req",
                "-new",
                "-key",
                &format!("{side}.key"),
                "-subj",
                &format!("/CN={side}"),
                "-out",
                &format!("{side}.csr"),
            ],
        );
        std::fs::write(dir.join(format!("{side}.ext")), format!("subjectAltName={san}\n")).unwrap();
        openssl(
            dir,
            &[
                "x509",
                "-req",
                "-in",
                &format!("{side}.csr"),
                "-CA",
                "ca.pem",
                "-CAkey",
                "ca.key",
                "-CAcreateserial",
                "-days",
                "2",
                "-extfile",
                &format!("{side}.ext"),
                "-out",
                &format!("{side}.pem"),
            ],
        );
    }
    let path = |name: &str| dir.join(name).display().to_string();
    let config = |listen: bool| {
        let side = if listen { "listen" } else { "connect" };
        let file = if listen { "server" } else { "client" };
        format!(
            "{{ mode: \"peer\", scouting: {{ multicast: {{ enabled: false }} }}, transport: {{ link: {{ tls: {{ \
             root_ca_certificate: \"{}\", {side}_private_key: \"{}\", {side}_certificate: \"{}\", enable_mtls: true }} }} }} }}",
            path("ca.pem"),
            path(&format!("{file}.key")),
            path(&format!("{file}.pem"))
        )
    };
    let (server, client) = (dir.join("server.json5"), dir.join("client.json5"));
    std::fs::write(&server, config(true)).unwrap();
    std::fs::write(&client, config(false)).unwrap();
    (server, client)
}

/// Over zenoh TLS with certificates of a CA made here (mutual TLS): a joined host runs
/// its island and the run completes; a host without a certificate gets no plan.
#[test]
fn islands_join_over_tls_and_a_host_without_the_certificate_is_refused() {
    if Command::new("openssl").arg("version").output().is_err() {
        eprintln!("SKIPPED: openssl is not installed; the TLS test did not run");
        return;
    }
    let Some(hosts) = Hosts::new(2) else { return };
    let sb = Sandbox::new();
    let dir = sb.path();
    let (server, client) = tls_files(dir);
    let listen = format!("tls/0.0.0.0:{PORT}");
    let endpoint = format!("tls/10.77.0.1:{PORT}");
    let mut args =
        vec!["run", "--islands", "ga:1,ga:1", "--remote-islands", "1", "--no-polish", "--quiet", "--out", "a"];
    args.extend(["--max-generations", "200", "--stagnation", "0", "--join-timeout", "40", "--listen", &listen]);
    let coordinator =
        Spawned::start(hosts.skyisles('a', dir, &args).arg("--zenoh-config").arg(&server), dir, "coordinator");
    let token = token_file(dir, &token_of(&coordinator, dir));
    // Without a certificate of its own (zenoh's defaults; or trusting the CA but with no
    // client certificate, which mutual TLS refuses): no handshake, no plan.
    let plain = sb.write("plain.json5", "{ mode: \"peer\", scouting: { multicast: { enabled: false } } }");
    let ca_only = sb.write(
        "ca-only.json5",
        &format!(
            "{{ mode: \"peer\", scouting: {{ multicast: {{ enabled: false }} }}, \
             transport: {{ link: {{ tls: {{ root_ca_certificate: \"{}\" }} }} }} }}",
            dir.join("ca.pem").display()
        ),
    );
    for (name, config) in [("plain", &plain), ("ca-only", &ca_only)] {
        let args = ["join", &endpoint, "--token-file", &token, "--out", name, "--wait", "4", "--zenoh-config"];
        let refused = run(hosts.skyisles('b', dir, &args).arg(config));
        assert_eq!(refused.code, Some(1), "{name}: a host without the certificate:\n{}", refused.stderr);
        assert!(refused.stderr.contains("no coordinator answered"), "{name}: {}", refused.stderr);
        assert!(!dir.join(name).join("islands/plan.json").exists(), "{name}: it got the plan");
    }
    // With the client certificate: joined, its island runs to the end.
    let joined = run(hosts
        .skyisles('b', dir, &["join", &endpoint, "--token-file", &token, "--out", "b", "--zenoh-config"])
        .arg(&client));
    assert_eq!(
        joined.code,
        Some(0),
        "join over TLS:\n{}\ncoordinator:\n{}",
        joined.stderr,
        coordinator.stderr_so_far()
    );
    coordinator.wait(Duration::from_secs(120)).expect_code(0);
    let result = json(&dir.join("a/result.json"));
    assert_eq!(result["islands"][1]["status"], "finished", "{}", result["islands"]);
    assert_eq!(result["islands"][1]["generations"], 200, "{}", result["islands"]);
}
