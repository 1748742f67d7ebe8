"""Branch two-ports, the bus admittance matrix and branch flows of a case.

Per unit on the system base. Every branch is a π model between two ideal
transformers (``case.model.Branch`` gives the formulas); the two-port convention is

    I_f = Yff V_f + Yft V_t,        I_t = Ytf V_f + Ytt V_t

with currents entering the branch. Out-of-service branches keep their two-port (so an
event can close them) but contribute nothing while open.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from pfscreen.case.model import Case


@dataclass
class Branches:
    """Two-ports of every branch of a case, in case order (open ones included)."""
    f: np.ndarray              # from-bus index
    t: np.ndarray              # to-bus index
    Yff: np.ndarray
    Yft: np.ndarray
    Ytf: np.ndarray
    Ytt: np.ndarray
    in_service: np.ndarray     # bool, as the case has it
    names: list[str]

    def __len__(self):
        return len(self.f)

    def flows(self, V: np.ndarray, status: np.ndarray | None = None):
        """Complex power entering each branch at its from and to ends, ``(Sf, St)``, pu.
        ``V`` may carry leading dimensions (..., nbus); open branches carry zero."""
        Vf, Vt = V[..., self.f], V[..., self.t]
        Sf = Vf * np.conj(self.Yff * Vf + self.Yft * Vt)
        St = Vt * np.conj(self.Ytf * Vf + self.Ytt * Vt)
        on = self.in_service if status is None else status
        return Sf * on, St * on


def branches(case: Case) -> Branches:
    idx = case.bus_index()
    br = case.branches
    n = len(br)
    f = np.fromiter((idx[b.from_bus] for b in br), dtype=np.intp, count=n)
    t = np.fromiter((idx[b.to_bus] for b in br), dtype=np.intp, count=n)
    z = np.array([complex(b.r, b.x) for b in br], dtype=complex)
    ys = 1.0 / z if n else np.zeros(0, complex)
    a = np.array([b.tap * np.exp(1j * np.deg2rad(b.shift_deg)) for b in br], dtype=complex)
    c = np.array([b.tap_to * np.exp(1j * np.deg2rad(b.shift_to_deg)) for b in br], dtype=complex)
    yf = np.array([complex(b.g_from, b.b / 2 + b.b_from) for b in br], dtype=complex)
    yt = np.array([complex(b.g_to, b.b / 2 + b.b_to) for b in br], dtype=complex)
    ym = np.array([complex(b.g_mag, b.b_mag) for b in br], dtype=complex)
    Yff = (ys + yf) / np.abs(a) ** 2 + ym
    Yft = -ys / (np.conj(a) * c)
    Ytf = -ys / (a * np.conj(c))
    Ytt = (ys + yt) / np.abs(c) ** 2
    on = np.array([b.in_service for b in br], dtype=bool)
    return Branches(f, t, Yff, Yft, Ytf, Ytt, on, [b.name for b in br])


def shunt_admittance(case: Case) -> np.ndarray:
    """Per bus, the sum of in-service fixed (and frozen switched) shunts, pu."""
    idx = case.bus_index()
    y = np.zeros(len(case.buses), complex)
    for s in case.shunts:
        if s.in_service:
            y[idx[s.bus]] += complex(s.g, s.b)
    return y


def ybus(br: Branches, nbus: int, status: np.ndarray | None = None,
         shunt: np.ndarray | None = None) -> sp.csr_matrix:
    """Sparse bus admittance matrix of the branches in service (``status`` overrides the
    case's), plus an optional diagonal shunt per bus."""
    on = br.in_service if status is None else np.asarray(status, bool)
    f, t = br.f[on], br.t[on]
    rows = np.concatenate([f, f, t, t])
    cols = np.concatenate([f, t, f, t])
    vals = np.concatenate([br.Yff[on], br.Yft[on], br.Ytf[on], br.Ytt[on]])
    Y = sp.coo_matrix((vals, (rows, cols)), shape=(nbus, nbus)).tocsr()
    if shunt is not None:
        Y = Y + sp.diags(shunt)
    return Y.tocsr()


def faulted_two_port(b, at: float, y_fault: complex) -> tuple[complex, complex, complex, complex]:
    """The two-port (Yff, Yft, Ytf, Ytt) of branch ``b`` (a ``case.model.Branch``) with a
    fault shunt ``y_fault`` (pu) on its series part at fraction ``at`` of the way from
    its from end (0: at the from end, on the line side of the breaker; 1: at the to end).

    The line is split at the fault into two π sections (series impedance and charging
    in proportion, ``at`` and 1 − ``at``; the end shunts stay at the ends), and the fault
    node is eliminated exactly (Kron): while the fault is on, the branch is still a
    two-port between its own buses, so the network's sparsity pattern does not change.
    The ratios and the magnetizing admittance apply as in the unfaulted branch."""
    z = complex(b.r, b.x)
    jb = 1j * b.b
    ef, et = complex(b.g_from, b.b_from), complex(b.g_to, b.b_to)
    if at <= 0.0:
        ys = 1.0 / z
        l00, l01, l11 = ef + jb / 2 + ys + y_fault, -ys, et + jb / 2 + ys
    elif at >= 1.0:
        ys = 1.0 / z
        l00, l01, l11 = ef + jb / 2 + ys, -ys, et + jb / 2 + ys + y_fault
    else:
        y1, y2 = 1.0 / (z * at), 1.0 / (z * (1.0 - at))
        c1, c2 = jb * at / 2, jb * (1.0 - at) / 2
        d = y1 + c1 + y2 + c2 + y_fault
        l00 = ef + c1 + y1 - y1 * y1 / d
        l11 = et + c2 + y2 - y2 * y2 / d
        l01 = -y1 * y2 / d
    a = b.tap * np.exp(1j * np.deg2rad(b.shift_deg))
    c = b.tap_to * np.exp(1j * np.deg2rad(b.shift_to_deg))
    ym = complex(b.g_mag, b.b_mag)
    return (complex(l00 / abs(a) ** 2 + ym), complex(l01 / (np.conj(a) * c)), complex(l01 / (a * np.conj(c))),
            complex(l11 / abs(c) ** 2))


def one_end_shunt(yff: complex, yft: complex, ytf: complex, ytt: complex, closed_end: int) -> complex:
    """A branch open at one end seen from the other (``closed_end`` 0: from, 1: to): no
    current enters at the open end, so the branch is the shunt left by eliminating that
    end's node (its charging, or a fault along it, still fed from the closed end)."""
    if closed_end == 0:
        return yff - yft * ytf / ytt
    return ytt - ytf * yft / yff
