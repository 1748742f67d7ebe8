"""pfscreen info: counts, models, unsupported records with bus, id and line, init notes,
the power flow against the stored solution; exit 0 usable, 2 not (with the reason)."""

from __future__ import annotations

import pytest

from tests.cli.support import REF_CASES, assert_error, cli, copy_case, edit, out_json, ref, shared_case

KEYS = ("buses", "generators", "branches", "transformers", "transformers_3w", "loads", "shunts", "machines",
        "areas", "models", "unsupported", "pf_converged", "pf_iterations", "pf_mismatch", "pv_to_pq",
        "max_dv_vs_stored", "max_dtheta_deg_vs_stored", "init_notes", "usable", "reason")


def _info(*args):
    r = cli("info", *args, "--json")
    s = out_json(r)
    if "buses" in s:                  # the case was read: every documented key is there
        assert set(KEYS) <= set(s), set(KEYS) - set(s)
    return r, s


@pytest.mark.parametrize("name", REF_CASES)
def test_reference_cases(name):
    raw, dyr = ref(name)
    r, s = _info(raw, "--dyr", dyr)
    assert r.exit_code == 0, r.output
    assert set(KEYS) <= set(s)
    assert s["usable"] and s["reason"] is None and s["pf_converged"] and s["unsupported"] == []
    assert s["machines"] == s["generators"] == 2 and sum(s["models"].values()) >= 2
    if name != "LOAD":   # LOAD's RAW keeps ThreeBusMulti's bus voltages though its loads differ (1.2e-2 pu)
        assert s["max_dv_vs_stored"] < 1e-3 and s["max_dtheta_deg_vs_stored"] < 0.05


def test_table_output():
    raw, dyr = ref("SEXS")
    r = cli("info", raw, "--dyr", dyr)
    assert r.exit_code == 0, r.output
    for text in ("what was read", "dynamic models", "GENROU", "SEXS", "power flow: converged",
                 "against the solution stored in the file", "usable"):
        assert text in r.stdout, r.stdout


def test_raw_alone_and_yaml_cases():
    raw, _ = ref("GENROU")
    r, s = _info(raw)
    assert r.exit_code == 0 and s["dynamics"] is False and s["models"] == {} and "--dyr" in s["note"]
    r, s = _info("ieee11")
    assert r.exit_code == 0 and s["usable"] and s["generators"] == 4 and s["models"]
    assert s["stored_solution"] is False and s["max_dv_vs_stored"] is None


def test_unusable_cases_exit_2_with_the_reason(tmp_path):
    raw, dyr = copy_case(tmp_path, "TGOV1")
    edit(dyr, "0.05  0.2  1.2  0.1", "0.05  0.2  0.9  0.1")
    r, s = _info(raw, "--dyr", dyr)
    assert r.exit_code == 2 and not s["usable"] and "no valid initial point" in s["reason"] and "VMAX" in s["reason"]
    assert "the case cannot be used" in r.stderr
    r, s = _info(raw, "--dyr", dyr, "--init-limits", "extend")
    assert r.exit_code == 0 and [n["param"] for n in s["init_notes"]] == ["VMAX"]
    r = cli("info", raw, "--dyr", dyr, "--init-limits", "extend")
    assert "1 limit(s) widened at t = 0" in r.stdout and "102_1 TGOV1 VMAX: 0.9 ->" in r.stdout
    edit(raw, "250.000,    30.000,", "25000.000,    30.000,")       # a load no power flow can carry
    r, s = _info(raw, "--dyr", dyr)
    assert r.exit_code == 2 and "no power-flow solution" in s["reason"]
    assert_error(cli("info", tmp_path / "none.raw"), r"none\.raw: file not found")
    r, s = _info(tmp_path / "none.raw")
    assert r.exit_code == 2 and s["usable"] is False and "file not found" in s["reason"]


def test_ieee14():
    raw = shared_case("ieee14/ieee14.raw")
    r, s = _info(raw, "--dyr", raw.with_suffix(".dyr"), "--unsupported", "drop")
    assert r.exit_code == 0, r.output
    assert (s["buses"], s["generators"], s["branches"], s["transformers"], s["loads"]) == (14, 5, 20, 4, 11)
    assert s["models"] == {"ESST3A": 4, "EXST1": 1, "GENROU": 5, "IEEEG1": 2, "IEEEST": 1, "ST2CUT": 2, "TGOV1": 3}
    assert [(u["model"], u["line"]) for u in s["unsupported"]] == [("TOGGLE", 69), ("TOGGLE", 70)]
    assert sorted(s["pv_to_pq"]) == ["2_1", "3_1", "6_1", "8_1"]
    assert s["max_dv_vs_stored"] < 1e-4 and s["max_dtheta_deg_vs_stored"] < 0.01


def test_kundur():
    raw = shared_case("kundur/kundur.raw")
    r, s = _info(raw, "--dyr", raw.with_name("kundur_full.dyr"), "--unsupported", "drop")
    assert r.exit_code == 0, r.output
    assert (s["buses"], s["generators"], s["areas"]) == (10, 4, 2)
    assert s["models"] == {"EXDC2": 4, "GENROU": 4, "TGOV1": 4}
    assert s["max_dv_vs_stored"] < 1e-4 and s["max_dtheta_deg_vs_stored"] < 0.01


def test_wecc240_renewables_are_listed():
    raw = shared_case("wecc240/240busWECC_2018_PSS_fixedshunt.raw")
    dyr = raw.with_name("240busWECC_2018_PSS_mod.dyr")
    r = cli("info", raw, "--dyr", dyr)
    assert_error(r, r"REGCA1", r"--unsupported drop")
    r, s = _info(raw, "--dyr", dyr, "--unsupported", "drop")
    assert s["buses"] == 243 and s["models"]["GENROU"] == 109
    assert set(s["models_unsupported"]) == {"REECA1", "REGCA1", "REPCA1"}
    assert all(isinstance(u["bus"], int) and u["line"] > 0 and u["id"] for u in s["unsupported"])
    netted = [u for u in s["unsupported"] if u["model"] == "REGCA1"]
    assert netted and all("netted" in u["treatment"] for u in netted)
    assert r.exit_code in (0, 2) and (s["usable"] or s["reason"])


def test_activsg2000():
    raw = shared_case("activsg2000/ACTIVSg2000.RAW")
    r, s = _info(raw, "--dyr", raw.with_name("ACTIVSg2000_dynamics.dyr"), "--unsupported", "drop",
                 "--init-limits", "extend")
    assert r.exit_code == 0, r.output
    assert (s["buses"], s["generators"], s["transformers"]) == (2000, 446, 861)
    assert s["models"]["GENROU"] == 410 and s["models"]["GGOV1"] == 367
    assert len(s["unsupported"]) == 98 and all("netted" in u["treatment"] for u in s["unsupported"])
    assert len(s["init_notes"]) > 0 and all(n["new"] != n["old"] for n in s["init_notes"])
    assert s["max_dv_vs_stored"] < 1e-4 and s["max_dtheta_deg_vs_stored"] < 0.01
