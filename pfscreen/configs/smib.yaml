# Single machine against an infinite bus: the textbook equal-area case.
# G1 is a classical machine (constant e' behind x'd, no AVR, no governor); the
# infinite bus is a classical source with H = inf behind a tiny reactance.
# Lossless network, no charging, so the critical clearing time of a bus-2 fault
# follows from the equal-area criterion (tests/test_smib.py).
name: smib
description: Classical machine against an infinite bus (equal-area criterion test)
system: {base_mva: 100, frequency_hz: 60}
buses:
  - {id: 1, base_kv: 20}
  - {id: 2, base_kv: 230}
  - {id: 3, base_kv: 230}
branches:
  - {name: 1-2, from: 1, to: 2, kind: transformer, x: 0.2}
  - {name: 2-3, from: 2, to: 3, x: 0.3}
generators:
  - name: G1
    bus: 1
    type: pv
    v_set: 1.0
    p_mw: 80
    machine: {model: classical, H: 3.5, D: 0, xd_prime: 0.3}
  - name: INF
    bus: 3
    type: slack
    v_set: 1.0
    machine: {model: classical, H: .inf, xd_prime: 1.0e-4}
