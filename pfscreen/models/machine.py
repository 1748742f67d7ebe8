"""Synchronous machines: two-axis (fourth order) and classical, vectorized.

States per machine: δ (rad), ω (pu of synchronous speed), e'q, e'd (pu, system base).
Park frame: v_d + j v_q = V e^{-j(δ - π/2)}; the stator is algebraic:

    v_q + ra i_q = e'q - x'd i_d,      v_d + ra i_d = e'd + x'q i_q
    pe = v_d i_d + v_q i_q + ra (i_d² + i_q²)
    dδ/dt = ω_b (ω - 1)
    dω/dt = (pm - pe - D (ω - 1)) / (2H)
    de'q/dt = (-e'q - (xd - x'd) i_d + vf) / T'd0
    de'd/dt = (-e'd + (xq - x'q) i_q) / T'q0

A classical machine is the same with x'q = xq = x'd and T'd0 = T'q0 = ∞, so e' is
constant. H = ∞ makes an infinite bus (ω stays 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STATES = ("delta", "omega", "eq1", "ed1")

# Rows of the local gradient arrays: derivatives with respect to these variables.
LOCAL = ("delta", "eq1", "ed1", "vr", "vi")


@dataclass
class Stator:
    """Stator solution for all machines, with gradients w.r.t. LOCAL (shape (5, n))."""
    vd: np.ndarray
    vq: np.ndarray
    id: np.ndarray
    iq: np.ndarray
    Ir: np.ndarray   # injected current, network frame (real part)
    Ii: np.ndarray
    pe: np.ndarray
    did: np.ndarray
    diq: np.ndarray
    dIr: np.ndarray
    dIi: np.ndarray
    dpe: np.ndarray


class Machines:
    """All synchronous machines of a case (one per generator)."""

    def __init__(self, machines, omega_b: float):
        p = lambda k: np.array([getattr(m, k) for m in machines], dtype=float)
        self.n = len(machines)
        self.omega_b = omega_b
        self.M = 2.0 * p("H")
        self.D, self.ra = p("D"), p("ra")
        self.xd, self.xd1, self.xq, self.xq1 = p("xd"), p("xd1"), p("xq"), p("xq1")
        self.Td01, self.Tq01 = p("Td01"), p("Tq01")
        self.det = self.ra ** 2 + self.xd1 * self.xq1
        self.has_ra = bool(np.any(self.ra != 0))
        self.kd = (self.xd - self.xd1)       # multiplies i_d in de'q/dt
        self.kq = (self.xq - self.xq1)       # multiplies i_q in de'd/dt
        self.classical = np.array([m.model == "classical" for m in machines])

    def initialize(self, V: np.ndarray, S: np.ndarray):
        """Initial δ, e'q, e'd, field voltage vf and mechanical power pm from the terminal
        voltage phasor V and the output S = P + jQ (pu) of every machine."""
        I = np.conj(S / V)
        delta = np.angle(V + (self.ra + 1j * self.xq) * I)
        rot = np.exp(-1j * (delta - np.pi / 2))
        vdq, idq = V * rot, I * rot
        vd, vq, id_, iq = vdq.real, vdq.imag, idq.real, idq.imag
        eq1 = vq + self.ra * iq + self.xd1 * id_
        ed1 = vd + self.ra * id_ - self.xq1 * iq
        pm = vd * id_ + vq * iq + self.ra * (id_ ** 2 + iq ** 2)
        vf = eq1 + (self.xd - self.xd1) * id_
        return delta, eq1, ed1, vf, pm

    def currents(self, delta, eq1, ed1, vr, vi):
        """Stator solution: (sin δ, cos δ, vd, vq, id, iq, Ir, Ii, pe); (Ir, Ii) is the
        current injected into the network in its own (real, imaginary) frame."""
        s, c = np.sin(delta), np.cos(delta)
        vd = vr * s - vi * c
        vq = vr * c + vi * s
        a, b = ed1 - vd, eq1 - vq
        id_ = (self.ra * a + self.xq1 * b) / self.det
        iq = (self.ra * b - self.xd1 * a) / self.det
        Ir = id_ * s + iq * c
        Ii = iq * s - id_ * c
        pe = vd * id_ + vq * iq
        if self.has_ra:
            pe += self.ra * (id_ * id_ + iq * iq)
        return s, c, vd, vq, id_, iq, Ir, Ii, pe

    def stator(self, delta, eq1, ed1, vr, vi) -> Stator:
        """``currents`` plus gradients with respect to LOCAL (for the Jacobian)."""
        s, c, vd, vq, id_, iq, Ir, Ii, pe = self.currents(delta, eq1, ed1, vr, vi)
        ra, xd1, xq1, det = self.ra, self.xd1, self.xq1, self.det
        z, o = np.zeros_like(s), np.ones_like(s)
        dvd = np.stack([vq, z, z, s, -c])
        dvq = np.stack([-vd, z, z, c, s])
        da = np.stack([-vq, z, o, -s, c])
        db = np.stack([vd, o, z, -c, -s])
        did = (ra * da + xq1 * db) / det
        diq = (-xd1 * da + ra * db) / det
        dIr = s * did + c * diq
        dIi = s * diq - c * did
        dIr[0] += id_ * c - iq * s
        dIi[0] += iq * c + id_ * s
        dpe = dvd * id_ + vd * did + dvq * iq + vq * diq + 2 * ra * (id_ * did + iq * diq)
        return Stator(vd, vq, id_, iq, Ir, Ii, pe, did, diq, dIr, dIi, dpe)

    def rhs(self, out, omega, eq1, ed1, pe, id_, iq, pm, vf):
        """Right-hand sides written into ``out`` = (dδ, dω, de'q, de'd) views."""
        dw = omega - 1.0
        np.multiply(dw, self.omega_b, out=out[0])
        np.divide(pm - pe - self.D * dw, self.M, out=out[1])
        np.divide(vf - eq1 - self.kd * id_, self.Td01, out=out[2])
        np.divide(self.kq * iq - ed1, self.Tq01, out=out[3])
