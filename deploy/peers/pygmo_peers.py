#!/usr/bin/env python3
"""Peer benchmark: pygmo's `pso` and `sga` on skyisles' model.

The fitness is not computed here. By default (`--via problem`) pygmo runs on
`skyisles.Problem` (the Python package, `pip install ./python`): the model's own kernel
in-process, a population at a time through `batch_fitness`, over the genome's variables
in metres (split "genome": waypoints and δ, the islands' seed encoding). With
`--via pipe` every genome goes to a co-process, `skyisles evaluate --genomes -`, which
answers with the same kernel (skyisles_model::Model::fitness). This script holds no
formula of the model; the genome's shape and the straight path come from
`skyisles evaluate --genome-info`.

One invocation runs one scenario (the `seed` preset with the given `--set`
overrides) for the given algorithms and seeds, appends one CSV row per run to
`--csv`, skips runs that file already holds, and prints the markdown summary of
every row of the file. See README.md beside this file.
"""

import argparse
import concurrent.futures
import csv
import json
import math
import os
import subprocess
import sys
import time

CSV_FIELDS = ["scenario", "algorithm", "seed", "best_mbit", "feasible", "violation", "evaluations", "wall_s",
              "generations", "population", "fitness", "init", "via"]


def fail(message):
    """A usage or input error: the message on stderr, exit code 2 (as skyisles)."""
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)


class CoProcess:
    """`skyisles evaluate --genomes -` over pipes: one line out, one line back.

    wire "bits": each gene as the 16 hex digits of its IEEE-754 bits (--gene-format
    bits), exact and about 50 times cheaper to write from Python than decimal text;
    wire "decimal": repr() of each gene, the shortest decimal that reads back exactly.
    """

    def __init__(self, skyisles, sets, wire="bits"):
        import numpy as np
        self.np = np
        self.wire = wire
        args = [skyisles, "evaluate"] + [a for s in sets for a in ("--set", s)]
        args += ["--genomes", "-", "--gene-format", wire]
        self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, bufsize=1)

    def line(self, genome):
        if self.wire == "bits":
            # Big-endian bytes of each double, 8 bytes per word: f64::to_bits in hex.
            return self.np.asarray(genome, dtype=">f8").tobytes().hex(" ", -8) + "\n"
        return " ".join(map(repr, self.np.asarray(genome, dtype=float).tolist())) + "\n"

    def evaluate(self, genome):
        """(delivered Mbit, violation, feasible) of a genome (a sequence of floats)."""
        self.proc.stdin.write(self.line(genome))
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            self.proc.wait()
            raise RuntimeError(f"skyisles evaluate ended (exit {self.proc.returncode}): {self.proc.stderr.read().strip()}")
        mbit, violation, feasible = line.split()
        return float(mbit), float(violation), feasible == "1"

    def close(self):
        self.proc.stdin.close()
        self.proc.wait()
        if self.proc.returncode != 0:
            raise RuntimeError(f"skyisles evaluate exited {self.proc.returncode}: {self.proc.stderr.read().strip()}")


def genome_info(skyisles, sets):
    """{"slots": N, "genome_len": 3N-2, "straight_genome": [...]} of the scenario."""
    args = [skyisles, "evaluate", "--genome-info"] + [a for s in sets for a in ("--set", s)]
    done = subprocess.run(args, capture_output=True, text=True)
    if done.returncode != 0:
        fail(f"{' '.join(args)} exited {done.returncode}:\n{done.stderr.strip()}")
    return json.loads(done.stdout)


class SkyislesProblem:
    """pygmo UDP: minimize the fitness of a genome in [0, 1]^(3N-2).

    fitness "paper": the seed's fitness, -Mbit when feasible, -1 otherwise.
    fitness "penalty": -Mbit + PENALTY * violation (violation: docs/model.md (M35)).
    """

    PENALTY = 1e3

    def __init__(self, coprocess, dim, fitness):
        self.coprocess = coprocess
        self.dim = dim
        self.mode = fitness

    def __deepcopy__(self, memo):
        # pygmo copies its problem; the copies share the one co-process.
        return self

    def fitness(self, x):
        mbit, violation, feasible = self.coprocess.evaluate(x)
        if self.mode == "paper":
            return [-mbit if feasible else -1.0]
        return [-mbit + self.PENALTY * violation]

    def get_bounds(self):
        return ([0.0] * self.dim, [1.0] * self.dim)

    def get_name(self):
        return "skyisles model (co-process)"


class InProcess:
    """`skyisles.Problem` (split "genome") as the co-process's stand-in: a genome in
    [0, 1]^(3N-2) is its decision vector scaled to the bounds."""

    def __init__(self, sets, fitness):
        import skyisles
        scenario = skyisles.Scenario.preset("seed")
        if sets:
            scenario = skyisles.Scenario(scenario._native.with_sets(list(sets)))
        self.problem = skyisles.Problem(scenario, split="genome", constraints=fitness, penalty=SkyislesProblem.PENALTY)

    def to_x(self, genome):
        return self.problem.genome_to_x(genome)

    def evaluate(self, x):
        report = self.problem.evaluate(x)
        return report.delivered_mbit, report.violation, report.feasible

    def close(self):
        pass


def one_run(skyisles, sets, label, algorithm, seed, generations, population, fitness, init, wire, via):
    """One pygmo run; returns its CSV row."""
    import numpy as np
    import pygmo as pg

    info = genome_info(skyisles, sets)
    dim = info["genome_len"]
    coprocess = InProcess(sets, fitness) if via == "problem" else CoProcess(skyisles, sets, wire)
    to_x = coprocess.to_x if via == "problem" else (lambda g: g)
    try:
        started = time.perf_counter()
        udp = coprocess.problem if via == "problem" else SkyislesProblem(coprocess, dim, fitness)
        prob = pg.problem(udp)
        if init == "uniform":
            pop = pg.population(prob, size=population, seed=seed)
        else:
            # The islands' heuristic start (docs/model.md (M39)): the straight path with
            # every delta = 0.5, plus N(0, 0.1^2) per gene, clamped to [0, 1].
            rng = np.random.default_rng(seed)
            mean = np.array(info["straight_genome"])
            pop = pg.population(prob, size=0, seed=seed)
            for _ in range(population):
                pop.push_back(to_x(np.clip(mean + rng.normal(0.0, 0.1, dim), 0.0, 1.0)))
        if algorithm == "pso":
            algo = pg.algorithm(pg.pso(gen=generations, variant=5, seed=seed))
        else:
            algo = pg.algorithm(pg.sga(gen=generations, seed=seed))
        pop = algo.evolve(pop)
        wall = time.perf_counter() - started
        evaluations = pop.problem.get_fevals()
        mbit, violation, feasible = coprocess.evaluate(pop.champion_x)
    finally:
        coprocess.close()
    return {
        "scenario": label, "algorithm": algorithm, "seed": seed, "best_mbit": repr(mbit),
        "feasible": int(feasible), "violation": repr(violation), "evaluations": evaluations,
        "wall_s": f"{wall:.2f}", "generations": generations, "population": population, "fitness": fitness,
        "init": init, "via": via,
    }


def via_of(row):
    """How a CSV row's run reached the model (rows from before `--via` used the pipe)."""
    return row.get("via") or "pipe"


def read_rows(path):
    if not os.path.exists(path):
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def summary(rows):
    """Markdown table per scenario x algorithm (in the order first seen)."""
    groups = {}
    for r in rows:
        key = (r["scenario"], r["algorithm"], r["fitness"], r["init"], r["generations"], r["population"], via_of(r))
        groups.setdefault(key, []).append(r)
    out = ["| scenario | algorithm | fitness | init | via | gen × pop | seeds | feasible runs | mean Mbit | worst Mbit "
           "| mean wall s | mean evaluations |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for (scenario, algorithm, fitness, init, gen, pop, via), rs in groups.items():
        ok = [float(r["best_mbit"]) for r in rs if r["feasible"] == "1"]
        mean = f"{sum(ok) / len(ok):.2f}" if ok else "—"
        worst = f"{min(ok):.2f}" if ok else "—"
        wall = sum(float(r["wall_s"]) for r in rs) / len(rs)
        evals = sum(int(r["evaluations"]) for r in rs) / len(rs)
        seeds = ",".join(sorted((r["seed"] for r in rs), key=int))
        out.append(f"| {scenario} | {algorithm} | {fitness} | {init} | {via} | {gen} × {pop} | {seeds} | {len(ok)}/{len(rs)} "
                   f"| {mean} | {worst} | {wall:.1f} | {evals:.0f} |")
    return "\n".join(out)


def bench(skyisles, sets, count, wire):
    """Evaluations per second of the co-process, round trip from Python included."""
    import numpy as np
    info = genome_info(skyisles, sets)
    rng = np.random.default_rng(1)
    genomes = [rng.random(info["genome_len"]) for _ in range(min(count, 1000))]
    coprocess = CoProcess(skyisles, sets, wire)
    started = time.perf_counter()
    for k in range(count):
        coprocess.evaluate(genomes[k % len(genomes)])
    wall = time.perf_counter() - started
    coprocess.close()
    print(f"N = {info['slots']}, genome length {info['genome_len']}, wire {wire}: {count} evaluations in {wall:.2f} s, "
          f"{count / wall:.0f} evaluations/s ({1e6 * wall / count:.1f} µs each, Python's side included)")


def parse_seeds(text):
    """`1-5` or `1,2,3` (or both: `1-3,7`) as a list of seeds."""
    seeds = []
    try:
        for part in text.split(","):
            if "-" in part:
                lo, hi = part.split("-")
                seeds.extend(range(int(lo), int(hi) + 1))
            else:
                seeds.append(int(part))
    except ValueError:
        fail(f"--seeds {text!r}: expected seeds like 1-5 or 1,2,3")
    if not seeds or min(seeds) < 0:
        fail(f"--seeds {text!r}: expected non-negative seeds like 1-5 or 1,2,3")
    return seeds


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--skyisles", default="target/release/skyisles", help="the skyisles binary")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="scenario override, as for skyisles (repeatable), e.g. --set 'power.p_wpt_w=\"30 dBW\"'")
    p.add_argument("--label", help="the scenario's name in the CSV (default: the --set values, or 'seed')")
    p.add_argument("--algorithms", default="pso,sga", help="comma-separated: pso, sga")
    p.add_argument("--seeds", default="1-5", help="e.g. 1-5 or 1,2,3")
    p.add_argument("--generations", type=int, default=6000)
    p.add_argument("--population", type=int, default=100)
    p.add_argument("--fitness", choices=["paper", "penalty"], default="paper",
                   help="paper: -Mbit when feasible, -1 otherwise (the seed's); "
                        "penalty: -Mbit + 1e3 * violation")
    p.add_argument("--init", choices=["uniform", "straight"], default="uniform",
                   help="uniform: pygmo's default random population; straight: the straight path "
                        "(delta 0.5) + N(0, 0.1) per gene, clamped")
    p.add_argument("--via", choices=["problem", "pipe"], default="problem",
                   help="problem: skyisles.Problem in-process (batch_fitness); pipe: the skyisles evaluate co-process")
    p.add_argument("--wire", choices=["bits", "decimal"], default="bits",
                   help="how genomes go to the co-process: bits (exact hex of the doubles, fast) or decimal")
    p.add_argument("--jobs", type=int, default=1, help="runs at once (each with its own co-process)")
    p.add_argument("--csv", default="pygmo_peers.csv", help="CSV file the rows are appended to")
    p.add_argument("--summary-only", action="store_true", help="print the summary of --csv and stop")
    p.add_argument("--bench", type=int, metavar="COUNT", help="time COUNT co-process evaluations and stop")
    a = p.parse_args()

    if a.summary_only:
        print(summary(read_rows(a.csv)))
        return
    if not os.path.exists(a.skyisles):
        fail(f"--skyisles {a.skyisles}: no such file (build it: cargo build --release)")
    if a.bench:
        bench(a.skyisles, a.set, a.bench, a.wire)
        return
    algorithms = a.algorithms.split(",")
    for name in algorithms:
        if name not in ("pso", "sga"):
            fail(f"--algorithms: unknown algorithm {name!r} (pso, sga)")
    if a.generations < 1 or a.population < 2:
        fail("--generations must be at least 1 and --population at least 2")
    genome_info(a.skyisles, a.set)  # the scenario is valid, or the error names the key
    seeds = parse_seeds(a.seeds)
    label = a.label or (" ".join(a.set) if a.set else "seed")

    if a.via == "problem":
        try:
            import skyisles  # noqa: F401
        except ImportError:
            fail("--via problem needs the skyisles Python package: pip install ./python (or give --via pipe)")
    done = {(r["scenario"], r["algorithm"], r["seed"], r["fitness"], r["init"], r["generations"], r["population"],
             via_of(r)) for r in read_rows(a.csv)}
    todo = [(alg, seed) for seed in seeds for alg in algorithms
            if (label, alg, str(seed), a.fitness, a.init, str(a.generations), str(a.population), a.via) not in done]
    new_file = not os.path.exists(a.csv)
    if not new_file:
        with open(a.csv, newline="") as f:
            header = next(csv.reader(f), [])
        if header and header != CSV_FIELDS:
            fail(f"--csv {a.csv}: its columns are {','.join(header)}, not this version's {','.join(CSV_FIELDS)}; "
                 "give a new file")
    with open(a.csv, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        if new_file:
            writer.writeheader()
            f.flush()
        with concurrent.futures.ProcessPoolExecutor(max_workers=max(1, a.jobs)) as pool:
            futures = [pool.submit(one_run, a.skyisles, a.set, label, alg, seed, a.generations, a.population,
                                   a.fitness, a.init, a.wire, a.via) for alg, seed in todo]
            for fut in concurrent.futures.as_completed(futures):
                row = fut.result()
                writer.writerow(row)
                f.flush()
                print(",".join(str(row[k]) for k in CSV_FIELDS), flush=True)
    print()
    print(summary(read_rows(a.csv)))


if __name__ == "__main__":
    main()
