# The WSCC 3-machine, 9-bus system (the classic textbook data), with the two-axis
# machine, the DC1-type AVR and a governor on every unit. Used to validate the
# simulator against PSAT (tests/data/psat-ieee9). See docs/cases.md.
# Units: loads and dispatch in MW / Mvar; impedances in pu on 100 MVA; times in s.
name: ieee9
description: WSCC 3-machine 9-bus system, governors on all units
system: {base_mva: 100, frequency_hz: 60}
metric: {alpha: 1000, T: 5, tau: 5, m_bar: 0.1}
fault: {time: 1.0, x: 1.0e-4}

buses:
  - {id: 1, base_kv: 16.5}
  - {id: 2, base_kv: 18}
  - {id: 3, base_kv: 13.8}
  - {id: 4, base_kv: 230}
  - {id: 5, base_kv: 230}
  - {id: 6, base_kv: 230}
  - {id: 7, base_kv: 230}
  - {id: 8, base_kv: 230}
  - {id: 9, base_kv: 230}

branches:
  - {name: 9-8, from: 9, to: 8, r: 0.0119, x: 0.1008, b: 0.209}
  - {name: 7-8, from: 7, to: 8, r: 0.0085, x: 0.072, b: 0.149}
  - {name: 9-6, from: 9, to: 6, r: 0.039, x: 0.17, b: 0.358}
  - {name: 7-5, from: 7, to: 5, r: 0.032, x: 0.161, b: 0.306}
  - {name: 5-4, from: 5, to: 4, r: 0.01, x: 0.085, b: 0.176}
  - {name: 6-4, from: 6, to: 4, r: 0.017, x: 0.092, b: 0.158}
  - {name: 2-7, from: 2, to: 7, kind: transformer, x: 0.0625, tap: 1.0}
  - {name: 3-9, from: 3, to: 9, kind: transformer, x: 0.0586, tap: 1.0}
  - {name: 1-4, from: 1, to: 4, kind: transformer, x: 0.0576, tap: 1.0}

loads:
  - {bus: 5, p_mw: 125, q_mvar: 50}
  - {bus: 6, p_mw: 90, q_mvar: 30}
  - {bus: 8, p_mw: 100, q_mvar: 35}

# Shared dynamic data (YAML anchors): every unit has the same AVR and governor dynamics.
x-avr: &avr {model: ieee_dc1, Ka: 20, Ta: 0.2, Kf: 0.063, Tf: 0.35, Ke: 0.01, Te: 0.314,
             Tr: 0.001, Ae: 0.0039, Be: 1.555, vrmax: 5, vrmin: -5}
x-gen3: &gen3 {model: two_axis, H: 3.01, D: 0, ra: 0, xd: 1.3125, xd_prime: 0.1813,
               xq: 1.2578, xq_prime: 0.25, Td0_prime: 5.89, Tq0_prime: 0.6}

generators:
  - name: G1
    bus: 1
    type: slack
    v_set: 1.04
    machine: {model: two_axis, H: 23.64, D: 0, ra: 0, xd: 0.146, xd_prime: 0.0608,
              xq: 0.0969, xq_prime: 0.0969, Td0_prime: 8.96, Tq0_prime: 0.31}
    exciter: *avr
    governor:
      {model: tg2, R: 0.04, T1: 0.3, T2: 0.1, pmax: 2.5, pmin: 0,
       monitored: [{branch: 5-4, at_bus: 4}, {branch: 6-4, at_bus: 4}]}
  - name: G2
    bus: 2
    type: pv
    v_set: 1.025
    p_mw: 163
    machine: {model: two_axis, H: 6.4, D: 0, ra: 0, xd: 0.8958, xd_prime: 0.1198,
              xq: 0.8645, xq_prime: 0.1969, Td0_prime: 6.0, Tq0_prime: 0.535}
    exciter: *avr
    governor:
      {model: tg2, R: 0.04, T1: 0.3, T2: 0.1, pmax: 2.5, pmin: 0,
       monitored: [{branch: 7-5, at_bus: 7}, {branch: 7-8, at_bus: 7}]}
  - name: G3
    bus: 3
    type: pv
    v_set: 1.025
    p_mw: 85
    machine: *gen3
    exciter: *avr
    governor:
      {model: tg2, R: 0.04, T1: 0.3, T2: 0.1, pmax: 1.5, pmin: 0,
       monitored: [{branch: 9-6, at_bus: 9}, {branch: 9-8, at_bus: 9}]}
