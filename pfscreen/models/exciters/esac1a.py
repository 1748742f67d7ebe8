"""ESAC1A: IEEE Type AC1A excitation system (field-controlled alternator with
non-controlled rectifiers), PSS/E's ESAC1A.

DYR record (19 values after ``bus 'ESAC1A' id``)::

    TR TB TC KA TA VAMAX VAMIN TE KF TF KC KD KE E1 SE(E1) E2 SE(E2) VRMAX VRMIN

Block diagram as equations (pu; EFD and IFD = XADIFD in the machine's field base)::

    dVC/dt  = (VT - VC)/TR                                   (TR = 0: VC = VT)
    VFE     = KD·IFD + KE·VE + VE·SE(VE)                     exciter field current
    VF      = sKF/(1 + sTF) · VFE    (state xf: VF = KF/TF·(VFE - xf), dxf/dt = (VFE - xf)/TF)
    VIN     = VREF + DVREF + VS - VC - VF
    VLL     = (1 + sTC)/(1 + sTB) · VIN                      (TB = 0: VLL = VIN)
    dVA/dt  = (KA·VLL - VA)/TA,  VA in [VAMIN, VAMAX]  NON-WINDUP  (TA = 0: VA = clip(KA·VLL))
    VR      = clip(VA, VRMIN, VRMAX)                         windup (a static clip)
    dVE/dt  = (VR - VFE)/TE,     VE >= 0  NON-WINDUP (the exciter cannot go negative)
    EFD     = VE·FEX(KC·IFD/VE)

States: VC, xll (lead-lag), VA, VE, xf (rate feedback). SE is PSS/E's scaled quadratic
through (E1, SE(E1)), (E2, SE(E2)) (see ``_ac_common``). VREF is chosen at
initialization; DVREF (the engine's reference offset) and VS (stabilizer) add to it at the
summing junction. The HV gate with VUEL and the LV gate with VOEL of the PSS/E diagram
are open (no under/over-excitation limiters are modelled), so VR = clip(VA).

Limits: the VA lag is non-windup at VAMAX/VAMIN (IEEE 421.5 AC1A; OpenIPSL's
``SimpleLagLim``; OPAL-RT's ``Lag_NonWindupLimit``); VRMAX/VRMIN clip the exciter's input;
the exciter integrator stops at VE = 0 (OpenIPSL ``RotatingExciterWithDemagnetization
Limited``, PowerSimulationsDynamics' ``integrator_nonwindup(..., 0, Inf)``).

Zero time constants: TR, TB, TA, TF may be 0 (the state becomes algebraic and tracks its
input; TB = 0 bypasses the lead-lag whatever TC; TF = 0 needs KF = 0). TE must be > 0.

Parameter order: PowerSystems.jl's PSS/E DYR mapping (ESAC1A: Tr Tb Tc Ka Ta Va_lim(6, 7)
Te Kf Tf Kc Kd Ke E_sat(14, 16) Se(15, 17) Vr_lim(18, 19)); OPAL-RT's ePHASORsim Modelica
ESAC1A (TR TB TC KA TA VAMAX VAMIN TE KF TF KC KD KE E1 SE_E1 E2 SE_E2 VRMAX VRMIN);
OpenIPSL's PSSE ESAC1A (same order). All agree.

Implementation: the shared kernel of ``_ac_rotating`` (with EXAC1 and EXAC2), run with
KB = 1, KH = 0 and the LV gate open; the parameters are copied into its canonical rows
(this family's ``derived`` rows) at initialization.
"""

from __future__ import annotations

from pfscreen.models.base import Family, Param
from pfscreen.models.exciters import _ac_rotating as acr

(TR, TB, TC, KA, TA, VAMAX, VAMIN, TE, KF, TF, KC, KD, KE, E1, SE1, E2, SE2, VRMAX,
 VRMIN) = range(19)
NPAR = 19
SAT = (E1, SE1, E2, SE2)


def fill(p):
    acr.fill(p, NPAR, {acr.TR: TR, acr.TB: TB, acr.TC: TC, acr.KA: KA, acr.TA: TA,
                       acr.VAMAX: VAMAX, acr.VAMIN: VAMIN, acr.VRMAX: VRMAX, acr.VRMIN: VRMIN,
                       acr.TE: TE, acr.KF: KF, acr.TF: TF, acr.KC: KC, acr.KD: KD, acr.KE: KE},
             {acr.KB: 1.0, acr.KH: 0.0, acr.KL: 1.0, acr.VLR: acr.OPEN})


def initialize(p, sig):
    fill(p)
    return acr.initialize(p, sig, "ESAC1A", NPAR, SAT, "VA = VFE", "VAMIN, VAMAX", "VRMIN, VRMAX")


def check(p):
    fill(p)
    return acr.check(p, NPAR, [(VAMIN, VAMAX, "VAMIN", "VAMAX"), (VRMIN, VRMAX, "VRMIN", "VRMAX")], SAT)


FAMILY = Family(
    name="ESAC1A", role="exciter",
    params=acr.ac_params("VAMAX", "VAMIN", "regulator (VA) upper limit, non-windup",
                         "regulator (VA) lower limit, non-windup")
    + acr.exciter_params()
    + (Param("VRMAX", "pu", "exciter input (VR) upper limit"),
       Param("VRMIN", "pu", "exciter input (VR) lower limit")),
    states=("VC", "xll", "VA", "VE", "xf"),
    inputs=("VT", "IFD", "VS", "DVREF"), outputs=("EFD",), feedthrough=("IFD",),
    derived=acr.CANON, n_zc=4, kinks=(1, 3), nonwindup=(0, 2), n_modes=2,
    initialize=initialize, kernel=acr.kernel, check=check, algebraic=acr.algebraic,
    doc=__doc__, source="PSS/E Model Library ESAC1A (IEEE Std 421.5 AC1A); OpenIPSL PSSE.ES.ESAC1A; "
                        "PowerSystems.jl PSS/E DYR mapping; OPAL-RT ePHASORsim ESAC1A")
