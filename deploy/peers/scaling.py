#!/usr/bin/env python3
"""Worker scaling and migration cost: one island's generations per second against W
islands', each island in its own worker process, and the same W islands migrating every
`--interval` generations against never.

A run's wall time holds a fixed part (the coordinator and its workers starting, the
initial populations, the files written at the end) and a part per generation. Each
configuration runs at `--generations` G and at G/2 generations; the difference of the
two walls is the time of G/2 generations with the fixed part cancelled, the "steady"
rate. The whole-run rate (G generations over the whole wall, process start included) is
printed too, and the CPU time (user + system of the coordinator and its workers) per
island: where it grows with W, an island's work itself costs more beside others (caches,
memory, the host), which no scheduling recovers.

Every run is `skyisles run --islands ISLAND:K --max-generations G --stagnation 0
--no-polish --quiet --force --seed S --out DIR` (plus `--migration-interval`, `--interval` or
never, for W islands, and any `--set`), S = 1 … `--repeats`; the configurations take turns,
so that the machine's drift falls on all of them alike. Medians over the repeats, and
the best (min) walls in brackets. Needs only Python 3 and the skyisles executable
(`cargo build --release`). Exits 2 on a bad argument or a run that fails, 130 when
interrupted (the run's own exit on SIGINT or SIGTERM). See README.md.
"""

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SKYISLES_DEFAULT = os.path.join(HERE, "..", "..", "target", "release", "skyisles")


def fail(message):
    print(f"scaling.py: {message}", file=sys.stderr)
    sys.exit(2)


def cpu_seconds():
    """User + system time of the finished children so far (the coordinator waits for its
    workers, so theirs is included)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def wall(skyisles, sets, island, count, generations, seed, interval, out):
    """The wall and CPU times [s] of one run, measured around the process."""
    args = [skyisles, "run"] + [a for s in sets for a in ("--set", s)]
    args += ["--islands", f"{island}:{count}", "--max-generations", str(generations), "--stagnation", "0",
             "--no-polish", "--quiet", "--force", "--seed", str(seed), "--out", out]
    if interval is not None:
        args += ["--migration-interval", str(interval)]
    started, cpu = time.perf_counter(), cpu_seconds()
    done = subprocess.run(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    elapsed = time.perf_counter() - started
    if done.returncode == 130 or done.returncode < 0:
        # Interrupted (the run exits 130 on SIGINT or SIGTERM): not an input error.
        print(f"scaling.py: interrupted during {' '.join(args)}", file=sys.stderr)
        sys.exit(130)
    if done.returncode != 0:
        fail(f"{' '.join(args)} exited {done.returncode}:\n{done.stderr.strip()}")
    return elapsed, cpu_seconds() - cpu


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--skyisles", default=SKYISLES_DEFAULT, help="the skyisles binary")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="scenario override, as for skyisles (repeatable)")
    p.add_argument("--island", default="ga", help="the islands' algorithm (ga, ipso, pso, memetic)")
    p.add_argument("--workers", type=int, default=2, help="W, the islands of the wide configurations")
    p.add_argument("--generations", type=int, default=6000, help="G, each island's generations (even)")
    p.add_argument("--interval", type=int, default=10, help="the migration interval of the migration pair")
    p.add_argument("--repeats", type=int, default=7, help="runs of each configuration")
    a = p.parse_args()
    if not os.path.exists(a.skyisles):
        fail(f"--skyisles {a.skyisles}: no such file (build it: cargo build --release)")
    if a.workers < 2:
        fail(f"--workers {a.workers}: must be at least 2")
    if a.generations < 2 or a.generations % 2:
        fail(f"--generations {a.generations}: must be an even number of at least 2")
    if a.interval < 1:
        fail(f"--interval {a.interval}: must be at least 1")
    if a.repeats < 1:
        fail(f"--repeats {a.repeats}: must be at least 1")
    cores = len(os.sched_getaffinity(0))
    if cores < a.workers:
        print(f"note: {cores} cores for {a.workers} workers; the wide runs share cores", file=sys.stderr)

    half = a.generations // 2
    never = a.generations + 1
    wide, alone = f"{a.workers} islands, migration every {a.interval}", f"{a.workers} islands, no migration"
    # name: (islands, migration interval); one island has no one to migrate to.
    configs = {"one island": (1, None), wide: (a.workers, a.interval), alone: (a.workers, never)}
    walls = {(name, g): [] for name in configs for g in (half, a.generations)}
    cpus = {name: [] for name in configs}
    with tempfile.TemporaryDirectory(prefix="skyisles-scaling-") as tmp:
        out = os.path.join(tmp, "run")
        for seed in range(1, a.repeats + 1):
            for name, (count, interval) in configs.items():
                for g in (half, a.generations):
                    w, cpu = wall(a.skyisles, a.set, a.island, count, g, seed, interval, out)
                    walls[(name, g)].append(w)
                    if g == a.generations:
                        cpus[name].append(cpu / count)

    def rates(name, stat):
        count = configs[name][0]
        whole, part = stat(walls[(name, a.generations)]), stat(walls[(name, half)])
        steady = count * (a.generations - half) / (whole - part) if whole > part else float("nan")
        return count * a.generations / whole, steady, whole

    print(f"{platform.node()}: {cores} cores, {platform.processor() or platform.machine()}; "
          f"{a.island} islands, {a.generations} and {half} generations, {a.repeats} runs each")
    print()
    print("| configuration | wall of G generations, s | CPU per island, s | generations/s (whole run) "
          "| generations/s (steady) |")
    print("|---|---|---|---|---|")
    for name in configs:
        whole, steady, w = rates(name, statistics.median)
        best_whole, best_steady, best_w = rates(name, min)
        cpu = f"{statistics.median(cpus[name]):.3f} ({min(cpus[name]):.3f})"
        print(f"| {name} | {w:.3f} ({best_w:.3f}) | {cpu} | {whole:.0f} ({best_whole:.0f}) "
              f"| {steady:.0f} ({best_steady:.0f}) |")
    print()
    for stat in (statistics.median, min):
        one, mig, none = rates("one island", stat), rates(wide, stat), rates(alone, stat)
        label = "medians" if stat is statistics.median else "best walls"
        print(f"{label}: {a.workers} workers give {mig[1] / one[1]:.3f}× one worker's generations/s steady, "
              f"{mig[0] / one[0]:.3f}× over the whole run; migration every {a.interval} generations costs "
              f"{100 * (1 - mig[1] / none[1]):+.1f} % of the steady rate ({100 * (1 - mig[0] / none[0]):+.1f} % "
              f"over the whole run)")


if __name__ == "__main__":
    main()
