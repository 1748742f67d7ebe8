"""EXAC2: IEEE Type AC2 excitation system (1981; high-initial-response alternator-rectifier
with exciter field current feedback and limiter), PSS/E's EXAC2.

DYR record (23 values after ``bus 'EXAC2' id``)::

    TR TB TC KA TA VAMAX VAMIN KB VRMAX VRMIN TE KL KH KF TF KC KD KE VLR E1 SE(E1) E2 SE(E2)

Block diagram as equations (pu; EFD and IFD = XADIFD in the machine's field base)::

    dVC/dt  = (VT - VC)/TR                                   (TR = 0: VC = VT)
    VFE     = KD·IFD + KE·VE + VE·SE(VE)                     exciter field current
    VF      = sKF/(1 + sTF)·VFE                              rate feedback (state xf)
    VIN     = VREF + DVREF + VS - VC - VF
    VLL     = (1 + sTC)/(1 + sTB)·VIN                        (TB = 0: VLL = VIN)
    dVA/dt  = (KA·VLL - VA)/TA,  VA in [VAMIN, VAMAX]  NON-WINDUP  (TA = 0: VA = clip(KA·VLL))
    VH      = KH·VFE                                         exciter field current feedback
    VL      = KL·(VLR - VFE)                                 exciter field current limiter
    VR      = clip(KB·min(VA - VH, VL), VRMIN, VRMAX)        LV gate, then a windup clip
    dVE/dt  = (VR - VFE)/TE,     VE >= 0  NON-WINDUP
    EFD     = VE·FEX(KC·IFD/VE)

States VC, xll, VA, VE, xf. VREF is chosen at initialization; DVREF and VS add to it at
the summing junction. The LV gate's switch (the limiter taking over when VFE exceeds its
reference) is located by a switching function; an operating point where the limiter
already acts (KL·(VLR - VFE0) below VR0/KB) has no equilibrium at the required EFD and
raises InitError. The optional speed multiplier of some PSS/E versions (SPDMLT) is not in
the 23-value record and not modelled.

Limits: VAMAX/VAMIN non-windup on the TA lag and VE >= 0 on the exciter (OPAL-RT's
ePHASORsim EXAC2: ``Lag_NonWindupLimit(VAMAX, VAMIN)``, ``Integrator_NonWindupLimit(VRMIN = 0)``;
IEEE 421.5 AC2A); VRMAX/VRMIN a plain clip after KB (OPAL-RT: ``Limiter``).

Parameter order: PowerSystems.jl's PSS/E DYR mapping (EXAC2: Tr Tb Tc Ka Ta Va_lim(6, 7)
Kb Vr_lim(9, 10) Te Kl Kh Kf Tf Kc Kd Ke V_lr E_sat(20, 22) Se(21, 23)); OPAL-RT's
ePHASORsim EXAC2 (TR TB TC KA TA VAMAX VAMIN KB VRMAX VRMIN TE KL KH KF TF KC KD KE VLR E1
SE_E1 E2 SE_E2). They agree. Implementation: the shared kernel of ``_ac_rotating``; the
parameters are copied into its canonical rows (this family's ``derived`` rows).
"""

from __future__ import annotations

from pfscreen.models.base import Family, Param
from pfscreen.models.exciters import _ac_rotating as acr
from pfscreen.models.exciters._ac_common import SATURATION, params

(TR, TB, TC, KA, TA, VAMAX, VAMIN, KB, VRMAX, VRMIN, TE, KL, KH, KF, TF, KC, KD, KE, VLR,
 E1, SE1, E2, SE2) = range(23)
NPAR = 23
SAT = (E1, SE1, E2, SE2)


def fill(p):
    acr.fill(p, NPAR, {acr.TR: TR, acr.TB: TB, acr.TC: TC, acr.KA: KA, acr.TA: TA,
                       acr.VAMAX: VAMAX, acr.VAMIN: VAMIN, acr.VRMAX: VRMAX, acr.VRMIN: VRMIN,
                       acr.TE: TE, acr.KF: KF, acr.TF: TF, acr.KC: KC, acr.KD: KD, acr.KE: KE,
                       acr.KB: KB, acr.KH: KH, acr.KL: KL, acr.VLR: VLR})


def initialize(p, sig):
    fill(p)
    return acr.initialize(p, sig, "EXAC2", NPAR, SAT, "VA = (1/KB + KH)·VFE", "VAMIN, VAMAX",
                          "VRMIN, VRMAX")


def check(p):
    fill(p)
    return acr.check(p, NPAR, [(VAMIN, VAMAX, "VAMIN", "VAMAX"), (VRMIN, VRMAX, "VRMIN", "VRMAX")], SAT)


_head = acr.ac_params("VAMAX", "VAMIN", "regulator (VA) upper limit, non-windup",
                      "regulator (VA) lower limit, non-windup")
_exc = {q.name: q for q in acr.exciter_params()}

FAMILY = Family(
    name="EXAC2", role="exciter",
    params=_head + (
        Param("KB", "pu", "second-stage regulator gain", positive=True),
        Param("VRMAX", "pu", "exciter input (VR) upper limit"),
        Param("VRMIN", "pu", "exciter input (VR) lower limit"),
        _exc["TE"],
        Param("KL", "pu", "exciter field current limiter gain", nonneg=True),
        Param("KH", "pu", "exciter field current feedback gain", nonneg=True),
        _exc["KF"], _exc["TF"], _exc["KC"], _exc["KD"], _exc["KE"],
        Param("VLR", "pu", "exciter field current limit reference"),
        *params(*SATURATION)),
    states=("VC", "xll", "VA", "VE", "xf"),
    inputs=("VT", "IFD", "VS", "DVREF"), outputs=("EFD",), feedthrough=("IFD",),
    derived=acr.CANON, n_zc=4, kinks=(1, 3), nonwindup=(0, 2), n_modes=2,
    initialize=initialize, kernel=acr.kernel, check=check, algebraic=acr.algebraic,
    doc=__doc__, source="PSS/E Model Library EXAC2 (IEEE 1981 Type AC2); OPAL-RT ePHASORsim EXAC2; "
                        "PowerSystems.jl PSS/E DYR mapping")
