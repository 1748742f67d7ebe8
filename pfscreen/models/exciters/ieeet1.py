"""IEEET1: the 1968 IEEE Type 1 excitation system (rotating DC exciter), PSS/E's model.

DYR record (PSS/E order): ``TR KA TA VRMAX VRMIN KE TE KF TF SWITCH E1 SE(E1) E2 SE(E2)``.
States vm (measured voltage), vr (regulator output), efd (exciter output = EFD), xf
(rate-feedback lag), all pu on the machine's field base:

    TR dvm/dt  = VT - vm                                   (TR = 0: vm = VT)
    VF         = KF/TF (efd - xf),  TF dxf/dt = efd - xf   (rate feedback sKF/(1+sTF) of EFD)
    TA dvr/dt  = KA (VREF + DVREF + VS - vm - VF) - vr     vr in [VRMIN, VRMAX], NON-WINDUP
    TE defd/dt = vr - (KE + SE(efd)) efd                   (TA = 0: vr = clip(KA·err))
    SE(E)      = B (E - A)² / E  for E > A (PSS/E two-point quadratic through
                 (E1, SE(E1)), (E2, SE(E2)); none when either SE is 0)

VS (stabilizer output) is added at the summing point with the reference; DVREF offsets
the reference VREF computed at initialization. The regulator limit is non-windup (the
state is held at VRMAX/VRMIN while its derivative points outward), as in PSS/E's block
diagram and OpenIPSL's PSSE.ES.IEEET1 (a limited lag). PSS/E's rules applied at
initialization (PAGV2 §15.2.4, as OpenIPSL transcribes them): KE = 0 means a
self-excited exciter whose KE is computed so that VR0 = VRMAX/10, i.e.
KE = VRMAX/(10·EFD0) - SE(EFD0); VRMAX = 0 means VRMAX = (KE + SE(E2))·E2 (SE(E2)·E2 when
KE <= 0) and VRMIN = -VRMAX. SWITCH is read and not used (PowerWorld: "not used";
every real record carries 0).

Parameter order from PowerSystems.jl's PSS/E dynamic mapping (IEEET1: 14 values) and
PowerWorld's IEEET1 page; equations from OpenIPSL's verified PSSE.ES.IEEET1.
"""

from __future__ import annotations

from numba import njit

from pfscreen.models.base import Family
from pfscreen.models.exciters._dc_common import (DC_DERIVED, dc_algebraic, dc_check, dc_device, dc_initialize,
                                                  dc_params, dc_rows)

PARAMS = dc_params(False, "TF")
R = dc_rows(PARAMS)
(TR, KA, TA, VRMAX, VRMIN, KE, TE, KF, TF, SWITCH, E1, SE1, E2, SE2,
 VREF, KEF, VRMAXF, VRMINF, SA, SB, VTS, FL0) = range(22)


@njit(cache=True)
def kernel(flags, p, x, u, f, y, zc, mode, Jx, Ju, Yx, Yu):
    for k in range(x.shape[1]):
        # typed switches (bool(), not literals): the same compiled dc_device as the DC16 models
        dc_device(flags, k, x, u, f, y, zc, mode, Jx, Ju, Yx, bool(False),
                  p[TR, k], p[KA, k], p[TA, k], 0.0, 0.0, p[KEF, k], p[TE, k], p[KF, k], p[TF, k],
                  p[VREF, k], p[VRMAXF, k], p[VRMINF, k], bool(False), bool(False), p[SA, k], p[SB, k])


def initialize(p, sig):
    return dc_initialize(p, sig, R, False, False, False)


FAMILY = Family(
    name="IEEET1", role="exciter", params=PARAMS,
    states=("vm", "vr", "efd", "xf"), inputs=("VT", "VS", "DVREF"), outputs=("EFD",),
    derived=DC_DERIVED, n_zc=2, nonwindup=(0, 1), n_modes=2, initialize=initialize, kernel=kernel,
    check=lambda p: dc_check(p, R), algebraic=lambda p: dc_algebraic(p, R, False),
    doc=__doc__, min_params=10,
    source="PSS/E Model Library IEEET1 (via OpenIPSL PSSE.ES.IEEET1, PowerSystems.jl DYR mapping, PowerWorld)")
