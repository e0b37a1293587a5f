# A 6-joint arm on the closed-curve assembly cycle: the UR5e (scenarios/robots/ur5e.yaml) traces a
# horizontal ellipse with the flange facing down while a human pushes on the tool at the same moment
# of every cycle; stiffness model, then ILC, between cycles. The push, disturbances, timing and
# learning are closed_curve.yaml's; the ellipse is scaled to the arm's reach.
name: ur5e_closed_curve
description: >-
  6-DOF elastic UR5e, ellipse at z = 0.25 m, 20 N +/- 2 N push at the tool from 4.8 s to 8.6 s,
  20% sinusoidal torque error, 15% inertial uncertainty, 10 cycles with S-then-ILC.

robot: robots/ur5e.yaml

uncertainty:
  inertial: 0.15        # plant mass, com and inertia within +/-15% of nominal
  seed: 1

disturbances:
  torque_error:         # tau_d = 0.2 sat(tau) sin(2 pi t / 2 s), repeating every cycle
    amplitude: 0.2
    shape: sine
    period: 2.0
  torque_noise: 0.0
  encoder_counts: 0     # exact encoders (docs/model.md#encoders)
  contact:              # the human's push at the tool
    magnitude: 20.0     # N
    variation: 2.0      # N, U(-2, 2) drawn per cycle
    direction: [-0.6, -0.8, 0.0]
    link: 6
    ramp_on: [4.8, 5.2]
    ramp_off: [8.2, 8.6]
    seed: 7

trajectory:
  kind: closed_curve
  shape: ellipse
  plane: xy
  center: [-0.45, -0.15, 0.25]
  semi_axes: [0.10, 0.08]
  start: [-0.55, -0.15, 0.25]
  direction: ccw
  tool_pitch: -pi/2     # flange facing down
  timing: quintic
  duration: 8.0
  dwell: 2.0

controller:
  law: fastsmc
  # closed_curve.yaml's gains, unchanged: the laws act on the joint errors in rad/s^2 through the
  # nominal model, so the arm's size does not enter them. With them stiffness+ILC brings the tool
  # RMS error to 11.4 % of cycle 1 (median of cycles 3-10; closed_curve.yaml: 8.7 %).
  gains_by_law:
    fastsmc:
      lambda: 20.0
      eps_phi: 3.0e-3
      eps: 450.0
      L_max: 2000.0
    stsmc:
      lambda: 20.0
      stsmc_omega0: 600.0
    smc:
      lambda: 150.0
      smc_k: 200.0
      smc_phi: 0.4
  # MPC baseline: closed_curve.yaml's weights, not tuned for this arm.
  mpc:
    horizon: 1000
    q_weight: 1.0e7
    qd_weight: 1.0e3
    r_weight: 1.0

cosim:
  step: 0.001
  substeps: 4           # RK4 substeps; the plant splits further where the fastest joint mode needs it
  coupling: gauss-seidel
  hold: 2.0             # settle at the start pose before cycle 1 (from cold, joint RMS doubles)

cycle:
  iterations: 10
  learning: stiffness+ilc
  ilc:
    gain: 0.9
    lead: 0.01          # s
    q_cutoff: 3.0       # Hz
  tool_sensor_noise: 0.0

logging:
  dir: logs
  rate_3d: 50.0
  enabled: true
