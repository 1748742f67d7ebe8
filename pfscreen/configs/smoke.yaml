# Tiny smoke case for CI: three buses, two units with every dynamic model
# (two-axis machine, DC1 AVR, governor with one power-flow feedback each).
# Machine data are the 9-bus system's G1 and G2.
name: smoke
description: Three-bus, two-machine smoke case exercising every device model
system: {base_mva: 100, frequency_hz: 60}
buses:
  - {id: 1, base_kv: 230}
  - {id: 2, base_kv: 230}
  - {id: 3, base_kv: 230}
branches:
  - {name: 1-3, from: 1, to: 3, r: 0.01, x: 0.085, b: 0.176}
  - {name: 2-3, from: 2, to: 3, r: 0.017, x: 0.092, b: 0.158}
  - {name: 1-2, from: 1, to: 2, r: 0.032, x: 0.161, b: 0.306}
loads:
  - {bus: 3, p_mw: 150, q_mvar: 40}
x-avr: &avr {model: ieee_dc1, Ka: 20, Ta: 0.2, Kf: 0.063, Tf: 0.35, Ke: 0.01, Te: 0.314,
             Tr: 0.001, Ae: 0.0039, Be: 1.555, vrmax: 5, vrmin: -5}
generators:
  - name: G1
    bus: 1
    type: slack
    v_set: 1.04
    machine: {model: two_axis, H: 23.64, xd: 0.146, xd_prime: 0.0608,
              xq: 0.0969, xq_prime: 0.0969, Td0_prime: 8.96, Tq0_prime: 0.31}
    exciter: *avr
    governor: {R: 0.04, T1: 0.3, T2: 0.1, pmax: 2.5, pmin: 0,
               monitored: [{branch: 1-3, at_bus: 1}]}
  - name: G2
    bus: 2
    type: pv
    v_set: 1.025
    p_mw: 80
    machine: {model: two_axis, H: 6.4, xd: 0.8958, xd_prime: 0.1198,
              xq: 0.8645, xq_prime: 0.1969, Td0_prime: 6.0, Tq0_prime: 0.535}
    exciter: *avr
    governor: {R: 0.04, T1: 0.3, T2: 0.1, pmax: 2.5, pmin: 0,
               monitored: [{branch: 2-3, at_bus: 2}]}
