"""The Dask executor on a LocalCluster of 2 workers (one per module): the same numbers as
the local pool to the bit, a worker killed mid-run, a task that always kills its worker,
an interrupted Dask run resumed with the local pool, Ctrl-C with an own cluster."""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

distributed = pytest.importorskip("distributed")

import dask  # noqa: E402

from pfscreen import load_case  # noqa: E402
from pfscreen.cli import main  # noqa: E402
from pfscreen.errors import ClusterError  # noqa: E402
from pfscreen.io.contingencies import load_contingencies  # noqa: E402
from pfscreen.run.cluster import DaskExecutor  # noqa: E402
from pfscreen.run.executor import ExecutorSpec  # noqa: E402
from pfscreen.run.pool import Pool, sim_task  # noqa: E402
from pfscreen.studies.screening import screen  # noqa: E402
from pfscreen.studies.sweep import sweep  # noqa: E402
from tests import proc  # noqa: E402

linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc")


@pytest.fixture(scope="module")
def cluster():
    # a task may run on 2 workers that die (1 retry): enough to test re-runs, fewer restarts
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                      dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL)
    yield cl
    cl.close()


@pytest.fixture
def addr(cluster):
    return cluster.scheduler_address


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def same(a, b) -> bool:
    """Equal to the bit (floats by repr, NaN equal to NaN)."""
    return json.dumps(a, sort_keys=True, default=repr) == json.dumps(b, sort_keys=True, default=repr)


def table(res):
    return {"c": [c.as_dict() for c in res.contingencies],
            "scans": {k: {kk: list(map(repr, vv)) for kk, vv in v.items()} for k, v in res.scans.items()},
            "p_sys": res.p_sys, "simulations": res.simulations}


def test_screen_bit_identical_to_local_pool(addr):
    case, cs = load_case("ieee11"), load_contingencies("ieee11-faults")
    scan = np.arange(0.05, 0.30, 0.04)                      # 42 short runs: several per batch
    ref = screen(case, cs, jobs=1, cct=True, scan=scan)
    assert same(table(ref), table(screen(case, cs, jobs=2, cct=True, scan=scan)))
    with DaskExecutor(case, scheduler=addr) as ex:
        got = screen(case, cs, pool=ex, cct=True, scan=scan)
        assert ex.tasks_run == 6 + 6 + 6 * len(scan) and ex.crashes == 0
        assert ex.batches < ex.tasks_run                    # batched
    assert same(table(ref), table(got))
    with DaskExecutor(case, scheduler=addr, batch_size=64) as ex:      # other batches, other workers
        assert same(table(ref), table(screen(case, cs, pool=ex, cct=True, scan=scan)))
    # the same through the studies' executor option
    got2 = screen(case, cs, executor=ExecutorSpec("dask", addr))
    assert [c.penalty for c in got2.contingencies] == [c.penalty for c in ref.contingencies]


def test_sweep_bit_identical_to_local_pool(addr):
    """Screening at each scale, a re-optimization (gradients as one batch) and its CCTs."""
    case, cs = load_case("ieee11"), load_contingencies("ieee11-faults")
    scales = [0.9, 1.0, 1.1]
    ref = sweep(case, cs, scales, jobs=2).summary()
    got = sweep(case, cs, scales, executor=ExecutorSpec("dask", addr)).summary()
    for s in (ref, got):
        s.pop("wall_s")
    assert ref["gain_sets"][1:], "no re-optimization: the test would not cover gradients"
    assert same(ref, got)


def _story_reruns(client, prefix) -> int:
    """Batches of this run that were sent to a worker more than once."""
    def count(dask_scheduler, prefix=prefix):
        n = {}
        for rec in dask_scheduler.transition_log:
            key, start, finish = rec[0], rec[1], rec[2]
            if isinstance(key, str) and key.startswith(prefix) and finish == "processing":
                n[key] = n.get(key, 0) + 1
        return sum(1 for v in n.values() if v > 1)
    return client.run_on_scheduler(count)


@linux
def test_worker_killed_mid_run_every_task_once(addr):
    case, cs = load_case("ieee11"), load_contingencies("ieee11-faults")
    scan = np.arange(0.05, 0.30, 0.01)
    ref = screen(case, cs, jobs=2, scan=scan)
    seen: dict = {}
    with DaskExecutor(case, scheduler=addr) as ex:
        pids = sorted(ex.client.run(os.getpid).values())

        def on_result(key, r):
            seen[key] = seen.get(key, 0) + 1
            if len(seen) == 40:
                os.kill(pids[0], signal.SIGKILL)          # a worker with a batch running
        got = screen(case, cs, pool=ex, scan=scan, on_result=on_result)
        assert _story_reruns(ex.client, ex.name) >= 1     # its batches ran again elsewhere
        assert ex.crashes == 0
        proc.poll(lambda: len(ex.client.nthreads()) == 2, timeout=60)     # the nanny restarted it
        assert pids[0] not in ex.client.run(os.getpid).values()
    assert len(seen) == 6 * (1 + len(scan)) and set(seen.values()) == {1}   # each exactly once
    assert same(table(ref), table(got))


def test_task_that_kills_its_worker_fails_alone(addr):
    case = load_case("smoke")
    tasks = [sim_task(1.0, b, d, None, (0.0, 0.0)) for d in (0.05, 0.06, 0.07, 0.08) for b in (1, 2, 3)]
    tasks.insert(5, ("crash",))
    with Pool(case, jobs=2) as pool:
        ref = pool.map(tasks)
    with DaskExecutor(case, scheduler=addr, batch_size=4) as ex:     # the crash shares a batch
        out = ex.map(tasks)
        assert ex.crashes == 1
    assert out[5]["status"] == "failed" and "worker process died" in out[5]["message"]
    assert ref[5]["status"] == "failed"
    for i, (a, b) in enumerate(zip(out, ref)):
        if i != 5:
            for k in ("task_s", "wall_s"):                  # timings
                a.pop(k), b.pop(k)
            assert a["status"] == "ok" and same(a, b), i


def test_worker_with_other_sources_refused(addr, monkeypatch):
    import pfscreen
    monkeypatch.setattr(pfscreen, "source_digest", lambda: "not-these-sources")   # the client's claim
    with pytest.raises(ClusterError, match="is not the client's"):
        with DaskExecutor(load_case("smoke"), scheduler=addr):
            pass


def test_cli_options_checked():
    r = cli("screen", "smoke", "smoke-faults", "--scheduler", "tcp://127.0.0.1:1", "-j", "2")
    assert r.exit_code == 2 and "drop -j" in r.output, r.output
    r = cli("screen", "smoke", "smoke-faults", "--executor", "local", "--scheduler", "tcp://127.0.0.1:1")
    assert r.exit_code == 2 and "needs --executor dask" in r.output, r.output
    r = cli("screen", "smoke", "smoke-faults", "--scheduler", "nonsense://x")
    assert r.exit_code == 2 and "cannot reach the Dask scheduler" in r.output, r.output


@linux
def test_interrupted_dask_run_resumes_with_local_pool(tmp_path, addr, cluster):
    out = tmp_path / "r.h5"
    args = ["ieee11", "ieee11-faults", "--scan", "0.05:0.30:0.025", "-q", "--json"]
    p = proc.popen("screen", *args, "--scheduler", addr, "-o", out, start_new_session=True)

    def finished():
        with h5py.File(out, "r", locking=False) as f:
            return len(f["work"].attrs) >= 10 if "work" in f else False
    proc.poll(finished, timeout=120)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 130, err
    assert "Traceback" not in err and err.strip() == "pfscreen: interrupted; finished results are in the output file"
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "incomplete"
        n_done = len(f["work"].attrs)
    total = 6 * (1 + 1 + 11)
    assert 10 <= n_done < total
    # the cluster given by its address is left running, without this run's case
    client = distributed.Client(addr)
    try:
        states = lambda: list(__import__("pfscreen.run.cluster", fromlist=["_"])._STATES)  # noqa: E731
        proc.poll(lambda: not any(client.run(states).values()), timeout=10)
        proc.poll(lambda: len(client.nthreads()) == 2, timeout=60)      # (an earlier test killed one)
    finally:
        client.close()
    r = cli("screen", *args, "-o", out, "--resume", "-j", "1")
    assert r.exit_code == 3, r.output
    fresh = json.loads(cli("screen", *args, "-j", "2").output)
    resumed = json.loads(r.output)
    assert resumed["contingencies"] == fresh["contingencies"] and resumed["scans"] == fresh["scans"]
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "complete" and len(f["work"].attrs) == total


@linux
def test_own_local_cluster_results_and_ctrl_c(tmp_path):
    """--executor dask without an address: a LocalCluster of -j workers, the same table as
    the local pool, nothing on stderr; Ctrl-C to the process group mid-run: 130, results
    kept, every worker gone, no traceback."""
    r = proc.run("screen", "smoke", "smoke-faults", "--executor", "dask", "-j", "2", "--json", "-q")
    assert r.returncode == 0 and r.stderr == "", r.stderr
    ref = cli("screen", "smoke", "smoke-faults", "-j", "1", "--json", "-q")
    assert json.loads(r.stdout)["contingencies"] == json.loads(ref.output)["contingencies"]

    out = tmp_path / "c.h5"
    p = proc.popen("screen", "ieee11", "ieee11-faults", "--scan", "0.05:0.40:0.005", "--executor", "dask",
                   "-j", "2", "-q", "--json", "-o", out, start_new_session=True)

    def started():
        with h5py.File(out, "r", locking=False) as f:
            return len(f["work"].attrs) >= 8 if "work" in f else False
    proc.poll(started, timeout=120)
    workers = proc.children(p.pid)
    assert len(workers) >= 2
    t0 = time.monotonic()
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=30)
    assert time.monotonic() - t0 < 10
    assert p.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err and "Exception" not in err, err
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "incomplete" and len(f["work"].attrs) >= 8
    proc.poll(lambda: not any(proc.alive(w) for w in workers), timeout=10)
    assert not os.path.exists(str(out) + ".lock")
