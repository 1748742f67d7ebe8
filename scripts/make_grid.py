#!/usr/bin/env python
"""A synthetic transmission grid for the large-grid benchmarks, deterministic from a seed.

    python scripts/make_grid.py -o grid2240.yaml                   # 2240 buses, 400 machines
    python scripts/make_grid.py --buses 4480 --machines 800 -o big.yaml
    python scripts/make_grid.py --loads zip -o grid_zip.yaml       # 50 % I, 50 % P loads

Construction (in the spirit of the Texas A&M synthetic grids, Birchfield et al., IEEE
Trans. Power Syst. 2017: substations placed like population, lines from a Delaunay
triangulation, two voltage levels):
- ``machines`` generator terminal buses (one unit each, behind its step-up transformer)
  and ``buses - machines`` network buses: 230-kV substations in a square whose side
  grows with the square root of the size (constant density), placed around Gaussian
  "cities" plus a uniform background, and a 500-kV bus beside one substation in six.
- Lines: per voltage level, the minimum spanning tree of the Delaunay triangulation
  plus its shortest other edges, to a mean degree of 3.2 (500 kV) and 2.9 (230 kV);
  impedances from the route length (1.15 × the distance) with typical per-km data
  (500 kV: 0.02 + j0.33 Ω/km, 5.0 µS/km; 230 kV: 0.05 + j0.48 Ω/km, 3.4 µS/km). A
  500/230-kV autotransformer in every 500-kV substation (x = 0.02 pu on 600 MVA, or on
  1.2 × the generation it carries; tap 1.0-1.03).
- Units: 30 % at 500-kV buses (250-700 MW), the others at 230-kV buses (40-180 MW),
  sited by drawing substations by load; step-up transformer x = 0.12 pu on the unit's
  MVA base (= rating / 0.9). Classical machines: H 2.5-6.5 s, x'd 0.25-0.35, D 2 (pu on
  the MVA base), ra 0. Dispatch 65 % of the rating; the largest unit is the slack.
- Loads at the 230-kV buses: each unit's dispatch (less 0.5 % for losses) spread over the
  substations around it (Gaussian kernel, 25 km + 3 km per 10 MW, weighted by
  lognormal substation sizes), so each region balances; power factor 0.92-0.97
  lagging. ``--loads z``: constant admittance (``yp_mw``/``yq_mvar``); ``--loads zip``:
  half constant current, half constant power (``ip``/``p``, ``load_model: raw``).
- Line reactors at the line ends for the charging the loads' Q does not absorb, then
  planning touches (``_tune``, with pfscreen's power flow): shunt capacitors and
  reactors where a bus is outside [0.97, 1.05] pu, each load rescaled to consume its
  intended power at its solved voltage.

The stored bus voltages are the solved power flow (as in a RAW file); a flat start
converges too at the default sizes. ``build_case`` returns the same grid as a Case
without writing YAML.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

V_HV, V_LV = 500.0, 230.0
PER_KM = {V_HV: (0.02, 0.33, 5.0e-6), V_LV: (0.05, 0.48, 3.4e-6)}     # r, x (Ω/km), b (S/km)
BASE = 100.0


def _positions(rng, n, side):
    """n points: 70 % around cities (sizes lognormal), 30 % uniform."""
    n_city = max(4, n // 60)
    centers = rng.uniform(0.1 * side, 0.9 * side, (n_city, 2))
    weights = rng.lognormal(0.0, 1.0, n_city)
    weights /= weights.sum()
    n_c = int(0.7 * n)
    which = rng.choice(n_city, n_c, p=weights)
    spread = side * 0.03 * (1.0 + 2.0 * weights[which] / weights.max())
    pts = centers[which] + rng.normal(0.0, 1.0, (n_c, 2)) * spread[:, None]
    pts = np.vstack([pts, rng.uniform(0.0, side, (n - n_c, 2))])
    return np.clip(pts, 0.0, side) + rng.uniform(-0.01, 0.01, (n, 2))   # no exact duplicates


def _lines(pts, mean_degree):
    """Edges (i, j): MST of the Delaunay graph plus its shortest other edges."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import minimum_spanning_tree
    from scipy.spatial import Delaunay
    tri = Delaunay(pts)
    e = set()
    for s in tri.simplices:
        for a, b in ((0, 1), (1, 2), (0, 2)):
            i, j = sorted((int(s[a]), int(s[b])))
            e.add((i, j))
    e = np.array(sorted(e))
    length = np.hypot(*(pts[e[:, 0]] - pts[e[:, 1]]).T)
    n = len(pts)
    g = coo_matrix((length, (e[:, 0], e[:, 1])), shape=(n, n))
    t = minimum_spanning_tree(g).tocoo()
    tree = {(min(i, j), max(i, j)) for i, j in zip(t.row.tolist(), t.col.tolist())}
    target = int(round(mean_degree * n / 2))
    chosen = list(tree)
    for k in np.argsort(length, kind="stable"):
        if len(chosen) >= target:
            break
        ij = (int(e[k, 0]), int(e[k, 1]))
        if ij not in tree:
            chosen.append(ij)
    return sorted(chosen)


def generate(buses: int = 2240, machines: int = 400, seed: int = 1, loads: str = "z") -> dict:
    """The grid as plain data (the YAML document's structure)."""
    if machines < 2 or buses < 3 * machines // 2:
        raise ValueError("need machines >= 2 and buses >= 1.5 machines")
    rng = np.random.default_rng(seed)
    n_net = buses - machines
    n_hv = max(4, n_net // 6)                    # 500-kV buses, each beside a 230-kV one
    n_sub = n_net - n_hv                         # substations (230-kV buses)
    side = 1000.0 * math.sqrt(buses / 2000.0)
    pts = _positions(rng, n_sub, side)
    hv_at = np.sort(rng.choice(n_sub, n_hv, replace=False))     # substation of each 500-kV bus
    lv_id = lambda k: int(k) + 1                 # 230-kV buses 1..n_sub
    hv_id = lambda h: n_sub + int(h) + 1         # 500-kV buses after them
    gen_id = lambda g: n_net + int(g) + 1        # generator terminals last

    # --- loads at the 230-kV buses; units sited where the load is --------------------------
    load_w = np.clip(rng.lognormal(0.0, 0.6, n_sub), 0.2, 4.0)
    cap = np.empty(machines)
    n_big = int(0.3 * machines)
    cap[:n_big] = rng.uniform(250.0, 700.0, n_big)
    cap[n_big:] = rng.uniform(40.0, 180.0, machines - n_big)
    disp = 0.65 * cap
    prob = load_w / load_w.sum()
    from scipy.spatial import cKDTree
    hv_tree = cKDTree(pts[hv_at])
    # big units at the 500-kV bus nearest to a load-drawn site, small ones at the site
    draw = rng.choice(n_sub, machines, p=prob)
    site_hv = hv_tree.query(pts[draw[:n_big]])[1]
    # each unit's output is consumed around it (Gaussian kernel, 25 km + 3 km per 10 MW
    # installed): the load follows the weights and stays balanced region by region
    where = np.where(np.arange(machines) < n_big, hv_at[np.r_[site_hv, np.zeros(machines - n_big, int)]], draw)
    tree = cKDTree(pts)
    p_load = np.zeros(n_sub)
    for g in range(machines):
        sig = 25.0 + 0.3 * cap[g]
        near = np.array(tree.query_ball_point(pts[where[g]], 3.0 * sig), np.int64)
        kern = load_w[near] * np.exp(-0.5 * (np.hypot(*(pts[near] - pts[where[g]]).T) / sig) ** 2)
        p_load[near] += disp[g] * (1 - 0.005) * kern / kern.sum()
    pf = rng.uniform(0.92, 0.97, n_sub)
    q_load = p_load * np.tan(np.arccos(pf))

    # --- network --------------------------------------------------------------------------
    out_buses = [{"id": lv_id(k), "base_kv": V_LV} for k in range(n_sub)]
    out_buses += [{"id": hv_id(h), "base_kv": V_HV} for h in range(n_hv)]
    out_buses += [{"id": gen_id(g), "base_kv": 20.0} for g in range(machines)]
    branches = []
    for level, where, ids, deg in ((V_HV, hv_at, hv_id, 3.2), (V_LV, np.arange(n_sub), lv_id, 2.9)):
        r_km, x_km, b_km = PER_KM[level]
        zb = level * level / BASE
        for i, j in _lines(pts[where], deg):
            km = max(2.0, float(np.hypot(*(pts[where[i]] - pts[where[j]]))) * 1.15)   # routes are not straight
            branches.append({"name": f"L{ids(i)}-{ids(j)}", "from": ids(i), "to": ids(j),
                             "r": round(r_km * km / zb, 6), "x": round(x_km * km / zb, 6),
                             "b": round(b_km * km * zb, 6)})
    # 500/230-kV autotransformers in every 500-kV substation, rated for what it carries
    inst = np.zeros(n_hv)
    np.add.at(inst, site_hv, cap[:n_big])
    for h in range(n_hv):
        mva = max(600.0, 1.2 * inst[h])
        branches.append({"name": f"T{hv_id(h)}-{lv_id(hv_at[h])}", "from": hv_id(h), "to": lv_id(hv_at[h]),
                         "kind": "transformer", "r": round(0.0005 * 600.0 / mva, 6),
                         "x": round(0.02 * 600.0 / mva, 6), "tap": round(float(rng.uniform(1.0, 1.03)), 4)})
    # step-up transformers
    for g in range(machines):
        mva = cap[g] / 0.9
        to = hv_id(site_hv[g]) if g < n_big else lv_id(draw[g])
        branches.append({"name": f"GSU{g + 1}", "from": gen_id(g), "to": to, "kind": "transformer",
                         "x": round(0.12 * BASE / mva, 6)})

    # --- loads and shunts ----------------------------------------------------------------------
    out_loads = []
    for k in np.flatnonzero(p_load > 0.05):
        p, q = float(p_load[k]), float(q_load[k])
        if loads == "z":
            out_loads.append({"bus": lv_id(k), "yp_mw": round(p, 3), "yq_mvar": round(q, 3)})
        elif loads == "zip":
            out_loads.append({"bus": lv_id(k), "p_mw": round(p / 2, 3), "q_mvar": round(q / 2, 3),
                              "ip_mw": round(p / 2, 3), "iq_mvar": round(q / 2, 3)})
        else:
            raise ValueError(f"loads must be z or zip, got {loads!r}")
    # line reactors: the charging beyond what the loads absorb, compensated at the line
    # ends in proportion to each bus's charging (the rest is placed by _tune)
    charge = np.zeros(buses + 1)
    for b in branches:
        charge[b["from"]] += b.get("b", 0.0) / 2
        charge[b["to"]] += b.get("b", 0.0) / 2
    k_comp = float(np.clip(1.0 - q_load.sum() / BASE / max(charge.sum(), 1e-9), 0.0, 0.9))
    shunts = [{"bus": int(i), "b_mvar": round(-k_comp * BASE * float(charge[i]), 3)}
              for i in np.flatnonzero(charge > 0) if k_comp * BASE * charge[i] >= 1.0]

    # --- units ---------------------------------------------------------------------------------
    slack = int(np.argmax(cap))
    gens = []
    for g in range(machines):
        mva = cap[g] / 0.9
        gen = {"name": f"G{g + 1}", "bus": gen_id(g), "type": "slack" if g == slack else "pv",
               "v_set": round(float(rng.uniform(1.0, 1.04)), 4), "mva": round(float(mva), 3),
               "machine": {"model": "classical", "H": round(float(rng.uniform(2.5, 6.5)), 3), "D": 2.0,
                           "xd_prime": round(float(rng.uniform(0.25, 0.35)), 4)}}
        if g != slack:
            gen["p_mw"] = round(float(disp[g]), 3)
        gens.append(gen)
    doc = {"name": f"synthetic{buses}", "description": f"synthetic grid: {buses} buses, {machines} classical "
           f"machines, seed {seed}, loads {loads} (scripts/make_grid.py)",
           "system": {"base_mva": BASE, "frequency_hz": 60.0}}
    if loads == "zip":
        doc["load_model"] = "raw"
    doc.update({"buses": out_buses, "branches": branches, "loads": out_loads, "shunts": shunts, "generators": gens})
    _tune(doc)
    return doc


def _dc_angles(doc: dict) -> np.ndarray:
    """Bus angles (rad, doc bus order) of the DC power flow of the dispatch and loads."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla
    ids = {b["id"]: k for k, b in enumerate(doc["buses"])}
    n = len(ids)
    p = np.zeros(n)
    slack = 0
    for g in doc["generators"]:
        if g["type"] == "slack":
            slack = ids[g["bus"]]
        else:
            p[ids[g["bus"]]] += g["p_mw"] / BASE
    for ld in doc["loads"]:
        p[ids[ld["bus"]]] -= sum(ld.get(k, 0.0) for k in ("p_mw", "ip_mw", "yp_mw")) / BASE
    f = np.array([ids[b["from"]] for b in doc["branches"]])
    t = np.array([ids[b["to"]] for b in doc["branches"]])
    y = 1.0 / np.array([b["x"] for b in doc["branches"]])
    B = sp.coo_matrix((np.r_[y, y, -y, -y], (np.r_[f, t, f, t], np.r_[f, t, t, f])), shape=(n, n)).tocsc()
    keep = np.flatnonzero(np.arange(n) != slack)
    th = np.zeros(n)
    th[keep] = spla.spsolve(B[keep][:, keep], p[keep])
    return th


def _store(doc: dict, V: np.ndarray) -> None:
    """The solution as the case's stored bus voltages (the power flow's starting point)."""
    for b, v in zip(doc["buses"], V):
        b["vm"] = round(float(abs(v)), 6)
        b["va_deg"] = round(float(np.degrees(np.angle(v))), 5)


def _tune(doc: dict, rounds: int = 16, v_lo: float = 0.97, v_hi: float = 1.05) -> None:
    """Planning touches, with the power flow (started from the DC angles, then from the
    last solution): at every network bus outside [v_lo, v_hi], a shunt (capacitor below,
    reactor above) grown round by round; then every load rescaled so that it consumes
    its intended power at the solved voltage (constant-admittance parts by 1/|V|²,
    constant-current ones by 1/|V|), so that the slack ends near its share. The final
    solution is stored with the buses, as a RAW file stores its solved case."""
    from pfscreen.engine.powerflow import solve_power_flow
    th = _dc_angles(doc)
    _store(doc, np.exp(1j * th))
    sh = {s["bus"]: s for s in doc["shunts"]}
    terminals = {g["bus"] for g in doc["generators"]}
    net = [b["id"] for b in doc["buses"] if b["id"] not in terminals]
    for _ in range(rounds):
        pf = solve_power_flow(to_case(doc), start="stored", q_limits=False)
        _store(doc, pf.V)
        vm = dict(zip((b["id"] for b in doc["buses"]), np.abs(pf.V).tolist()))
        off = [b for b in net if not v_lo <= vm[b] <= v_hi]
        if not off:
            break
        for b in off:
            s = sh.setdefault(b, {"bus": b, "b_mvar": 0.0})
            target = v_lo if vm[b] < v_lo else v_hi
            s["b_mvar"] = round(s["b_mvar"] + 100.0 * (target - vm[b]), 3)
        doc["shunts"] = [sh[b] for b in sorted(sh)]
    doc["shunts"] = [sh[b] for b in sorted(sh) if sh[b]["b_mvar"] != 0.0]
    pf = solve_power_flow(to_case(doc), start="stored", q_limits=False)
    vm = dict(zip((b["id"] for b in doc["buses"]), np.abs(pf.V).tolist()))
    for ld in doc["loads"]:
        v = vm[ld["bus"]]
        for k, e in (("yp_mw", 2), ("yq_mvar", 2), ("ip_mw", 1), ("iq_mvar", 1)):
            if k in ld:
                ld[k] = round(ld[k] / v ** e, 3)
    _store(doc, solve_power_flow(to_case(doc), start="stored", q_limits=False).V)


def _flow(items) -> str:
    """One flow mapping per line (compact, and fast to parse)."""
    def val(v):
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k}: {val(x)}" for k, x in v.items()) + "}"
        if isinstance(v, str):
            return v if v.replace("_", "").replace("-", "").isalnum() and not v[0].isdigit() else repr(v)
        if isinstance(v, (bool, np.bool_)):
            return "true" if v else "false"
        if isinstance(v, (int, np.integer)):
            return str(int(v))
        t = repr(float(v))
        if "e" in t and "." not in t.split("e")[0]:
            t = t.replace("e", ".0e")            # YAML 1.1 reads 8e-05 as a string
        return t
    return "".join(f"  - {val(it)}\n" for it in items)


def to_yaml(doc: dict) -> str:
    head = [f"name: {doc['name']}", f"description: {doc['description']!r}",
            f"system: {{base_mva: {doc['system']['base_mva']}, frequency_hz: {doc['system']['frequency_hz']}}}"]
    if "load_model" in doc:
        head.append(f"load_model: {doc['load_model']}")
    body = "\n".join(head) + "\n"
    for key in ("buses", "branches", "loads", "shunts", "generators"):
        body += f"{key}:\n" + _flow(doc[key])
    return body


def to_case(doc: dict):
    """The grid as a pfscreen Case built directly (what the YAML reader would make of
    ``to_yaml(doc)``, without parsing)."""
    from pfscreen.case.model import Branch, Bus, Case, Device, Generator, Load, LoadModel, Shunt
    base = doc["system"]["base_mva"]
    buses = tuple(Bus(b["id"], f"Bus {b['id']}", b["base_kv"], vm=b.get("vm", 1.0), va_deg=b.get("va_deg", 0.0))
                  for b in doc["buses"])
    branches = tuple(Branch(b["name"], b["from"], b["to"], b.get("r", 0.0), b["x"], b=b.get("b", 0.0),
                            tap=b.get("tap", 1.0), kind=b.get("kind", "line")) for b in doc["branches"])
    loads = tuple(Load(f"{ld['bus']}_1", ld["bus"], p=ld.get("p_mw", 0.0) / base, q=ld.get("q_mvar", 0.0) / base,
                       ip=ld.get("ip_mw", 0.0) / base, iq=ld.get("iq_mvar", 0.0) / base,
                       yp=ld.get("yp_mw", 0.0) / base, yq=ld.get("yq_mvar", 0.0) / base) for ld in doc["loads"])
    shunts = tuple(Shunt(f"{sh['bus']}_1", sh["bus"], b=sh["b_mvar"] / base) for sh in doc["shunts"])
    gens = tuple(Generator(g["name"], g["bus"], kind=g["type"], p_set=g.get("p_mw", 0.0) / base, v_set=g["v_set"],
                           mbase=g["mva"],
                           machine=Device("classical", {k: v for k, v in g["machine"].items() if k != "model"}))
                 for g in doc["generators"])
    lm = LoadModel.parse(doc["load_model"]) if "load_model" in doc else LoadModel()
    return Case(doc["name"], buses, branches, gens, loads, shunts, doc["description"], base,
                doc["system"]["frequency_hz"], load_model=lm, file=f"{doc['name']}.yaml")


def build_case(buses: int = 2240, machines: int = 400, seed: int = 1, loads: str = "z"):
    """The grid as a Case, built in memory (no YAML)."""
    return to_case(generate(buses, machines, seed, loads))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--buses", type=int, default=2240)
    ap.add_argument("--machines", type=int, default=400)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--loads", choices=("z", "zip"), default="z")
    ap.add_argument("-o", "--output", default="-", help="YAML file to write (- for stdout)")
    a = ap.parse_args()
    text = to_yaml(generate(a.buses, a.machines, a.seed, a.loads))
    if a.output == "-":
        sys.stdout.write(text)
    else:
        with open(a.output, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
