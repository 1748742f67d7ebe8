# Smoke contingencies for the smoke case: two short faults, for CI.
description: Two short faults on the smoke case
defaults: {duration: 0.08, threshold: 0.05}
contingencies:
  - {buses: [1, 3]}
