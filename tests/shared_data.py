"""Where the workplace's shared data is (GPL or unlicensed cases and references that stay
out of the repository): one rule for every test.

``$PFSCREEN_SHARED`` when set (a folder that does not exist then means "absent": run the
suite as a plain clone would, every test needing it skipped with its reason); else the
first ``shared/`` holding ``cases/psse`` beside a parent of this checkout (CI's layout, and
/work/shared from a worktree); else ``/work/shared``; else none.
"""

from __future__ import annotations

import os
from pathlib import Path


def shared_dir() -> Path | None:
    env = os.environ.get("PFSCREEN_SHARED")
    if env:
        return Path(env) if (Path(env) / "cases" / "psse").is_dir() else None
    for parent in Path(__file__).resolve().parents:
        cand = parent / "shared"
        if (cand / "cases" / "psse").is_dir():
            return cand
    cand = Path("/work/shared")
    return cand if (cand / "cases" / "psse").is_dir() else None


SHARED = shared_dir()

# PSS/E's own reference runs (BSD-3) are in the repository: no test needs shared/ for them
PSSE_REFERENCE = Path(__file__).resolve().parent / "data" / "psse_reference" / "cases"

# real DYR records: the shared cases when present, else the permissively licensed copies here
# (ACTIVSg2000 and wecc240 only; tests needing ieee14 or kundur skip through ``need``)
PSSE_CASES = SHARED / "cases" / "psse" if SHARED else Path(__file__).resolve().parent / "data" / "psse_cases"


def need(*paths: Path) -> None:
    """Skip the calling test unless every path exists (a GPL case only in shared/)."""
    import pytest
    for p in paths:
        if not Path(p).exists():
            pytest.skip(f"{p} is not present (a shared case: set PFSCREEN_SHARED to the shared folder)")


def requires_shared(fn):
    """Mark a test that needs the whole shared case set (its counts, a GPL case)."""
    import pytest
    return pytest.mark.skipif(SHARED is None, reason="needs the shared PSS/E cases (GPL ieee14/kundur among "
                                                     "them): set PFSCREEN_SHARED to the shared folder")(fn)
