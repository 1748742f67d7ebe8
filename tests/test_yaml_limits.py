"""YAML input: bombs, recursive aliases, deep nesting, duplicate keys, huge numbers, speed.

Every bad file is refused with exit 2 and one message naming the file and line, within a
second; a large legitimate case parses quickly.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from pfscreen import limits
from pfscreen.case import load_case
from pfscreen.cli import main
from pfscreen.errors import InputError
from pfscreen.io.contingencies import load_contingencies
from pfscreen.io.gains import load_gains
from pfscreen.io.yamlio import read_yaml

SMOKE = (Path(__file__).parent.parent / "pfscreen" / "configs" / "smoke.yaml").read_text()


def billion_laughs() -> str:
    text = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    prev = "a"
    for n in "bcdefghi":
        text += f"{n}: &{n} [" + ",".join([f"*{prev}"] * 9) + "]\n"
        prev = n
    return text


BAD = {
    "billion_laughs": (billion_laughs(), "expands to more than"),
    "self_alias_list": ("x: &a [*a]\n", "refers to a node that contains it"),
    "self_alias_map": ("x: &a {y: [1, *a]}\n", "refers to a node that contains it"),
    "deep_flow": ("[" * 900 + "]" * 900 + "\n", "nesting deeper than"),
    "deep_block": "".join("  " * i + f"k{i}:\n" for i in range(200)) + "  " * 200 + "v\n",
    "long_integer": ("name: x\nbuses: [{id: " + "9" * 5000 + "}]\n", "out of range"),
}
BAD["deep_block"] = (BAD["deep_block"], "nesting deeper than")


@pytest.mark.parametrize("kind", sorted(BAD))
def test_hostile_yaml_refused_fast(tmp_path, kind):
    text, what = BAD[kind]
    p = tmp_path / f"{kind}.yaml"
    p.write_text(text)
    t0 = time.perf_counter()
    with pytest.raises(InputError) as ei:
        read_yaml(p)
    assert time.perf_counter() - t0 < 1.0
    assert what in str(ei.value) and str(p) in str(ei.value)
    for cmd in (["simulate", str(p)], ["screen", "smoke", str(p)]):
        r = CliRunner().invoke(main, cmd)
        assert r.exit_code == 2, r.output
        assert what in r.output and "Traceback" not in r.output


def test_duplicate_key_names_both_lines(tmp_path):
    text = SMOKE.replace("H: 6.4,", "H: 6.4, H: 0.05,")
    p = tmp_path / "dup.yaml"
    p.write_text(text)
    line = next(i for i, s in enumerate(text.splitlines(), 1) if "H: 0.05" in s)
    with pytest.raises(InputError) as ei:
        load_case(p)
    msg = str(ei.value)
    assert "duplicate key 'H'" in msg and f"{p}:{line}:" in msg and "generators[1].machine.H" in msg, msg
    assert f"at line {line}" in msg


def test_duplicate_key_in_fault_and_gains_files(tmp_path):
    f = tmp_path / "f.yaml"
    f.write_text("contingencies:\n  - {bus: 1, duration: 0.1, duration: 0.5, threshold: 0.1}\n")
    with pytest.raises(InputError, match="duplicate key 'duration'"):
        load_contingencies(f)
    g = tmp_path / "g.yaml"
    g.write_text("gains:\n  G1/1-3: 0.1\n  G1/1-3: 0.2\n")
    with pytest.raises(InputError, match=r"g.yaml:3: gains.G1/1-3: duplicate key"):
        load_gains(g)


def test_anchors_and_merge_keys_still_work(tmp_path):
    d = read_yaml(tmp_path / "x.yaml", "a: &x {b: 1}\nc: *x\nd: {<<: *x, e: 2}\n")
    assert d.data == {"a": {"b": 1}, "c": {"b": 1}, "d": {"b": 1, "e": 2}}
    g = load_case("smoke").generators
    assert (g[1].exciter.model, g[1].exciter.params) == (g[0].exciter.model, g[0].exciter.params)   # one anchor


def test_huge_numbers_refused_with_field(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text(SMOKE.replace("H: 6.4", "H: " + "9" * 400))
    with pytest.raises(InputError, match=r"generators\[1\]\.machine\.H: number out of range"):
        load_case(p)
    p.write_text(SMOKE.replace("{id: 2, base_kv: 230}", "{id: " + "9" * 30 + ", base_kv: 230}"))
    with pytest.raises(InputError, match=r"buses\[1\]\.id: integer out of range"):
        load_case(p)


def test_fault_range_limit(tmp_path):
    p = tmp_path / "f.yaml"
    p.write_text("contingencies:\n  - {buses: 1-100000000, duration: 0.1}\n")
    t0 = time.perf_counter()
    r = CliRunner().invoke(main, ["screen", "smoke", str(p)])
    assert time.perf_counter() - t0 < 2.0
    assert r.exit_code == 2 and f"more than {limits.MAX_CONTINGENCIES}" in r.output, r.output


def test_file_size_limit(tmp_path, monkeypatch):
    monkeypatch.setattr(limits, "MAX_FILE_BYTES", 1000)
    p = tmp_path / "big.yaml"
    p.write_text("# " + "x" * 2000 + "\n")
    with pytest.raises(InputError, match="larger than the limit"):
        read_yaml(p)


def _big_case(n: int) -> str:
    head, gens = SMOKE.split("buses:\n")[0], SMOKE.split("generators:\n")[1]
    out = [head, "buses:\n"]
    out += [f"  - {{id: {i}, base_kv: 230, name: 'Bus number {i} somewhere'}}\n" for i in range(1, n + 1)]
    out.append("branches:\n  - {name: 1-3, from: 1, to: 3, r: 0.01, x: 0.085, b: 0.176}\n"
               "  - {name: 2-3, from: 2, to: 3, r: 0.017, x: 0.092, b: 0.158}\n")
    out += [f"  - {{name: b{i}, from: {i}, to: {i + 1}, r: 0.001, x: 0.0085, b: 0.0176}}\n" for i in range(3, n)]
    out.append("loads:\n  - {bus: 3, p_mw: 150, q_mvar: 40}\n")
    out += [f"  - {{bus: {i}, p_mw: 0.001, q_mvar: 0.0}}\n" for i in range(4, n + 1)]
    out.append("x-avr: &avr {model: ieee_dc1, Ka: 20, Ta: 0.2, Kf: 0.063, Tf: 0.35, Ke: 0.01, Te: 0.314,\n"
               "             Tr: 0.001, Ae: 0.0039, Be: 1.555, vrmax: 5, vrmin: -5}\n")
    out.append("generators:\n" + gens)
    return "".join(out)


def test_large_case_parses_fast(tmp_path):
    """A 640 KB case (3600 buses): read in well under a second (4.5 s with the
    pure-Python loader and an eager line map), and errors still carry lines."""
    p = tmp_path / "big.yaml"
    text = _big_case(3600)
    p.write_text(text)
    assert 600_000 < len(text) < 700_000
    best = min(_timed(read_yaml, p) for _ in range(2))
    assert best < 1.0, best
    doc = read_yaml(p)
    assert doc.error("buses[100].id", "x").line == 108
    bad = text.replace("{id: 3000, base_kv: 230", "{id: 3000, base_kv: -230")
    p.write_text(bad)
    line = next(i for i, s in enumerate(bad.splitlines(), 1) if "base_kv: -230" in s)
    with pytest.raises(InputError, match=rf"big.yaml:{line}: buses\[2999\]\.base_kv"):
        load_case(p)


def _timed(fn, *a):
    t0 = time.perf_counter()
    fn(*a)
    return time.perf_counter() - t0


# --- the event-driven reader agrees with yaml.safe_load ------------------------------

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import yaml  # noqa: E402

_scalars = st.one_of(st.none(), st.booleans(), st.integers(-2**40, 2**40),
                     st.floats(allow_nan=False, allow_infinity=True, width=64), st.text(max_size=12))
_docs = st.recursive(_scalars, lambda kids: st.one_of(st.lists(kids, max_size=5),
                                                        st.dictionaries(st.text(max_size=8), kids, max_size=5)),
                     max_leaves=30)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_docs, st.booleans())
def test_reader_matches_safe_load(data, flow):
    text = yaml.safe_dump(data, default_flow_style=flow, allow_unicode=True)
    assert read_yaml("x.yaml", text).data == _reference(text)


def _reference(text):
    """PyYAML's safe loader on the same parser (libyaml where PyYAML has it)."""
    return yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet="ab:-[]{}&*!|>'\"#\n ,?<1.e", max_size=60))
def test_reader_fails_only_with_input_error(text):
    try:
        got = read_yaml("x.yaml", text).data
    except InputError:
        return
    try:
        ref = _reference(text)
    except yaml.YAMLError:
        raise AssertionError(f"accepted what PyYAML refuses: {text!r}") from None
    assert got == ref or got != got, (text, got, ref)


@pytest.mark.parametrize("text", ["<<", "- <<\n", "a: <<\n", "[<<, 1]"])
def test_a_merge_key_anywhere_but_a_key_is_refused(text):
    """Found by the fuzz test above: PyYAML refuses '<<' as a value; so does the reader."""
    with pytest.raises(yaml.YAMLError):
        _reference(text)
    with pytest.raises(InputError, match="merge key"):
        read_yaml("x.yaml", text)
