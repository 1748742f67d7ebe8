"""Running a study's simulations on a Dask cluster (``--executor dask``).

The executor interface is :mod:`pfscreen.run.executor`; this is its Dask side. A
:class:`DaskExecutor` connects to a running scheduler (``scheduler="tcp://host:8786"``)
or starts a ``LocalCluster`` of ``jobs`` single-threaded worker processes, and then:

Case distribution and warm-up. The case, the integrator options and the metric travel
once per worker, in a ``WorkerPlugin`` that the scheduler also hands to every worker
that joins later (a replacement for a dead one, a new SLURM job). Its ``setup`` builds
the worker's state (the case's Simulator; other load scales on first use, exactly as a
pool worker) and loads the compiled kernels with a short fault, holding a lock file in
numba's cache directory: where the cache lacks them, the first worker compiles and
writes them while the workers sharing that directory wait, and then only read them
(docs/cluster.md: node-local or shared cache, warming it in advance). The client does
not simulate, so it loads none. The plugin refuses a worker whose pfscreen sources
differ from the client's (results would not be the same numbers).

Batches. Tasks go out in batches (one Dask task runs several pfscreen tasks in order),
so the scheduler's per-task cost (a few ms) is shared. The batch size follows the
measured task time (about ``TARGET_BATCH_S`` of work per batch, at most ``MAX_BATCH``
tasks; one task per batch until a time is known) and shrinks at the end of a list so
the last batches spread over the workers. About two batches per worker thread are in
flight, so a worker always has the next one queued; the client tops up as results
arrive, so a long list never floods the scheduler.

Results are the same numbers as the local pool's: every task runs
:func:`pfscreen.run.pool.run_task` on a Simulator built from the same case, whatever
worker, batch or order; they are returned in task order, and ``on_result`` is called
in the client's thread as each batch arrives (the HDF5 file is written there only).

Faults. A worker that dies (killed, out of memory) has its batches re-run by the
scheduler on other workers, up to Dask's ``distributed.scheduler.allowed-failures``
(default 3). A batch that exhausts them (``KilledWorker``) is not taken as proof
against any one task (a task queued on a dying worker counts as suspect too): its
tasks are re-run at the end one at a time, alone on the cluster, so a task that still
kills its worker is the culprit and is marked failed with the reason, and the others
finish. Anything else a batch raises is isolated the same way.

Interrupts. Ctrl-C or SIGTERM in the client cancels the batches in flight and shuts
the LocalCluster down at once (its workers are killed, not waited for); a cluster
given by its address is left running, with this run's plugin removed. Finished results
are those already passed to ``on_result``.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import threading
import time
import uuid
from collections import deque
from contextlib import contextmanager
from typing import Callable

from pfscreen.errors import ClusterError, InputError
from pfscreen.run import pool as _pool

TARGET_BATCH_S = 0.25     # s of work per batch once task times are known
MAX_BATCH = 64            # tasks per batch at most

_STATES: dict = {}        # worker side: plugin name -> {"w": worker state, "lock": Lock}
_SETUP_ERRORS: dict = {}  # worker side: plugin name -> why its set-up failed here


def _distributed():
    try:
        import distributed
    except ImportError:
        raise InputError("--executor dask needs Dask: pip install 'pfscreen[dask]'", None, "--executor") from None
    return distributed


# ---------------------------------------------------------------------------------
# worker side

try:
    from distributed.diagnostics.plugin import WorkerPlugin as _WorkerPlugin
except ImportError:          # without Dask this module only reports that it is missing
    _WorkerPlugin = object


class CasePlugin(_WorkerPlugin):
    """Holds one study's case on every worker (see the module doc)."""

    def __init__(self, name, case, options, metric, digest):
        self.name = name
        self.case, self.options, self.metric, self.digest = case, options, metric, digest

    def setup(self, worker=None):
        import pfscreen
        if self.digest != pfscreen.source_digest():
            _SETUP_ERRORS[self.name] = msg = (f"pfscreen on this worker ({pfscreen.__version__}, sources "
                                              f"{pfscreen.source_digest()}) is not the client's (sources "
                                              f"{self.digest})")
            raise RuntimeError(msg)
        st = {"w": _pool.worker_state(self.case, self.options, self.metric), "lock": threading.Lock()}
        try:
            _pool.warm_kernels(self.case, st["w"])
        except Exception:  # noqa: BLE001 - a case without solution: each task reports it
            pass
        _STATES[self.name] = st

    def teardown(self, worker=None):
        _STATES.pop(self.name, None)
        _SETUP_ERRORS.pop(self.name, None)


def _run_batch(name: str, tasks: list) -> list[dict]:
    """One Dask task: run ``tasks`` in order against this worker's copy of the case.
    A worker thread at a time (a Simulator is not shared between threads)."""
    st = _STATES.get(name)
    if st is None:
        raise RuntimeError("pfscreen is not set up on this Dask worker"
                           + (f": {_SETUP_ERRORS[name]}" if name in _SETUP_ERRORS else ""))
    with st["lock"], _pool.using_state(st["w"]):
        return [_pool.run_task(t) for t in tasks]


# ---------------------------------------------------------------------------------
# client side

class DaskExecutor:
    """The executor interface (:mod:`pfscreen.run.executor`) on a Dask cluster."""

    def __init__(self, case, options=None, metric=None, jobs: int | None = None, scheduler: str | None = None,
                 batch_size: int | None = None, cluster_options: dict | None = None):
        from pfscreen.engine.integrator import Options
        self.case = case
        self.options = options or Options()
        self.metric = metric or case.metric
        self.scheduler = scheduler
        self.jobs = _pool.default_jobs() if jobs is None else jobs
        if scheduler is None and self.jobs < 1:
            raise InputError("a LocalCluster needs at least one worker", None, "--jobs")
        self.batch_size = batch_size
        self.cluster_options = dict(cluster_options or {})
        self.client = None
        self.cluster = None
        self.name = f"pfscreen-{uuid.uuid4().hex[:12]}"
        self.tasks_run = 0
        self.crashes = 0
        self.busy_s = 0.0
        self.batches = 0
        self.isolated = 0            # tasks re-run alone after a KilledWorker or an error
        self._task_s: dict = {}      # task kind -> running mean of its time in a worker
        self._threads = (0, 0.0)     # (worker threads, when asked)

    # --- start and stop ---------------------------------------------------------
    def __enter__(self):
        try:
            self._start()
        except BaseException:
            self.close(kill=True)
            raise
        return self

    def __exit__(self, *exc):
        self.close(kill=exc[0] is not None)
        return False

    def _start(self) -> None:
        distributed = _distributed()
        quiet = not os.environ.get("PFSCREEN_DEBUG")
        if quiet:
            # worker deaths and KilledWorker are reported as pfscreen results, a lost scheduler
            # as an error, not as log lines (Dask gives some of its loggers levels of their own)
            names = [n for n in logging.Logger.manager.loggerDict if n.startswith("distributed.")]
            for name in ["distributed", *names]:
                logging.getLogger(name).setLevel(logging.CRITICAL)
        if self.scheduler is None:
            # the scheduler's HTTP routes on a free loopback port (a fixed one may be taken)
            opts = dict(n_workers=self.jobs, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address="127.0.0.1:0",
                        silence_logs=logging.CRITICAL if quiet else logging.WARNING)
            opts.update(self.cluster_options)
            with _sigint_blocked():
                self.cluster = distributed.LocalCluster(**opts)
                self.client = distributed.Client(self.cluster)
        else:
            try:
                with _sigint_blocked():
                    # Dask's distributed.comm.timeouts.connect (30 s) bounds the wait
                    self.client = distributed.Client(self.scheduler)
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError(f"cannot reach the Dask scheduler at {self.scheduler}: {exc}", None,
                                 "--scheduler") from None
        import pfscreen
        plugin = CasePlugin(self.name, self.case, self.options, self.metric, pfscreen.source_digest())
        try:
            replies = self.client.register_plugin(plugin, name=self.name) or {}
        except OSError as exc:               # (CommClosedError is one)
            raise ClusterError(f"lost the connection to the Dask scheduler: {exc}") from None
        except Exception as exc:  # noqa: BLE001 - a worker's setup raised (recent Dask raises it here)
            raise ClusterError(f"a Dask worker cannot run this study: {exc}") from None
        bad = {w: r for w, r in replies.items() if isinstance(r, dict) and r.get("status") != "OK"}
        if bad:
            w, r = next(iter(bad.items()))
            raise ClusterError(f"{len(bad)} of {len(replies)} Dask workers cannot run this study; {w}: "
                               f"{r.get('exception_text') or r.get('exception') or r}")

    def close(self, kill: bool = False) -> None:
        """Stop: remove this run's plugin from a cluster given by its address; shut an own
        LocalCluster down (``kill``: its workers at once, not after their running task)."""
        client, cluster, self.client, self.cluster = self.client, self.cluster, None, None
        if client is not None and cluster is None:
            try:
                client.unregister_worker_plugin(self.name)
            except Exception:  # noqa: BLE001 - a lost scheduler: nothing left to clean
                pass
        if kill and not os.environ.get("PFSCREEN_DEBUG"):
            # comms cut mid-message leave futures whose errors asyncio would print at exit
            logging.getLogger("asyncio").setLevel(logging.CRITICAL)
        if kill and cluster is not None:
            _kill_workers(cluster)
        for obj in (client, cluster):
            if obj is not None:
                try:
                    obj.close(timeout=2 if kill else 10)
                except Exception:  # noqa: BLE001 - closing what may already be gone
                    pass

    # --- running tasks ----------------------------------------------------------
    def _worker_threads(self) -> int:
        n, t = self._threads
        now = time.monotonic()
        if now - t > 1.0:
            try:
                n = sum(self.client.nthreads().values())
            except Exception:  # noqa: BLE001 - keep the last count
                pass
            self._threads = (n, now)
        return n

    def _size(self, kind: str, remaining: int, threads: int) -> int:
        """Tasks in the next batch: about TARGET_BATCH_S of work, and at most a
        (2 · threads)-th of what remains, so that the batches shrink toward the end of
        the list and its last tasks spread over the workers."""
        if self.batch_size is not None:
            return max(1, min(self.batch_size, remaining))
        est = self._task_s.get(kind)
        if est is None:
            return 1
        b = max(1, min(MAX_BATCH, int(TARGET_BATCH_S / max(est, 1e-6))))
        return max(1, min(b, math.ceil(remaining / max(2, 2 * threads))))

    def _learn(self, kind: str, r: dict) -> None:
        t = r.get("task_s")
        if t is None:
            return
        old = self._task_s.get(kind)
        self._task_s[kind] = t if old is None else 0.8 * old + 0.2 * t

    def map(self, tasks: list[tuple], on_result: Callable[[int, dict], None] | None = None) -> list[dict]:
        """Run ``tasks``; return their results in order (see the module doc)."""
        if self.client is None:
            raise RuntimeError("the executor is not started (use it in a with block)")
        distributed = _distributed()
        results: list[dict | None] = [None] * len(tasks)

        def done(i, r):
            results[i] = r
            self.tasks_run += 1
            self.busy_s += r.get("task_s", 0.0)
            self._learn(tasks[i][0], r)
            if on_result is not None:
                on_result(i, r)

        pending = deque(range(len(tasks)))
        suspects: list[int] = []
        inflight: dict = {}
        ac = distributed.as_completed()
        try:
            while pending or inflight:
                threads = self._worker_threads()
                while pending and len(inflight) < max(2, 2 * threads + 1):
                    b = self._size(tasks[pending[0]][0], len(pending), threads)
                    idx = [pending.popleft() for _ in range(min(b, len(pending)))]
                    f = self._submit([tasks[i] for i in idx])
                    inflight[f.key] = (f, idx)
                    ac.add(f)
                f = next(ac)
                _, idx = inflight.pop(f.key)
                ok, out = self._outcome(f)
                if ok:
                    for i, r in zip(idx, out):
                        done(i, r)
                else:
                    suspects.extend(idx)
            for i in sorted(suspects):      # alone on the cluster: a death is this task's
                self.isolated += 1
                # (an error raised by a batch is the worker's, never the task's: run_task
                # returns failures, so retry it, maybe on another worker)
                f = self._submit([tasks[i]], retries=2)
                ok, out = self._outcome(f, wait=True)
                if ok:
                    done(i, out[0])
                else:
                    if out[0] == "killed":
                        self.crashes += 1
                    done(i, {"status": "failed", "message": out[1]})
        except BaseException:
            for f, _ in inflight.values():
                try:
                    f.cancel()
                except Exception:  # noqa: BLE001
                    pass
            raise
        return results

    def _submit(self, batch: list, retries: int = 0):
        self.batches += 1
        return self.client.submit(_run_batch, self.name, batch, key=f"{self.name}-{self.batches}", pure=False,
                                  retries=retries)

    def _outcome(self, f, wait: bool = False):
        """(True, results) or (False, (why, message)) for a finished batch future."""
        from distributed import KilledWorker
        if wait:
            distributed = _distributed()
            distributed.wait([f])
        status = f.status
        try:
            if status == "finished":
                return True, f.result()
            exc = f.exception() if status == "error" else None
        except Exception as e:  # noqa: BLE001 - the result could not be fetched
            exc = e
        finally:
            f.release()
        if status == "cancelled":
            raise ClusterError("the scheduler cancelled this run's tasks: the connection to it was lost, "
                               "or it was restarted")
        if isinstance(exc, KilledWorker):
            return False, ("killed", f"the worker process died running this contingency "
                                     f"({exc.allowed_failures + 1} Dask workers lost)")
        return False, ("error", f"{type(exc).__name__}: {exc}")


@contextmanager
def _sigint_blocked():
    """SIGINT blocked in this thread while Dask starts its threads: they, and the worker
    processes they spawn (now and when a worker is restarted), inherit the mask, so a
    Ctrl-C to the terminal's process group reaches the client's main thread only (which
    then shuts the cluster down) and no worker prints a KeyboardInterrupt. An interrupt
    meanwhile stays pending and is raised when the block ends."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    try:
        # started later from Dask's thread, multiprocessing's resource tracker would
        # unblock SIGINT there (it blocks and unblocks it around its own start)
        # and it warns of the cluster's queues when the run is interrupted (it removes them)
        import sys
        from multiprocessing import resource_tracker
        if "ignore:resource_tracker:UserWarning" not in sys.warnoptions:
            sys.warnoptions.append("ignore:resource_tracker:UserWarning")
        resource_tracker.ensure_running()
    except Exception:  # noqa: BLE001 - then Dask starts it
        pass
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _kill_workers(cluster) -> None:
    """Kill an own LocalCluster's worker processes now, with their nannies told not to
    restart them (a running task would otherwise delay the shutdown to its end)."""
    for nanny in list(getattr(cluster, "workers", {}).values()):
        try:
            nanny.close_gracefully(reason="pfscreen-interrupted")
        except Exception:  # noqa: BLE001
            pass
        try:
            pid = nanny.pid
            if pid:
                os.kill(pid, signal.SIGKILL)
        except (OSError, AttributeError, TypeError):
            pass
