# Monte-Carlo robustness of the closed-curve assembly cycle: 100 draws of the plant's inertial
# uncertainty (every link's mass, centre of mass and inertia within +/-15 % of nominal, drawn
# from uncertainty.seed) paired with 100 draws of the push's per-cycle magnitudes (20 N +/- 2 N,
# drawn from disturbances.contact.seed), each run with every registered learning method, 10 cycles.
#   cycle-runner sweep sweeps/robustness.yaml --workers 2            (or --draws 20 for a first look)
name: robustness
description: closed_curve, 100 inertial and push draws x every learning method, 10 cycles each.
scenario: ../scenarios/closed_curve.yaml
set:
  cycle.iterations: 10
combine: grid
axes:
  - zip:                              # one draw: a plant and a sequence of pushes
      - field: uncertainty.seed
        draws: 100
        seed: 20260101
        integers: [1, 2147483647]
      - field: disturbances.contact.seed
        draws: 100
        seed: 20260102
        integers: [1, 2147483647]
  - field: cycle.learning
    values: all                       # every method in cycle_runner/learning.py's LEARNERS
report:
  group_by: cycle.learning
  figures: [last_tool_rms_mm, last_percent, worst_closure_gap_mm]
  tolerance:                          # what "the cycle closes" means here
    last_tool_rms_mm: 0.41            # cycle 10's tool RMS at most a quarter of the uncorrected
                                      # cycle 1's (1.65 mm nominal; in mm, not % of the run's own
                                      # cycle 1, which the in-cycle methods already compensate)
    worst_closure_gap_mm: 0.5         # and no learned cycle opens by more than 0.5 mm: a push
                                      # 2 N off the last one's leaves up to 4/20 of cycle 1's
                                      # ~2.7 mm gap (docs/learning.md#push-variation-floor)
