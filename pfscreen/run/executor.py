"""What runs a study's simulations: one interface, two executors.

A study (screening, CCT bisection, optimization gradients, the load sweep) hands an
executor a list of tasks (plain tuples: :func:`pfscreen.run.pool.sim_task`,
``("cct", ...)``) and gets their results back in task order; it does not know which
executor ran them:

- ``local`` (:class:`pfscreen.run.pool.Pool`): a crash-isolating process pool on this
  machine (``jobs`` workers, forked with the compiled kernels loaded); the default.
- ``dask`` (:class:`pfscreen.run.cluster.DaskExecutor`): the workers of a Dask cluster,
  an existing one (``scheduler``: its address) or a ``LocalCluster`` of ``jobs``
  single-threaded worker processes started for the run. Needs the optional extra
  ``pip install 'pfscreen[dask]'``.

Every executor runs each task with the same code (:func:`pfscreen.run.pool.run_task`)
from the same inputs, so the results are bit-identical whichever executor, and however
many workers, ran them. Each one:

- ``with executor:`` starts (and at the end stops) its workers;
- ``map(tasks, on_result=None)`` returns the results in task order and calls
  ``on_result(i, result)`` in the calling thread as each one arrives (to save it and
  report progress); it never raises for a task: a task that fails, or that kills the
  workers running it, comes back as ``{"status": "failed", "message": ...}`` and the
  others still finish;
- ``close(kill=False)``: stop the workers (``kill``: at once);
- has ``case``, ``options``, ``metric`` (what the workers simulate) and the counters
  ``tasks_run``, ``crashes`` (tasks that killed a worker) and ``busy_s`` (summed task
  time in the workers).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

from pfscreen.errors import InputError

EXECUTORS = ("local", "dask")


class Executor(Protocol):
    case: object
    options: object
    metric: object
    tasks_run: int
    crashes: int
    busy_s: float

    def __enter__(self) -> "Executor": ...

    def __exit__(self, *exc) -> bool: ...

    def close(self, kill: bool = False) -> None: ...

    def map(self, tasks: list[tuple], on_result: Callable[[int, dict], None] | None = None) -> list[dict]: ...


@dataclass(frozen=True)
class ExecutorSpec:
    """Which executor a study opens: ``kind`` local or dask; for dask the ``scheduler``
    address of a running cluster (None: a LocalCluster sized like ``jobs``) and
    ``batch_size`` (tasks per Dask task; None: chosen from the measured task times)."""
    kind: str = "local"
    scheduler: str | None = None
    batch_size: int | None = None

    def __post_init__(self):
        if self.kind not in EXECUTORS:
            raise InputError(f"expected one of {', '.join(EXECUTORS)}, got {self.kind!r}", None, "--executor")
        if self.scheduler is not None and self.kind != "dask":
            raise InputError("a scheduler address needs --executor dask", None, "--scheduler")
        if self.scheduler is not None and not str(self.scheduler).strip():
            raise InputError("empty scheduler address", None, "--scheduler")
        if self.batch_size is not None and (isinstance(self.batch_size, bool) or not isinstance(self.batch_size, int)
                                            or self.batch_size < 1):
            raise InputError(f"batch size must be a positive integer, got {self.batch_size!r}", None, "batch_size")


def as_spec(executor: "ExecutorSpec | str | None") -> ExecutorSpec:
    if executor is None:
        return ExecutorSpec()
    if isinstance(executor, str):
        return ExecutorSpec(executor)
    return executor


def open_executor(case, options=None, metric=None, jobs: int | None = None,
                  executor: "ExecutorSpec | str | None" = None) -> Executor:
    """The executor ``executor`` names (default local) for ``case``, not yet started
    (enter it). ``jobs``: the local pool's workers, or the LocalCluster's when no
    scheduler is given."""
    spec = as_spec(executor)
    if spec.kind == "local":
        from pfscreen.run.pool import Pool
        return Pool(case, options, metric, jobs)
    from pfscreen.run.cluster import DaskExecutor
    return DaskExecutor(case, options, metric, jobs=jobs, scheduler=spec.scheduler, batch_size=spec.batch_size)
