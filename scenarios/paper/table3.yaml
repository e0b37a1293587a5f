# The 4-DOF arm with the paper's Table 3 gains, beside the tuned ones of fig13a.yaml: the same
# curve, push and disturbances, 2 iterations with the stiffness model.
name: paper_table3
description: 4-DOF closed curve with the paper's Table 3 gains (lambda 5, omega0 4), 2 iterations.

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
  # The paper's Table 3 gains where it gives them (lambda, beta0, k0, r0, gamma, omega0); the
  # others at the controller FMU's defaults (docs/defaults.md#controller-fmu). SMC, MPC and PD
  # have no Table 3 values: the tuned ones (fig13a.yaml).
  gains_by_law:
    fastsmc:
      lambda: 5.0
      beta0: 1.99
      k0: 3.0
      r0: 3.0
      gamma: 5.0
    stsmc:
      lambda: 5.0
      stsmc_omega0: 4.0
    smc:
      lambda: 150.0
      smc_k: 200.0
      smc_phi: 0.4
    pd:
      pd_kp: 40000.0
      pd_kd: 400.0
    tsmpc:              # task-space impedance MPC (eqs. 35-36): the joint MPC's loop (Kp 3030,
      tsmpc_k: 3000.0   # Kd 83.5) put on the tool point
      tsmpc_d: 85.0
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
  iterations: 2
  learning: stiffness   # the paper's stiffness-model correction between iterations (eq. 34)
  tool_sensor_noise: 0.0

logging:
  dir: logs
  rate_3d: 50.0
  enabled: true
