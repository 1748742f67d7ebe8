"""EXAC1: IEEE Type AC1 excitation system (1981), PSS/E's EXAC1.

DYR record (17 values after ``bus 'EXAC1' id``)::

    TR TB TC KA TA VRMAX VRMIN TE KF TF KC KD KE E1 SE(E1) E2 SE(E2)

Block diagram as equations (pu; EFD and IFD = XADIFD in the machine's field base)::

    dVC/dt  = (VT - VC)/TR                                   (TR = 0: VC = VT)
    VFE     = KD·IFD + KE·VE + VE·SE(VE)
    VF      = sKF/(1 + sTF) · VFE
    VIN     = VREF + DVREF + VS - VC - VF
    VLL     = (1 + sTC)/(1 + sTB) · VIN                      (TB = 0: VLL = VIN)
    dVR/dt  = (KA·VLL - VR)/TA,  VR in [VRMIN, VRMAX]  NON-WINDUP  (TA = 0: VR = clip(KA·VLL))
    dVE/dt  = (VR - VFE)/TE,     VE >= 0  NON-WINDUP
    EFD     = VE·FEX(KC·IFD/VE)

States: VC, xll, VR, VE, xf. It is ESAC1A without the separate VA/VR stages: the
regulator output itself is the non-windup limited VR. Implementation: the shared kernel
of ``_ac_rotating`` with KB = 1, KH = 0, the LV gate and the static VR clip open (±1e30);
the parameters are copied into its canonical rows at initialization. VREF is chosen at
initialization; DVREF and VS add to it at the summing junction.

Limits: VRMAX/VRMIN non-windup on the TA lag; VE >= 0 non-windup on the exciter
integrator (PowerSimulationsDynamics' EXAC1: ``low_pass_nonwindup`` on Vr2 and
``integrator_nonwindup(..., 0.0, Inf)`` on Ve; OPAL-RT's EXAC1: ``Lag_NonWindupLimit`` and
``Integrator_NonWindupLimit(VRMIN = 0)``).

Parameter order: PowerSystems.jl's PSS/E DYR mapping (EXAC1: Tr Tb Tc Ka Ta
Vr_lim(6, 7) Te Kf Tf Kc Kd Ke E_sat(14, 16) Se(15, 17)); OPAL-RT's ePHASORsim Modelica
EXAC1 (TR TB TC KA TA VRMAX VRMIN TE KF TF KC KD KE E1 SE_E1 E2 SE_E2). They agree.
"""

from __future__ import annotations

from pfscreen.models.base import Family
from pfscreen.models.exciters import _ac_rotating as acr

TR, TB, TC, KA, TA, VRMAX, VRMIN, TE, KF, TF, KC, KD, KE, E1, SE1, E2, SE2 = range(17)
NPAR = 17
SAT = (E1, SE1, E2, SE2)


def fill(p):
    acr.fill(p, NPAR, {acr.TR: TR, acr.TB: TB, acr.TC: TC, acr.KA: KA, acr.TA: TA,
                       acr.VAMAX: VRMAX, acr.VAMIN: VRMIN, acr.TE: TE, acr.KF: KF, acr.TF: TF,
                       acr.KC: KC, acr.KD: KD, acr.KE: KE},
             {acr.VRMAX: acr.OPEN, acr.VRMIN: -acr.OPEN, acr.KB: 1.0, acr.KH: 0.0, acr.KL: 1.0,
              acr.VLR: acr.OPEN})


def initialize(p, sig):
    fill(p)
    return acr.initialize(p, sig, "EXAC1", NPAR, SAT, "VR = VFE", "VRMIN, VRMAX", None)


def check(p):
    fill(p)
    return acr.check(p, NPAR, [(VRMIN, VRMAX, "VRMIN", "VRMAX")], SAT)


FAMILY = Family(
    name="EXAC1", role="exciter",
    params=acr.ac_params("VRMAX", "VRMIN", "regulator output upper limit, non-windup",
                         "regulator output lower limit, non-windup") + acr.exciter_params(),
    states=("VC", "xll", "VR", "VE", "xf"),
    inputs=("VT", "IFD", "VS", "DVREF"), outputs=("EFD",), feedthrough=("IFD",),
    derived=acr.CANON, n_zc=4, kinks=(1, 3), nonwindup=(0, 2), n_modes=2,
    initialize=initialize, kernel=acr.kernel, check=check, algebraic=acr.algebraic,
    doc=__doc__, source="PSS/E Model Library EXAC1 (IEEE 1981 Type AC1); PowerSimulationsDynamics EXAC1; "
                        "PowerSystems.jl PSS/E DYR mapping; OPAL-RT ePHASORsim EXAC1")
