"""skyisles from Python: the UAV relay model of docs/model.md, its GA/IPSO/PSO islands and BCD.

Three lines to a result::

    import skyisles
    result = skyisles.optimize(skyisles.Scenario.preset("seed"), islands="ga:1,ipso:1", seed=1)
    print(result.delivered_mbit, result.waypoints.shape, result.delta.shape)

Everything is computed by the same Rust code as the ``skyisles`` command: a scenario is
built and checked by its scenario builder, the keyword arguments of :func:`optimize`
and :func:`bcd` are the run's settings, checked by the command's own code (a bad value
raises ``ValueError`` with the command's message, naming the key), and a result is the
``result.json`` the command would write.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import warnings
import weakref
from typing import Any, Callable, Dict, List, NamedTuple, Optional, Sequence, Union, overload

import numpy as np

from . import _processes, _skyisles
from ._skyisles import __version__

__all__ = [
    "Scenario",
    "Problem",
    "Report",
    "Result",
    "Progress",
    "ProblemProgress",
    "ProblemResult",
    "evaluate",
    "optimize",
    "bcd",
    "multistart",
    "run",
    "start",
    "settings",
    "Run",
    "__version__",
]


def _toml_value(value: Any, nested: bool = False) -> str:
    """A Python value as the TOML value of a ``--set KEY=VALUE`` override: numbers, bools,
    strings, lists (``[6, 0, 0]``) and dicts (a keep-out zone's ``{"center": [10, 3],
    "radius_m": 2.5}``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(value, str):
        # Text that is not a TOML value (e.g. ``30 dBW``) is taken as a string.
        return json.dumps(value) if nested else value
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(v, nested=True) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(v, nested=True)}" for k, v in value.items()) + "}"
    raise ValueError(f"{value!r}: a scenario value must be a number, a bool, a string, a list or a dict")


class Scenario:
    """A validated scenario (the TOML keys of docs/model.md §6)."""

    __slots__ = ("_native",)

    def __init__(self, native: "_skyisles.Scenario") -> None:
        self._native = native

    @classmethod
    def preset(cls, name: str = "seed") -> "Scenario":
        """A built-in preset: ``seed`` (the paper's setting) or ``zeng-physical``."""
        return cls(_skyisles.Scenario.preset(name))

    @classmethod
    def from_toml(cls, path_or_text: Union[str, "os.PathLike[str]"]) -> "Scenario":
        """A scenario file, or TOML text; keys it does not name keep the ``seed`` preset's values.

        A string with a newline or an ``=`` is TOML text; any other string is a path.
        """
        if isinstance(path_or_text, str) and ("\n" in path_or_text or "=" in path_or_text):
            return cls(_skyisles.Scenario.from_toml_text(path_or_text, "<text>"))
        return cls(_skyisles.Scenario.from_toml_file(os.fspath(path_or_text)))

    def with_(self, **overrides: Any) -> "Scenario":
        """This scenario with keys replaced, e.g. ``with_(**{"power.p_wpt_w": "30 dBW"})``
        or ``with_(power__p_wpt_w="30 dBW")`` (``__`` stands for the dot). A key without a
        section names the section that has it: ``with_(keep_out=[{"center": [10, 3],
        "radius_m": 2.5}])`` sets ``geometry.keep_out``."""
        sections = self.to_dict()

        def full(key: str) -> str:
            key = key.replace("__", ".")
            if "." in key:
                return key
            owners = [s for s, keys in sections.items() if key in keys]
            return f"{owners[0]}.{key}" if len(owners) == 1 else key

        sets = [f"{full(key)}={_toml_value(v)}" for key, v in overrides.items()]
        return Scenario(self._native.with_sets(sets))

    def to_dict(self) -> Dict[str, Dict[str, Any]]:
        """Every key and value, by section."""
        return json.loads(self._native.to_json())

    def to_toml(self) -> str:
        """The scenario as a commented TOML file (``skyisles scenario show``)."""
        return self._native.to_toml()

    def check(self) -> List[str]:
        """The impossibilities the diagnosis proves (``skyisles scenario check``); empty when none."""
        return self._native.check()

    @property
    def slots(self) -> int:
        """N, the number of time slots."""
        return self._native.slots

    @property
    def source(self) -> str:
        """Where the scenario came from (recorded in results)."""
        return self._native.source

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Scenario) and self._native == other._native

    def __reduce__(self) -> tuple:
        # Pickled (and deep-copied) as its complete TOML and its source: multiprocessing
        # and joblib sweeps hand scenarios to other processes.
        return (_scenario_from_toml, (self.to_toml(), self.source))

    def __hash__(self) -> int:
        return hash(self._native.to_json())

    def __repr__(self) -> str:
        return repr(self._native)


def _scenario_from_toml(text: str, source: str) -> Scenario:
    """A pickled :class:`Scenario` back."""
    return Scenario(_skyisles.Scenario.from_toml_text(text, source))


class Report:
    """The exact evaluation of a plan: totals, slacks and per-slot numpy arrays
    (``skyisles evaluate --json``, docs/model.md §11).

    Attributes:
        delivered_mbit, delivered_bits: Σ D_d, what the plan delivers [Mbit], [bit].
        feasible: every slack ≥ −10⁻⁹ × its scale.
        violation: Σ over the slacks of max(0, −slack / scale), 0 when feasible (M35).
        slack: ``relay`` [bit] τξ + Σ D_u − Σ D_d (eq. 20); ``demand`` [bit] Σ D_d − ξ
            (eq. 21); ``energy`` [J] harvested − consumed, or its causal form (eq. 22);
            ``speed`` [m] min over slots of V_max σ_t − Δ (eq. 23); ``keep_out`` [m] the
            smallest clearance from the zones (only with zones). Each ≥ 0 when it holds.
        totals: sums over the slots (bits, energies [J]).
        slots: per-slot numpy arrays (distances [m], rates, bits, energies [J], δ).
        raw: the JSON object itself (``slack_scale`` among the rest).
    """

    def __init__(self, raw: Dict[str, Any]) -> None:
        self.raw = raw
        self.delivered_mbit: float = raw["delivered_mbit"]
        self.delivered_bits: float = raw["delivered_bits"]
        self.feasible: bool = raw["feasible"]
        self.violation: float = raw["violation"]
        self.slack: Dict[str, float] = dict(raw["slack"])
        self.totals: Dict[str, float] = dict(raw["totals"])
        self.slots: Dict[str, np.ndarray] = {k: np.asarray(v, dtype=float) for k, v in raw["slots"].items()}

    def __repr__(self) -> str:
        return f"Report({self.delivered_mbit:.6f} Mbit, feasible={self.feasible})"


class Progress(NamedTuple):
    """A running optimization's state, as the callback receives it: the run's generation
    (the slowest island's, or the last decided epoch), the best so far in Mbit (0 while
    infeasible), whether it is feasible, the evaluations so far. ``final`` is True once,
    in the last call: the result's own numbers (after the polish)."""

    generation: int
    best_mbit: float
    feasible: bool
    evaluations: int
    final: bool = False


class ProblemProgress(NamedTuple):
    """A running optimization of a user-defined problem, as the callback receives it
    (as :class:`Progress`, with the best ``f`` so far)."""

    generation: int
    best_f: float
    feasible: bool
    evaluations: int
    final: bool = False


def _history(rows: Sequence[tuple], best: str = "best_mbit") -> Any:
    columns = {
        "generation": np.array([r[0] for r in rows], dtype=np.int64),
        best: np.array([r[1] for r in rows], dtype=float),
        "feasible": np.array([r[2] for r in rows], dtype=bool),
        "evaluations": np.array([r[3] for r in rows], dtype=np.int64),
        "time_s": np.array([r[4] for r in rows], dtype=float),
    }
    try:
        import pandas  # noqa: PLC0415 (optional)
    except ImportError:
        return columns
    return pandas.DataFrame(columns)


class Result:
    """What a run found: the ``result.json`` of ``skyisles run``, with numpy arrays.

    Attributes:
        delivered_mbit, feasible, violation: the best plan's Σ D_d [Mbit] and whether it
            holds every constraint (look at both before using the number).
        waypoints: (N + 1) × 2 [m], start and end included; delta: the N time splits.
        report: the best plan's :class:`Report`.
        method, seed, stop_reason, interrupted, generations, generations_to_best,
        evaluations: what ran and why it stopped.
        wall_time_s, time_to_best_s, time_to_s: seconds (the whole run, polish included;
            when the best first reached its final value; and 99 %, 99.9 %, 99.99 % of it).
        islands: each island's summary; polish: what the final polish did.
        history: the best so far per generation and second (a dict of arrays, or a
            pandas DataFrame when pandas is installed).
        raw: the JSON object itself.
    """

    #: The output folder of a :func:`run` given ``out`` (None otherwise).
    out: Optional[str] = None

    def __init__(self, result_json: str, rows: Sequence[tuple]) -> None:
        self._json = result_json
        self.raw: Dict[str, Any] = json.loads(result_json)
        raw = self.raw
        self.method: str = raw["method"]
        self.seed: int = raw["seed"]
        #: Mbit the best plan delivers (look at ``feasible`` and ``violation`` before using it).
        self.delivered_mbit: float = raw["delivered_mbit"]
        self.feasible: bool = raw["feasible"]
        #: The best plan's constraint violation (0 when feasible; docs/model.md (M35)).
        self.violation: float = raw["report"]["violation"]
        self.stop_reason: str = raw["stop_reason"]
        self.interrupted: bool = raw["interrupted"]
        self.generations: int = raw["generations"]
        self.generations_to_best: int = raw["generations_to_best"]
        self.evaluations: int = raw["evaluations"]
        self.wall_time_s: float = raw["wall_time_s"]
        #: Seconds from the start until the best first reached its final value (None when infeasible).
        self.time_to_best_s: Optional[float] = raw.get("time_to_best_s")
        #: Seconds until the best first reached 99 %, 99.9 %, 99.99 % of its final value.
        self.time_to_s: Dict[str, Optional[float]] = raw.get("time_to_s", {})
        self.waypoints: np.ndarray = np.asarray(raw["solution"]["waypoints"], dtype=float).reshape(-1, 2)
        self.delta: np.ndarray = np.asarray(raw["solution"]["delta"], dtype=float)
        self.report = Report(raw["report"])
        self.islands: List[Dict[str, Any]] = raw["islands"]
        self.polish: Optional[Dict[str, Any]] = raw.get("polish")
        self.history = _history(rows)

    def to_json(self) -> str:
        """The result as ``result.json`` holds it."""
        return self._json

    def __repr__(self) -> str:
        state = "feasible" if self.feasible else "infeasible"
        return f"Result({self.method}: {self.delivered_mbit:.6f} Mbit, {state}; {self.stop_reason})"


class ProblemResult:
    """What :func:`optimize` found for a user-defined problem."""

    def __init__(self, result_json: str, rows: Sequence[tuple]) -> None:
        self._json = result_json
        self.raw: Dict[str, Any] = json.loads(result_json)
        raw = self.raw
        self.x: np.ndarray = np.asarray(raw["x"], dtype=float)
        # JSON has no NaN or infinity: a problem's non-finite values come back as null.
        self.f: float = math.nan if raw["f"] is None else raw["f"]
        self.feasible: bool = raw["feasible"]
        self.violation: float = math.inf if raw["violation"] is None else raw["violation"]
        self.stop_reason: str = raw["stop_reason"]
        self.interrupted: bool = raw["interrupted"]
        self.seed: int = raw["seed"]
        self.generations: int = raw["generations"]
        self.evaluations: int = raw["evaluations"]
        self.wall_time_s: float = raw["wall_time_s"]
        self.islands: List[Dict[str, Any]] = raw["islands"]
        #: What the final polish (SLSQP from the islands' best) did: ``applied``,
        #: ``islands_f``, ``islands_feasible``, ``evaluations``, ``wall_time_s``; None
        #: with ``polish=False``.
        self.polish: Optional[Dict[str, Any]] = raw.get("polish")
        self.history = _history(rows, "best_f")

    def to_json(self) -> str:
        """The result as JSON."""
        return self._json

    def __repr__(self) -> str:
        state = "feasible" if self.feasible else "infeasible"
        return f"ProblemResult(f = {self.f:.6g}, {state}; {self.stop_reason})"


def evaluate(scenario: Scenario, waypoints: Any, delta: Any) -> Report:
    """The exact evaluation of a plan: ``waypoints`` (N + 1) × 2 [m], ``delta`` N time splits."""
    w = np.asarray(waypoints, dtype=float)
    if w.ndim != 2 or w.shape[1] != 2:
        raise ValueError(f"waypoints: shape {w.shape}, expected (N + 1, 2) = ({scenario.slots + 1}, 2)")
    d = np.asarray(delta, dtype=float)
    if d.ndim != 1:
        raise ValueError(f"delta: shape {d.shape}, expected (N,) = ({scenario.slots},)")
    return Report(json.loads(_skyisles.evaluate(scenario._native, w.tolist(), d.tolist())))


class Problem:
    """The model of a scenario as a problem for any optimizer: pygmo's user-defined
    problem form and scipy's, evaluated by the same Rust kernel as everything else.

    The decision vector ``x`` (metres, then time splits): the free waypoints' x
    coordinates x_2..x_N, their y coordinates y_2..y_N (inside the flight area), and,
    with ``split="genome"`` only, the time splits δ_1..δ_N in [0, 1]. With
    ``split="exact"`` (the default, as ``skyisles run``) every trajectory gets the exact
    optimal δ (docs/model.md §13), so ``x`` has 2(N − 1) values. A point outside the
    bounds is evaluated at its projection onto them.

    ``constraints="penalty"`` (the default): ``fitness(x)`` is ``[−Mbit + penalty ×
    violation]``, one number for unconstrained optimizers (pygmo's ``pso``, ``de``,
    ``cmaes``; nevergrad; optuna). ``constraints="vector"``: ``fitness(x)`` is ``[−Mbit,
    c_relay, c_demand, c_energy, c_speed(, c_keep_out)]``, pygmo's constrained form
    (``get_nic()`` inequality constraints ``c ≤ 0``, each a slack over its scale, with
    tolerance ``c_tol``; in pygmo set ``pg.problem(p).c_tol = p.c_tol``).
    ``constraints="paper"``: the seed's fitness, ``[−Mbit]`` when feasible and ``[−1]``
    otherwise (docs/model.md (M38)). "Mbit" is what
    the plan delivers (docs/model.md); a plan is feasible exactly when every ``c ≤
    c_tol``, as :func:`evaluate` says.

    For scipy: ``scipy.optimize.minimize(**p.scipy(), method="SLSQP")``.
    """

    _SPLITS = ("exact", "genome")
    _CONSTRAINTS = ("penalty", "vector", "paper")

    def __init__(
        self, scenario: Scenario, split: str = "exact", constraints: str = "penalty", penalty: float = 1000.0
    ) -> None:
        if not isinstance(scenario, Scenario):
            raise TypeError(f"scenario: a skyisles.Scenario, not {type(scenario).__name__}")
        if split not in self._SPLITS:
            raise ValueError(f"split: {split!r} is not one of {', '.join(self._SPLITS)}")
        if constraints not in self._CONSTRAINTS:
            raise ValueError(f"constraints: {constraints!r} is not one of {', '.join(self._CONSTRAINTS)}")
        penalty = float(penalty)
        if not (math.isfinite(penalty) and penalty >= 0):
            raise ValueError(f"penalty: {penalty} must be a finite number ≥ 0")
        self.scenario = scenario
        self.split = split
        self.constraints = constraints
        self.penalty = penalty
        self._native = _skyisles.ModelProblem(scenario._native, split == "exact")
        self._dim: int = self._native.dimension()
        #: The constraints' names, in the fitness vector's order (``constraints="vector"``).
        self.constraint_names: List[str] = list(self._native.constraint_names())
        nic = len(self.constraint_names) if constraints == "vector" else 0
        #: Each constraint's tolerance (pygmo's ``c_tol``).
        self.c_tol: List[float] = [self._native.tolerance()] * nic

    def _rows(self, xs: Any) -> np.ndarray:
        """Rows of (Mbit, violation, feasible, constraint values…) for the vectors of ``xs``."""
        a = np.ascontiguousarray(xs, dtype=np.float64)
        if a.ndim == 1:
            a = a.reshape(1, -1) if a.size == self._dim else a
        if a.ndim == 1:
            if a.size % self._dim:
                raise ValueError(f"x: {a.size} values; this problem has {self._dim} per decision vector")
            a = a.reshape(-1, self._dim)
        if a.ndim != 2 or a.shape[1] != self._dim:
            raise ValueError(f"x: shape {a.shape}; this problem has {self._dim} values per decision vector")
        rows = np.frombuffer(self._native.rows(a.tobytes()), dtype=np.float64)
        return rows.reshape(a.shape[0], 3 + len(self.constraint_names))

    def _fitness_rows(self, rows: np.ndarray) -> np.ndarray:
        if self.constraints == "vector":
            return np.column_stack([-rows[:, 0], rows[:, 3:]])
        if self.constraints == "paper":
            return np.where(rows[:, 2] == 1.0, -rows[:, 0], -1.0).reshape(-1, 1)
        with np.errstate(invalid="ignore"):
            return (-rows[:, 0] + self.penalty * rows[:, 1]).reshape(-1, 1)

    def fitness(self, x: Any) -> np.ndarray:
        """pygmo's fitness vector of one decision vector (see the class doc)."""
        return self._fitness_rows(self._rows(np.asarray(x, dtype=float).reshape(1, -1)))[0]

    def batch_fitness(self, dvs: Any) -> np.ndarray:
        """Fitness vectors of many decision vectors at once, without the GIL: pygmo's
        form (one flat array in, one flat array out) or a 2-D array (one row each)."""
        a = np.asarray(dvs, dtype=float)
        out = self._fitness_rows(self._rows(a))
        return out if a.ndim == 2 else out.ravel()

    def has_batch_fitness(self) -> bool:
        return True

    def get_bounds(self) -> tuple:
        """(lower, upper): the flight area for the coordinates, [0, 1] for δ."""
        lower, upper = self._native.bounds()
        return np.asarray(lower), np.asarray(upper)

    def get_nec(self) -> int:
        return 0

    def get_nic(self) -> int:
        return len(self.c_tol)

    def get_name(self) -> str:
        return f"skyisles UAV relay plan ({self.scenario.source}, N = {self.scenario.slots})"

    def get_extra_info(self) -> str:
        return f"split = {self.split}, constraints = {self.constraints}" + (
            f", penalty = {self.penalty}" if self.constraints == "penalty" else ""
        )

    def delivered_mbit(self, x: Any) -> float:
        """What the plan of ``x`` delivers [Mbit], feasible or not."""
        return float(self._rows(np.asarray(x, dtype=float).reshape(1, -1))[0, 0])

    def constraint_values(self, x: Any) -> np.ndarray:
        """Each constraint's value at ``x`` (feasible at ≤ its ``c_tol``), in
        ``constraint_names``' order, whatever ``constraints`` is."""
        return self._rows(np.asarray(x, dtype=float).reshape(1, -1))[0, 3:]

    def is_feasible(self, x: Any) -> bool:
        return bool(self._rows(np.asarray(x, dtype=float).reshape(1, -1))[0, 2])

    def decode(self, x: Any) -> tuple:
        """The plan of ``x``: waypoints (N + 1) × 2 (start and end included) and δ (N,)."""
        waypoints, delta = self._native.decode(np.asarray(x, dtype=float).ravel().tolist())
        return np.asarray(waypoints, dtype=float), np.asarray(delta, dtype=float)

    def encode(self, waypoints: Any, delta: Any = None) -> np.ndarray:
        """The decision vector of a plan (``delta`` may be left out with the exact split)."""
        w = np.asarray(waypoints, dtype=float)
        if w.ndim != 2 or w.shape[1] != 2:
            raise ValueError(f"waypoints: shape {w.shape}, expected (N + 1, 2) = ({self.scenario.slots + 1}, 2)")
        if delta is None:
            if self.split != "exact":
                raise ValueError("delta: needed with split='genome'")
            delta = np.full(self.scenario.slots, 0.5)
        d = np.asarray(delta, dtype=float).ravel()
        return np.asarray(self._native.encode(w.tolist(), d.tolist()), dtype=float)

    def straight(self) -> np.ndarray:
        """The straight start-to-end path at constant speed: a start for local optimizers."""
        return np.asarray(self._native.straight(), dtype=float)

    def evaluate(self, x: Any) -> Report:
        """The full report of the plan of ``x`` (as :func:`evaluate`)."""
        return evaluate(self.scenario, *self.decode(x))

    def scipy(self) -> Dict[str, Any]:
        """Keyword arguments for ``scipy.optimize.minimize``: ``fun`` (−Mbit, or the
        penalized value), ``x0`` (the straight path), ``bounds`` and, with
        ``constraints="vector"``, the constraints as ``{"type": "ineq"}`` (≥ 0 feasible)."""
        lower, upper = self.get_bounds()
        args: Dict[str, Any] = {"x0": self.straight(), "bounds": list(zip(lower.tolist(), upper.tolist()))}
        if self.constraints == "vector":
            tol = np.asarray(self.c_tol)
            args["fun"] = lambda x: -self.delivered_mbit(x)
            args["constraints"] = [{"type": "ineq", "fun": lambda x: tol - self.constraint_values(x)}]
        else:
            args["fun"] = lambda x: float(self.fitness(x)[0])
        return args

    def genome_to_x(self, genome: Any) -> np.ndarray:
        """The decision vector of a genome in [0, 1]^d (docs/model.md §8: each value over
        its bound's range): ``lower + genome × (upper − lower)``."""
        lower, upper = self.get_bounds()
        return lower + np.asarray(genome, dtype=float) * (upper - lower)

    def __reduce__(self) -> tuple:
        return (Problem, (self.scenario, self.split, self.constraints, self.penalty))

    def __repr__(self) -> str:
        return f"Problem({self.scenario!r}, split={self.split!r}, constraints={self.constraints!r}, dimension={self._dim})"


def _plain(value: Any) -> Any:
    """A keyword argument's value as JSON (paths as text, numpy scalars as numbers)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def _island_spec(islands: Any) -> Optional[str]:
    """``islands`` as the settings' spec: ``"ga:1,ipso:1"`` as it is, ``{"ga": 1, "ipso": 1}``
    (or pairs) joined into it."""
    if islands is None or isinstance(islands, str):
        return islands
    pairs = islands.items() if isinstance(islands, dict) else islands
    try:
        return ",".join(f"{name}:{int(count)}" for name, count in pairs)
    except (TypeError, ValueError) as e:
        raise ValueError(f"islands: {islands!r}: expected \"ga:1,ipso:1\" or {{\"ga\": 1, \"ipso\": 1}} ({e})") from None


def _settings(config: Any, settings: Dict[str, Any]) -> tuple:
    """The native calls' settings: a settings file (or None) and the keyword arguments as
    a JSON object of settings keys (a ``None`` keeps the default)."""
    if "islands" in settings:
        settings = dict(settings, islands=_island_spec(settings["islands"]))
    return json.dumps(_plain(settings)), (os.fspath(config) if config is not None else None)


def settings(*, config: Optional[Union[str, "os.PathLike[str]"]] = None, **settings: Any) -> str:
    """The whole run settings file (TOML) that these keyword arguments make: what
    :func:`optimize` and :func:`run` run, and what ``skyisles run --config`` reads.

    The keys are ``skyisles run --print-settings``' (the flags' names with underscores,
    sections as dicts, e.g. ``ga={"population": 50}``); ``config`` is a settings file
    they lay over. The differences from the command's defaults are ``sync = true`` and
    ``runtime = "threads"`` (:func:`optimize`'s islands are threads of this process;
    :func:`run` and :func:`start` run the command with ``runtime = "processes"`` unless
    told otherwise).
    """
    patch, config = _settings(config, settings)
    return _skyisles.settings_toml(patch, config)


_settings_file = settings


@overload
def optimize(
    scenario: Scenario,
    islands: Union[str, Dict[str, int], None] = None,
    *,
    config: Optional[Union[str, "os.PathLike[str]"]] = None,
    callback: Optional[Callable[[Progress], Any]] = None,
    **settings: Any,
) -> Result: ...


@overload
def optimize(
    scenario: object,
    islands: Union[str, Dict[str, int], None] = None,
    *,
    config: Optional[Union[str, "os.PathLike[str]"]] = None,
    callback: Optional[Callable[[ProblemProgress], Any]] = None,
    **settings: Any,
) -> ProblemResult: ...


def optimize(
    scenario: Any,
    islands: Union[str, Dict[str, int], None] = None,
    *,
    config: Optional[Union[str, "os.PathLike[str]"]] = None,
    callback: Optional[Callable[[Any], Any]] = None,
    **settings: Any,
) -> Union[Result, ProblemResult]:
    """Optimizes ``scenario`` with GA/IPSO/PSO islands in this process (one thread each).

    The keyword arguments are the run's settings (see :func:`settings`): ``seed``,
    ``max_generations``, ``stagnation``, ``time_limit``, ``target``, ``population``,
    ``constraints``, ``repair``, ``split``, ``topology``, ``migration_interval``,
    ``migrants``, ``select``, ``replace``, ``polish``, sections such as
    ``ga={"population": 50}``; ``None`` keeps the default, ``config`` is a settings file
    they lay over. ``sync=True`` (the default here, unlike the command) exchanges
    migrants at epoch boundaries, so a seed gives the same result bit for bit: the same
    as ``skyisles run --sync`` with that seed; with ``sync=False`` the command's stall
    rule applies too (``stall``, 0.25: stop once the last quarter of the run's time
    brought nothing). ``polish`` runs the command's final BCD polish.

    The GIL is released while the islands run. ``callback(progress)`` is called from
    this thread for every generation of the run (with ``sync=True``, once every island
    has ended it), in order, as a :class:`Progress`, and once
    more at the end with the result's numbers (``final`` True); returning True stops
    the run (it is not called again until the end). Ctrl-C stops it too; either
    way the best so far is returned with ``interrupted`` set.

    In place of a scenario, ``scenario`` may be a user-defined problem as pygmo's UDPs
    are written: an object with ``fitness(x)`` (a number, or ``[f, ec…, ic…]`` with
    ``get_nec()``/``get_nic()``; equality constraints ``ec = 0``, inequality ``ic ≤ 0``,
    tolerance ``c_tol``) and ``get_bounds()`` returning ``(lower, upper)``; ``f`` is
    minimized and ``target`` is a value of ``f``. The GIL is taken around each call of
    ``fitness``. The result is then a :class:`ProblemResult` and the callback gets a
    :class:`ProblemProgress`. With ``runtime="processes"`` the problem is pickled once
    into one worker process per island (pygmo's ``mp_island``): each generation's points
    are evaluated there, so the islands evaluate in parallel; the result is the same as
    with threads (the islands, their migration and the polish stay in this process).
    """
    patch, config = _settings(config, dict(settings, islands=islands))
    udp = not isinstance(scenario, Scenario)
    if callback is not None and not callable(callback):
        raise TypeError(f"callback: {callback!r} is not callable")
    native_callback = None
    if callback is not None:
        progress = ProblemProgress if udp else Progress

        def native_callback(generation: int, best: float, feasible: bool, evaluations: int) -> Any:
            return callback(progress(generation, best, feasible, evaluations))

    if udp and settings.get("runtime") == "processes":
        # The islands stay threads here; their evaluations go to worker processes.
        patch, config = _settings(config, dict(settings, islands=islands, runtime="threads"))
        spec = _island_spec(islands)
        count = sum(int(part.split(":")[1]) for part in spec.split(",")) if spec else max(2, os.cpu_count() or 1)
        with _processes.ProcessEvaluator(scenario, count) as evaluator:
            solved = ProblemResult(*_skyisles.optimize_problem(evaluator, patch, config, native_callback))
        if callback is not None:
            callback(ProblemProgress(solved.generations, solved.f, solved.feasible, solved.evaluations, True))
        return solved
    if udp:
        solved = ProblemResult(*_skyisles.optimize_problem(scenario, patch, config, native_callback))
        if callback is not None:
            callback(ProblemProgress(solved.generations, solved.f, solved.feasible, solved.evaluations, True))
        return solved
    result = Result(*_skyisles.optimize(scenario._native, patch, config, native_callback))
    if callback is not None:
        callback(Progress(result.generations, result.delivered_mbit, result.feasible, result.evaluations, True))
    return result


def bcd(
    scenario: Scenario,
    *,
    tran: bool = False,
    config: Optional[Union[str, "os.PathLike[str]"]] = None,
    seed: Optional[int] = None,
) -> Result:
    """The BCD baseline (``skyisles run --algorithm bcd``); ``tran=True`` is Tran et al.'s
    BCD as published (``--algorithm bcd-tran``). ``config`` is a run config file whose
    ``[bcd]`` section sets its options."""
    patch, config = _settings(config, {"method": "bcd-tran" if tran else "bcd", "seed": seed})
    result_json, rows = _skyisles.bcd(scenario._native, patch, config)
    return Result(result_json, rows)


def multistart(
    scenario: Scenario,
    *,
    starts: int = 16,
    config: Optional[Union[str, "os.PathLike[str]"]] = None,
    seed: Optional[int] = None,
) -> Result:
    """The multi-start local optimizer (``skyisles run --algorithm multistart``): BCD's
    convex blocks from ``starts`` random starts drawn like the islands' initial members,
    one thread per core; the best feasible plan wins. The same seed gives the same plan."""
    patch, config = _settings(config, {"method": "multistart", "starts": starts, "seed": seed})
    result_json, rows = _skyisles.bcd(scenario._native, patch, config)
    return Result(result_json, rows)


def _history_csv(path: str) -> List[tuple]:
    """The global best per generation from a run's history.csv (one row per island and
    generation): the best of the islands, feasible if any is, their evaluations added,
    at the time the last of them reached the generation; then the final polish's rows."""
    by_generation: Dict[int, List[Any]] = {}
    polish: List[tuple] = []
    with open(path, newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            feasible = row["best_feasible"] == "true"
            mbit = float(row["best_mbit"]) if feasible else 0.0
            t = float(row["time_s"])
            if row["island"] == "":
                polish.append((mbit, feasible, t))
                continue
            g = int(row["generation"])
            best, any_feasible, evaluations, at = by_generation.get(g, [0.0, False, 0, 0.0])
            by_generation[g] = [max(best, mbit), any_feasible or feasible, evaluations + int(row["evaluations"]), max(at, t)]
    rows = [(g, *by_generation[g]) for g in sorted(by_generation)]
    if rows:
        g, _, _, evaluations, _ = rows[-1]
        rows += [(g, mbit, feasible, evaluations, t) for mbit, feasible, t in polish]
    return rows


class Run:
    """A ``skyisles run`` in its own processes (:func:`start`): a coordinator and one worker
    process per island. They end with the thread that started them however it ends, and
    with this handle: garbage-collecting it stops the run (SIGTERM: the workers stop)."""

    def __init__(self, argv: List[str], folder: str, scratch: str, keep: bool) -> None:
        self._folder = folder
        self._keep = keep
        self._messages = os.path.join(scratch, "messages.txt")
        self._process = _skyisles.Process(argv, self._messages)
        # Once the handle is gone: stop the run (the native handle's drop), then remove
        # the temporary folder. A reference to the native handle keeps it alive until then.
        self._cleanup = weakref.finalize(self, _finish, self._process, scratch)

    @property
    def out(self) -> Optional[str]:
        """The output folder when ``out`` was given (else a temporary one, removed)."""
        return self._folder if self._keep else None

    @property
    def pid(self) -> int:
        """The coordinator's process id."""
        return self._process.pid

    def done(self) -> bool:
        """Whether the run has ended."""
        return self._process.poll() is not None

    def stop(self) -> None:
        """Stops the run as Ctrl-C would: the workers stop, the best so far is the result."""
        self._process.send_signal(signal.SIGINT)

    def wait(self, timeout: Optional[float] = None) -> Optional[Result]:
        """Waits for the run and returns its result (None if ``timeout`` seconds pass first).
        Ctrl-C meanwhile stops the run and returns the best so far (``interrupted``)."""
        code = self._process.wait(timeout)
        if code is None:
            return None
        with open(self._messages, encoding="utf-8", errors="replace") as f:
            messages = f.read().strip()
        # Exit 2: the command refused its input (a flag, the scenario, the output folder)
        # before it claimed the folder, so a result.json there is an earlier run's.
        if code == 2:
            self._cleanup()
            raise ValueError(messages.removeprefix("error: ") or "skyisles run refused its input")
        result_path = os.path.join(self._folder, "result.json")
        if not os.path.exists(result_path):
            self._cleanup()
            raise RuntimeError(f"skyisles run exited with {code} and wrote no result: {messages}")
        # 130: stopped by a signal (Ctrl-C, stop()), the result is the best so far.
        if messages and code not in (0, 130):
            warnings.warn(f"skyisles run exited with {code}: {messages}", RuntimeWarning, stacklevel=2)
        with open(result_path, encoding="utf-8") as f:
            result_json = f.read()
        history = os.path.join(self._folder, "history.csv")
        result = Result(result_json, _history_csv(history) if os.path.exists(history) else [])
        result.out = self.out
        self._cleanup()
        return result


def _finish(process: Any, scratch: str) -> None:
    process.send_signal(signal.SIGTERM)
    # A run ends within a generation of its stop; its temporary folder goes after it.
    process.wait(10.0)
    shutil.rmtree(scratch, ignore_errors=True)


def start(
    scenario: Scenario,
    islands: Union[str, Dict[str, int], None] = None,
    *,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    config: Optional[Union[str, "os.PathLike[str]"]] = None,
    **settings: Any,
) -> Run:
    """Starts ``skyisles run`` on ``scenario`` in its own processes and returns at once;
    see :func:`run`."""
    scratch = tempfile.mkdtemp(prefix="skyisles-run-")
    folder = os.fspath(out) if out is not None else os.path.join(scratch, "out")
    try:
        if scenario.source.startswith("preset ") and " " not in scenario.source[len("preset ") :]:
            where = {"preset": scenario.source[len("preset ") :]}
        else:
            where = {"file": os.path.join(scratch, "scenario.toml")}
            with open(where["file"], "w", encoding="utf-8") as f:
                f.write(scenario.to_toml())
        # The whole settings, as a file: the run reads them as they are, no flag between.
        path = os.path.join(scratch, "settings.toml")
        with open(path, "w", encoding="utf-8") as f:
            given = dict({"runtime": "processes"}, **settings)
            f.write(_settings_file(config=config, **dict(given, islands=islands, scenario=where, out=folder)))
        argv = [sys.executable, "-m", "skyisles", "run", "--quiet", "--config", path]
        return Run(argv, folder, scratch, out is not None)
    except BaseException:
        shutil.rmtree(scratch, ignore_errors=True)
        raise


def run(scenario: Scenario, islands: Union[str, Dict[str, int], None] = None, **options: Any) -> Result:
    """Optimizes ``scenario`` as ``skyisles run`` does: a coordinator process and one worker
    process per island, migrants through shared memory. The arguments are :func:`optimize`'s
    (but ``callback``); ``out`` keeps the run's output folder (``result.json``,
    ``history.csv``, …), otherwise it is a temporary folder removed once read.

    The processes are ``python -m skyisles`` with this interpreter; they end with the
    thread that called ``run`` however it ends. Ctrl-C stops the run as in a terminal: the
    workers stop, the best so far is returned with ``interrupted`` set.
    """
    result = start(scenario, islands, **options).wait()
    assert result is not None
    return result
