"""Turbine governor of the paper's Eq. 1-4 with the power-flow feedback, vectorized.

One state x per governor. The input is speed droop plus the power-flow term:

    u     = (ω - 1)/R + Σ_j λ_j (P_j - P_j(0))                (Eq. 4, γ read as 1/R)
    dx/dt = -(x + (1 - T1/T2) u) / T2                         (Eq. 1)
    pm*   = x - (T1/T2) u + pm0                               (Eq. 3)
    pm    = min(pmax, max(pmin, pm*))                         (Eq. 2)

so pm - pm0 = -(1 + s T1)/(1 + s T2) · u: steady gain 1 (1/R on ω), high-frequency
gain T1/T2. P_j is the active power (pu, system base) entering monitored branch j at
the generator's high-voltage bus. Only the output is limited; x is not held.
"""

from __future__ import annotations

import numpy as np

STATES = ("x",)


class TG2Governors:
    def __init__(self, governors, n_monitors_by_gov):
        p = lambda k: np.array([getattr(g, k) for g in governors], dtype=float)
        self.n = len(governors)
        self.R, self.T1, self.T2 = p("R"), p("T1"), p("T2")
        self.pmax, self.pmin = p("pmax"), p("pmin")
        self.r12 = self.T1 / self.T2
        self.pm0 = np.zeros(self.n)
        # Λ maps monitored-branch flow deviations to each governor's input.
        nm = sum(n_monitors_by_gov)
        self.owner = np.repeat(np.arange(self.n), n_monitors_by_gov).astype(np.intp)
        self.Lam = np.zeros((self.n, nm))
        self.set_gains(np.array([m.gain for g in governors for m in g.monitored], dtype=float))

    def set_gains(self, lam: np.ndarray) -> None:
        """Set the feedback gains λ (pu power per pu power), one per monitored branch."""
        self.lam = np.asarray(lam, dtype=float).copy()
        self.any_gain = bool(np.any(self.lam != 0))
        self.Lam[:] = 0.0
        self.Lam[self.owner, np.arange(len(self.lam))] = self.lam

    def input(self, omega, dP):
        """Governor input u (Eq. 4) from rotor speeds (..., n) and flow deviations (..., nm)."""
        return (omega - 1.0) / self.R + dP @ self.Lam.T

    def output(self, x, u):
        """Mechanical power pm (Eq. 2-3) and the mask where the limit is not active."""
        pm_star = x - self.r12 * u + self.pm0
        pm = np.minimum(self.pmax, np.maximum(self.pmin, pm_star))
        free = (pm_star < self.pmax) & (pm_star > self.pmin)
        return pm, free

    def rhs(self, x, u):
        return -(x + (1.0 - self.r12) * u) / self.T2
