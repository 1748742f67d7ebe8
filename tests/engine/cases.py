"""Small constructed cases for the engine tests (YAML text, parsed by the YAML reader).

``mixed``: nine buses with every network feature the engine must carry: ZIP loads with
every part (constant power kept as such: ``load_model: raw``), shunts, off-nominal taps
on the from and on the to side, phase shifters on either winding, magnetizing
admittance, branch-end shunts (one of them a reactor, negative B), a series capacitor
(x < 0), two units on one bus, MBASE ≠ SBASE, ra ≠ 0, D ≠ 0, and the paper's feedback
with nonzero gains feeding two governor models (tg2 and TGOV1).

``droop``: the same network with classical machines (constant e' behind x'd), damping
and droop governors only, so that a post-event equilibrium is a power flow of the
network augmented by each machine's internal bus (``equilibrium.py``).

``islands``: six buses, two areas joined by one tie line, and a radial load bus.
"""

from __future__ import annotations

from pfscreen.io.cases import parse_case_text

NETWORK = """
system: {base_mva: 100, frequency_hz: 60}
load_model: raw
buses:
  - {id: 1, base_kv: 20, vm: 1.03}
  - {id: 2, base_kv: 18, vm: 1.02}
  - {id: 3, base_kv: 16}
  - {id: 4, base_kv: 230}
  - {id: 5, base_kv: 230}
  - {id: 6, base_kv: 230}
  - {id: 7, base_kv: 230}
  - {id: 8, base_kv: 230}
  - {id: 9, base_kv: 230}
branches:
  - {name: T1, from: 1, to: 4, kind: transformer, r: 0.002, x: 0.05, tap: 1.04}
  - {name: T2, from: 2, to: 5, kind: transformer, r: 0.001, x: 0.06, tap_to: 0.96,
     g_mag: 0.002, b_mag: -0.01}
  - {name: T3, from: 3, to: 6, kind: transformer, x: 0.07, tap: 1.02, shift_deg: 4.0}
  - {name: L45, from: 4, to: 5, r: 0.01, x: 0.085, b: 0.17, g_from: 0.002, b_from: -0.03, b_to: 0.02}
  - {name: L56, from: 5, to: 6, r: 0.017, x: 0.092, b: 0.15}
  - {name: L47, from: 4, to: 7, r: 0.02, x: 0.14, b: 0.2}
  - {name: C78, from: 7, to: 8, x: -0.03}
  - {name: T86, from: 8, to: 6, kind: transformer, r: 0.015, x: 0.12, tap_to: 1.01, shift_to_deg: -3.0,
     g_to: 0.001, b_to: -0.02}
  - {name: L69, from: 6, to: 9, r: 0.02, x: 0.1, b: 0.1}
  - {name: L59, from: 5, to: 9, r: 0.03, x: 0.15, b: 0.1}
  - {name: L59b, from: 5, to: 9, r: 0.03, x: 0.16, b: 0.1}
loads:
  - {bus: 4, p_mw: 60, q_mvar: 20, ip_mw: 30, iq_mvar: 10, yp_mw: 20, yq_mvar: 5}
  - {bus: 5, p_mw: 100, q_mvar: 30}
  - {bus: 7, ip_mw: 80, iq_mvar: 25}
  - {bus: 8, p_mw: 20, q_mvar: 4, yp_mw: 50, yq_mvar: 15}
  - {bus: 9, p_mw: 40, q_mvar: 10, ip_mw: 20, iq_mvar: 5, yp_mw: 20, yq_mvar: 5}
  - {bus: 9, id: "2", p_mw: 15, q_mvar: -5}
shunts:
  - {bus: 7, b_mvar: 30}
  - {bus: 9, g_mw: 1, b_mvar: -10}
"""

MIXED_UNITS = """
x-avr: &avr {model: ieee_dc1, Ka: 20, Ta: 0.2, Kf: 0.063, Tf: 0.35, Ke: 1.0, Te: 0.314,
             Tr: 0.02, Ae: 0.0039, Be: 1.555, vrmax: 5, vrmin: -5}
generators:
  - name: G1
    bus: 1
    type: slack
    v_set: 1.03
    mva: 300
    machine: {model: two_axis, H: 8.0, D: 1.0, ra: 0.003, xd: 1.2, xd_prime: 0.25,
              xq: 0.9, xq_prime: 0.35, Td0_prime: 6.0, Tq0_prime: 0.5}
    exciter: *avr
    governor: {model: tg2, R: 0.05, T1: 0.3, T2: 0.1, pmax: 1.2, pmin: 0}
    feedback: [{branch: L45, at_bus: 4, gain: 1.5}, {branch: L47, at_bus: 4, gain: -0.8}]
  - name: G2a
    bus: 2
    type: pv
    v_set: 1.02
    p_mw: 120
    mva: 150
    machine: {model: two_axis, H: 5.0, D: 2.0, ra: 0.002, xd: 1.1, xd_prime: 0.2,
              xq: 1.0, xq_prime: 0.3, Td0_prime: 5.0, Tq0_prime: 0.6}
    exciter: {model: SEXS, TA_TB: 0.1, TB: 10.0, K: 100, TE: 0.1, EMIN: 0, EMAX: 4}
    governor: {model: TGOV1, R: 0.05, T1: 0.5, VMAX: 1.1, VMIN: 0.0, T2: 1.0, T3: 3.0, Dt: 0.1}
    feedback: [{branch: L56, at_bus: 5, gain: 2.0}]
  - name: G2b
    bus: 2
    type: pv
    v_set: 1.02
    p_mw: 50
    mva: 80
    machine: {model: classical, H: 3.0, D: 2.0, ra: 0.01, xd_prime: 0.3}
  - name: G3
    bus: 3
    type: pv
    v_set: 1.01
    p_mw: 120
    mva: 150
    machine: {model: classical, H: 4.0, D: 1.0, ra: 0.005, xd_prime: 0.25}
    governor: {model: tg2, R: 0.04, T1: 0.2, T2: 0.5, pmax: 1.0, pmin: 0}
    feedback: [{branch: T86, at_bus: 6, gain: 1.0}]
"""

DROOP_UNITS = """
generators:
  - name: G1
    bus: 1
    type: slack
    v_set: 1.03
    mva: 300
    machine: {model: classical, H: 8.0, D: 20.0, ra: 0.003, xd_prime: 0.25}
    governor: {model: tg2, R: 0.05, T1: 0.3, T2: 0.1, pmax: 2.0, pmin: 0}
    feedback: [{branch: L45, at_bus: 4, gain: 0.5}, {branch: L47, at_bus: 4, gain: -0.3}]
  - name: G2a
    bus: 2
    type: pv
    v_set: 1.02
    p_mw: 120
    mva: 150
    machine: {model: classical, H: 5.0, D: 15.0, ra: 0.002, xd_prime: 0.2}
    governor: {model: TGOV1, R: 0.05, T1: 0.5, VMAX: 2.0, VMIN: 0.0, T2: 1.0, T3: 3.0, Dt: 0.5}
    feedback: [{branch: L56, at_bus: 5, gain: 0.4}]
  - name: G2b
    bus: 2
    type: pv
    v_set: 1.02
    p_mw: 50
    mva: 80
    machine: {model: classical, H: 3.0, D: 12.0, ra: 0.01, xd_prime: 0.3}
  - name: G3
    bus: 3
    type: pv
    v_set: 1.01
    p_mw: 120
    mva: 150
    machine: {model: classical, H: 4.0, D: 16.0, ra: 0.005, xd_prime: 0.25}
    governor: {model: tg2, R: 0.04, T1: 0.2, T2: 0.5, pmax: 2.0, pmin: 0}
    feedback: [{branch: T86, at_bus: 6, gain: 0.6}]
"""

ISLANDS = """
name: islands
system: {base_mva: 100, frequency_hz: 60}
buses:
  - {id: 1}
  - {id: 2}
  - {id: 3}
  - {id: 4}
  - {id: 5}
  - {id: 6}
branches:
  - {name: 1-2, from: 1, to: 2, r: 0.01, x: 0.1, b: 0.05}
  - {name: 2-3, from: 2, to: 3, r: 0.01, x: 0.1, b: 0.05}
  - {name: 1-3, from: 1, to: 3, r: 0.01, x: 0.12, b: 0.05}
  - {name: 3-4, from: 3, to: 4, r: 0.02, x: 0.2, b: 0.05}
  - {name: 4-5, from: 4, to: 5, r: 0.01, x: 0.1, b: 0.05}
  - {name: 5-6, from: 5, to: 6, r: 0.01, x: 0.1, b: 0.02}
loads:
  - {bus: 2, p_mw: 150, q_mvar: 30}
  - {bus: 3, p_mw: 60, q_mvar: 10, ip_mw: 20}
  - {bus: 4, p_mw: 20, q_mvar: 5}
  - {bus: 5, yp_mw: 70, yq_mvar: 10}
  - {bus: 6, p_mw: 30, q_mvar: 10, ip_mw: 10, yp_mw: 10}
generators:
  - name: GA
    bus: 1
    type: slack
    v_set: 1.03
    mva: 200
    machine: {model: classical, H: 6.0, D: 15.0, xd_prime: 0.25}
    governor: {model: tg2, R: 0.05, T1: 0.3, T2: 0.1, pmax: 2.0, pmin: 0}
  - name: GB
    bus: 3
    type: pv
    v_set: 1.01
    p_mw: 80
    machine: {model: classical, H: 4.0, D: 10.0, ra: 0.004, xd_prime: 0.3}
    governor: {model: tg2, R: 0.05, T1: 0.3, T2: 0.1, pmax: 2.0, pmin: 0}
  - name: GC
    bus: 4
    type: pv
    v_set: 1.0
    p_mw: 60
    mva: 120
    machine: {model: classical, H: 5.0, D: 12.0, xd_prime: 0.28}
    governor: {model: tg2, R: 0.04, T1: 0.3, T2: 0.1, pmax: 2.0, pmin: 0}
"""


def mixed(**extra):
    return parse_case_text("name: mixed\n" + NETWORK + MIXED_UNITS, "mixed.yaml")


def droop():
    return parse_case_text("name: droop\n" + NETWORK + DROOP_UNITS, "droop.yaml")


def islands():
    return parse_case_text(ISLANDS, "islands.yaml")
