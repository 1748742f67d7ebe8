"""Exact gradients of a contingency's metric M and penalty P with respect to the feedback
gains λ: one forward run recording every state, then the discrete adjoint sweep of
``engine/adjoint.py`` (the gradient of exactly what the simulator computes, on its own
time grid). Cost: about 2-3 simulations whatever the number of gains (scripts/bench.py,
"gradient cost ratio"); memory: the recorded trajectory, points × (states + 2·buses)
floats (docs/gradients.md).

>>> from pfscreen import load_case
>>> from pfscreen.studies.simulate import Simulator, Fault
>>> from pfscreen.studies.gradients import penalty_gradient
>>> g = penalty_gradient(Simulator(load_case("ieee11")), Fault(bus=4, duration=0.10))
>>> g.penalty, g.d_penalty          # P and dP/dλ (one entry per gain, Simulator.gain_names)

P = min(M, M̄) and M̄ for an unstable, failed or incomplete run: its gradient is 0 there
(capped: the optimizer's continuation keeps such contingencies out of the way).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from pfscreen.engine.adjoint import gains_gradient
from pfscreen.studies.metrics import metric_gradient, metric_time_gradient, normalize_summary, run_status


@dataclass
class PenaltyGradient:
    """P, M and their gradients dP/dλ, dM/dλ (in Simulator.gain_names order)."""
    status: str                 # the run status of metrics.run_status (ok, unstable, incomplete, failed)
    penalty: float
    metric: float
    d_penalty: np.ndarray
    d_metric: np.ndarray
    capped: bool                # P = M̄ (unstable, failed, incomplete, or M ≥ M̄): dP/dλ = 0
    summary: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    wall_s: float = 0.0
    forward_s: float = 0.0


def penalty_gradient(sim, fault=None, *, events=None, gains=None, t_end=None, full: bool = False) -> PenaltyGradient:
    """P and dP/dλ (and M, dM/dλ) of one run of ``sim`` (a studies.simulate.Simulator)
    for ``fault`` and/or ``events``. ``full``: run the adjoint back to t = 0 (by default it
    stops at the first event: before it the system rests at its equilibrium, where the
    feedback and so every contribution to the gradient is zero)."""
    wall = time.perf_counter()
    if gains is not None:
        sim.set_gains(gains)
    res = sim.run(fault, t_end=t_end, keep=False, events=events, states=True)
    fwd = time.perf_counter() - wall
    tr = res.trajectory
    sysm = sim.system
    summary = normalize_summary(res.summary(), res.t_clear, float(res.t[-1]), res.t_clear + sim.metric_options.T)
    status = run_status(summary)[0]
    m_bar = sim.metric_options.m_bar
    n = len(sysm.m_lam)
    zero = np.zeros(n)
    if status != "ok":
        return PenaltyGradient(status, m_bar, float(summary.get("metric", np.nan)), zero, zero.copy(), True, summary,
                               {}, time.perf_counter() - wall, fwd)
    on = tr.alive.all(axis=0)
    dw_on, dv = metric_gradient(res.t, res.omega[:, on], res.v, np.abs(sysm.pf.V), res.t_clear, sim.metric_options)
    dw = np.zeros_like(res.omega)
    dw[:, on] = dw_on
    dt = metric_time_gradient(res.t, res.omega[:, on], res.v, np.abs(sysm.pf.V), res.t_clear, sim.metric_options)
    k_stop = 0
    if not full:
        jumps = np.flatnonzero(np.diff(tr.segment) != 0)
        k_stop = int(jumps[0]) if len(jumps) else 0
    dM, st = gains_gradient(sysm, tr, dw, dv, k_stop, dJt=dt, opts=sim.options)
    M = res.metric.metric
    capped = not M < m_bar
    dP = zero if capped else dM.copy()
    st["forward_s"] = fwd
    return PenaltyGradient(status, res.metric.penalty, M, dP, dM, capped, summary, st,
                           time.perf_counter() - wall, fwd)
