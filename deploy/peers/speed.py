#!/usr/bin/env python3
"""Per-generation speed: pygmo's `sga` and `pso` with the numpy fitness against skyisles'
GA and PSO islands, on the same machine in one run.

(a) pygmo: `pygmo.problem` wrapping a UDP whose fitness is numpy_model's (the seed's
    fitness (M38): −Mbit when feasible, −1 otherwise; no speed repair), population
    `--population` (100) from pygmo's uniform random start; `pygmo.sga(gen, seed)` and
    `pygmo.pso(gen, variant=5, seed)` with pygmo's defaults otherwise, as in
    pygmo_peers.py. The clock covers `algorithm.evolve` only (not the initial
    population): time / `--generations`. Best of `--repeats`.
(b) skyisles: `skyisles run --islands ga:1 --split genome --no-polish --constraints paper
    --population P --max-generations G --stagnation 0 --quiet --json --seed S --out DIR`
    (and pso:1), with skyisles' default speed repair of every new genome
    (`--skyisles-repair off` adds `--repair off`; pygmo has no repair): `wall_time_s`
    of its JSON / `generations`. Best of `--repeats`. `wall_time_s`
    includes starting the worker and the initial population; the same command with
    `--max-generations 1` measures that fixed part, and the table also gives the
    marginal time per generation, (wall(G) − wall(1)) / (G − 1).

Also printed: the numpy fitness alone per evaluation, and the evaluations per
generation of each side (pygmo's fevals; skyisles' `evaluations` less the initial
population). Needs pygmo and numpy (`pip install pygmo numpy`). See README.md.
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import numpy as np  # noqa: E402

import numpy_model  # noqa: E402


class NumpyUDP:
    """pygmo UDP: minimize the seed's fitness over [0, 1]^(3N − 2), in numpy."""

    def __init__(self, model):
        self.model = model

    def fitness(self, x):
        return [self.model.paper_fitness(x)]

    def get_bounds(self):
        dim = self.model.genome_len
        return ([0.0] * dim, [1.0] * dim)

    def get_name(self):
        return "skyisles model (numpy)"


def loadavg():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def time_pygmo(model, algorithm, generations, population, seed):
    """(seconds per generation, evaluations per generation) of one pygmo run."""
    import pygmo as pg
    prob = pg.problem(NumpyUDP(model))
    pop = pg.population(prob, size=population, seed=seed)
    before = pop.problem.get_fevals()
    if algorithm == "sga":
        algo = pg.algorithm(pg.sga(gen=generations, seed=seed))
    else:
        algo = pg.algorithm(pg.pso(gen=generations, variant=5, seed=seed))
    started = time.perf_counter()
    pop = algo.evolve(pop)
    wall = time.perf_counter() - started
    return wall / generations, (pop.problem.get_fevals() - before) / generations


def run_skyisles(skyisles, sets, island, generations, population, seed, extra=()):
    """The JSON summary of one `skyisles run`, and its command line."""
    with tempfile.TemporaryDirectory(prefix="skyisles-speed-") as tmp:
        out = os.path.join(tmp, "run")
        args = [skyisles, "run"] + [a for s in sets for a in ("--set", s)]
        args += ["--islands", f"{island}:1", "--split", "genome", "--no-polish", "--constraints", "paper",
                 "--population", str(population), "--max-generations", str(generations), "--stagnation", "0",
                 "--quiet", "--json", "--seed", str(seed), "--out", out] + list(extra)
        done = subprocess.run(args, capture_output=True, text=True)
        if done.returncode != 0:
            numpy_model.fail(f"{' '.join(args)} exited {done.returncode}:\n{done.stderr.strip()}")
        return json.loads(done.stdout), " ".join(args[1:]).replace(out, "DIR")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--skyisles", default=numpy_model.SKYISLES_DEFAULT, help="the skyisles binary")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="scenario override, as for skyisles (repeatable)")
    p.add_argument("--population", type=int, default=100)
    p.add_argument("--generations", type=int, default=200, help="pygmo's generations per run")
    p.add_argument("--skyisles-generations", type=int, default=2000, help="skyisles' generations per run")
    p.add_argument("--repeats", type=int, default=3, help="runs of each; the best counts")
    p.add_argument("--evaluations", type=int, default=20000, help="numpy fitness evaluations timed alone")
    p.add_argument("--seed", type=int, default=1, help="seed of the first repetition (then +1, +2, …)")
    p.add_argument("--skyisles-repair", choices=["on", "off"], default="on",
                   help="on (skyisles' default, not passed): the speed repair of every new genome; "
                        "off: adds `--repair off` (pygmo has no repair)")
    a = p.parse_args()
    if not os.path.exists(a.skyisles):
        numpy_model.fail(f"--skyisles {a.skyisles}: no such file (build it: cargo build --release)")
    import pygmo as pg

    label = " ".join(a.set) if a.set else "seed preset"
    load_start = loadavg()
    model = numpy_model.model_for(a.skyisles, a.set)
    print(f"scenario: {label}; N = {model.n}, {model.genome_len} genes; population {a.population}")
    print(f"python {platform.python_version()}, numpy {np.__version__}, pygmo {pg.__version__}, "
          f"{os.cpu_count()} cores; load average at start {load_start}")

    _, per_eval = numpy_model.bench(a.skyisles, a.set, a.evaluations)
    print(f"numpy fitness alone: {1e6 * per_eval:.1f} µs per evaluation (best of 3 passes of {a.evaluations})")

    seeds = [a.seed + k for k in range(a.repeats)]
    extra = ["--repair", "off"] if a.skyisles_repair == "off" else []
    rows = []
    for pygmo_alg, island in (("sga", "ga"), ("pso", "pso")):
        runs = [time_pygmo(model, pygmo_alg, a.generations, a.population, s) for s in seeds]
        py_gen, py_evals = min(runs)
        full, fixed = [], []
        for s in seeds:
            summary, command = run_skyisles(a.skyisles, a.set, island, a.skyisles_generations, a.population, s,
                                            extra)
            full.append((summary["wall_time_s"] / summary["generations"], summary["wall_time_s"],
                         (summary["evaluations"] - a.population) / summary["generations"], summary["generations"]))
            one, _ = run_skyisles(a.skyisles, a.set, island, 1, a.population, s, extra)
            fixed.append(one["wall_time_s"])
        sk_gen, sk_wall, sk_evals, sk_generations = min(full)
        sk_fixed = min(fixed)
        sk_marginal = (sk_wall - sk_fixed) / (sk_generations - 1)
        rows.append((pygmo_alg, island, py_gen, py_evals, sk_gen, sk_marginal, sk_evals, sk_fixed))
        print(f"pygmo {pygmo_alg}: {[f'{1e3 * r[0]:.3f}' for r in runs]} ms/generation; skyisles {island}: "
              f"{[f'{1e3 * r[0]:.4f}' for r in full]} ms/generation, --max-generations 1: "
              f"{[f'{1e3 * w:.1f}' for w in fixed]} ms; command: {command}", flush=True)

    print()
    print(f"Best of {a.repeats} (seeds {seeds[0]}–{seeds[-1]}); pygmo {a.generations} generations, skyisles "
          f"{a.skyisles_generations}; load average at end {loadavg()}")
    print()
    print("| pygmo | ms/gen | evals/gen | µs/eval | skyisles | ms/gen (wall/gen) | ms/gen (marginal) | evals/gen "
          "| µs/eval (marginal) | ratio pygmo/skyisles per gen (wall/gen) | ratio (marginal) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for pygmo_alg, island, py_gen, py_evals, sk_gen, sk_marginal, sk_evals, sk_fixed in rows:
        print(f"| {pygmo_alg} | {1e3 * py_gen:.2f} | {py_evals:.0f} | {1e6 * py_gen / py_evals:.1f} | {island} "
              f"| {1e3 * sk_gen:.4f} | {1e3 * sk_marginal:.4f} | {sk_evals:.0f} | {1e6 * sk_marginal / sk_evals:.2f} "
              f"| {py_gen / sk_gen:.0f} | {py_gen / sk_marginal:.0f} |")
    print()
    print(f"skyisles' fixed part (--max-generations 1, best): "
          + ", ".join(f"{island} {1e3 * r[7]:.1f} ms" for r in rows for island in [r[1]]))


if __name__ == "__main__":
    main()
