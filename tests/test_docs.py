"""The generated model library (docs/model-library.md) is current: adding or changing a
model without regenerating it fails here."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_model_library_is_current():
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "model_docs.py"), "--check"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
