"""The Python API against the command: same numbers, same messages, and a run that stops on request."""

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import typing
from pathlib import Path

import numpy as np
import pytest

import skyisles

REPO = Path(__file__).resolve().parents[2]


def skyisles_command() -> str:
    """The `skyisles` executable the API is compared with: $SKYISLES_BIN, the
    repository's release build, or the one on PATH."""
    candidates = [os.environ.get("SKYISLES_BIN"), str(REPO / "target" / "release" / "skyisles"), shutil.which("skyisles")]
    for c in candidates:
        if c and Path(c).is_file():
            return c
    pytest.fail("no skyisles executable: build it (cargo build --release --bin skyisles) or set SKYISLES_BIN")


def cli_run(tmp_path: Path, *flags: str) -> dict:
    out = tmp_path / "cli"
    subprocess.run([skyisles_command(), "run", "--quiet", "--out", str(out), *flags], check=True, stdout=subprocess.DEVNULL)
    return json.loads((out / "result.json").read_text())


SEED = skyisles.Scenario.preset("seed")
SMALL = dict(islands="ga:1,ipso:1", seed=7, max_generations=120, population=40)


def test_optimize_equals_the_synchronous_command(tmp_path):
    api = skyisles.optimize(SEED, **SMALL)
    cli = cli_run(tmp_path, "--islands", "ga:1,ipso:1", "--seed", "7", "--max-generations", "120", "--population", "40", "--sync")
    assert api.raw["solution"] == cli["solution"]
    assert api.delivered_mbit == cli["delivered_mbit"]
    assert (api.generations, api.evaluations, api.stop_reason) == (cli["generations"], cli["evaluations"], cli["stop_reason"])
    assert api.polish["islands_mbit"] == cli["polish"]["islands_mbit"]
    assert [i["best_mbit"] for i in api.islands] == [i["best_mbit"] for i in cli["islands"]]
    # The arrays are the solution's, and the report is the exact evaluation.
    assert api.waypoints.shape == (SEED.slots + 1, 2) and api.delta.shape == (SEED.slots,)
    assert skyisles.evaluate(SEED, api.waypoints, api.delta).delivered_mbit == api.delivered_mbit


def test_the_same_seed_gives_the_same_result_and_history():
    a = skyisles.optimize(SEED, polish=False, **SMALL)
    b = skyisles.optimize(SEED, polish=False, **SMALL)
    assert a.to_json() != "" and json.loads(a.to_json())["solution"] == json.loads(b.to_json())["solution"]
    assert a.polish is None and a.feasible
    gens = np.asarray(a.history["generation"])
    best = np.asarray(a.history["best_mbit"])
    assert gens[-1] == 120 and np.all(np.diff(gens) > 0) and np.all(np.diff(best) >= 0)
    assert best[-1] == pytest.approx(a.delivered_mbit, abs=0)


def test_keep_out_zones_from_python_and_a_plan_through_one_is_infeasible():
    zone = SEED.with_(keep_out=[{"center": [10, 9], "radius_m": 1.5}])
    assert zone.to_dict()["geometry"]["keep_out"] == [{"center": [10.0, 9.0], "radius_m": 1.5}]
    assert zone == SEED.with_(geometry__keep_out=[{"center": np.array([10.0, 9.0]), "radius_m": 1.5}])
    assert SEED.with_(geometry__gbs=[6, 0, 0]).to_dict()["geometry"]["gbs"] == [6.0, 0.0, 0.0]
    straight = np.column_stack([np.linspace(0, 20, SEED.slots + 1), np.full(SEED.slots + 1, 10.0)])
    inside = skyisles.evaluate(zone, straight, np.full(SEED.slots, 0.5))
    assert not inside.feasible and inside.slack["keep_out"] == pytest.approx(-0.5)
    assert "keep_out" not in skyisles.evaluate(SEED, straight, np.full(SEED.slots, 0.5)).slack
    with pytest.raises(ValueError, match=r"geometry.keep_out\[0\].*start"):
        SEED.with_(keep_out=[{"center": [1, 9], "radius_m": 2}])
    r = skyisles.optimize(zone, islands="ga:1", seed=2, max_generations=60, population=20)
    assert r.feasible and r.report.slack["keep_out"] >= 0, r.report.slack


def test_a_scenario_pickles_and_copies_and_islands_take_a_dict():
    import copy
    import pickle

    zone = SEED.with_(keep_out=[{"center": [10, 9], "radius_m": 1.5}], power__p_wpt_w="30 dBW")
    for s in (SEED, zone, skyisles.Scenario.preset("zeng-physical")):
        back = pickle.loads(pickle.dumps(s))
        assert back == s and back.source == s.source and back.to_dict() == s.to_dict()
        assert copy.deepcopy(s) == s
    a = skyisles.optimize(SEED, {"ga": 1, "ipso": 1}, seed=7, max_generations=40, population=20, polish=False)
    b = skyisles.optimize(SEED, "ga:1,ipso:1", seed=7, max_generations=40, population=20, polish=False)
    assert [i["algorithm"] for i in a.islands] == ["ga", "ipso"] and a.delivered_mbit == b.delivered_mbit
    with pytest.raises(ValueError, match="islands"):
        skyisles.optimize(SEED, {"ga": "many"}, max_generations=5)


def test_an_infeasible_result_says_by_how_much():
    r = skyisles.optimize(SEED.with_(power__p_wpt_w="20 dBW"), islands="ga:1", seed=1, max_generations=20,
                          population=12, polish=False)
    assert not r.feasible and r.delivered_mbit == r.report.delivered_mbit > 0, r
    assert r.violation == r.report.violation > 0, r.violation


def test_bcd_equals_the_command(tmp_path):
    api = skyisles.bcd(SEED)
    cli = cli_run(tmp_path, "--algorithm", "bcd", "--seed", "0")
    assert api.method == "bcd" and api.raw["solution"] == cli["solution"]
    assert list(api.history["generation"]) == list(range(api.generations + 1))  # iteration 0: the start
    tran = skyisles.bcd(SEED, tran=True)
    assert tran.method == "bcd-tran" and tran.delivered_mbit < api.delivered_mbit


def test_multistart_equals_the_command_and_names_bad_starts(tmp_path):
    api = skyisles.multistart(SEED, starts=2, seed=3)
    cli = cli_run(tmp_path, "--algorithm", "multistart", "--starts", "2", "--seed", "3")
    assert api.method == "multistart" and api.raw["solution"] == cli["solution"]
    assert api.feasible and len(api.history["generation"]) == 2
    with pytest.raises(ValueError, match="starts = 0"):
        skyisles.multistart(SEED, starts=0)


def test_scenarios_are_built_and_checked_by_the_model():
    low = SEED.with_(**{"power.p_wpt_w": "30 dBW"})
    assert low.to_dict()["power"]["p_wpt_w"] == pytest.approx(1000.0)
    assert low == SEED.with_(power__p_wpt_w=1000.0) and low != SEED
    assert skyisles.Scenario.from_toml("[power]\np_wpt_w = \"30 dBW\"\n") == low
    assert skyisles.Scenario.from_toml(SEED.to_toml()) == SEED
    assert SEED.check() == []
    far = SEED.with_(**{"time.flight_s": 1})
    assert far.check(), "a one-second flight cannot reach the end point"


def test_an_endless_scenario_file_is_refused_naming_it():
    with pytest.raises(ValueError, match=r"/dev/zero: larger than \d+ bytes"):
        skyisles.Scenario.from_toml("/dev/zero")


def test_bad_input_raises_value_error_naming_the_key_or_flag():
    with pytest.raises(ValueError, match=r"power\.p_wpt_w"):
        SEED.with_(**{"power.p_wpt_w": "loud"})
    with pytest.raises(ValueError, match=r"power\.loudness"):
        SEED.with_(**{"power.loudness": 1})
    with pytest.raises(ValueError, match=r"max_generations = 0"):
        skyisles.optimize(SEED, max_generations=0)
    with pytest.raises(ValueError, match=r"islands = .*unknown algorithm"):
        skyisles.optimize(SEED, islands="de:1")
    with pytest.raises(ValueError, match=r"migrants = 500"):
        skyisles.optimize(SEED, migrants=500)
    with pytest.raises(ValueError, match=r"waypoints"):
        skyisles.evaluate(SEED, np.zeros((3, 2)), np.zeros(SEED.slots))
    with pytest.raises(ValueError, match=r"delta\[2\]"):
        d = np.full(SEED.slots, 0.5)
        d[2] = np.nan
        skyisles.evaluate(SEED, np.zeros((SEED.slots + 1, 2)), d)
    with pytest.raises(ValueError, match=r"unknown preset"):
        skyisles.Scenario.preset("moon")
    with pytest.raises(ValueError, match=r"seed: invalid value: integer `-1`"):
        skyisles.optimize(SEED, seed=-1)
    with pytest.raises(ValueError, match=r"ga\.populaton: unknown field `populaton`"):
        skyisles.optimize(SEED, ga={"populaton": 10})
    with pytest.raises(ValueError, match=r"generatons: unknown field"):
        skyisles.optimize(SEED, generatons=10)
    with pytest.raises(TypeError, match=r"callback: 3 is not callable"):
        skyisles.optimize(SEED, callback=3)


def test_a_bad_setting_is_named_in_the_same_words_by_python_and_the_command():
    for flags, keywords in [
        (["--max-generations", "0"], {"max_generations": 0}),
        (["--migrants", "500"], {"migrants": 500}),
        (["--setting", "memetic.every=-3"], {"memetic": {"every": -3}}),
    ]:
        done = subprocess.run([skyisles_command(), "run", *flags], capture_output=True, text=True)
        assert done.returncode == 2, done.stderr
        with pytest.raises(ValueError) as raised:
            skyisles.optimize(SEED, **keywords)
        assert done.stderr.strip() == f"error: {raised.value}", (done.stderr, str(raised.value))


def test_pythons_defaults_are_the_commands_but_the_documented_sync_and_runtime():
    import tomllib

    done = subprocess.run([skyisles_command(), "run", "--print-settings"], capture_output=True, text=True, check=True)
    command = tomllib.loads(done.stdout)
    python = tomllib.loads(skyisles.settings())
    assert python.pop("sync") is True and command.pop("sync") is False
    assert python.pop("runtime") == "threads" and command.pop("runtime") == "processes"
    assert python == command
    # A keyword is a settings key; the file it makes is what the command reads back.
    made = skyisles.settings(max_generations=50, ga={"population": 30})
    assert tomllib.loads(made)["ga"]["population"] == 30


def test_a_callback_sees_every_generation_then_the_final_state_and_can_stop_the_run():
    # Every generation, whether the run is synchronous (migration at epochs of 10) or not.
    for sync in (False, True):
        seen = []

        def callback(p):
            seen.append(p)
            return p.generation >= 50

        r = skyisles.optimize(SEED, islands="ga:1,pso:1", seed=3, max_generations=1_000_000, stagnation=0,
                              population=30, sync=sync, migration_interval=10, callback=callback)
        assert r.interrupted and r.stop_reason == "interrupted" and r.polish is None
        assert r.feasible and r.delivered_mbit > 0 and r.generations < 1_000_000
        *running, last = seen
        assert last.final and not any(p.final for p in running)
        assert (last.generation, last.best_mbit, last.feasible, last.evaluations) == (
            r.generations, r.delivered_mbit, r.feasible, r.evaluations)
        generations = [p.generation for p in running]
        # In order, none left out, none after the one that stopped the run.
        assert generations == list(range(generations[0], 51)), (sync, generations)
        assert generations[0] <= 2, (sync, generations)
        # The history has the same rows as the callback saw, up to the polish's.
        history = np.asarray(r.history["generation"])
        assert list(history[: len(generations)]) == generations, (sync, history)


def test_a_callback_that_raises_stops_the_run_and_its_error_is_raised():
    def callback(p):
        raise LookupError("from the callback")

    with pytest.raises(LookupError, match="from the callback"):
        skyisles.optimize(SEED, islands="ga:1", seed=3, max_generations=1_000_000, stagnation=0, population=30, callback=callback)


def interrupt(child: subprocess.Popen) -> dict:
    """Sends SIGINT to a script that prints its result as JSON, and reads the result."""
    try:
        child.send_signal(signal.SIGINT)
        out, _ = child.communicate(timeout=60)
    finally:
        child.kill()
        child.wait()
    assert child.returncode == 0
    return json.loads(out.strip().splitlines()[-1])


def test_ctrl_c_stops_optimize_and_returns_the_best_so_far(tmp_path):
    script = textwrap.dedent(
        """
        import json, sys, skyisles
        said = []
        def ready(p):
            if p.generation >= 20 and not said:
                said.append(1)
                print("ready", flush=True)
        r = skyisles.optimize(skyisles.Scenario.preset("seed"), islands="ga:1,ipso:1", seed=1,
                              max_generations=1_000_000, stagnation=0, callback=ready)
        print(json.dumps({"interrupted": r.interrupted, "generations": r.generations,
                          "feasible": r.feasible, "mbit": r.delivered_mbit}), flush=True)
        """
    )
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "ready"
    r = interrupt(child)
    assert r["interrupted"] and 20 <= r["generations"] < 1_000_000 and r["feasible"] and r["mbit"] > 0


def test_run_drives_the_processes_and_equals_optimize(tmp_path):
    r = skyisles.run(SEED, out=tmp_path / "out", **SMALL)
    api = skyisles.optimize(SEED, **SMALL)
    assert r.method == "islands" and r.raw["solution"] == api.raw["solution"]
    assert r.raw["scenario_source"] == "preset seed" and r.out == str(tmp_path / "out")
    assert (tmp_path / "out" / "history.csv").is_file() and list(r.history["generation"])[-1] == 120
    low = SEED.with_(power__p_wpt_w="30 dBW")
    assert skyisles.run(low, islands="ga:1", seed=2, max_generations=20, population=20).raw["scenario"] == json.loads(json.dumps(low.to_dict()))


def processes_naming(text: str) -> list:
    """The pids of live processes whose command line holds `text`."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                state = next((line for line in (entry / "status").read_text().splitlines() if line.startswith("State:")), "")
            except OSError:
                continue
            if text in cmdline and "zombie" not in state:
                found.append(int(entry.name))
    return found


def recording(out: Path) -> bool:
    """Whether both workers of the run writing `out` are up and have recorded generations."""

    def island(i: int) -> bool:
        folder = out / "islands" / f"island-{i}"
        return folder.is_dir() and any(f.stat().st_size > 0 for f in folder.iterdir())

    if len(processes_naming(str(out / "islands" / "plan.json"))) >= 2 and island(0) and island(1):
        # A synchronous run has a best once its first epoch (10 generations) is decided;
        # a stop before that has nothing to return. A second is thousands of generations.
        time.sleep(1.0)
        return True
    return False


def start_long_run(out: Path) -> subprocess.Popen:
    script = textwrap.dedent(
        f"""
        import json, skyisles
        r = skyisles.run(skyisles.Scenario.preset("seed"), islands="ga:1,ipso:1", seed=1, out={str(out)!r},
                         max_generations=1_000_000, stagnation=0, population=30)
        print(json.dumps({{"interrupted": r.interrupted, "generations": r.generations, "feasible": r.feasible}}), flush=True)
        """
    )
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    for _ in range(600):
        if recording(out):
            return child
        if child.poll() is not None:
            pytest.fail(f"the run ended early with {child.returncode}")
        time.sleep(0.05)
    child.kill()
    pytest.fail("the workers never started")


def test_ctrl_c_stops_run_and_returns_the_best_so_far(tmp_path):
    r = interrupt(start_long_run(tmp_path / "out"))
    assert r["interrupted"] and r["feasible"] and r["generations"] < 1_000_000
    assert processes_naming(str(tmp_path / "out")) == []


def test_no_process_outlives_a_killed_caller(tmp_path):
    child = start_long_run(tmp_path / "out")
    child.kill()
    child.wait()
    deadline = time.monotonic() + 20
    while processes_naming(str(tmp_path / "out")) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert processes_naming(str(tmp_path / "out")) == []


class Sphere:
    """pygmo's UDP form: fitness and get_bounds."""

    def __init__(self, dim: int):
        self.dim = dim
        self.calls = 0

    def fitness(self, x):
        self.calls += 1
        assert isinstance(x, np.ndarray) and x.shape == (self.dim,)
        return [float(np.sum((x - 1.0) ** 2))]

    def get_bounds(self):
        return ([-5.0] * self.dim, [5.0] * self.dim)


def test_a_python_problem_is_solved_by_the_same_islands():
    udp = Sphere(5)
    r = skyisles.optimize(udp, islands="ga:1,pso:1", seed=1, max_generations=400, population=40)
    # The optimum is x = 1 (f = 0); 400 generations bring every coordinate within 1e-2.
    assert r.f < 1e-4 and np.max(np.abs(r.x - 1.0)) < 1e-2, r
    assert r.feasible and r.evaluations == udp.calls and r.generations == 400
    again = skyisles.optimize(Sphere(5), islands="ga:1,pso:1", seed=1, max_generations=400, population=40)
    assert again.f == r.f and np.array_equal(again.x, r.x), "a seed gives the same result"
    best = np.asarray(r.history["best_f"])
    assert np.all(np.diff(best) <= 0) and best[-1] == r.f


class Constrained:
    """min x0 + x1 subject to x0 * x1 >= 1 (ic = 1 - x0 x1 <= 0), x in [0.1, 4]^2: optimum 2 at (1, 1)."""

    def fitness(self, x):
        return [x[0] + x[1], 1.0 - x[0] * x[1]]

    def get_bounds(self):
        return ([0.1, 0.1], [4.0, 4.0])

    def get_nic(self):
        return 1


def test_constraints_follow_pygmos_convention():
    r = skyisles.optimize(Constrained(), islands="ga:1,ipso:1", seed=2, max_generations=300, population=40)
    assert r.feasible and r.x[0] * r.x[1] >= 1.0 and r.f == pytest.approx(2.0, abs=2e-2), r


class Equality:
    """min x0² + x1² subject to x0 − 2 x1 = 0 and x0 + x1 ≥ 1: optimum 5/9 at (2/3, 1/3)."""

    c_tol = 1e-6

    def fitness(self, x):
        return [x[0] ** 2 + x[1] ** 2, x[0] - 2 * x[1], 1 - x[0] - x[1]]

    def get_bounds(self):
        return ([-5.0, -5.0], [5.0, 5.0])

    def get_nec(self):
        return 1

    def get_nic(self):
        return 1


class Counted:
    """A 4-D sphere that counts its calls."""

    def __init__(self):
        self.fitness_calls = 0

    def fitness(self, x):
        self.fitness_calls += 1
        return [float(np.sum((np.asarray(x) - 0.3) ** 2))]

    def get_bounds(self):
        return ([-1.0] * 4, [1.0] * 4)


class Batched(Counted):
    """The same sphere with pygmo's batch_fitness: flat points in, flat fitness out."""

    def __init__(self):
        super().__init__()
        self.batch_calls = 0

    def batch_fitness(self, dvs):
        self.batch_calls += 1
        xs = np.asarray(dvs).reshape(-1, 4)
        return np.sum((xs - 0.3) ** 2, axis=1)


def test_batch_fitness_takes_each_generations_points_in_one_call_with_the_same_result():
    budget = dict(islands="ga:1,pso:1", seed=2, max_generations=30, population=20, polish=False)
    one_by_one, batched = Counted(), Batched()
    a = skyisles.optimize(one_by_one, **budget)
    b = skyisles.optimize(batched, **budget)
    assert (a.f, list(a.x), a.evaluations) == (b.f, list(b.x), b.evaluations)
    # Two islands × 30 generations: one call each; single calls are left for the
    # initial members and the migrants' re-evaluations only.
    assert batched.batch_calls >= 2 * 30, batched.batch_calls
    assert batched.fitness_calls < one_by_one.fitness_calls / 5, (batched.fitness_calls, one_by_one.fitness_calls)

    class Declined(Batched):
        def has_batch_fitness(self):
            return False

    declined = Declined()
    skyisles.optimize(declined, **budget)
    assert declined.batch_calls == 0

    class Short(Batched):
        def batch_fitness(self, dvs):
            return super().batch_fitness(dvs)[:-1]

    with pytest.raises(ValueError, match=r"batch_fitness\(dvs\): returned \d+ values for \d+ points, expected"):
        skyisles.optimize(Short(), **budget)


class Logged:
    """A 6-D sphere whose fitness writes down the process that computed it."""

    def __init__(self, log):
        self.log = str(log)

    def fitness(self, x):
        with open(self.log, "a") as f:
            f.write(f"{os.getpid()}\n")
        return [float(np.sum(np.asarray(x) ** 2))]

    def get_bounds(self):
        return ([-1.0] * 6, [1.0] * 6)


def test_process_islands_evaluate_in_worker_processes_and_find_what_threads_find(tmp_path):
    budget = dict(islands="ga:1,pso:1", seed=4, max_generations=20, population=16, polish=False)
    threads = skyisles.optimize(Logged(tmp_path / "threads.log"), **budget)
    processes = skyisles.optimize(Logged(tmp_path / "processes.log"), runtime="processes", **budget)
    assert (processes.f, list(processes.x), processes.evaluations) == (threads.f, list(threads.x), threads.evaluations)
    here = str(os.getpid())
    assert set((tmp_path / "threads.log").read_text().split()) == {here}
    # The initial members and the migrants here, the generations in one worker per island.
    pids = set((tmp_path / "processes.log").read_text().split())
    assert here in pids and len(pids - {here}) == 2, pids

    import threading

    unpicklable = Logged(tmp_path / "x.log")
    unpicklable.lock = threading.Lock()
    with pytest.raises(ValueError, match=r"runtime = \"processes\": the problem does not pickle"):
        skyisles.optimize(unpicklable, runtime="processes", **budget)


def test_equality_constraints_are_solved_by_the_polish():
    BUDGET = dict(max_generations=300, population=40)
    results = {seed: skyisles.optimize(Equality(), islands="ga:1,pso:1", seed=seed, **BUDGET) for seed in (1, 2, 3)}
    for r in results.values():
        # c_tol lets x0 − 2 x1 be 1e-6 off, which f may use: within 2e-6 of 5/9 (f ≥ 5/9 − 2e-6).
        assert r.feasible and abs(r.f - 5 / 9) < 1e-5, r
        assert abs(r.x[0] - 2 * r.x[1]) <= 1e-6 and r.x[0] + r.x[1] >= 1 - 1e-6, r.x
        assert r.polish["applied"] and r.polish["islands_f"] > r.f, r.polish
        assert r.history["best_f"][-1] == r.f
    alone = skyisles.optimize(Equality(), islands="ga:1,pso:1", seed=1, polish=False, **BUDGET)
    assert alone.polish is None and alone.f == results[1].polish["islands_f"], "the same islands, unpolished"
    assert alone.f > 5 / 9 + 1e-3, "the islands alone stay off the optimum"


def test_ctrl_c_during_the_polish_returns_the_best_so_far_marked_interrupted():
    import signal as signals

    budget = dict(islands="ga:1", seed=1, max_generations=5, population=20)
    calm = skyisles.optimize(Equality(), **budget)
    islands_calls = calm.evaluations - calm.polish["evaluations"]
    assert calm.polish["evaluations"] > 3 and not calm.interrupted, calm.polish

    class Interrupted(Equality):
        calls = 0

        def fitness(self, x):
            Interrupted.calls += 1
            if Interrupted.calls == islands_calls + 2:  # the polish's second call (the same islands first)
                signals.raise_signal(signals.SIGINT)
            return super().fitness(x)

    r = skyisles.optimize(Interrupted(), **budget)
    assert r.interrupted and r.polish["interrupted"], r.polish
    assert r.polish["evaluations"] < calm.polish["evaluations"], "it stopped at once"
    assert r.feasible == calm.polish["islands_feasible"] or r.polish["applied"]

    class EarlyCtrlC(Sphere):
        def fitness(self, x):
            if self.calls == 50:  # inside the islands' first generations
                signals.raise_signal(signals.SIGINT)
            return super().fitness(x)

    udp = EarlyCtrlC(3)
    early = skyisles.optimize(udp, islands="ga:1", max_generations=1_000_000, stagnation=0)
    assert early.interrupted and early.polish is None and udp.calls < 10_000, (early, udp.calls)


def test_a_bad_problem_is_named():
    class NoBounds:
        def fitness(self, x):
            return [0.0]

    with pytest.raises(ValueError, match=r"get_bounds"):
        skyisles.optimize(NoBounds())

    class Inverted(Sphere):
        def get_bounds(self):
            return ([1.0, 0.0], [0.0, 1.0])

    with pytest.raises(ValueError, match=r"bound 0 is \[1, 0\]"):
        skyisles.optimize(Inverted(2))

    class Raises(Sphere):
        def fitness(self, x):
            raise ArithmeticError("inside fitness")

    with pytest.raises(ArithmeticError, match="inside fitness"):
        skyisles.optimize(Raises(3), islands="ga:2", max_generations=1_000_000, stagnation=0)

    class Long(Sphere):
        def fitness(self, x):
            return [1.0, 2.0]

    with pytest.raises(ValueError, match=r"returned 2 values, expected 1"):
        skyisles.optimize(Long(3), islands="ga:1", max_generations=5)

    class Nan(Sphere):
        def fitness(self, x):
            return [float("nan")]

    r = skyisles.optimize(Nan(3), islands="ga:1", max_generations=5)
    assert not r.feasible and r.violation == float("inf"), "a NaN fitness is no feasible point"

    class NanConstraint(Constrained):
        def fitness(self, x):
            return [x[0] + x[1], float("nan")]

    r = skyisles.optimize(NanConstraint(), islands="ga:1", max_generations=5)
    assert not r.feasible and r.violation == float("inf")

    class Integers(Sphere):
        def get_nix(self):
            return 1

    with pytest.raises(ValueError, match=r"get_nix\(\) = 1: integer variables are not supported"):
        skyisles.optimize(Integers(3))

    class TwoObjectives(Sphere):
        def get_nobj(self):
            return 2

    with pytest.raises(ValueError, match=r"get_nobj\(\) = 2: several objectives are not supported"):
        skyisles.optimize(TwoObjectives(3))

    class WrongTolerances(Constrained):
        c_tol = [1e-6, 1e-6]

    with pytest.raises(ValueError, match=r"c_tol: 2 values for 1 constraints"):
        skyisles.optimize(WrongTolerances())

    class NegativeTolerance(Constrained):
        c_tol = [-1.0]

    with pytest.raises(ValueError, match=r"c_tol\[0\]: -1 must be a finite number"):
        skyisles.optimize(NegativeTolerance())


def test_c_tol_may_be_one_tolerance_per_constraint_as_in_pygmo():
    class Loose(Constrained):
        c_tol = [0.5]  # x0 x1 >= 0.5: optimum 2 sqrt(0.5) at x0 = x1

    r = skyisles.optimize(Loose(), islands="ga:1,ipso:1", seed=2, max_generations=300, population=40)
    assert r.feasible and r.x[0] * r.x[1] >= 0.5 and r.f == pytest.approx(2 * 0.5**0.5, abs=2e-2), r


def test_no_process_outlives_a_garbage_collected_run(tmp_path):
    import gc

    handle = skyisles.start(SEED, islands="ga:1,ipso:1", seed=1, out=tmp_path / "out", max_generations=1_000_000, stagnation=0)
    pid = handle.pid
    for _ in range(600):
        if recording(tmp_path / "out"):
            break
        time.sleep(0.05)
    assert not handle.done() and processes_naming(str(tmp_path / "out")), "the run is up"
    del handle
    gc.collect()
    deadline = time.monotonic() + 20
    while processes_naming(str(tmp_path / "out")) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert processes_naming(str(tmp_path / "out")) == [], f"coordinator {pid} or its workers outlived the handle"


def test_a_started_run_can_be_stopped_and_waited_for(tmp_path):
    handle = skyisles.start(SEED, islands="ga:1,ipso:1", seed=1, out=tmp_path / "out", max_generations=1_000_000, stagnation=0)
    assert handle.wait(timeout=0.2) is None and not handle.done()
    for _ in range(600):
        if recording(tmp_path / "out"):
            break
        time.sleep(0.05)
    handle.stop()
    r = handle.wait(timeout=60)
    assert r is not None and r.interrupted and r.feasible and r.out == str(tmp_path / "out"), r
    assert handle.done() and processes_naming(str(tmp_path / "out")) == []


def test_a_refused_run_raises_the_commands_message_not_an_earlier_result(tmp_path):
    out = tmp_path / "out"
    skyisles.run(SEED, islands="ga:1", seed=1, max_generations=5, population=20, out=out)
    assert (out / "result.json").is_file()
    # The command refuses the flag before it claims the folder; the earlier result stays
    # there and must not be returned as this run's.
    with pytest.raises(ValueError, match=r"migrants = 500"):
        skyisles.run(SEED, islands="ga:2", seed=1, max_generations=5, population=20, migrants=500, out=out)
    # A folder another live run holds is refused the same way.
    busy = tmp_path / "busy"
    first = skyisles.start(SEED, islands="ga:1,ipso:1", seed=1, max_generations=1_000_000, stagnation=0, out=busy)
    try:
        for _ in range(600):
            if recording(busy):
                break
            time.sleep(0.05)
        with pytest.raises(ValueError, match=r"--out .*another skyisles run"):
            skyisles.run(SEED, islands="ga:1", seed=2, max_generations=5, out=busy)
    finally:
        first.stop()
        assert first.wait(timeout=60) is not None


def test_optimize_is_typed_by_what_it_is_given():
    # A type checker (and help()) sees a Result for a Scenario, a ProblemResult for a
    # user-defined problem.
    if not hasattr(typing, "get_overloads"):
        pytest.skip("typing.get_overloads needs Python 3.11")
    hints = [typing.get_type_hints(o) for o in typing.get_overloads(skyisles.optimize)]
    assert [(h["scenario"], h["return"]) for h in hints] == [
        (skyisles.Scenario, skyisles.Result),
        (object, skyisles.ProblemResult),
    ]
