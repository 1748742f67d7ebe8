"""Helpers for the machine tests: a tiny DYR record splitter (the real DYR reader lives
elsewhere) and PSS/E's three-bus reference system (``/work/shared/reference/psse``:
ThreeBusMulti, bus 101 an infinite bus GENCLS H = 0 behind ZSORCE j1e-5, bus 102 the
machine under test, bus 103 a 250 MW + 30 Mvar load converted to constant admittance)
solved with any machine family through the family's own kernel."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from pfscreen.models import registry, testing
from pfscreen.models.base import F, Y
from tests.shared_data import PSSE_CASES, PSSE_REFERENCE

CASES = PSSE_CASES
REFERENCE = PSSE_REFERENCE


def dyr_records(path, model=None):
    """[(bus, model, id, [floats])] of a DYR file: a record ends at '/', the rest of that
    line is a comment; fields are whitespace (or comma) separated, the id may be quoted;
    lines starting with '@' or '//' are comments."""
    out, buf = [], []

    def flush():
        try:
            tok = shlex.split(" ".join(buf).replace(",", " "))
        except ValueError:
            return
        if len(tok) < 3 or not re.fullmatch(r"\d+", tok[0]):
            return
        name = tok[1].strip().upper()
        if model is not None and name != model:
            return
        try:
            vals = [float(v) for v in tok[3:]]
        except ValueError:
            return
        out.append((int(tok[0]), name, tok[2].strip(), vals))

    for line in Path(path).read_text(errors="replace").splitlines():
        if line.lstrip().startswith(("@", "//")):
            continue
        if "/" in line:
            buf.append(line.split("/", 1)[0])
            flush()
            buf = []
        else:
            buf.append(line)
    return out


def records(fam, path, limit=None):
    """The family's parameter dicts from the DYR records of its model in ``path``."""
    out = []
    for bus, _, gid, vals in dyr_records(path, fam.name):
        out.append(dict(zip(fam.param_names, vals[:len(fam.params)])))
    return out[:limit]


def reference_csv(path):
    """(t, ANGL) of a PSS/E reference CSV, the repeated pre-event row dropped."""
    d = np.loadtxt(path, delimiter=",")
    t, a = d[:, 0], d[:, 1]
    keep = np.r_[True, np.diff(t) > 0]
    return t[keep], a[keep]


class SmallNet:
    """A few-bus PSS/E reference system: bus 0 the slack, an infinite bus (GENCLS H = 0
    behind ZSORCE j1e-5, as in the PSS/E cases); the machine under test (``fam``, its
    ZSORCE X = ``x_source`` on MBASE 100) at PV bus 1 with (P, V); loads (P, Q at bus
    2...) solved as constant power, then converted to constant admittance; ``lines`` are
    (from, to, r, x); ``run`` trips line ``trip`` at ``t_trip``. The network is solved with
    the machines' Norton equivalents read off their own kernels."""

    def __init__(self, fam, record, v_slack, p_gen, v_gen, lines, loads=(), trip=0, x_source=0.25):
        self.fam, self.lines, self.trip = fam, list(lines), trip
        self.nb = 2 + len(loads)
        self.gen = testing.Kernel(fam, [record], unit={"r_source": 0.0, "x_source": x_source})
        self.inf = testing.Kernel(registry.family("GENCLS"), [{"H": 0.0, "D": 0.0}],
                                  unit={"r_source": 0.0, "x_source": 1e-5})
        self.V = self._power_flow(v_slack, p_gen, v_gen, list(loads))
        self.yload = np.zeros(self.nb, complex)
        for b, (pl, ql) in enumerate(loads, start=2):
            self.yload[b] = (pl - 1j * ql) / abs(self.V[b]) ** 2
        I = self._ybus(True) @ self.V + self.yload * self.V
        self.x_inf, e = self.inf.initialize(self._sig(0, I[0]))
        self.x_gen, self.extra = self.gen.initialize(self._sig(1, I[1]))
        self.u_gen = {"EFD": self.extra["EFD"], "PM": self.extra["PM"]}
        self.u_inf = {"PM": e["PM"]}
        self.pm_hook = None          # (omega) -> PM fed to the machine, to emulate other swing conventions
        self.efd_hook = None         # (states) -> EFD fed to the machine, to emulate other saturation forms

    def _sig(self, b, I):
        return {"VTR": self.V[b].real, "VTI": self.V[b].imag, "ITR": I.real, "ITI": I.imag}

    def _ybus(self, with_trip):
        Y = np.zeros((self.nb, self.nb), complex)
        for i, (a, b, r, x) in enumerate(self.lines):
            if i == self.trip and not with_trip:
                continue
            y = 1.0 / (r + 1j * x)
            Y[a, a] += y
            Y[b, b] += y
            Y[a, b] -= y
            Y[b, a] -= y
        return Y

    def _power_flow(self, v_slack, p_gen, v_gen, loads):
        Y = self._ybus(True)
        nb = self.nb
        v = np.r_[v_slack, v_gen, np.ones(nb - 2)]
        th = np.zeros(nb)

        def mismatch(v, th):
            V = v * np.exp(1j * th)
            S = V * np.conj(Y @ V)
            m = [S[1].real - p_gen]
            for b, (pl, ql) in enumerate(loads, start=2):
                m += [S[b].real + pl, S[b].imag + ql]
            return np.array(m)

        def unpack(z):
            vv, tt = v.copy(), th.copy()
            tt[1] = z[0]
            for i in range(nb - 2):
                tt[2 + i], vv[2 + i] = z[1 + 2 * i], z[2 + 2 * i]
            return vv, tt

        z = np.r_[0.0, np.ravel([[0.0, 1.0]] * (nb - 2))]
        for _ in range(40):
            m = mismatch(*unpack(z))
            if np.max(np.abs(m)) < 1e-13:
                break
            J = np.empty((len(z), len(z)))
            for j in range(len(z)):
                dz = z.copy()
                dz[j] += 1e-7
                J[:, j] = (mismatch(*unpack(dz)) - m) / 1e-7
            z = z - np.linalg.solve(J, m)
        v, th = unpack(z)
        return v * np.exp(1j * th)

    def _call(self, k, flags, x, u):
        for a in (k.Jx, k.Ju, k.Yx, k.Yu):
            a[:] = 0.0
        k.fam.kernel(flags, k.p, x, u, k.f, k.y, k.zc, k.mode, k.Jx, k.Ju, k.Yx, k.Yu)

    def _norton(self, k, x, u):
        """Norton source current and admittance of a machine, I(V) = Is - Ys V, read off
        the kernel at V = 0 and V = 1 (its current is affine in V)."""
        u[0, 0], u[1, 0] = 0.0, 0.0
        self._call(k, Y, x, u)
        Is = k.y[0, 0] + 1j * k.y[1, 0]
        u[0, 0] = 1.0
        self._call(k, Y, x, u)
        return Is, Is - (k.y[0, 0] + 1j * k.y[1, 0])

    def _rhs(self, t, z, Yn):
        xg = np.ascontiguousarray(z[2:].reshape(-1, 1))
        ug = self._ug
        if self.pm_hook is not None:
            ug[self.fam.inputs.index("PM"), 0] = self.pm_hook(xg[1, 0])
        if self.efd_hook is not None:
            ug[self.fam.inputs.index("EFD"), 0] = self.efd_hook(xg[:, 0])
        Ig, Yg = self._norton(self.gen, xg, ug)
        A = Yn + np.diag(self.yload)
        A[0, 0] += self._Yi
        A[1, 1] += Yg
        rhs = np.zeros(self.nb, complex)
        rhs[0], rhs[1] = self._Ii, Ig
        V = np.linalg.solve(A, rhs)
        ug[0, 0], ug[1, 0] = V[1].real, V[1].imag
        self._call(self.gen, Y | F, xg, ug)
        return np.r_[0.0, 0.0, self.gen.f[:, 0]]          # the infinite bus (H = 0) does not move

    def run(self, t_end=20.0, t_trip=1.0, dt=0.005, rtol=1e-8):
        """Times and rotor angle of the machine (degrees), like PSS/E's ANGL channel."""
        ui = self.inf.inputs({"VTR": 0.0, "VTI": 0.0, **self.u_inf})
        self._Ii, self._Yi = self._norton(self.inf, self.x_inf, ui)
        self._ug = self.gen.inputs({"VTR": 0.0, "VTI": 0.0, **self.u_gen})
        z0 = np.r_[self.x_inf[:, 0], self.x_gen[:, 0]]
        ts, angles = [], []
        for (a, b, with_trip) in ((0.0, t_trip, True), (t_trip, t_end, False)):
            te = np.arange(a, b + 1e-9, dt)
            sol = solve_ivp(self._rhs, (a, b), z0, t_eval=te, args=(self._ybus(with_trip),),
                            method="DOP853", rtol=rtol, atol=rtol * 0.1)
            ts.append(sol.t)
            angles.append(np.rad2deg(sol.y[2]))
            z0 = sol.y[:, -1]
        return np.concatenate(ts), np.concatenate(angles)


def three_bus(fam, record, x_source=0.25):
    """PSS/E's ThreeBusMulti: 101 slack 1.05 pu, 102 the machine (100 MW at 1.02 pu),
    103 a 250 MW + 30 Mvar load; lines 101-102 (tripped), 101-103, 102-103, r 0.01 x 0.12."""
    return SmallNet(fam, record, 1.05, 1.0, 1.02, [(0, 1, 0.01, 0.12), (0, 2, 0.01, 0.12), (1, 2, 0.01, 0.12)],
                    loads=[(2.5, 0.3)], trip=0, x_source=x_source)


def omib(fam, record, x_source=0.2995):
    """PSS/E's OMIB (Test01): 101 slack 1.05 pu, 102 the machine (50 MW at 1.04 pu), two
    circuits x = 0.1; one is tripped."""
    return SmallNet(fam, record, 1.05, 0.5, 1.04, [(0, 1, 0.0, 0.1), (0, 1, 0.0, 0.1)], trip=0, x_source=x_source)
