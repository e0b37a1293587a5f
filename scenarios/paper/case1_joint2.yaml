# Case 1 of the paper's section 4, the push on the second link: a large smooth curve with the
# periodic force applied on the arm's second link, as the paper's Simscape model applies it "at the
# second joint". On this arm joint 2's axis passes through the base axis, so a force at the axis
# itself would give no joint torque; the force acts mid-link 2 (0.075 m from joint 2) instead.
name: paper_case1_joint2
description: Case 1, large ellipse, 20 N periodic push on link 2, 15% uncertainty, 20% torque error.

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
  contact:              # the periodic 20 +/- 2 N push, the same moment of every cycle
    magnitude: 20.0
    variation: 2.0
    direction: [-0.6, -0.8, 0.0]
    link: 2
    point: [-0.075, 0.0, 0.0]
    ramp_on: [3.0, 3.4]
    ramp_off: [5.6, 6.0]
    seed: 7

trajectory:             # case 1: a large smooth curve (no sharp turn): an ellipse 140 x 120 mm
  kind: closed_curve
  shape: ellipse
  plane: xy
  center: [0.19, 0.0, 0.12]
  semi_axes: [0.07, 0.06]
  start: [0.12, 0.0, 0.12]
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
