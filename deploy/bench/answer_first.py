#!/usr/bin/env python3
"""The default `skyisles run` against `--algorithm bcd`, side by side: for each scenario
point and seed the two commands run one after the other (alternating, on the same
machine), and the table gives BCD's wall time, the default's wall time, their ratio,
the default's time to BCD's value (the first history row at or above BCD's final
Mbit) and its ratio to BCD's wall, the default's Mbit (mean, worst seed) and relative
to BCD's. Medians over the seeds unless said.

    python3 deploy/bench/answer_first.py [--bin target/release/skyisles] [--seeds 1 2 3]
        [--points seed 30dBW T40 ...] [--out /tmp/answer-first]
"""

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import time

POINTS = {
    "seed": [],
    "30dBW": ["--set", 'power.p_wpt_w="30 dBW"'],
    "34dBW": ["--set", 'power.p_wpt_w="34 dBW"'],
    "T40": ["--set", "time.flight_s=40"],
    "T80": ["--set", "time.flight_s=80"],
    "T140": ["--set", "time.flight_s=140"],
    # Keep-out zones (docs/model.md §14), not in the default list: --points ko10-2-3 ...
    "ko10-2-3": ["--set", "geometry.keep_out=[{center = [10, 2], radius_m = 3}]"],
    "ko9-2-2.5": ["--set", "geometry.keep_out=[{center = [9, 2], radius_m = 2.5}]"],
    "ko10-1-4": ["--set", "geometry.keep_out=[{center = [10, 1], radius_m = 4}]"],
}
DEFAULT_POINTS = ["seed", "30dBW", "34dBW", "T40", "T80", "T140"]


def run(binary, out, args):
    started = time.perf_counter()
    subprocess.run([binary, "run", "--quiet", "--out", out, *args], check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - started
    with open(os.path.join(out, "result.json"), encoding="utf-8") as f:
        result = json.load(f)
    return wall, result


def time_to(out, mbit):
    """The first time a feasible history row reaches `mbit` (None if none does)."""
    first = None
    with open(os.path.join(out, "history.csv"), newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            if row["best_feasible"] == "true" and float(row["best_mbit"]) >= mbit * (1 - 1e-9):
                t = float(row["time_s"])
                first = t if first is None else min(first, t)
    return first


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bin", default="target/release/skyisles")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--points", nargs="+", default=DEFAULT_POINTS, choices=list(POINTS))
    parser.add_argument("--out", default="/tmp/skyisles-answer-first")
    a = parser.parse_args()
    print("| point | BCD wall s | default wall s | ratio | time_to_bcd s | time_to_bcd / BCD wall | "
          "default Mbit mean (worst) | default/BCD Mbit % (median, worst) |")
    print("|---|---|---|---|---|---|---|---|")
    for point in a.points:
        rows = []
        for seed in a.seeds:
            common = [*POINTS[point], "--seed", str(seed)]
            bcd_out = os.path.join(a.out, f"{point}-bcd-{seed}")
            def_out = os.path.join(a.out, f"{point}-default-{seed}")
            bcd_wall, bcd = run(a.bin, bcd_out, ["--algorithm", "bcd", *common])
            def_wall, default = run(a.bin, def_out, common)
            reached = time_to(def_out, bcd["delivered_mbit"]) if bcd["feasible"] else None
            mbit = default["delivered_mbit"] if default["feasible"] else 0.0
            rows.append((bcd_wall, def_wall, reached, 100 * mbit / max(bcd["delivered_mbit"], 1e-12), mbit))
            print(f"  {point} seed {seed}: bcd {bcd_wall:.2f} s {bcd['delivered_mbit']:.6f}, default {def_wall:.2f} s "
                  f"{default['delivered_mbit']:.6f} (time to BCD {reached})", file=sys.stderr)
        med = statistics.median
        reached = [r[2] for r in rows if r[2] is not None]
        every = len(reached) == len(rows)
        to_bcd = f"{med(reached):.2f}" if every else f"{len(rows) - len(reached)} never"
        to_ratio = f"{med(r[2] / r[0] for r in rows):.2f}" if every else "–"
        mbits = [r[4] for r in rows]
        print(f"| {point} | {med(r[0] for r in rows):.2f} | {med(r[1] for r in rows):.2f} | "
              f"{med(r[1] / r[0] for r in rows):.2f} | {to_bcd} | {to_ratio} | "
              f"{statistics.mean(mbits):.3f} ({min(mbits):.3f}) | "
              f"{med(r[3] for r in rows):.4f}, {min(r[3] for r in rows):.4f} |", flush=True)


if __name__ == "__main__":
    main()
