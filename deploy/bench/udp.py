"""A user-defined problem's evaluations through the islands, against pygmo's `pso`.

A 10-D sphere in pygmo's UDP form, 1000 generations of a 100-member swarm (100 100
evaluations), best of three runs each: `fitness` alone, with `batch_fitness`, and
pygmo's own `pso` on the same `fitness`. Then a costly fitness (a pure-Python loop,
about 0.1 ms a call) on one island and on two, as threads and with
`runtime="processes"`. Run it where the package and pygmo are installed:
`python deploy/bench/udp.py`.
"""

import time

import numpy as np
import pygmo as pg
import skyisles

D = 10


class Sphere:
    def fitness(self, x):
        return [float(np.dot(x, x))]

    def get_bounds(self):
        return ([-5.0] * D, [5.0] * D)


class BatchSphere(Sphere):
    def batch_fitness(self, dvs):
        xs = np.asarray(dvs).reshape(-1, D)
        return np.einsum("ij,ij->i", xs, xs)


class Costly(Sphere):
    def fitness(self, x):
        total = 0.0
        for _ in range(40):
            for v in x:
                total += v * v
        return [total / 40]


def best_of(run, k=3):
    times, result = [], None
    for _ in range(k):
        start = time.perf_counter()
        result = run()
        times.append(time.perf_counter() - start)
    return min(times), result


def main():
    budget = dict(seed=1, max_generations=1000, population=100, stagnation=0, polish=False)
    for name, problem in [("fitness", Sphere()), ("batch_fitness", BatchSphere())]:
        for islands in ["pso:1", "ga:1,pso:1"]:
            t, r = best_of(lambda: skyisles.optimize(problem, islands=islands, **budget))
            print(f"skyisles {islands:11s} {name:14s} {t:.3f} s  {r.evaluations} evaluations  f {r.f:.3g}")
    t, _ = best_of(lambda: pg.algorithm(pg.pso(gen=1000, seed=1)).evolve(pg.population(pg.problem(Sphere()), 100, seed=1)))
    print(f"pygmo    pso         fitness        {t:.3f} s  100100 evaluations")
    costly = dict(seed=1, max_generations=600, population=50, stagnation=0, polish=False)
    for runtime in ["threads", "processes"]:
        times = {}
        for islands in ["pso:1", "pso:2"]:
            times[islands], r = best_of(lambda: skyisles.optimize(Costly(), islands=islands, runtime=runtime, **costly))
            print(f"skyisles {islands:11s} costly, {runtime:9s} {times[islands]:.3f} s  {r.evaluations} evaluations")
        # Two islands do twice the work: their speed-up is twice one island's time over theirs.
        print(f"  two islands on {runtime}: {2 * times['pso:1'] / times['pso:2']:.2f}x the work rate of one")


if __name__ == "__main__":
    main()
