"""Shared pieces of the PSS/E AC-type and static (potential/compound source) exciters:
ESST3A, ESST4B, ESAC1A, EXAC1, EXAC2, EXPIC1, ESAC6A. (Leading underscore: the
registry does not list this module as a model.)

Rectifier regulation (IEEE 421.5 / PSS/E, "FEX = f(IN)"), with IN = KC·IFD/VE::

    FEX = 1                    IN <= 0
          1 - 0.577 IN         0 < IN <= 0.433
          sqrt(0.75 - IN²)     0.433 < IN <= 0.75
          1.732 (1 - IN)       0.75 < IN <= 1
          0                    IN > 1

and EFD = VE·FEX (VE > 0; VE <= 0 gives 0). Its inverse (VE from EFD and IFD) has a
closed form on each segment, so initialization needs no iteration; ``invert_rectifier``
uses it and polishes with one Newton step on the exact equation.

Potential / compound source (ESST3A, ESST4B, EXPIC1), with K_P∠θ_P a complex gain::

    VE = | K_P e^{jθ_P} V_T + j (K_I + K_P e^{jθ_P} X_L) I_T |

V_T, I_T the terminal voltage and the machine's output current, network frame, pu on
MBASE. θ_P is in degrees (PSS/E's THETAP).

Exciter saturation (PSS/E's scaled quadratic, the same as OpenIPSL's ``SE``): S_E(V) =
B (V - A)²/V for V > A, else 0, through the two DYR points (E1, S_E(E1)), (E2, S_E(E2));
the exciters use the product V·S_E(V) = B (V - A)². S_E(E1) = S_E(E2) = 0 means no
saturation; S_E(E1) = 0 < S_E(E2) puts A = E1 (the curve starts at E1).

Jacobians. The kernels carry, for every intermediate signal, its gradient with respect
to (states, inputs) as one row of a small work array ``G`` (columns: the states, then the
inputs) and combine rows with the chain rule (``g_*`` helpers). This keeps the analytic
partials in step with the values they differentiate.

Non-windup PI (IEEE 421.5 Annex E; PSS/E's PI blocks with limits drawn on the block):
y_raw = KP·u + x, y = clip(y_raw, lo, hi), dx/dt = KI·u except while held: held high
when y_raw >= hi and KI·u > 0, held low when y_raw <= lo and KI·u < 0 (then dx/dt = 0).
``pi_zc`` is its switching function: free, the distance of y_raw to the band; held, the
smaller of the inward distance and the raw derivative, so a step ends when the output
leaves the limit either way.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import InitError, Param, limit_fix

# ---------------------------------------------------------------- gradient rows

@njit(inline="always", cache=True)
def g_new(nr, nc):
    """The work array: rows 0..nc-1 the unit vectors of the states and inputs, the rest
    for the signals."""
    G = np.zeros((nr, nc))
    for c in range(nc):
        G[c, c] = 1.0
    return G


# The row operations are compiled once (not inlined: 25 inlined loops per kernel cost
# ~1 s of its compilation); the inlined shims make the row numbers typed (int(), not
# literals, which would compile a copy per call site). Jacobian path only: no run-time cost.

@njit(cache=True)
def _g_fill(G, r, c):
    for j in range(G.shape[1]):
        G[r, j] = 0.0
    if c >= 0:
        G[r, c] = 1.0


@njit(cache=True)
def _g_lin(G, r, a, i, b, l, c, m):
    """Row r = a·row i (+ b·row l if l >= 0) (+ c·row m if m >= 0), in that order."""
    for j in range(G.shape[1]):
        if m >= 0:
            G[r, j] = a * G[i, j] + b * G[l, j] + c * G[m, j]
        elif l >= 0:
            G[r, j] = a * G[i, j] + b * G[l, j]
        else:
            G[r, j] = a * G[i, j]


@njit(cache=True)
def _g_store(G, r, k, s, Ax, Au):
    ns = Ax.shape[2]
    for j in range(ns):
        Ax[k, s, j] = G[r, j]
    for j in range(Au.shape[2]):
        Au[k, s, j] = G[r, ns + j]


@njit(inline="always", cache=True)
def g_seed(G, r, c):
    """Row r = unit vector on column c."""
    _g_fill(G, int(r), int(c))


@njit(inline="always", cache=True)
def g_zero(G, r):
    _g_fill(G, int(r), int(-1))


@njit(inline="always", cache=True)
def g_lin1(G, r, a, i):
    """Row r = a·row i."""
    _g_lin(G, int(r), float(a), int(i), 0.0, int(-1), 0.0, int(-1))


@njit(inline="always", cache=True)
def g_lin2(G, r, a, i, b, l):
    """Row r = a·row i + b·row l."""
    _g_lin(G, int(r), float(a), int(i), float(b), int(l), 0.0, int(-1))


@njit(inline="always", cache=True)
def g_lin3(G, r, a, i, b, l, c, m):
    """Row r = a·row i + b·row l + c·row m."""
    _g_lin(G, int(r), float(a), int(i), float(b), int(l), float(c), int(m))


@njit(inline="always", cache=True)
def lag_res(u, x, t):
    """f of the state of a lag 1/(1 + sT) on u: (u - x)/T, or for T = 0 the algebraic
    residual u - x (the state then tracks its input)."""
    return (u - x) / t if t > 0.0 else u - x


@njit(inline="always", cache=True)
def g_lag(G, r, t, i, s):
    """Row r = the gradient of ``lag_res`` with input row i and state row s."""
    a = 1.0 / t if t > 0.0 else 1.0
    g_lin2(G, r, a, i, -a, s)


@njit(inline="always", cache=True)
def g_store(G, r, k, s, Jx, Ju):
    """Write row r of G as the partials of f[s] of device k (Jx then Ju)."""
    _g_store(G, int(r), int(k), int(s), Jx, Ju)


@njit(inline="always", cache=True)
def g_store_y(G, r, k, o, Yx, Yu):
    """Write row r of G as the partials of output o of device k."""
    _g_store(G, int(r), int(k), int(o), Yx, Yu)


# ---------------------------------------------------------------- nonlinear pieces

@njit(inline="always", cache=True)
def fex(i_n):
    """Rectifier regulation FEX(IN) and its derivative."""
    if i_n <= 0.0:
        return 1.0, 0.0
    if i_n <= 0.433:
        return 1.0 - 0.577 * i_n, -0.577
    if i_n <= 0.75:
        s = np.sqrt(0.75 - i_n * i_n)
        return s, -i_n / s
    if i_n <= 1.0:
        return 1.732 * (1.0 - i_n), -1.732
    return 0.0, 0.0


@njit(inline="always", cache=True)
def rectified(ve, ifd, kc):
    """VE·FEX(KC·IFD/VE) and its partials with respect to VE and IFD; 0 for VE <= 0, with
    the partials there taken from the right (VE only rises from its floor)."""
    if ve <= 0.0:
        return 0.0, (1.0 if kc * ifd <= 0.0 else 0.0), 0.0
    i_n = kc * ifd / ve
    fx, dfx = fex(i_n)
    return ve * fx, fx - dfx * i_n, dfx * kc


@njit(inline="always", cache=True)
def sat_product(v, a, b):
    """V·S_E(V) = B (V - A)² for V > max(A, 0), else 0; and its derivative."""
    if b == 0.0 or v <= a or v <= 0.0:
        return 0.0, 0.0
    d = v - a
    return b * d * d, 2.0 * b * d


@njit(inline="always", cache=True)
def source_ve(kp, cth, sth, ki, xl, vr, vi, ir, ii):
    """VE = |K_P∠θ V + j (K_I + K_P∠θ X_L) I| (cth, sth = cos θ, sin θ) and its partials
    with respect to (vr, vi, ir, ii)."""
    kr, kq = kp * cth, kp * sth
    cr, ci = ki + kr * xl, kq * xl
    re = kr * vr - kq * vi - ci * ir - cr * ii
    im = kr * vi + kq * vr + cr * ir - ci * ii
    ve = np.sqrt(re * re + im * im)
    if ve <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    return (ve, (re * kr + im * kq) / ve, (-re * kq + im * kr) / ve, (-re * ci + im * cr) / ve,
            (-re * cr - im * ci) / ve)


@njit(inline="always", cache=True)
def source_vb(G, jac, r_ve, r_vb, c0, kp, th_deg, ki, xl, kc, vbmax, vtr, vti, itr, iti, ifd):
    """The rectified potential/compound source of ESST3A, ESST4B, EXPIC1: returns
    (VE·FEX, VB = min(VE·FEX, VBMAX)); KP = KI = 0 means no source, VB = 1. With ``jac``,
    rows r_ve, r_vb of G get the gradients of VE and VB; c0 is the column of VTR, the
    inputs being VTR, VTI, VT, ITR, ITI, IFD from there (the three kernels' order)."""
    if kp == 0.0 and ki == 0.0:
        if jac:
            g_zero(G, r_ve)
            g_zero(G, r_vb)
        return 1.0, 1.0
    th = np.deg2rad(th_deg)
    ve, d_vr, d_vi, d_ir, d_ii = source_ve(kp, np.cos(th), np.sin(th), ki, xl, vtr, vti, itr, iti)
    vbr, dvb_ve, dvb_ifd = rectified(ve, ifd, kc)
    capped = vbr > vbmax
    if jac:
        g_lin2(G, r_ve, d_vr, c0, d_vi, c0 + 1)
        g_lin3(G, r_ve, 1.0, r_ve, d_ir, c0 + 3, d_ii, c0 + 4)
        if capped:
            g_zero(G, r_vb)
        else:
            g_lin2(G, r_vb, dvb_ve, r_ve, dvb_ifd, c0 + 5)
    return vbr, (vbmax if capped else vbr)


ST_INPUTS = ("VTR", "VTI", "VT", "ITR", "ITI", "IFD", "VS", "DVREF")     # ESST3A, ESST4B, EXPIC1


@njit(inline="always", cache=True)
def st_inputs(u, k):
    """Device k's inputs in the ``ST_INPUTS`` order."""
    return u[0, k], u[1, k], u[2, k], u[3, k], u[4, k], u[5, k], u[6, k], u[7, k]


@njit(inline="always", cache=True)
def pi_zc(y_raw, raw, lo, hi, mode):
    """Switching function of the non-windup PI (see the module doc)."""
    if mode == 0.0:
        return min(y_raw - lo, hi - y_raw)
    if mode > 0.0:
        return min(raw, y_raw - hi)
    return min(-raw, lo - y_raw)


# ---------------------------------------------------------------- numpy side

def two_point_saturation(e1, s1, e2, s2):
    """(A, B) of V·S_E(V) = B (V - A)² through (E1, S_E(E1)), (E2, S_E(E2)) (arrays)."""
    e1, s1, e2, s2 = (np.asarray(v, float) for v in (e1, s1, e2, s2))
    a = np.zeros(np.broadcast(e1, s1, e2, s2).shape)
    b = np.zeros_like(a)
    with np.errstate(divide="ignore", invalid="ignore"):
        only2 = (s1 == 0) & (s2 > 0)
        a = np.where(only2, e1, a)
        b = np.where(only2, s2 * e2 / (e2 - e1) ** 2, b)
        both = (s1 > 0) & (s2 > 0)
        r = np.sqrt(s2 * e2 / (s1 * e1))
        aa = (e2 - r * e1) / (1.0 - r)
        a = np.where(both, aa, a)
        b = np.where(both, s1 * e1 / (e1 - aa) ** 2, b)
    return a, b


def saturation_problems(p, k, e1, s1, e2, s2):
    """check() rows for a device's saturation data (E1, S_E(E1), E2, S_E(E2) row indices)."""
    E1, S1, E2, S2 = p[e1, k], p[s1, k], p[e2, k], p[s2, k]
    if S1 < 0 or S2 < 0:
        return [(k, "SE_E1", "saturation factors must not be negative")]
    if S1 == 0 and S2 == 0:
        return []
    if not (E1 > 0 and E2 > E1):
        return [(k, "E2", f"saturation points need 0 < E1 < E2, got E1 = {E1:g}, E2 = {E2:g}")]
    if S1 > 0 and not S2 * E2 > S1 * E1:
        return [(k, "SE_E2", f"E2·SE(E2) = {S2 * E2:g} must exceed E1·SE(E1) = {S1 * E1:g} "
                             "(a saturation curve that grows)")]
    return []


def sat_product_np(v, a, b):
    v = np.asarray(v, float)
    d = v - a
    return np.where((b != 0) & (v > a) & (v > 0), b * d * d, 0.0)


def fex_np(i_n):
    i_n = np.asarray(i_n, float)
    out = np.zeros_like(i_n)
    out = np.where(i_n <= 1.0, 1.732 * (1.0 - i_n), out)
    out = np.where(i_n <= 0.75, np.sqrt(np.maximum(0.75 - i_n ** 2, 0.0)), out)
    out = np.where(i_n <= 0.433, 1.0 - 0.577 * i_n, out)
    return np.where(i_n <= 0.0, 1.0, out)


def rectified_np(ve, ifd, kc):
    ve = np.asarray(ve, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = ve * fex_np(kc * ifd / ve)
    return np.where(ve > 0, out, 0.0)


def invert_rectifier(efd, ifd, kc):
    """VE with VE·FEX(KC·IFD/VE) = EFD (EFD > 0): closed form on each FEX segment, the
    consistent one chosen, then one Newton step on the exact equation. NaN where EFD <= 0."""
    efd, ifd, kc = np.broadcast_arrays(*(np.asarray(v, float) for v in (efd, ifd, kc)))
    c = kc * ifd
    cands = (efd,                                            # IN <= 0 (FEX = 1)
             efd + 0.577 * c,                                # 0 < IN <= 0.433
             np.sqrt((efd ** 2 + c ** 2) / 0.75),            # 0.433 < IN <= 0.75
             efd / 1.732 + c)                                # 0.75 < IN <= 1
    bounds = ((-np.inf, 0.0), (0.0, 0.433), (0.433, 0.75), (0.75, 1.0))
    ve = np.full(efd.shape, np.nan)
    for cand, (lo, hi) in zip(cands, bounds):
        with np.errstate(divide="ignore", invalid="ignore"):
            i_n = np.where(cand > 0, c / cand, np.inf)
        ok = np.isnan(ve) & (cand > 0) & (i_n > lo - 1e-12) & (i_n <= hi + 1e-12)
        ve = np.where(ok, cand, ve)
    ve = np.where(efd > 0, ve, np.nan)
    # one Newton step on g(VE) = VE·FEX - EFD (removes the rounding of the segment pick)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = 1e-7 * np.maximum(1.0, np.abs(ve))
        g = rectified_np(ve, ifd, kc) - efd
        dg = (rectified_np(ve + h, ifd, kc) - rectified_np(ve - h, ifd, kc)) / (2 * h)
        ve = np.where(np.isfinite(ve) & (dg > 0), ve - g / dg, ve)
    return ve


def source_ve_np(kp, thetap_deg, ki, xl, vtr, vti, itr, iti):
    kpc = kp * np.exp(1j * np.deg2rad(thetap_deg))
    v = vtr + 1j * vti
    i = itr + 1j * iti
    return np.abs(kpc * v + 1j * (ki + kpc * xl) * i)


def st_start(model, p, sig, rows):
    """The common start of the ESST3A / ESST4B initialization: (Problems, EFD0, VT0, VS0,
    VB0, VM0 = EFD0/VB0), VM0 checked against its limits; ``rows`` = the family's rows of
    (KP, THETAP, KI, XL, KC, VBMAX, VMMIN, VMMAX)."""
    kp, th, ki, xl, kc, vbmax, vmmin, vmmax = (p[r] for r in rows)
    efd, vt = sig["EFD"], sig["VT"]
    vs = sig.get("VS", np.zeros_like(vt))
    pr = Problems(model)
    vb = available_vb(pr, sig, kp, th, ki, xl, kc, vbmax)
    vm = efd / vb
    pr.outside("VM = EFD/VB", vm, vmmin, vmmax, "VMMIN, VMMAX")
    return pr, efd, vt, vs, vb, vm


def available_vb(pr, sig, kp, thetap, ki, xl, kc, vbmax=np.inf):
    """VB at the operating point (numpy side of ``source_vb``); devices without any
    (VB <= 0) are recorded in ``pr`` and get VB = 1 so the caller can go on."""
    ve = source_ve_np(kp, thetap, ki, xl, sig["VTR"], sig["VTI"], sig["ITR"], sig["ITI"])
    vb = np.where((kp != 0) | (ki != 0), np.minimum(rectified_np(ve, sig["IFD"], kc), vbmax), 1.0)
    pr.where(~(vb > 0), lambda k: f"the rectifier's available voltage VB = {vb[k]:.5g} pu at the "
                                  f"operating point (VE = {ve[k]:.5g}): no field voltage available")
    return np.where(vb > 0, vb, 1.0)


class Problems:
    """Collects the InitError messages of a family's devices."""

    def __init__(self, model: str):
        self.model = model
        self.rows: dict[int, str] = {}
        self.fixes: dict[int, dict] = {}

    def where(self, bad, message, fix=None):
        """Record message(k) (and the fix(k) that would remove it) for every device k where
        ``bad`` holds (first message kept)."""
        for k in np.flatnonzero(np.asarray(bad, bool)):
            if int(k) not in self.rows:
                self.rows[int(k)] = f"{self.model}: {message(int(k))}"
                self.fixes[int(k)] = fix(int(k)) if fix else {}

    def outside(self, name, v, lo, hi, what, fix=None):
        """Devices whose initial ``name`` = v lies outside [lo, hi] (a limit violated at t = 0);
        ``fix(k)`` overrides the default widening of the parameters named in ``what``."""
        tol = 1e-9 * np.maximum(1.0, np.abs(v))
        self.where(~((v >= lo - tol) & (v <= hi + tol)),
                   lambda k: f"the operating point needs {name} = {v[k]:.5g} pu, outside "
                             f"[{lo[k]:.5g}, {hi[k]:.5g}] ({what}): the exciter cannot deliver "
                             f"the required EFD within its limits",
                   fix or (lambda k: limit_fix(v[k], lo[k], hi[k], what)))

    def raise_if_any(self):
        if self.rows:
            raise InitError([(k, m, self.fixes[k]) for k, m in sorted(self.rows.items())])


def order_problems(p, pairs):
    """check() rows for (lo row, hi row, lo name, hi name) pairs that must satisfy lo < hi."""
    out = []
    for k in range(p.shape[1]):
        for lo, hi, nlo, nhi in pairs:
            if not p[lo, k] < p[hi, k]:
                out.append((k, nlo, f"{nlo} = {p[lo, k]:g} must be below {nhi} = {p[hi, k]:g}"))
    return out


# ---------------------------------------------------------------- parameters

_COMMON = {q.name: q for q in (
    Param("TR", "s", "voltage-transducer time constant (0: none)", nonneg=True),
    Param("KC", "pu", "rectifier loading factor (commutating reactance)", nonneg=True),
    Param("KD", "pu", "demagnetizing factor (exciter armature reaction)", nonneg=True),
    Param("KE", "pu", "exciter field resistance constant"),
    Param("KF", "pu", "rate-feedback gain", nonneg=True),
    Param("KP", "pu", "potential circuit gain K_P", nonneg=True),
    Param("KI", "pu", "compound circuit (current) gain K_I", nonneg=True),
    Param("XL", "pu", "reactance of the potential source", nonneg=True),
    Param("THETAP", "deg", "potential circuit phase angle θ_P"),
    Param("VBMAX", "pu", "maximum available exciter voltage"),
    Param("E1", "pu", "exciter voltage of the first saturation point", nonneg=True),
    Param("SE_E1", "pu", "saturation factor SE(E1)", nonneg=True),
    Param("E2", "pu", "exciter voltage of the second saturation point", nonneg=True),
    Param("SE_E2", "pu", "saturation factor SE(E2)", nonneg=True))}
SATURATION = ("E1", "SE_E1", "E2", "SE_E2")


def params(*items):
    """A family's parameter tuple: names of the common parameters above, or Params."""
    return tuple(_COMMON[q] if isinstance(q, str) else q for q in items)
