"""Processes and signals, with real processes: every interrupt is exit 130 with the
finished results kept, no traceback and no hang; workers die with their parent."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import h5py
import pytest

from tests import proc

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc")

LONG = ["screen", "ieee11", "ieee11-faults", "--scan", "0.05:0.40:0.005", "-j", "2", "-q", "--json"]


def _work(out) -> int:
    with h5py.File(out, "r", locking=False) as f:
        return len(f["work"].attrs) if "work" in f else 0


def _start(tmp_path, **kw):
    out = tmp_path / "run.h5"
    p = proc.popen(*LONG, "-o", out, start_new_session=True, **kw)
    proc.poll(lambda: _work(out) >= 8 or p.poll() is not None, timeout=180)
    assert p.poll() is None, "the run ended before it could be interrupted"
    workers = proc.poll(lambda: len(proc.children(p.pid)) >= 2 and proc.children(p.pid), timeout=30)
    return p, out, workers


@pytest.mark.parametrize("how", ["SIGINT to the group (Ctrl-C)", "SIGINT", "SIGTERM"])
def test_interrupt_mid_run(tmp_path, how):
    p, out, workers = _start(tmp_path)
    t0 = time.monotonic()
    if how.startswith("SIGINT to"):
        os.killpg(p.pid, signal.SIGINT)
    else:
        os.kill(p.pid, getattr(signal, how))
    _, err = p.communicate(timeout=20)
    assert time.monotonic() - t0 < 10, "the interrupt took too long"
    assert p.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err and "Exception ignored" not in err, err
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "incomplete" and len(f["work"].attrs) >= 8
    proc.poll(lambda: not any(proc.alive(w) for w in workers), timeout=10)
    assert not os.path.exists(str(out) + ".lock")


def test_kill9_of_parent_kills_workers_and_frees_stdout(tmp_path):
    """`pfscreen ... | cat` must end when pfscreen is killed: no orphaned worker may keep
    the pipe open (they ran forever with PPID 1 before)."""
    p, out, workers = _start(tmp_path)
    os.kill(p.pid, signal.SIGKILL)
    p.wait(timeout=10)
    proc.poll(lambda: not any(proc.alive(w) for w in workers), timeout=10)
    t0 = time.monotonic()
    assert p.stdout.read() is not None          # EOF: nobody holds the pipe any more
    assert time.monotonic() - t0 < 5


def test_sigterm_during_start_up_is_130(tmp_path):
    """The program entry point handles SIGTERM before the heavy imports (was -15)."""
    cmd = [sys.executable, "-m", "_pfscreen_cli", *LONG]
    p = subprocess.Popen(cmd, env=proc.env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.poll(lambda: proc.catches(p.pid, signal.SIGTERM), timeout=30, every=0.001)
    os.kill(p.pid, signal.SIGTERM)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 130, (p.returncode, err)
    assert "Traceback" not in err


def test_workers_stopped_quietly_and_clean_exit(tmp_path):
    """Repeated short runs with two workers: no traceback from a worker, no 'Exception
    ignored ... Bad file descriptor' at exit."""
    for _ in range(4):
        r = proc.run("screen", "smoke", "smoke-faults", "-j", 2, "-q")
        assert r.returncode == 0, r.stderr
        assert r.stderr == "", r.stderr


def test_sigterm_to_a_worker_no_traceback(tmp_path):
    """A worker stopped by SIGTERM (as the pool stops them) prints nothing; the run goes
    on and records the lost task as failed."""
    p, out, workers = _start(tmp_path)
    os.kill(workers[0], signal.SIGTERM)
    _, err = p.communicate(timeout=300)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert p.returncode == 3, err           # bus 7 violates its margin (and the lost task failed)


def test_fork_handler_starts_no_thread_and_workers_watch_their_parent():
    """The fork handler runs before h5py's, which releases h5py's global lock in the
    child: a thread started there (Thread.start waits for it) could meet a garbage
    collection that needs that lock, and the worker hung. The watch thread must start
    in the worker's initializer instead."""
    from pfscreen.run import pool as P
    r, w = os.pipe()
    P._FORKING["parent"] = os.getpid()
    try:
        pid = os.fork()
        if pid == 0:                                    # the child: report, then leave
            import threading
            names = ",".join(t.name for t in threading.enumerate())
            os.write(w, f"{names};{P._WATCH['parent']}".encode())
            os._exit(0)
    finally:
        P._FORKING["parent"] = None
    os.close(w)
    names, watched = os.read(r, 4096).decode().split(";")
    os.waitpid(pid, 0)
    os.close(r)
    assert "pfscreen-parent-watch" not in names
    assert watched == str(os.getpid())                  # left for the initializer

    # a real worker: the initializer started the watch
    from pfscreen.case import load_case
    case = load_case("ieee11")
    with P.Pool(case, jobs=1) as pool:
        ex = pool._executor(1)
        try:
            names = ex.submit(_thread_names).result(timeout=60)
        finally:
            ex.shutdown()
    assert "pfscreen-parent-watch" in names


def _thread_names():
    import threading
    return [t.name for t in threading.enumerate()]
