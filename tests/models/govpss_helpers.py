"""Test helpers for the governor and stabilizer families: a tiny DYR record splitter
(the real reader is written elsewhere), parameter dicts in DYR order, a fixed-step
integrator of a kernel with prescribed inputs (modes re-decided at each step start,
algebraic states solved by fixed-point iteration), and finite-difference checks."""

from __future__ import annotations

import glob
import shlex
from pathlib import Path

import numpy as np

from pfscreen.models import registry
from pfscreen.models.base import F, Y
from pfscreen.models.testing import Kernel
from tests.shared_data import PSSE_CASES, PSSE_REFERENCE

CASES = PSSE_CASES
REFERENCE = PSSE_REFERENCE


def dyr_files():
    return sorted(glob.glob(str(CASES / "*" / "*.dyr"))) + sorted(glob.glob(str(REFERENCE / "*" / "*.dyr")))


def split_records(path):
    """[(bus, model, id, [values])] of a DYR file: records end with '/', '//' lines
    are comments, ids may be quoted with blanks."""
    text = Path(path).read_text(errors="replace")
    out = []
    for chunk in text.split("/"):
        lines = [ln for ln in chunk.splitlines() if not ln.strip().startswith("//")]
        try:
            tok = shlex.split(" ".join(lines).replace(",", " "))
        except ValueError:
            continue
        if len(tok) < 3:
            continue
        try:
            vals = [float(v) for v in tok[3:]]
        except ValueError:
            continue
        out.append((tok[0], tok[1].strip().upper(), tok[2].strip(), vals))
    return out


def real_records(model: str, limit: int | None = None, per_file: int | None = None):
    """(file, bus, values) of every shipped record of ``model``; distinct value sets."""
    out, seen = [], set()
    for path in dyr_files():
        n = 0
        for bus, m, _, vals in split_records(path):
            if m != model.upper() or tuple(vals) in seen:
                continue
            if per_file is not None and n >= per_file:
                break
            seen.add(tuple(vals))
            out.append((Path(path).parent.name + "/" + Path(path).name, bus, vals))
            n += 1
    return out[:limit] if limit else out


def record(model: str, values) -> dict:
    """Parameter dict of one DYR record's values, in the family's DYR order."""
    fam = registry.family(model)
    names = fam.param_names
    assert len(values) <= len(names), (model, len(values), len(names))
    return dict(zip(names, values))


def kernel(model: str, recs: list[dict], unit: dict | None = None) -> Kernel:
    return Kernel(registry.family(model), recs, unit)


def solve_algebraic(k: Kernel, x, u, iters: int = 50, alg=None):
    """Fixed-point iteration x_a += f_a on the algebraic states (their residuals are
    written as g - x_a, so this converges at once for chains of pass-throughs)."""
    fam = k.fam
    if alg is None:
        if fam.algebraic is None:
            return x
        alg = fam.algebraic(k.p)
    if not alg.any():
        return x
    x = x.copy()
    for _ in range(iters):
        f, _ = k.call(Y | F, x, u)
        x[alg] += f[alg]
        if np.max(np.abs(f[alg])) < 1e-13:
            break
    return x


def simulate(k: Kernel, x0, inputs, t_end: float, dt: float = 1e-3, record_every: int = 1):
    """Fixed-step RK4 of the kernel's f with inputs(t) -> dict of signals; the modes are
    re-decided (and held states clipped) at every step start, as the engine does.
    Returns (t, X (steps, n_states, n), Yout (steps, n_outputs, n))."""
    fam = k.fam
    alg = fam.algebraic(k.p) if fam.algebraic is not None else np.zeros_like(x0, bool)
    has_alg = bool(alg.any())
    x = np.array(x0, float)
    ts, xs, ys = [], [], []
    n_steps = int(round(t_end / dt))
    for i in range(n_steps + 1):
        t = i * dt
        u = k.inputs(inputs(t))
        x = k.update(x, u)
        if has_alg:
            x = solve_algebraic(k, x, u, alg=alg)
            x = k.update(x, u)
        _, yv = k.call(Y | F, x, u)
        if i % record_every == 0:
            ts.append(t)
            xs.append(x.copy())
            ys.append(yv.copy())
        if i == n_steps:
            break
        um = k.inputs(inputs(t + dt / 2))
        ue = k.inputs(inputs(t + dt))

        def rhs(xx, uu):
            f, _ = k.call(Y | F, xx, uu)
            f = f.copy()
            f[alg] = 0.0
            return f
        k1 = rhs(x, u)
        k2 = rhs(x + dt / 2 * k1, um)
        k3 = rhs(x + dt / 2 * k2, um)
        k4 = rhs(x + dt * k3, ue)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(ts), np.array(xs), np.array(ys)


def perturbed(x0, scale=0.02, seed=0):
    rng = np.random.default_rng(seed)
    return x0 + scale * rng.standard_normal(x0.shape) * np.maximum(0.1, np.abs(x0))


def transfer(k: Kernel, x, u, s: complex, inp: str, dev: int = 0, out: int = 0) -> complex:
    """H(s) from input ``inp`` to output ``out`` of device ``dev``, linearized at (x, u)
    with the modes the last update left: C (sE - A)^-1 B + D, E = 0 on algebraic states."""
    from pfscreen.models.base import JAC
    k.call(Y | F | JAC, x, u)
    A, C = k.Jx[dev], k.Yx[dev]
    i = k.fam.inputs.index(inp)
    B, D = k.Ju[dev][:, i], k.Yu[dev][:, i]
    alg = k.fam.algebraic(k.p)[:, dev] if k.fam.algebraic is not None else np.zeros(len(k.fam.states), bool)
    E = np.diag(np.where(alg, 0.0, 1.0))
    return complex((C @ np.linalg.solve(s * E - A, B) + D)[out])


def jacobian_points(k: Kernel, x0, u0, n: int = 4, scale: float = 0.03, du: float = 0.01, seed: int = 0,
                    margin: float = 1e-4):
    """Perturbed (x, u) points (after a step-start update) where every switching function
    is at least ``margin`` from zero, so central differences do not straddle a kink."""
    rng = np.random.default_rng(seed)
    pts = []
    tries = 0
    while len(pts) < n and tries < 50 * n:
        tries += 1
        x = x0 + scale * rng.standard_normal(x0.shape) * np.maximum(0.1, np.abs(x0))
        u = u0 + du * rng.standard_normal(u0.shape) * np.maximum(0.1, np.abs(u0))
        x = k.update(x, u)
        k.call(Y | F, x, u)
        if k.zc.size and np.min(np.abs(k.zc)) < margin:
            continue
        pts.append((x, u))
    return pts


def worst_jacobian(k: Kernel, x0, u0, **kw) -> float:
    """Worst relative error of the analytic partials over the initial point and
    perturbed points."""
    k.update(x0, u0)
    worst = k.check_jacobian(x0, u0)
    for x, u in jacobian_points(k, x0, u0, **kw):
        worst = max(worst, k.check_jacobian(x, u))
    return worst
