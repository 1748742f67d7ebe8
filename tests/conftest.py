"""Shared fixtures and helpers for the physics validation tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).parent / "data"
PSAT_CSV = DATA / "psat-ieee9" / "ieee9_bus7_0.10s.csv"


def interp_across_events(t, y, tq, events):
    """Linearly interpolate samples (t, y) onto query times tq without ever
    interpolating across an event.

    pfscreen records two rows with the same t at an event (pre- and post-event).
    The time axis is cut at every event; on each piece [a, b) we use the post-event
    row at a and the pre-event row at b, so a query just before an event only sees
    pre-event samples and a query at or after it only post-event ones.
    ``y`` may be 1-D (time) or 2-D (time x k).
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    tq = np.asarray(tq, float)
    y2 = y.reshape(len(t), -1)
    out = np.full((len(tq), y2.shape[1]), np.nan)
    edges = [-np.inf, *sorted(events), np.inf]
    for a, b in zip(edges[:-1], edges[1:]):
        idx = np.flatnonzero((t >= a) & (t <= b))
        tt = t[idx]
        keep = np.ones(len(idx), bool)
        for k in range(len(tt) - 1):
            if tt[k] == tt[k + 1]:
                if tt[k] == a:
                    keep[k] = False        # at the left edge keep the post-event row
                else:
                    keep[k + 1] = False    # at the right edge keep the pre-event row
        q = (tq >= a) & (tq < b)
        if q.any():
            for j in range(y2.shape[1]):
                out[q, j] = np.interp(tq[q], tt[keep], y2[idx[keep], j])
    return out.reshape((len(tq),) + y.shape[1:])


@pytest.fixture(scope="session")
def psat():
    """The PSAT reference trajectory as a structured array (columns by name)."""
    return np.genfromtxt(PSAT_CSV, delimiter=",", names=True)


@pytest.fixture(scope="session")
def interp():
    """``interp_across_events`` as a fixture."""
    return interp_across_events
