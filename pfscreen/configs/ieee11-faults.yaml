# The paper's system study (Sec. IV-B): three-phase faults at buses 4-9 of ieee11,
# each cleared after 0.24 s. Thresholds calibrated at base load with lambda = 0:
# Thresholds calibrated by: pfscreen screen ieee11 ieee11-faults.yaml --calibrate-thresholds --write-faults ieee11-faults.yaml -q
# Rule: P̄ = penalty of the fault cleared at 0.9 × its CCT (case ieee11, scale 1).
# CCTs (s): bus4 0.391, bus5 0.500, bus6 0.565, bus7 0.258, bus8 0.290, bus9 0.345
description: Faults at buses 4-9 cleared at 0.24 s (the paper, Sec. IV-B)
contingencies:
- {name: bus4, bus: 4, duration: 0.24, threshold: 0.0454899}
- {name: bus5, bus: 5, duration: 0.24, threshold: 0.04842}
- {name: bus6, bus: 6, duration: 0.24, threshold: 0.0469335}
- {name: bus7, bus: 7, duration: 0.24, threshold: 0.0351383}
- {name: bus8, bus: 8, duration: 0.24, threshold: 0.0310746}
- {name: bus9, bus: 9, duration: 0.24, threshold: 0.0370987}
