"""Small compiled building blocks shared by the model kernels (inlined by numba).

Limits follow one convention everywhere. A *non-windup* limit on a state x (the state
itself is held at the limit, as in the IEEE 421.5 / PSS/E block diagrams) keeps a mode
per device: 0 free, +1 held at the upper limit, -1 held at the lower. At each step start
(``UPDATE``) ``nonwindup_mode`` re-decides it from the raw derivative; while held, the
applied derivative is 0. Its switching function ``nonwindup_zc`` changes sign exactly
when the mode must change: leaving [lo, hi] while free, the raw derivative turning
inward while held, so the integrator ends the step there. A *windup* limit (an output
clipped while the state runs on) is ``clip`` with the switching function
``band_zc(v, lo, hi)`` (positive inside the band).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(inline="always", cache=True)
def nonwindup_mode(x, raw, lo, hi):
    """The mode of a non-windup limited state at a step start: +1 held high, -1 held
    low, 0 free."""
    if x >= hi and raw > 0.0:
        return 1.0
    if x <= lo and raw < 0.0:
        return -1.0
    return 0.0


@njit(inline="always", cache=True)
def nonwindup_zc(x, raw, lo, hi, mode):
    """Switching function of a non-windup limit (see the module doc)."""
    if mode == 0.0:
        return min(x - lo, hi - x)
    return raw * mode


@njit(inline="always", cache=True)
def band_zc(v, lo, hi):
    """Positive while lo < v < hi, negative outside: locates a windup clip."""
    return min(v - lo, hi - v)


@njit(inline="always", cache=True)
def clip(v, lo, hi):
    return lo if v < lo else (hi if v > hi else v)


@njit(inline="always", cache=True)
def inside(v, lo, hi):
    """1.0 where a clip passes v through (its derivative), else 0.0."""
    return 1.0 if lo < v < hi else 0.0


@njit(inline="always", cache=True)
def quadratic_saturation(psi, a, b):
    """PSS/E quadratic saturation: Se(ψ) = B (ψ - A)² / ψ for ψ > A, else 0, and
    dSe/dψ. A, B come from ``quadratic_saturation_coefficients``."""
    if psi <= a or b == 0.0:
        return 0.0, 0.0
    d = psi - a
    se = b * d * d / psi
    return se, b * d * (psi + a) / (psi * psi)


def quadratic_saturation_coefficients(s10, s12):
    """(A, B) of PSS/E's quadratic saturation through Se(1.0) = s10 and Se(1.2) = s12
    (Se(ψ) = B (ψ - A)²/ψ for ψ > A). Arrays or scalars.

    No saturation (A = B = 0) unless both s10 > 0 and s12 > 0: a zero in either point
    switches saturation off, as OpenIPSL's ``SE`` and PowerSystems.jl's
    ``get_quadratic_saturation`` do. The curve exists only if 1.2·s12 > s10 (otherwise
    A >= 1 and Se(1.0) could not be s10): such data give NaN coefficients, and the
    family's ``check`` must refuse them (``quadratic_saturation_valid``).
    """
    s10 = np.asarray(s10, float)
    s12 = np.asarray(s12, float)
    a = np.zeros_like(s10)
    b = np.zeros_like(s10)
    on = (s10 > 0) & (s12 > 0)
    ok = on & (1.2 * s12 > s10)
    # 1.2·s12 = B (1.2 - A)², s10 = B (1 - A)²  ->  r = sqrt(1.2 s12 / s10) = (1.2 - A)/(1 - A)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.sqrt(1.2 * s12 / s10)
        aa = (1.2 - r) / (1.0 - r)
        bb = s10 / (1.0 - aa) ** 2
    a[ok] = aa[ok]
    b[ok] = bb[ok]
    a[on & ~ok] = np.nan
    b[on & ~ok] = np.nan
    return a, b


def quadratic_saturation_valid(s10, s12):
    """True where (s10, s12) define a PSS/E quadratic saturation curve (or none): both
    non-negative, and 1.2·s12 > s10 when both are positive."""
    s10 = np.asarray(s10, float)
    s12 = np.asarray(s12, float)
    on = (s10 > 0) & (s12 > 0)
    return (s10 >= 0) & (s12 >= 0) & (~on | (1.2 * s12 > s10))


@njit(inline="always", cache=True)
def lag_f(x, u, T):
    """dx/dt of the lag 1/(1 + sT) on input u (T > 0)."""
    return (u - x) / T


@njit(inline="always", cache=True)
def leadlag(x, u, Ta, Tb):
    """Lead-lag (1 + s Ta)/(1 + s Tb) realized with state x (dx/dt = (u - x)/Tb), Tb > 0:
    returns (output, dx/dt, ∂out/∂x, ∂out/∂u)."""
    r = Ta / Tb
    return x + r * (u - x), (u - x) / Tb, 1.0 - r, r


# Row operations on gradient vectors. Array-to-array slice assignment (``g[:] = a * h``)
# costs 0.2-0.8 s of compilation per site (numba builds a shape-mismatch error path each
# time) and array expressions allocate; these loops compute the same numbers.

@njit(inline="always", cache=True)
def vcopy(dst, src):
    """dst[:] = src"""
    for j in range(src.shape[0]):
        dst[j] = src[j]


@njit(inline="always", cache=True)
def vscale(dst, a, src):
    """dst[:] = a * src"""
    for j in range(src.shape[0]):
        dst[j] = a * src[j]


@njit(inline="always", cache=True)
def vdiv(dst, src, a):
    """dst[:] = src / a"""
    for j in range(src.shape[0]):
        dst[j] = src[j] / a


@njit(inline="always", cache=True)
def vneg(dst, src):
    """dst[:] = -src"""
    for j in range(src.shape[0]):
        dst[j] = -src[j]


@njit(inline="always", cache=True)
def vadd(dst, src):
    """dst += src"""
    for j in range(src.shape[0]):
        dst[j] += src[j]
