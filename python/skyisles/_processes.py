"""Process islands for a user-defined problem: the problem pickled once (with
cloudpickle where it is installed) into worker processes (pygmo's ``mp_island`` idea),
each island's generation evaluated by one of them, so that islands evaluate in parallel
instead of taking turns at the GIL. The workers are started with ``spawn``: a script
that uses them keeps its work under ``if __name__ == "__main__":``.

The islands still run as threads of the caller's process (migration, stop rules and
results are the in-process archipelago's, bit for bit); only the evaluations move. A
thread that waits for its worker's answer holds no GIL.
"""

from __future__ import annotations

import multiprocessing
import pickle
import queue
from typing import Any, List, Tuple

import numpy as np


def _serve(connection: Any, payload: bytes) -> None:
    """A worker: unpickles the problem, then answers batches until told to stop (None)
    or until its parent is gone (the pipe closes)."""
    problem = pickle.loads(payload)
    batch = getattr(problem, "batch_fitness", None)
    if batch is not None and hasattr(problem, "has_batch_fitness") and not problem.has_batch_fitness():
        batch = None
    while True:
        try:
            points = connection.recv()
        except EOFError:
            return
        if points is None:
            return
        try:
            if batch is not None:
                values = np.asarray(batch(points.ravel()), dtype=float).ravel()
            else:
                values = np.concatenate([np.atleast_1d(np.asarray(problem.fitness(x), dtype=float)) for x in points])
            connection.send(("ok", values))
        except BaseException as e:  # noqa: BLE001 - the parent raises it
            try:
                connection.send(("error", e))
            except Exception:  # an exception that does not pickle
                connection.send(("error", RuntimeError(repr(e))))


class ProcessEvaluator:
    """``problem`` with its batches evaluated by ``processes`` worker processes.

    Every other attribute (``fitness``, ``get_bounds``, ``get_nec``, ``c_tol``, …) is the
    problem's own, in this process: single calls (the initial members, migrants, the
    polish) stay here. Close it (or use it as a context manager) to end the workers.
    """

    def __init__(self, problem: Any, processes: int):
        if processes < 1:
            raise ValueError(f"processes: {processes} must be at least 1")
        try:
            # cloudpickle (pygmo's own choice) where it is installed: it also carries
            # classes defined in a notebook or a script's __main__, by value.
            try:
                import cloudpickle
            except ImportError:
                payload = pickle.dumps(problem)
            else:
                payload = cloudpickle.dumps(problem)
        except Exception as e:
            raise ValueError(f"runtime = \"processes\": the problem does not pickle ({e})") from None
        self._problem = problem
        # The bounds as the islands read them: get_bounds(), or a bounds attribute.
        if hasattr(problem, "get_bounds"):
            bounds = problem.get_bounds()
        elif hasattr(problem, "bounds"):
            bounds = problem.bounds() if callable(problem.bounds) else problem.bounds
        else:
            raise ValueError("problem: a user-defined problem needs get_bounds() (or bounds)")
        self._dimension = len(bounds[0])
        context = multiprocessing.get_context("spawn")
        self._workers: List[Tuple[Any, Any]] = []
        self._free: "queue.Queue[Tuple[Any, Any]]" = queue.Queue()
        try:
            for _ in range(processes):
                parent, child = context.Pipe()
                worker = context.Process(target=_serve, args=(child, payload), daemon=True, name="skyisles-evaluator")
                worker.start()
                child.close()
                self._workers.append((worker, parent))
                self._free.put((worker, parent))
        except BaseException:
            self.close()
            raise

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._problem, name)

    def batch_fitness(self, dvs: Any) -> np.ndarray:
        """The fitness vectors of a batch (pygmo's flat form), from a free worker."""
        points = np.asarray(dvs, dtype=float).reshape(-1, self._dimension)
        worker, connection = self._free.get()
        try:
            connection.send(points)
            status, value = connection.recv()
        except (EOFError, OSError):
            raise RuntimeError(f"the evaluation process {worker.pid} ended (exit code {worker.exitcode})") from None
        finally:
            self._free.put((worker, connection))
        if status == "error":
            raise value
        return value

    def has_batch_fitness(self) -> bool:
        return True

    def pids(self) -> List[int]:
        """The worker processes' ids."""
        return [w.pid for w, _ in self._workers]

    def close(self) -> None:
        """Ends the workers (at most a second each, then killed)."""
        for worker, connection in self._workers:
            try:
                connection.send(None)
            except (OSError, ValueError):
                pass
        for worker, connection in self._workers:
            worker.join(1.0)
            if worker.is_alive():
                worker.kill()
                worker.join(1.0)
            connection.close()
        self._workers = []

    def __enter__(self) -> "ProcessEvaluator":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
