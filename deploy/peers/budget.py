#!/usr/bin/env python3
"""pygmo's `pso` and `sade` on `skyisles.Problem` against the default `skyisles run`, at
the same number of evaluations, on the same machine in one run.

For each seed K: `skyisles run --seed K` (the default: islands, exact split, polish),
its evaluations E and wall time; then pygmo's `pso(gen=E/P, seed=K)` and
`sade(gen=E/P, seed=K)` with P members (`--population`, 40) from pygmo's random start on
`skyisles.Problem(scenario)` (split "exact", constraints "penalty"), each champion
checked by the model. Needs the skyisles package (`pip install ./python`) and pygmo.

    python3 deploy/peers/budget.py [--bin target/release/skyisles] [--seeds 1 2 3]
        [--set 'power.p_wpt_w="30 dBW"' …] [--population 40]
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    a = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    a.add_argument("--bin", default="target/release/skyisles")
    a.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    a.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    a.add_argument("--population", type=int, default=40)
    args = a.parse_args()
    if args.population < 5:
        print("error: --population: at least 5 (pygmo's sade needs 7 or more)", file=sys.stderr)
        sys.exit(2)
    try:
        import pygmo as pg
        import skyisles
    except ImportError as e:
        print(f"error: {e}: pip install pygmo ./python", file=sys.stderr)
        sys.exit(2)
    scenario = skyisles.Scenario.preset("seed")
    if args.set:
        scenario = skyisles.Scenario(scenario._native.with_sets(args.set))
    problem = skyisles.Problem(scenario)
    sets = [f for s in args.set for f in ("--set", s)]
    print("| seed | default Mbit | evaluations | wall s | pso Mbit | pso wall s | sade Mbit | sade wall s |")
    print("|---|---|---|---|---|---|---|---|")
    for seed in args.seeds:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "run"
            started = time.perf_counter()
            subprocess.run([args.bin, "run", "--quiet", "--seed", str(seed), "--out", str(out), *sets],
                           check=True, stdout=subprocess.DEVNULL)
            wall = time.perf_counter() - started
            result = json.loads((out / "result.json").read_text())
        evaluations = result["evaluations"]
        cells = [str(seed), f"{result['delivered_mbit']:.4f}", str(evaluations), f"{wall:.2f}"]
        generations = max(1, evaluations // args.population)
        for algorithm in (pg.pso(gen=generations, seed=seed), pg.sade(gen=generations, seed=seed)):
            started = time.perf_counter()
            start = pg.population(pg.problem(problem), size=args.population, seed=seed)
            champion = pg.algorithm(algorithm).evolve(start).champion_x
            wall = time.perf_counter() - started
            mbit = problem.delivered_mbit(champion)
            cells += [f"{mbit:.4f}" + ("" if problem.is_feasible(champion) else " (infeasible)"), f"{wall:.2f}"]
        print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
