"""A user-defined problem's evaluations through the islands, against pygmo's `pso`.

A 10-D sphere in pygmo's UDP form, 1000 generations of a 100-member swarm (100 100
evaluations), best of three runs each: `fitness` alone, with `batch_fitness`, and
pygmo's own `pso` on the same `fitness`. Run it where the package and pygmo are
installed: `python deploy/bench/udp.py`.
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


if __name__ == "__main__":
    main()
