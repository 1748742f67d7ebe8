"""N-1 lists generated from a case: what is listed, islanding elements, the file
written, and the counts on the shared PSS/E cases (wecc240, ACTIVSg2000)."""

from __future__ import annotations

import numpy as np
import pytest

from pfscreen import load_case
from pfscreen.io.contingencies import parse_contingencies
from pfscreen.io.yamlio import read_yaml
from pfscreen.studies.criteria import Criteria
from pfscreen.studies.nminus1 import bridges, generate, to_yaml
from tests.psse_support import shared_case


def _connected(n, edges):
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    if not edges:
        return n
    f, t = zip(*edges)
    return connected_components(sp.coo_matrix((np.ones(len(f)), (f, t)), shape=(n, n)), directed=False)[0]


def test_bridges_against_brute_force():
    rng = np.random.default_rng(3)
    for _ in range(30):
        n = int(rng.integers(2, 9))
        m = int(rng.integers(1, 12))
        f = rng.integers(0, n, m)
        t = (f + rng.integers(1, n, m)) % n            # no self-loops; parallel edges allowed
        got = bridges(n, f, t)
        base = _connected(n, list(zip(f, t)))
        want = [_connected(n, [e for j, e in enumerate(zip(f, t)) if j != k]) > base for k in range(m)]
        assert got.tolist() == want


def test_ieee11_lists():
    case = load_case("ieee11")
    lines = generate(case, "lines")
    assert len(lines) == 16                         # 8 lines, a fault at each end
    names = [e["name"] for e in lines.entries]
    assert names[:2] == ["9-8@9", "9-8@8"]
    isl = {e["name"] for e in lines.entries if e.get("islanding")}
    assert isl == {"10-11@10", "10-11@11", "11-8@11", "11-8@8"}       # G4 hangs on them
    assert lines.entries[names.index("10-11@10")]["note"] == "its loss separates 1 bus(es) with 1 unit(s)"
    assert lines.entries[names.index("11-8@8")]["note"] == "its loss separates 2 bus(es) with 1 unit(s)"
    e = lines.entries[0]["events"]
    assert e[0] == {"t": 1.0, "fault": {"branch": "9-8", "end": "9"}}
    assert e[1] == {"t": pytest.approx(1.0 + 5 / 60, abs=1e-8), "open": ["9-8"], "clearing": True}
    remote = generate(case, "lines", clearing=4, remote_clearing=8)
    ev = remote.entries[1]["events"]                # the fault at bus 8's end of 9-8
    assert ev[1]["open"] == [{"branch": "9-8", "end": "8"}] and ev[1]["t"] == pytest.approx(1 + 4 / 60)
    assert ev[2]["open"] == [{"branch": "9-8", "end": "9"}] and ev[2]["t"] == pytest.approx(1 + 8 / 60)
    mid = generate(case, "lines", faults_at="mid")
    assert len(mid) == 8 and mid.entries[0]["events"][0]["fault"] == {"branch": "9-8", "at": 0.5}
    hv = generate(case, "lines", kv_min=231)
    assert len(hv) == 0 and hv.skipped == {"below 231 kV": 8}
    buses = generate(case, "buses", clearing=6)
    assert len(buses) == 11 and buses.entries[3]["events"][1] == {"t": pytest.approx(1.1), "clear_fault": True,
                                                                  "clearing": True}
    gens = generate(case, "generators")
    assert [e["name"] for e in gens.entries] == ["trip-G1", "trip-G2", "trip-G3", "trip-G4"]


def test_the_file_reads_back_and_checks(tmp_path):
    case = load_case("ieee11")
    for kind in ("lines", "buses", "generators"):
        n1 = generate(case, kind, remote_clearing=7)
        text = to_yaml(n1, Criteria().with_rule("coi"), "a comment\nover two lines")
        assert text.startswith("# a comment\n# over two lines\n")
        cs = parse_contingencies(read_yaml("n1.yaml", text))
        assert len(cs) == len(n1) and cs.check_against(case) == []
        assert all(c.judge and c.criteria.stability.rule == "coi" for c in cs)
        assert [c.islanding for c in cs] == [bool(e.get("islanding")) for e in n1.entries]


def _psse(raw, dyr):
    from pfscreen.io.psse import read_psse
    case, _ = read_psse(shared_case(raw), shared_case(dyr), unsupported="drop")
    return case


def test_wecc240_counts():
    case = _psse("wecc240/240busWECC_2018_PSS_fixedshunt.raw", "wecc240/240busWECC_2018_PSS_mod.dyr")
    hv = generate(case, "lines", kv_min=230)
    # 329 lines in the RAW, 4 out of service, 4 at 115 kV: 321 lines at 230 kV and above
    assert len(hv) == 2 * 321 and hv.skipped == {"below 230 kV": 4, "out of service": 4}
    assert hv.islanding == 2                         # one radial line, both its ends
    ehv = generate(case, "lines", kv_min=231)
    assert len(ehv) == 2 * 158                       # 287, 345 and 500 kV lines
    units = generate(case, "generators")
    assert len(units) == 103 and units.skipped == {"out of service": 6}
    cs = parse_contingencies(read_yaml("w.yaml", to_yaml(hv, Criteria())))
    assert cs.check_against(case) == []


def test_activsg2000_counts():
    case = _psse("activsg2000/ACTIVSg2000.RAW", "activsg2000/ACTIVSg2000_dynamics.dyr")
    lines = generate(case, "lines")
    assert len(lines) == 2 * 2345 and lines.islanding == 0 and lines.skipped == {}
    assert len(generate(case, "lines", kv_min=230)) == 2 * 368
    units = generate(case, "generators")
    assert len(units) == 334                         # in service with a machine (the renewables are netted)
    assert len(generate(case, "buses")) == 2000
    cs = parse_contingencies(read_yaml("a.yaml", to_yaml(lines, Criteria())))
    assert len(cs) == 4690 and cs.check_against(case) == []


def test_bad_options():
    from pfscreen.errors import InputError
    case = load_case("ieee11")
    with pytest.raises(InputError, match="--kind"):
        generate(case, "transformers")
    with pytest.raises(InputError, match="--faults-at"):
        generate(case, "lines", faults_at="both")
    with pytest.raises(InputError, match="--remote-clearing"):
        generate(case, "lines", remote_clearing=-1)
