"""IEEE DC1-type exciter with a voltage-measurement lag, vectorized.

States per exciter: vm (measured voltage), vr (amplifier output), rf (rate-feedback
state), vf (field voltage), all pu. With kf = Kf/Tf:

    dvm/dt = (V - vm) / Tr
    dvr/dt = (Ka (vref - vm - rf - kf vf) - vr) / Ta      vr held in [vrmin, vrmax]
    drf/dt = -(kf vf + rf) / Tf
    dvf/dt = (vr - (Ke + Se(vf)) vf) / Te,   Se(vf) = Ae exp(Be |vf|)

The amplifier limit is non-windup: while vr sits at a limit and its derivative points
outward, the derivative is zero. The lock is decided at the start of each step and
vr is clipped to its limits at the end of each step.
"""

from __future__ import annotations

import numpy as np

STATES = ("vm", "vr", "rf", "vf")


class DC1Exciters:
    def __init__(self, exciters):
        p = lambda k: np.array([getattr(e, k) for e in exciters], dtype=float)
        self.n = len(exciters)
        for k in ("Ka", "Ta", "Kf", "Tf", "Ke", "Te", "Tr", "Ae", "Be", "vrmax", "vrmin"):
            setattr(self, k, p(k))
        self.kf = self.Kf / self.Tf
        self.vref = np.zeros(self.n)
        self.lock = np.zeros(self.n)   # +1 held at vrmax, -1 at vrmin, 0 free
        self.free = np.ones(self.n, dtype=bool)
        self.all_free = True

    def saturation(self, vf):
        return self.Ae * np.exp(self.Be * np.abs(vf))

    def initialize(self, V0, vf0):
        """States (vm, vr, rf, vf) and the reference vref from terminal voltage V0 and
        the field voltage vf0 the machine needs."""
        vr0 = (self.Ke + self.saturation(vf0)) * vf0
        if np.any(vr0 > self.vrmax) or np.any(vr0 < self.vrmin):
            raise ValueError("initial amplifier output outside [vrmin, vrmax]")
        rf0 = -self.kf * vf0
        self.vref = V0 + vr0 / self.Ka
        self.lock[:] = 0.0
        self.free[:] = True
        self.all_free = True
        return V0.copy(), vr0, rf0, vf0.copy()

    def rhs(self, out, Vt, vm, vr, rf, vf, update_lock: bool = False):
        """Right-hand sides written into ``out`` = (dvm, dvr, drf, dvf) views.

        ``update_lock`` re-decides the amplifier lock from the current point (start of a step).
        """
        Se = self.saturation(vf)
        np.divide(Vt - vm, self.Tr, out=out[0])
        dvr = (self.Ka * (self.vref - vm - rf - self.kf * vf) - vr) / self.Ta
        if update_lock:
            self.lock = np.where((vr >= self.vrmax) & (dvr > 0), 1.0,
                                 np.where((vr <= self.vrmin) & (dvr < 0), -1.0, 0.0))
            self.free = self.lock == 0.0
            self.all_free = bool(self.free.all())
        out[1][:] = dvr if self.all_free else np.where(self.free, dvr, 0.0)
        np.divide(-(self.kf * vf + rf), self.Tf, out=out[2])
        np.divide(vr - (self.Ke + Se) * vf, self.Te, out=out[3])

    def jacobian(self, vf):
        """Nonzero partial derivatives keyed (state, variable); variable "Vt" is the
        terminal voltage magnitude."""
        Se = self.saturation(vf)
        g = self.free / self.Ta
        return {
            ("vm", "Vt"): 1.0 / self.Tr, ("vm", "vm"): -1.0 / self.Tr,
            ("vr", "vm"): -self.Ka * g, ("vr", "rf"): -self.Ka * g,
            ("vr", "vf"): -self.Ka * self.kf * g, ("vr", "vr"): -g,
            ("rf", "vf"): -self.kf / self.Tf, ("rf", "rf"): -1.0 / self.Tf,
            ("vf", "vr"): 1.0 / self.Te,
            ("vf", "vf"): -(self.Ke + Se * (1.0 + self.Be * np.abs(vf))) / self.Te,
        }

    def clip(self, vr):
        return np.clip(vr, self.vrmin, self.vrmax)
