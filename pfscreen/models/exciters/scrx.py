"""SCRX: bus-fed or solid-fed static exciter, PSS/E's model.

DYR record (PSS/E order): ``TA/TB TB K TE EMIN EMAX CSWITCH rc/rfd``. States xll
(lead-lag), xe (limited exciter lag), pu on the machine's field base:

    err       = VREF + DVREF + VS - VT
    w         = (1 + s TA)/(1 + s TB) err,  TA = (TA/TB)·TB      (TB = 0: w = err)
    TE dxe/dt = K w - xe,   xe in [EMIN, EMAX], NON-WINDUP       (TE = 0: xe = clip(K w))
    E         = xe·VT (CSWITCH = 0, bus fed)  or  xe (CSWITCH = 1, solid fed)
    EFD       = E                 if IFD >= 0 or rc/rfd = 0
              = -rc/rfd · IFD     if IFD < 0 and rc/rfd > 0      (negative current logic)

The limits act on the TE lag (before the VT multiplier), non-windup as in SEXS. The
negative-current logic: with rc/rfd > 0 the bridge cannot carry negative field current
and the field discharges through the resistor rc, so EFD = -(rc/rfd)·IFD while IFD < 0
(OpenIPSL's NegCurLogic); rc/rfd = 0 means an exciter capable of negative field current
(PowerWorld's SCRX page: "Rc_Rfd: equal 0 for exciter negative field capability";
Dynawo's SCRX likewise passes E through when rc/rfd = 0) -- OpenIPSL's NegCurLogic
instead puts EFD = 0 for IFD < 0 when rc/rfd = 0; we follow PowerWorld and Dynawo. IFD
is XADIFD (exciter base). EFD depends directly on VT (bus fed) and IFD. The switching
function on IFD's sign is active only for rc/rfd > 0.

Parameter order from PowerSystems.jl's PSS/E dynamic mapping (SCRX: TA/TB, TB, K, TE,
(EMIN, EMAX), CSWITCH, rc/rfd), OpenIPSL's PSSE.ES.SCRX and PowerWorld; PSID's PSS/E
test records ThreeBus_SCRX_withSwitch.dyr / _withRcRfd.dyr use the same layout.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.base import Family, InitError, Param
from pfscreen.models.exciters import sexs
from pfscreen.models.exciters._dc_common import exc_signals, st_sexs_device

TA_TB, TB, K, TE, EMIN, EMAX, CSWITCH, RC_RFD, VREF = range(9)
assert (TA_TB, TB, K, TE, EMIN, EMAX) == (sexs.TA_TB, sexs.TB, sexs.K, sexs.TE, sexs.EMIN, sexs.EMAX)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    for k in range(x.shape[1]):
        st_sexs_device(flags, k, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu,
                       p[TA_TB, k], p[TB, k], p[K, k], p[TE, k], p[EMIN, k], p[EMAX, k], p[VREF, k],
                       True, p[CSWITCH, k], p[RC_RFD, k])


def initialize(p, sig):
    efd0, vt, ifd0, _vs0 = exc_signals(sig)
    bad = np.flatnonzero((p[RC_RFD] > 0) & (ifd0 < 0))
    if len(bad):
        raise InitError([(int(k), f"negative initial field current IFD0 = {ifd0[k]:.4g} with rc/rfd > 0: the "
                                   "negative-current logic holds EFD at -(rc/rfd)·IFD, no regulated equilibrium")
                         for k in bad])
    p[VREF] = 0.0
    sexs_p = p[[TA_TB, TB, K, TE, EMIN, EMAX, VREF]]
    e0 = np.where(p[CSWITCH] == 0, efd0 / vt, efd0)
    x0 = sexs.sexs_states(sexs_p, sig, e0)
    p[VREF] = sexs_p[sexs.VREF]
    return x0, {}


def check(p):
    out = sexs.check(p[[TA_TB, TB, K, TE, EMIN, EMAX]])
    out += [(k, "CSWITCH", f"CSWITCH must be 0 (bus fed) or 1 (solid fed), got {p[CSWITCH, k]:g}")
            for k in range(p.shape[1]) if p[CSWITCH, k] not in (0.0, 1.0)]
    out += [(k, "rc_rfd", f"rc/rfd must not be negative, got {p[RC_RFD, k]:g}")
            for k in range(p.shape[1]) if p[RC_RFD, k] < 0]
    return out


FAMILY = Family(
    name="SCRX", role="exciter",
    params=sexs.FAMILY.params + (
        Param("CSWITCH", "-", "0: bus fed (output times VT), 1: solid fed", default=0.0, integer=True),
        Param("rc_rfd", "-", "rc/rfd, field discharge to field resistance ratio (0: negative field "
                             "current capability)", default=0.0, nonneg=True)),
    states=("xll", "xe"), inputs=("VT", "VS", "DVREF", "IFD"), outputs=("EFD",), derived=("vref",),
    feedthrough=("VT", "IFD"), n_zc=2, nonwindup=(0,), n_modes=1, initialize=initialize, kernel=kernel, check=check,
    algebraic=sexs.algebraic, doc=__doc__,
    source="PSS/E Model Library SCRX (via OpenIPSL PSSE.ES.SCRX, Dynawo SCRX, PowerSystems.jl, PowerWorld)")
