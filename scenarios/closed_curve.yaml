# The 4-DOF assembly cycle (docs/defaults.md#scenarios): trace a horizontal ellipse while a human
# pushes on the tool at the same moment of every cycle; the controller estimates the push and
# compensates it inside the cycle.
# Where each value comes from: docs/defaults.md. Peak torque in cycle 1 is 53 / 48 / 63 / 17 % of the limits.
name: closed_curve
description: >-
  4-DOF elastic arm, ellipse at z = 0.12 m, 20 N +/- 2 N push at the tool from 4.8 s to 8.6 s,
  20% sinusoidal torque error, 15% inertial uncertainty, 10 cycles, the push estimated and compensated in the cycle.

robot: paper_4dof   # shipped with cycle-runner (scenarios/robots/paper_4dof.yaml); a path works too

uncertainty:
  inertial: 0.15        # plant mass, com and inertia within +/-15% of nominal (docs/model.md#uncertainty)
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
    link: 4
    ramp_on: [4.8, 5.2]
    ramp_off: [8.2, 8.6]
    seed: 7

trajectory:
  kind: closed_curve
  shape: ellipse
  plane: xy
  center: [0.20, 0.0, 0.12]
  semi_axes: [0.05, 0.04]
  start: [0.15, 0.0, 0.12]
  direction: ccw
  tool_pitch: -pi/2     # tool pointing down
  elbow: up
  timing: quintic
  duration: 8.0
  dwell: 2.0

controller:
  law: fastsmc
  # Gains belong to the scenario: the 20 N push on the elastic arm needs more than the 2-link gains
  # (docs/defaults.md#scenarios); unnamed gains keep the controller FMU's defaults
  # (docs/defaults.md#controller-fmu).
  gains_by_law:
    fastsmc:
      lambda: 20.0
      eps_phi: 3.0e-3
      eps: 450.0        # the floor of L carries the push (L moves between ~450 and ~800)
      L_max: 2000.0
    stsmc:
      lambda: 20.0
      stsmc_omega0: 600.0   # chatters at 500 Hz but holds
    smc:
      lambda: 150.0
      smc_k: 200.0
      smc_phi: 0.4      # h k / phi = 0.5: 1.6 is too little margin here (docs/control-laws.md#smc-step-limit)
    pd:                 # motor-side axis at 200 rad/s, critically damped: it lags the curve by
      pd_kp: 40000.0    # ~ q_d'' / kp (no inertia feed-forward); h = 1 ms is well inside its
      pd_kd: 400.0      # step bound 0.8 min(2 / kd, 2 kd / kp) = 4 ms
  # MPC baseline: unconstrained receding-horizon gain on the feedback-linearised joint error
  # (1 s horizon); weights set for a ~9 Hz loop, below the 16-54 Hz link modes. It has no
  # disturbance estimate, so the push bends it further than the sliding-mode laws.
  mpc:
    horizon: 1000
    q_weight: 1.0e7
    qd_weight: 1.0e3
    r_weight: 1.0

cosim:
  step: 0.001
  substeps: 4           # 4 and 8 substeps agree to 1e-9 m at the tool (docs/model.md#integration)
  coupling: gauss-seidel
  hold: 2.0             # settle at the start pose before cycle 1 (from cold, joint RMS doubles)

cycle:
  iterations: 10
  # the best method that needs no tool position sensor (docs/learning.md#online): the push
  # estimated by the controller and compensated inside the cycle; with a tool sensor,
  # online+ilc (--learning online+ilc) goes further
  learning: online
  ilc:
    gain: 0.9
    lead: 0.01          # s
    q_cutoff: 3.0       # Hz
  tool_sensor_noise: 0.0

logging:
  dir: logs
  rate_3d: 50.0
  enabled: true
