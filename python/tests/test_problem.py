"""`skyisles.Problem`: the model as pygmo's and scipy's problem, with the numbers of `evaluate`."""

import pickle

import numpy as np
import pytest

import skyisles

SEED = skyisles.Scenario.preset("seed")
ZONE = SEED.with_(keep_out=[{"center": [10, 6], "radius_m": 1.5}])  # beside the straight path
NAMES = ["relay", "demand", "energy", "speed"]


def points(problem: skyisles.Problem, n: int, seed: int) -> np.ndarray:
    """The straight start, then n points drawn in the bounds."""
    lower, upper = problem.get_bounds()
    drawn = lower + (upper - lower) * np.random.default_rng(seed).random((n, len(lower)))
    return np.vstack([problem.straight(), drawn])


@pytest.mark.parametrize("split", ["exact", "genome"])
@pytest.mark.parametrize("scenario", [SEED, ZONE], ids=["seed", "zone"])
def test_every_number_is_what_evaluate_says(split, scenario):
    vector = skyisles.Problem(scenario, split=split, constraints="vector")
    penalty = skyisles.Problem(scenario, split=split, penalty=250.0)
    paper = skyisles.Problem(scenario, split=split, constraints="paper")
    names = NAMES + (["keep_out"] if scenario is ZONE else [])
    assert vector.constraint_names == names and vector.get_nic() == len(names) and vector.get_nec() == 0
    assert vector.c_tol == [1e-9] * len(names) and penalty.get_nic() == 0
    n = scenario.slots
    assert len(vector.get_bounds()[0]) == (2 * (n - 1) if split == "exact" else 3 * n - 2)
    feasible_seen = set()
    for x in points(vector, 30, seed=3):
        waypoints, delta = vector.decode(x)
        report = skyisles.evaluate(scenario, waypoints, delta)
        f = vector.fitness(x)
        assert f[0] == -report.delivered_mbit
        scale = report.raw["slack_scale"]
        assert np.array_equal(f[1:], [-report.slack[k] / scale[k] for k in names])
        assert vector.is_feasible(x) == report.feasible == bool(np.all(f[1:] <= vector.c_tol))
        assert penalty.fitness(x)[0] == pytest.approx(-report.delivered_mbit + 250.0 * report.violation, rel=1e-12)
        assert paper.fitness(x)[0] == (-report.delivered_mbit if report.feasible else -1.0)
        feasible_seen.add(report.feasible)
    assert feasible_seen == {True, False}, "the points include feasible and infeasible plans"


def test_a_batch_is_the_single_calls_in_pygmos_flat_form_and_as_rows():
    for constraints in ("penalty", "vector"):
        p = skyisles.Problem(SEED, constraints=constraints)
        xs = points(p, 50, seed=5)
        single = np.array([p.fitness(x) for x in xs])
        assert np.array_equal(p.batch_fitness(xs), single)
        flat = p.batch_fitness(xs.ravel())
        assert flat.shape == (single.size,) and np.array_equal(flat, single.ravel())
        assert p.has_batch_fitness()


def test_the_decision_vector_round_trips_and_nan_or_out_of_bounds_points_are_handled():
    genome = skyisles.Problem(SEED, split="genome", constraints="vector")
    x = points(genome, 1, seed=9)[1]
    assert np.array_equal(genome.encode(*genome.decode(x)), x)
    lower, upper = genome.get_bounds()
    assert np.allclose(genome.genome_to_x((x - lower) / (upper - lower)), x, rtol=0, atol=1e-12)
    exact = skyisles.Problem(SEED)
    waypoints, delta = exact.decode(exact.straight())
    assert waypoints.shape == (41, 2) and delta.shape == (40,) and np.all((0 <= delta) & (delta <= 1))
    assert np.array_equal(exact.encode(waypoints), exact.straight())
    bad = genome.straight()
    bad[3] = np.nan
    assert not genome.is_feasible(bad) and np.all(genome.fitness(bad)[1:] == np.inf)
    assert skyisles.Problem(SEED, split="genome").fitness(bad)[0] == np.inf
    lower, upper = exact.get_bounds()
    outside = exact.straight()
    outside[0] = upper[0] + 50.0
    clipped = exact.straight()
    clipped[0] = upper[0]
    assert np.array_equal(exact.fitness(outside), exact.fitness(clipped)), "projected onto the bounds"


def test_bad_arguments_name_what_is_wrong():
    with pytest.raises(ValueError, match="split: 'fast'"):
        skyisles.Problem(SEED, split="fast")
    with pytest.raises(ValueError, match="constraints: 'none'"):
        skyisles.Problem(SEED, constraints="none")
    with pytest.raises(ValueError, match="penalty: nan"):
        skyisles.Problem(SEED, penalty=float("nan"))
    with pytest.raises(TypeError, match="scenario"):
        skyisles.Problem("seed")
    p = skyisles.Problem(SEED)
    with pytest.raises(ValueError, match="x: shape"):
        p.fitness(np.zeros(5))
    with pytest.raises(ValueError, match="77 values"):
        p.batch_fitness(np.zeros(77))
    with pytest.raises(ValueError, match="delta: needed"):
        skyisles.Problem(SEED, split="genome").encode(np.zeros((41, 2)))


def test_a_problem_pickles_and_copies_with_its_settings():
    p = skyisles.Problem(ZONE, split="genome", constraints="vector")
    q = pickle.loads(pickle.dumps(p))
    x = points(p, 1, seed=2)[1]
    assert (q.split, q.constraints, q.c_tol) == (p.split, p.constraints, p.c_tol)
    assert np.array_equal(q.fitness(x), p.fitness(x))


def test_pygmo_runs_on_it_and_agrees_on_feasibility():
    pg = pytest.importorskip("pygmo")
    p = skyisles.Problem(SEED)
    prob = pg.problem(p)
    assert prob.get_nx() == 78 and prob.has_batch_fitness() and prob.get_nic() == 0
    start = pg.population(prob, size=20, seed=1)
    pop = pg.algorithm(pg.pso(gen=60)).evolve(start)
    assert p.is_feasible(pop.champion_x) and pop.champion_f[0] == p.fitness(pop.champion_x)[0]
    assert pop.champion_f[0] < start.champion_f[0], "pso improved on its random start"
    v = skyisles.Problem(SEED, constraints="vector")
    prob = pg.problem(v)
    prob.c_tol = v.c_tol
    pop = pg.population(prob, size=10, seed=2)
    for x, f in zip(pop.get_x(), pop.get_f()):
        assert prob.feasibility_f(f) == v.is_feasible(x)


def test_scipy_slsqp_from_the_straight_path_reaches_a_feasible_better_plan():
    so = pytest.importorskip("scipy.optimize")
    p = skyisles.Problem(SEED, constraints="vector")
    result = so.minimize(**p.scipy(), method="SLSQP", options={"maxiter": 100})
    report = p.evaluate(result.x)
    assert report.feasible and report.delivered_mbit == -result.fun
    assert report.delivered_mbit > p.delivered_mbit(p.straight()) + 10
