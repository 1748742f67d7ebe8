"""Helpers for the command-line tests of PSS/E cases: the copied reference cases, the
shared ones (skipped when absent), an in-process CLI runner, small file edits."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

from click.testing import CliRunner

from pfscreen.cli import main
from tests.psse_support import DATA, shared_case  # noqa: F401  (re-exported)

REF = DATA / "reference"
THREE_BUS = REF / "GENROU" / "ThreeBusMulti.raw"


def ref(name: str) -> tuple[Path, Path]:
    """(RAW, DYR) of a reference case folder under tests/data/psse/reference."""
    d = REF / name
    return next(d.glob("*.raw")), next(d.glob("*.dyr"))


REF_CASES = sorted(p.name for p in REF.iterdir() if p.is_dir())


def cli(*args):
    """Run the command line in this process; stdout and stderr kept apart."""
    return CliRunner().invoke(main, [str(a) for a in args])


def out_json(r) -> dict:
    assert r.stdout.strip(), r.output
    return json.loads(r.stdout)


def copy_case(tmp_path: Path, name: str) -> tuple[Path, Path]:
    """A reference case copied to tmp_path (so a test may edit or sit beside it)."""
    raw, dyr = ref(name)
    return Path(shutil.copy(raw, tmp_path / raw.name)), Path(shutil.copy(dyr, tmp_path / dyr.name))


def edit(path: Path, old: str, new: str, dest: Path | None = None, count: int = 1) -> Path:
    text = path.read_text()
    assert text.count(old) >= 1, f"{old!r} not in {path}"
    dest = dest or path
    dest.write_text(text.replace(old, new, count))
    return dest


def error_line(r) -> str:
    """The error of a failed command (its line and any indented lines after it),
    checked to hold no traceback."""
    assert "Traceback" not in r.output, r.output
    lines = r.output.splitlines()
    first = [i for i, ln in enumerate(lines) if ln.startswith(("pfscreen: error:", "Error:"))]
    assert first, r.output
    return "\n".join(lines[first[-1]:])


def assert_error(r, *patterns):
    assert r.exit_code == 2, (r.exit_code, r.output)
    msg = error_line(r)
    for p in patterns:
        assert re.search(p, msg), (p, msg)
    return msg


FAULTS = """defaults: {duration: 0.05, threshold: 0.05}
contingencies:
  - {buses: [103]}
"""
