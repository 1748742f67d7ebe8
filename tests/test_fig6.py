"""The paper's single-fault study (Fig. 6): optimized gains support a longer bus-8 fault."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import h5py

ROOT = Path(__file__).resolve().parent.parent


def test_optimized_gains_support_longer_fault(tmp_path):
    out = tmp_path / "fig6.h5"
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "reproduce_fig6.py"), "-o", str(out),
                        "--scan", "0.20:0.50:0.01", "--max-rounds", "3"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout[r.stdout.index("{"):])
    # λ = 0 holds the margin to 0.26 s; two rounds of optimization carry it well beyond
    # (the paper: 0.20 s -> 0.40 s over several rounds)
    assert 0.22 <= s["supported_lambda0"] <= 0.30
    assert s["supported_optimized"] >= s["supported_lambda0"] + 0.05
    with h5py.File(out) as f:
        assert f.attrs["status"] == "complete"
        assert len(f["scans"]) >= 2
