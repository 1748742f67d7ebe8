"""Running the command line of this checkout in a real process (not an installed copy)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def env(**extra) -> dict:
    """The environment for a subprocess that imports pfscreen from this checkout."""
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    e.update(extra)
    return e


def command(*args) -> list[str]:
    return [sys.executable, "-m", "pfscreen.cli", *map(str, args)]


def run(*args, timeout=300, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(command(*args), capture_output=True, text=True, timeout=timeout, env=env(), **kw)


def _foreground():
    # a job started in the background by a non-interactive shell (nohup ... &) inherits
    # SIGINT ignored, and pfscreen keeps it so (cli/common.py): the interrupt tests want
    # the process as a terminal starts it, whatever started pytest
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def popen(*args, **kw) -> subprocess.Popen:
    kw.setdefault("stdout", subprocess.PIPE)
    kw.setdefault("stderr", subprocess.PIPE)
    kw.setdefault("preexec_fn", _foreground)
    return subprocess.Popen(command(*args), env=env(), text=True, **kw)


def poll(pred, timeout=120.0, every=0.02):
    """Wait until ``pred()`` is true (any exception counts as not yet); its last value."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            v = pred()
            if v:
                return v
        except Exception:  # noqa: BLE001 - e.g. a file being written
            pass
        time.sleep(every)
    raise TimeoutError("condition not reached")


def children(pid: int) -> list[int]:
    """The pids of the direct children of ``pid`` (Linux /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid == pid:
                out.append(int(d.name))
    return out


def alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def catches(pid: int, signum: int) -> bool:
    """Whether process ``pid`` has a handler installed for ``signum`` (SigCgt)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> (signum - 1) & 1)
    return False
