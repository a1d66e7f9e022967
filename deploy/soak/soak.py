#!/usr/bin/env python3
"""Soak test: short `skyisles run`s, each sent one random signal at a random moment.

Every run is a two-island run (``ga:1,ipso:1``) with a random time limit. At a random
moment a random process of the run (the coordinator or one of its workers) gets one of
SIGINT, SIGTERM, SIGHUP, SIGKILL, or SIGSTOP followed by SIGCONT. After the run the
script checks what the README promises:

- the exit code: 0 when a worker was signalled (its island is lost, the other
  finishes) or the coordinator was paused; 130 when the coordinator got SIGINT, SIGTERM
  or SIGHUP; killed by SIGKILL when it got that; 0 also when the signal came after the
  run had ended;
- the output folder: with exit 0 or 130 its manifest is complete and every output it
  lists has the size and SHA-256 the manifest gives;
- orphans: no process of the run outlives its coordinator by more than 5 s;
- shared memory: nothing of the run is left in /dev/shm (after a SIGKILL of the
  coordinator its workers clean up, or the next run's sweep does: the script counts
  those, it does not fail them).

It prints one line per run and the counts, and exits 1 if any check failed (2 for bad
arguments). Usage:

    python3 deploy/soak/soak.py --runs 100 --seed 7 [--bin target/release/skyisles]
"""

import argparse
import hashlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter

SIGNALS = ["INT", "TERM", "HUP", "KILL", "STOP+CONT"]


def processes_with(fragment):
    """Pids whose command line contains `fragment`."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                cmdline = f.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if fragment in cmdline:
            found.append(int(entry))
    return found


def shared_memory_of(run_id):
    prefix = f"sky_{run_id}_"
    try:
        return [n for n in os.listdir("/dev/shm") if n.startswith(prefix)]
    except OSError:
        return []


def manifest_problems(out):
    """Why the folder's outputs are not whole, or None."""
    try:
        with open(os.path.join(out, "manifest.json")) as f:
            manifest = json.load(f)
    except (OSError, ValueError) as e:
        return f"manifest: {e}"
    if not manifest.get("complete"):
        return f"manifest incomplete (pending {manifest.get('pending')})"
    for entry in manifest.get("outputs", []):
        path = os.path.join(out, entry["path"])
        try:
            with open(path, "rb") as f:
                content = f.read()
        except OSError as e:
            return f"{entry['path']}: {e}"
        if len(content) != entry["bytes"] or hashlib.sha256(content).hexdigest() != entry["sha256"]:
            return f"{entry['path']}: size or checksum differs from the manifest"
    return None


def expected_code(target, sig, ended_before):
    """The exit code the README gives, as Popen reports it."""
    if ended_before or target == "worker" or sig == "STOP+CONT":
        return 0
    return -signal.SIGKILL if sig == "KILL" else 130


def one_run(binary, work, index, rng, seed):
    run_id = f"soak{seed}-{index}"
    out = os.path.join(work, run_id)
    limit = rng.uniform(1.5, 3.0)
    cmd = [binary, "run", "--run-id", run_id, "--out", out, "--islands", "ga:1,ipso:1", "--population", "12",
           "--max-generations", "1000000", "--stagnation", "0", "--time-limit", f"{limit:.2f}", "--quiet"]
    target = rng.choice(["coordinator", "worker"])
    sig = rng.choice(SIGNALS)
    moment = rng.uniform(0.0, limit + 0.5)
    started = time.monotonic()
    coordinator = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    time.sleep(moment)
    ended_before = coordinator.poll() is not None
    pid = None
    if not ended_before:
        if target == "coordinator":
            pid = coordinator.pid
        else:
            workers = processes_with(os.path.join(out, "islands", "plan.json"))
            pid = rng.choice(workers) if workers else None
            ended_before = pid is None
    if pid is not None:
        try:
            if sig == "STOP+CONT":
                os.kill(pid, signal.SIGSTOP)
                time.sleep(rng.uniform(0.05, 0.5))
                os.kill(pid, signal.SIGCONT)
            else:
                os.kill(pid, getattr(signal, "SIG" + sig))
        except ProcessLookupError:
            ended_before = True
    try:
        _, stderr = coordinator.communicate(timeout=limit + 120)
    except subprocess.TimeoutExpired:
        coordinator.kill()
        _, stderr = coordinator.communicate()
        return run_id, target, sig, ["the run did not end within its time limit + 120 s"], False
    code = coordinator.returncode
    problems = []
    want = expected_code(target, sig, ended_before)
    if code != want:
        tail = stderr.decode(errors="replace").strip().splitlines()[-3:]
        problems.append(f"exit {code}, expected {want}: {' | '.join(tail)}")
    if code in (0, 130):
        why = manifest_problems(out)
        if why:
            problems.append(why)
    deadline = time.monotonic() + 5
    while processes_with(out) and time.monotonic() < deadline:
        time.sleep(0.05)
    orphans = processes_with(out)
    if orphans:
        problems.append(f"orphans: {orphans}")
        for p in orphans:
            try:
                os.kill(p, signal.SIGKILL)
            except ProcessLookupError:
                pass
    left = shared_memory_of(run_id)
    while left and time.monotonic() < deadline:
        time.sleep(0.05)
        left = shared_memory_of(run_id)
    swept = False
    if left:
        if target == "coordinator" and sig == "KILL" and not ended_before:
            swept = True
        else:
            problems.append(f"shared memory left: {left}")
    elapsed = time.monotonic() - started
    status = "ok" if not problems else "FAILED"
    moment_text = "after the end" if ended_before else f"at {moment:.2f} s"
    print(f"{run_id}: SIG{sig} to the {target} {moment_text}: exit {code}, {elapsed:.1f} s: {status}"
          + ("".join(f"\n    {p}" for p in problems)), flush=True)
    return run_id, target, sig, problems, swept


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=20, help="how many runs (default 20)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the random choices (default 1)")
    parser.add_argument("--bin", default=shutil.which("skyisles") or "target/release/skyisles",
                        help="the skyisles executable (default: on PATH, else target/release/skyisles)")
    parser.add_argument("--keep", help="keep the output folders in this folder (default: a temporary one, removed)")
    args = parser.parse_args()
    if args.runs < 1 or args.runs > 100000:
        parser.error(f"--runs {args.runs}: must be in 1..=100000")
    if not os.access(args.bin, os.X_OK):
        parser.error(f"--bin {args.bin}: not an executable")
    rng = random.Random(args.seed)
    work = args.keep or tempfile.mkdtemp(prefix="skyisles-soak-")
    os.makedirs(work, exist_ok=True)
    counts, failed, swept = Counter(), [], 0
    try:
        for i in range(args.runs):
            run_id, target, sig, problems, was_swept = one_run(args.bin, work, i, rng, args.seed)
            counts[(target, sig)] += 1
            swept += was_swept
            if problems:
                failed.append(run_id)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    print(f"{args.runs} runs: " + ", ".join(f"SIG{s} to the {t}: {n}" for (t, s), n in sorted(counts.items())))
    print(f"failed: {len(failed)}{' (' + ', '.join(failed) + ')' if failed else ''}; "
          f"shared memory left to the next run's sweep after a SIGKILL of the coordinator: {swept}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
