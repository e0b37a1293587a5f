# Case 2 of the paper's section 4: a small curve with sharp turns, no external force.
name: paper_case2
description: Case 2, small rounded rectangle with 4 mm corners, no push, 15% uncertainty, 20% torque error.

robot: paper_4dof   # the shipped arm (scenarios/robots/paper_4dof.yaml; Table 3's masses and lengths)

uncertainty:
  inertial: 0.15        # the paper's 15 % in link mass, inertia and centre of mass (section 4)
  seed: 1

disturbances:
  torque_error:         # the paper's periodic 20 % torque error: 0.2 sat(tau) sin(2 pi t / 2 s)
    amplitude: 0.2
    shape: sine
    period: 2.0
  torque_noise: 0.0
  encoder_counts: 0

trajectory:             # cases 2-3: a small curve with sharp turns: a 50 x 40 mm rectangle, 4 mm corners
  kind: closed_curve
  shape: rounded_rectangle
  plane: xy
  center: [0.20, 0.0, 0.12]
  size: [0.05, 0.04]
  corner_radius: 0.004
  direction: ccw
  tool_pitch: -pi/2
  elbow: up
  timing: quintic
  duration: 8.0
  dwell: 1.0

controller:
  law: fastsmc
  # The tuned gains of the shipped 4-DOF scenarios (docs/defaults.md#scenarios); table3.yaml runs
  # the paper's Table 3 gains on the same arm beside them.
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
    pd:
      pd_kp: 40000.0
      pd_kd: 400.0
    tsmpc:              # task-space impedance MPC (eqs. 35-36): the joint MPC's loop (Kp 3030,
      tsmpc_k: 3000.0   # Kd 83.5) put on the tool point
      tsmpc_d: 85.0
  mpc:
    horizon: 1000
    q_weight: 1.0e7
    qd_weight: 1.0e3
    r_weight: 1.0

cosim:
  step: 0.001
  substeps: 4
  coupling: gauss-seidel
  hold: 2.0

cycle:
  iterations: 1
  learning: none

logging:
  dir: logs
  rate_3d: 50.0
  enabled: true
