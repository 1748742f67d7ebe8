"""Figures from result files (the paper's Figs. 3-8), as PNG, one figure per file.

>>> from pfscreen.plotting import plot_file
>>> plot_file("out/sweep.h5", "figures")          # -> [Path("figures/penalties_vs_scale_lambda0.png"), ...]

``plot_file`` reads any pfscreen result file (root attribute ``kind``) and draws what it
holds:

========== ==================================================  ===========================================
kind       group / datasets                                    figures (file names)
========== ==================================================  ===========================================
simulate   ``runs/<run>``                                      ``speeds_<run>``, ``voltage_bus<B>_<run>``
screen     ``trajectories/<name>``                             ``speeds_<name>``, ``voltage_bus<B>_<name>``
screen     ``scans/<name>``                                    ``penalty_vs_duration_<name>``
screen     ``contingencies`` (2 or more)                       ``penalties_by_contingency``, ``cct_by_contingency``
fig6       ``scans/<label>`` (one per gain set)                ``penalty_vs_duration_bus<B>_by_gain_set``
sweep      ``scales``, ``penalties``, ``active_set``, ``gains`` ``penalties_vs_scale_lambda0``,
                                                               ``penalty_vs_scale_<name>`` (each contingency),
                                                               ``gains_vs_scale``, ``p_sys_vs_scale``
optimize   ``iterations/*``, ``final_screen``                  ``p_sys_vs_evaluation``, ``gains_vs_evaluation``,
                                                               ``penalties_by_contingency``
========== ==================================================  ===========================================

(Figs. 4-5: speeds and a bus voltage; Fig. 3: penalty against fault duration; Fig. 6:
the same per gain set; Fig. 7a: λ⁰ penalties against load scale; Fig. 7b-d: every gain
set's penalty per contingency; Fig. 8b: the gains in force against load scale.)

An interrupted sweep (root ``status`` incomplete) is drawn from the per-scale records it
saved so far. matplotlib is an optional dependency (``pip install 'pfscreen[plot]'``);
the Agg backend is used, so no display is needed.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from pfscreen.errors import InputError

KINDS = ("simulate", "screen", "optimize", "sweep", "fig6")
INSTALL_HINT = "pip install 'pfscreen[plot]'"


class PlotDependencyError(InputError):
    """matplotlib is not installed."""


def _mpl():
    try:
        import matplotlib
    except ImportError:
        raise PlotDependencyError(f"plotting needs matplotlib, which is not installed; install it with "
                                  f"{INSTALL_HINT}") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    return plt


# ---------------------------------------------------------------------------------
# helpers

def _s(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def _strs(a) -> list[str]:
    return [_s(v) for v in np.asarray(a).tolist()]


def _safe(name: str) -> str:
    """A file-name-safe version of a run or contingency name."""
    return re.sub(r"[^A-Za-z0-9._+-]+", "_", str(name)).strip("_") or "unnamed"


def _json_attr(h5, name, default=None):
    v = h5.attrs.get(name)
    if v is None:
        return default
    try:
        return json.loads(_s(v))
    except (TypeError, ValueError):
        return default


def _m_bar(h5) -> float | None:
    opts = _json_attr(h5, "options", {}) or {}
    m = opts.get("metric") if isinstance(opts, dict) else None
    if isinstance(m, dict) and m.get("m_bar") is not None:
        return float(m["m_bar"])
    return None


def _contingencies_from_text(h5) -> list:
    """The contingencies of the fault file stored in the root attribute ``faults_text``."""
    text = h5.attrs.get("faults_text")
    if text is None:
        return []
    from pfscreen.io.contingencies import parse_contingencies
    from pfscreen.io.yamlio import read_yaml
    try:
        return list(parse_contingencies(read_yaml(_s(h5.attrs.get("faults_file", "faults")), _s(text))))
    except InputError:
        return []


def _thresholds_from_text(h5) -> dict[str, float]:
    """Contingency thresholds P̄ by name, from the fault file stored in the result file."""
    return {c.name: c.threshold for c in _contingencies_from_text(h5) if c.threshold is not None}


def _gain_label(name: str) -> str:
    """``G2/7-8`` -> ``λ G2/7-8``."""
    return f"λ {name}"


def _set_label(k: int) -> str:
    sup = str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹")
    return "λ" + str(k).translate(sup)


class _Writer:
    """Saves figures into ``outdir`` with an optional name prefix and keeps the list."""

    def __init__(self, plt, outdir: Path, prefix: str, dpi: int):
        self.plt, self.outdir, self.prefix, self.dpi = plt, outdir, prefix, dpi
        self.written: list[Path] = []

    def figure(self, **kw):
        fig, ax = self.plt.subplots(figsize=kw.pop("figsize", (7.0, 4.4)), **kw)
        return fig, ax

    def save(self, fig, name: str) -> None:
        path = self.outdir / f"{self.prefix}{name}.png"
        fig.tight_layout()
        try:
            fig.savefig(path, dpi=self.dpi)
        except OSError as exc:
            from pfscreen.errors import OutputError
            raise OutputError(f"{path}: cannot write the figure ({exc})") from None
        finally:
            self.plt.close(fig)
        self.written.append(path)


# ---------------------------------------------------------------------------------
# entry point

def plot_file(path: str | Path, outdir: str | Path | None = None, *, bus: int = 1, prefix: str = "",
              dpi: int = 120) -> list[Path]:
    """Draw every figure that fits the result file ``path`` into ``outdir`` (PNG).

    ``outdir`` defaults to the directory holding the result file; ``bus`` is the bus whose
    voltage is drawn with trajectories; ``prefix`` is prepended to every file name.
    Returns the files written, in drawing order. Raises InputError (exit 2 in the CLI)
    for a file that is not a readable pfscreen result, or holds nothing to draw.
    """
    import h5py
    p = Path(path)
    if not p.exists():
        raise InputError("file not found", str(p))
    if not p.is_file():
        raise InputError("not a file", str(p))
    from pfscreen.store.results import check_not_being_written
    check_not_being_written(p)
    plt = _mpl()
    try:
        h5 = h5py.File(p, "r", locking=False)
    except OSError as exc:
        raise InputError(f"not a readable HDF5 file ({exc})", str(p)) from None
    with h5:
        kind = h5.attrs.get("kind")
        if kind is None or "pfscreen_version" not in h5.attrs:
            raise InputError("not a pfscreen result file (no root attributes 'kind' and 'pfscreen_version')",
                             str(p))
        kind = _s(kind)
        if kind not in KINDS:
            raise InputError(f"unknown result kind {kind!r} (known: {', '.join(KINDS)})", str(p))
        out = Path(outdir) if outdir is not None else p.parent
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            from pfscreen.errors import OutputError
            raise OutputError(f"{out}: cannot create the output directory ({exc})") from None
        w = _Writer(plt, out, prefix, dpi)
        try:
            {"simulate": _plot_simulate, "screen": _plot_screen, "optimize": _plot_optimize,
             "sweep": _plot_sweep, "fig6": _plot_fig6}[kind](h5, w, bus)
        except KeyError as exc:
            raise InputError(f"damaged {kind} result file: missing {exc}", str(p)) from None
        if not w.written:
            st = _s(h5.attrs.get("status", ""))
            raise InputError(f"{kind} result file holds nothing to plot"
                             + (" (the run did not finish: status incomplete)" if st != "complete" else
                                _nothing_hint(kind)), str(p))
        return w.written


def _nothing_hint(kind: str) -> str:
    return {"simulate": " (no runs/ group)",
            "screen": " (no scans, trajectories, or table of two or more contingencies; use --scan, "
                      "--save-trajectories all, or more contingencies)",
            "optimize": " (no iterations recorded)",
            "sweep": " (no scales recorded)",
            "fig6": " (no scans/ group)"}.get(kind, "")


# ---------------------------------------------------------------------------------
# trajectories (Figs. 4-5)

def _plot_simulate(h5, w, bus):
    if "runs" in h5:
        for name, g in h5["runs"].items():
            _trajectory(g, name, w, bus)


def _metric_window(g, t_clear):
    """[t_f, t_f + T] from the file's metric options (None if unknown)."""
    if t_clear is None or not math.isfinite(float(t_clear)):
        return None
    opts = _json_attr(g.file, "options", {}) or {}
    m = opts.get("metric") if isinstance(opts, dict) else None
    T = m.get("T") if isinstance(m, dict) else None
    if not isinstance(T, (int, float)) or not math.isfinite(T) or T <= 0:
        return None
    return float(t_clear), float(t_clear) + float(T)


def _trajectory(g, name, w, bus):
    t = g["t"][()]
    omega = g["omega"][()]
    v = g["v"][()]
    gens = _strs(g.attrs.get("generators", [f"G{i + 1}" for i in range(omega.shape[1])]))
    buses = _strs(g.attrs.get("buses", [str(i + 1) for i in range(v.shape[1])]))
    fb = g.attrs.get("fault_bus")
    fd = g.attrs.get("fault_duration")
    t_clear = g.attrs.get("t_clear")
    status = _s(g.attrs.get("status", "ok"))
    m = g.attrs.get("metric")
    t_fault = None
    if fd is not None and t_clear is not None and math.isfinite(float(t_clear)):
        t_fault = float(t_clear) - float(fd)
    what = (f"fault at bus {int(fb)}, {float(fd):g} s" if fb is not None else "undisturbed")
    tail = (f"; M = {float(m):.4g}" if m is not None and math.isfinite(float(m)) else "") + \
           ("" if status == "ok" else f"; {status}")

    sb = str(bus)
    if sb not in buses:
        raise InputError(f"no bus {bus} in run {name!r} (buses {', '.join(buses)})", None, "--bus")
    j = buses.index(sb)

    window = _metric_window(g, t_clear)

    def shade(ax):
        if t_fault is not None:
            ax.axvspan(t_fault, float(t_clear), color="0.85", zorder=0, label="fault on")
        if window is not None:
            ax.axvspan(window[0], window[1], color="C2", alpha=0.07, zorder=0,
                       label=f"metric window ({window[1] - window[0]:g} s)")

    fig, ax = w.figure()
    shade(ax)
    for i, gname in enumerate(gens):
        ax.plot(t, omega[:, i], lw=1.2, label=f"ω {gname}")
    ax.plot(t, omega.mean(axis=1), "k--", lw=1.4, label="mean ω̄")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("generator speed ω (pu)")
    ax.set_title(f"Generator speeds: {what}{tail}")
    ax.ticklabel_format(axis="y", useOffset=False)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    w.save(fig, f"speeds_{_safe(name)}")

    fig, ax = w.figure()
    shade(ax)
    ax.plot(t, v[:, j], lw=1.3, label=f"V bus {sb}")
    ax.axhline(v[0, j], color="k", ls="--", lw=1.0, label=f"pre-fault {v[0, j]:.4f} pu")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(f"voltage magnitude at bus {sb} (pu)")
    ax.set_title(f"Bus {sb} voltage: {what}{tail}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    w.save(fig, f"voltage_bus{sb}_{_safe(name)}")


# ---------------------------------------------------------------------------------
# screen: scans (Fig. 3), trajectories, contingency table

def _plot_screen(h5, w, bus):
    m_bar = _m_bar(h5)
    if "trajectories" in h5:
        for name, g in h5["trajectories"].items():
            _trajectory(g, name, w, bus)
    if "scans" in h5:
        for name, g in h5["scans"].items():
            _scan(g, name, w, m_bar)
    if "contingencies" in h5:
        _table(h5["contingencies"], w, m_bar)


def _scan(g, name, w, m_bar):
    d = g["durations"][()]
    pen = g["penalty"][()]
    st = np.array(_strs(g["status"][()])) if "status" in g else np.array(["ok"] * len(d))
    cct = float(g.attrs.get("cct", math.nan))
    thr = float(g.attrs.get("threshold", math.nan))
    ok = st == "ok"
    fig, ax = w.figure()
    ax.plot(d, np.where(ok, pen, np.nan), "o-", color="C0", ms=4, lw=1.4, label="penalty P = min(M, M̄)")
    if np.any(~ok):
        # never the truncated M of an unstable run (it would read as "better than stable"):
        # every run that is not ok is drawn at the cap M̄, as it counts in P_sys
        cap = m_bar if m_bar is not None else (np.nanmax(pen) if np.any(np.isfinite(pen)) else 1.0)
        ax.plot(d[~ok], np.full(int(np.sum(~ok)), cap), "s", mfc="none", color="C3", ms=7,
                label="unstable / failed / incomplete: P = M̄")
    if math.isfinite(thr):
        ax.axhline(thr, color="C2", ls="--", lw=1.2, label=f"threshold P̄ = {thr:.4g}")
    if m_bar is not None:
        ax.axhline(m_bar, color="0.4", ls=":", lw=1.0, label=f"cap M̄ = {m_bar:g}")
    if math.isfinite(cct):
        ax.axvline(cct, color="C3", ls="-.", lw=1.2, label=f"CCT = {cct:.3f} s")
    ax.set_xlabel("fault duration (s)")
    ax.set_ylabel("stability penalty P (dimensionless)")
    ax.set_title(f"Penalty against fault duration: {name}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    w.save(fig, f"penalty_vs_duration_{_safe(name)}")


def _read_table(g) -> dict:
    out = {}
    for k in g:
        a = g[k][()]
        out[k] = _strs(a) if a.dtype.kind in ("O", "S", "U") else np.asarray(a)
    return out


def _table(g, w, m_bar):
    tab = _read_table(g)
    names = tab.get("name", [])
    if len(names) < 2:
        return
    x = np.arange(len(names))
    pen = np.asarray(tab["penalty"], float)
    thr = np.asarray(tab["threshold"], float)
    st = tab.get("status", ["?"] * len(names))
    dur = np.asarray(tab.get("duration", np.full(len(names), np.nan)), float)
    fig, ax = w.figure()
    colors = ["C2" if s == "within_margin" else ("C1" if s == "margin_violated" else "C3") for s in st]
    ax.bar(x - 0.2, pen, 0.4, color=colors, label="penalty P")
    ax.bar(x + 0.2, thr, 0.4, color="0.7", label="threshold P̄")
    for i, s in enumerate(st):
        if s != "within_margin":
            ax.annotate(s.replace("_", "\n"), (x[i] - 0.2, pen[i] if math.isfinite(pen[i]) else 0),
                        ha="center", va="bottom", fontsize=7)
    top = np.nanmax(np.r_[pen, thr, 0.0])
    if top > 0:
        ax.set_ylim(0, 1.18 * top)
    if m_bar is not None and np.nanmax(np.r_[pen, thr]) > 0.5 * m_bar:
        ax.axhline(m_bar, color="0.4", ls=":", lw=1.0, label=f"cap M̄ = {m_bar:g}")
    ax.set_xticks(x)
    ax.set_xticklabels([f"{n}\n{d:g} s" if math.isfinite(d) else n for n, d in zip(names, dur)], fontsize=8)
    ax.set_xlabel("contingency (fault duration)")
    ax.set_ylabel("stability penalty (dimensionless)")
    ax.set_title("Penalty and threshold per contingency (green: within margin, orange: violated, red: unstable)",
                 fontsize=9)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    w.save(fig, "penalties_by_contingency")
    cct = np.asarray(tab.get("cct", np.full(len(names), np.nan)), float)
    if np.any(np.isfinite(cct)):
        fig, ax = w.figure()
        fin = np.isfinite(cct)
        ax.bar(x[fin], cct[fin], 0.6, color="C0", label="critical clearing time")
        beyond = np.isposinf(cct)          # stable up to the bisection's search limit
        if np.any(beyond):
            h = 1.1 * np.nanmax(np.r_[cct[fin], dur[np.isfinite(dur)], 0.1])
            ax.bar(x[beyond], np.full(beyond.sum(), h), 0.6, color="none", edgecolor="C0", hatch="//",
                   label="stable up to the search limit")
        ax.plot(x, dur, "k_", ms=22, mew=2, label="fault duration screened")
        for i, c in enumerate(cct):
            if math.isfinite(c):
                ax.annotate(f"{c:.3f}", (x[i], c), ha="center", va="bottom", fontsize=8)
            elif not beyond[i]:
                ax.annotate("n/a", (x[i], 0), ha="center", va="bottom", fontsize=8)
        ax.set_xticks(x)
        ax.set_xticklabels(names, fontsize=8)
        ax.set_xlabel("contingency")
        ax.set_ylabel("critical clearing time (s)")
        ax.set_title("Critical clearing time per contingency")
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=8, loc="best")
        w.save(fig, "cct_by_contingency")


# ---------------------------------------------------------------------------------
# fig6: one scan per gain set

def _fig6_order(label: str) -> float:
    m = re.search(r"(\d+(?:\.\d+)?)$", label)
    if label in ("lambda0", "lambda_0") or m is None:
        return -1.0
    return float(m.group(1))


def _fig6_label(label: str) -> str:
    if label in ("lambda0", "lambda_0"):
        return "λ⁰ (droop and AVR only)"
    m = re.match(r"lambda_(\d*\.?\d+)$", label)
    if m:
        return f"λ optimized at {float(m.group(1)):.2f} s"
    return label


def _plot_fig6(h5, w, bus):
    if "scans" not in h5:
        return
    opts = _json_attr(h5, "options", {}) or {}
    fbus = opts.get("bus")
    summary = _json_attr(h5, "summary", {}) or {}
    order = [r.get("label") for r in summary.get("rounds", []) if isinstance(r, dict)]
    labels = [lab for lab in order if lab in h5["scans"]]      # the order the rounds ran in
    labels += sorted((lab for lab in h5["scans"].keys() if lab not in labels), key=_fig6_order)
    fig, ax = w.figure(figsize=(7.5, 4.8))
    thr = None
    cmap = w.plt.get_cmap("tab10" if len(labels) <= 10 else "tab20")
    for k, lab in enumerate(labels):
        g = h5["scans"][lab]
        d = g["durations"][()]
        pen = g["penalty"][()]
        st = np.array(_strs(g["status"][()])) if "status" in g else np.array(["ok"] * len(d))
        thr = float(g.attrs.get("threshold", math.nan)) if thr is None else thr
        line, = ax.plot(d, np.where(st == "ok", pen, np.nan), "-", color=cmap(k % cmap.N), lw=1.4,
                        label=_fig6_label(lab))
        bad = st != "ok"
        if np.any(bad):
            cap = _m_bar(h5) if _m_bar(h5) is not None else np.nanmax(pen)
            ax.plot(d[bad], np.full(int(np.sum(bad)), cap), "x", color=line.get_color(), ms=5)
        fe = float(g.attrs.get("first_exceeded", math.nan))
        if math.isfinite(fe):
            i = int(np.argmin(np.abs(d - fe)))
            ax.plot([d[i]], [pen[i]], "o", mfc="none", color=line.get_color(), ms=8)
    if thr is not None and math.isfinite(thr):
        ax.axhline(thr, color="k", ls="--", lw=1.2, label=f"threshold P̄ = {thr:.4g}")
    ax.set_xlabel("fault duration (s)")
    ax.set_ylabel("stability penalty P (dimensionless)")
    ax.set_title(f"Penalty against fault duration per gain set: fault at bus {fbus}"
                 + " (○ first duration above P̄, × unstable)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    w.save(fig, f"penalty_vs_duration_bus{fbus}_by_gain_set" if fbus is not None else "penalty_vs_duration_by_gain_set")


# ---------------------------------------------------------------------------------
# sweep (Figs. 7-8)

def _sweep_data(h5) -> dict | None:
    """scales, penalties [scale × set × contingency], active_set, sets [set × gain], names,
    found_at, contingencies, p_sys, p_sys_fixed — from the final datasets or, for an
    interrupted run, from the per-scale records in ``work``."""
    names = _strs(h5["gains"].attrs["names"]) if "gains" in h5 else []
    if "scales" in h5 and "penalties" in h5:
        P = h5["penalties"][()]
        conts = _strs(h5["penalties"].attrs.get("contingencies", [f"c{i}" for i in range(P.shape[2])]))
        return {"scales": h5["scales"][()], "P": P, "active": h5["active_set"][()].astype(int),
                "sets": h5["gains/sets"][()] if "gains/sets" in h5 else np.zeros((P.shape[1], 0)),
                "found_at": np.asarray(h5["gains"].attrs.get("found_at", np.full(P.shape[1], np.nan)), float),
                "names": names, "contingencies": conts,
                "p_sys": h5["p_sys"][()] if "p_sys" in h5 else None,
                "p_sys_fixed": h5["p_sys_fixed"][()] if "p_sys_fixed" in h5 else None}
    if "work" not in h5 or not len(h5["work"].attrs):
        return None
    items = sorted((int(k.split("/")[1]), json.loads(_s(v))) for k, v in h5["work"].attrs.items()
                   if k.startswith("scale/"))
    recs = [it["record"] for _, it in items]
    sets_info = items[-1][1]["gain_sets"]
    conts = [c.name for c in _contingencies_from_text(h5)]
    nc = max((len(r["penalties"][0]) for r in recs if r["penalties"]), default=len(conts))
    if len(conts) != nc:
        conts = [f"c{i}" for i in range(nc)]
    P = np.full((len(recs), len(sets_info), nc), np.nan)
    for i, r in enumerate(recs):
        for k, row in enumerate(r["penalties"]):
            P[i, k] = row
    names = names or list(sets_info[0]["gains"].keys())
    return {"scales": np.array([r["scale"] for r in recs]), "P": P,
            "active": np.array([r["active_set"] for r in recs], int),
            "sets": np.array([[gs["gains"][n] for n in names] for gs in sets_info]),
            "found_at": np.array([np.nan if gs["found_at"] is None else gs["found_at"] for gs in sets_info]),
            "names": names, "contingencies": conts,
            "p_sys": np.array([r["p_sys"] for r in recs], float),
            "p_sys_fixed": np.array([r["p_sys_fixed"] for r in recs], float)}


def _plot_sweep(h5, w, bus):
    D = _sweep_data(h5)
    if D is None or not len(D["scales"]):
        return
    thr = _thresholds_from_text(h5)
    m_bar = _m_bar(h5)
    s, P, act, conts = D["scales"], D["P"], D["active"], D["contingencies"]
    nk = P.shape[1]

    # Fig. 7a: every contingency under λ⁰
    fig, ax = w.figure(figsize=(7.5, 4.8))
    for i, c in enumerate(conts):
        col = f"C{i % 10}"
        ax.plot(s, P[:, 0, i], "o-", color=col, ms=3.5, lw=1.3, label=f"P {c}")
        if c in thr:
            ax.axhline(thr[c], color=col, ls="--", lw=0.9, alpha=0.8)
    if m_bar is not None and np.nanmax(P[:, 0, :]) >= m_bar * 0.999:
        ax.axhline(m_bar, color="0.4", ls=":", lw=1.0, label=f"cap M̄ = {m_bar:g} (unstable)")
    ax.set_xlabel("load and generation scale (× base case)")
    ax.set_ylabel("stability penalty P (dimensionless)")
    ax.set_title("Penalties under λ⁰ (droop and AVR only) against load scale; dashed: thresholds P̄", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper left")
    w.save(fig, "penalties_vs_scale_lambda0")

    # Fig. 7b-d: one contingency, every gain set, the active set marked
    for i, c in enumerate(conts):
        fig, ax = w.figure()
        for k in range(nk):
            fa = D["found_at"][k] if k < len(D["found_at"]) else math.nan
            lab = _set_label(k) + ("" if not math.isfinite(fa) else f" (found at scale {fa:g})")
            ax.plot(s, P[:, k, i], "-", color=f"C{k % 10}", lw=1.3, label=lab)
        pa = P[np.arange(len(s)), np.minimum(act, nk - 1), i]
        ax.plot(s, pa, "o", color="k", mfc="none", ms=6, label="gain set in force")
        if c in thr:
            ax.axhline(thr[c], color="k", ls="--", lw=1.2, label=f"threshold P̄ = {thr[c]:.4g}")
        if m_bar is not None and np.nanmax(P[:, :, i]) >= m_bar * 0.999:
            ax.axhline(m_bar, color="0.4", ls=":", lw=1.0, label=f"cap M̄ = {m_bar:g} (unstable)")
        ax.set_xlabel("load and generation scale (× base case)")
        ax.set_ylabel(f"stability penalty P of {c} (dimensionless)")
        ax.set_title(f"Penalty of {c} against load scale, per gain set")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
        w.save(fig, f"penalty_vs_scale_{_safe(c)}")

    # Fig. 8b: the gains in force against load scale
    sets, names = D["sets"], D["names"]
    if sets.size and names:
        lam = sets[np.minimum(act, len(sets) - 1)]
        fig, ax = w.figure(figsize=(7.5, 4.8))
        for j, n in enumerate(names):
            ax.step(s, lam[:, j], where="post", lw=1.5, marker="o", ms=3, label=_gain_label(n))
        ax.axhline(0, color="0.5", lw=0.8)
        ax.set_xlabel("load and generation scale (× base case)")
        ax.set_ylabel("power-flow feedback gain λ (pu/pu)")
        ax.set_title("Gains in force against load scale (re-optimized when a margin is hit)", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        w.save(fig, "gains_vs_scale")

    # P_sys: fixed λ⁰ against adaptive
    if D["p_sys"] is not None and D["p_sys_fixed"] is not None:
        fig, ax = w.figure()
        ax.plot(s, D["p_sys_fixed"], "o-", ms=3.5, label="λ⁰ throughout")
        ax.plot(s, D["p_sys"], "s-", ms=3.5, label="adaptive (gain set in force)")
        for k, fa in enumerate(D["found_at"]):
            if math.isfinite(fa):
                ax.axvline(fa, color="0.6", ls=":", lw=1.0)
                ax.annotate(f"{_set_label(k)}", (fa, ax.get_ylim()[1]), ha="left", va="top", fontsize=8)
        ax.set_xlabel("load and generation scale (× base case)")
        ax.set_ylabel("system penalty P_sys (dimensionless)")
        ax.set_title("System penalty (Eq. 7) against load scale; dotted: re-optimizations", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
        w.save(fig, "p_sys_vs_scale")


# ---------------------------------------------------------------------------------
# optimize: history

def _plot_optimize(h5, w, bus):
    from matplotlib.ticker import MaxNLocator
    m_bar = _m_bar(h5)
    if "iterations" in h5 and "p_sys" in h5["iterations"]:
        g = h5["iterations"]
        p = g["p_sys"][()]
        it = g["iteration"][()] if "iteration" in g else np.arange(1, len(p) + 1)
        sims = g["simulations"][()] if "simulations" in g else None
        fig, ax = w.figure()
        ax.plot(it, p, "o-", color="C0", ms=4, label="P_sys")
        ax.set_xlabel("objective evaluation")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylabel("system penalty P_sys (dimensionless)", color="C0")
        ax.grid(alpha=0.3)
        if sims is not None:
            ax2 = ax.twinx()
            ax2.plot(it, sims, "s:", color="C1", ms=3, lw=1.0, label="simulations (cumulative)")
            ax2.set_ylabel("simulations run (cumulative)", color="C1")
        ax.set_title("Optimization history: system penalty per evaluation")
        w.save(fig, "p_sys_vs_evaluation")
        if "lam" in g and g["lam"].ndim == 2:
            lam = g["lam"][()]
            names = _strs(h5["gains"].attrs["names"]) if "gains" in h5 else [f"λ{j}" for j in range(lam.shape[1])]
            fig, ax = w.figure(figsize=(7.5, 4.8))
            for j, n in enumerate(names):
                ax.plot(it, lam[:, j], "o-", ms=3, lw=1.3, label=_gain_label(n))
            ax.axhline(0, color="0.5", lw=0.8)
            ax.set_xlabel("objective evaluation")
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            ax.set_ylabel("power-flow feedback gain λ (pu/pu)")
            ax.set_title("Optimization history: gains per evaluation")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, ncol=2)
            w.save(fig, "gains_vs_evaluation")
    if "final_screen" in h5:
        _table(h5["final_screen"], w, m_bar)
