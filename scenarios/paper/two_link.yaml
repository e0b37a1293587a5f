# The 2-link case of the source paper (docs/README.md#citation): a 2-link arm tracks
# q_d = [cos(0.5 t), 2 sin(0.5 t)] for 20 s. The paper gives no arm; this one is an assumption
# (docs/defaults.md#scenarios): a vertical 2-link arm, 1 kg and 1 m per link, rigid joints,
# starting at rest at q = [0.5, 0.5] (so the laws have an initial error to remove).
name: paper_two_link
description: "Section 3.4 of the paper: 2-link arm, q_d = [cos(0.5 t), 2 sin(0.5 t)], 15% inertial uncertainty, 20% periodic torque error."

robot:
  name: two_link
  joint_model: rigid
  # Planar arm in the vertical x-y plane: joint axes along z, gravity along -y.
  dh:
    - [1.0, 0.0, 0.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0]
  # ASSUMPTION: uniform slender rods (com mid-link, at x = -0.5 m in the distal frame),
  # I = m l^2 / 12 about the com across the rod, 0 along it (as robot.two_link_arm()).
  links:
    - {mass: 1.0, com: [-0.5, 0.0, 0.0], inertia: [0, 1/12, 1/12, 0, 0, 0]}
    - {mass: 1.0, com: [-0.5, 0.0, 0.0], inertia: [0, 1/12, 1/12, 0, 0, 0]}
  gravity: [0.0, -9.81, 0.0]
  tool_point: [0.0, 0.0, 0.0]
  tau_max: [1.0e3, 1.0e3]     # large: the paper's case has no saturation

uncertainty:
  inertial: 0.15
  seed: 1

disturbances:
  torque_error:               # 0.2 tau p(t), p a sin^2 pulse of 0.5 s every 2 s (docs/model.md#torque-error)
    amplitude: 0.2
    shape: sin2_pulse
    period: 2.0
    width: 0.5
  torque_noise: 0.0
  encoder_counts: 0

trajectory:
  kind: joint
  q:   ["cos(0.5*t)",       "2*sin(0.5*t)"]
  dq:  ["-0.5*sin(0.5*t)",  "cos(0.5*t)"]
  ddq: ["-0.25*cos(0.5*t)", "-0.5*sin(0.5*t)"]
  duration: 20.0
  initial_q: [0.5, 0.5]

controller:
  law: fastsmc
  # The controller FMU's defaults (docs/defaults.md#controller-fmu: Table 3 where it has them;
  # omega0 = 40, not the paper's 4, which loses sliding here). They equal the controller FMU's
  # start values, written out so the scenario states what it runs.
  gains_by_law:
    fastsmc:
      lambda: 5.0
      beta: 5.0
      eps_phi: 3.0e-4
      beta0: 1.99
      k0: 3.0
      r0: 3.0
      gamma: 5.0
      mu: 0.2
      eps: 3.0
      L_max: 50.0
      fuzzy_delta: 500.0
      fuzzy_psi_max: 10.0
    stsmc:
      lambda: 5.0
      stsmc_omega0: 40.0
    smc:
      lambda: 5.0
      smc_k: 8.0
      smc_phi: 0.005
    pd:                       # axis natural frequency 50 rad/s, critically damped
      pd_kp: 2500.0
      pd_kd: 100.0

cosim:
  step: 0.001
  substeps: 4
  coupling: gauss-seidel
  hold: 0.0                   # starts at t = 0 from q = [0.5, 0.5] (docs/defaults.md#scenarios)

cycle:
  iterations: 1
  learning: none

logging:
  dir: logs
  rate_3d: 50.0
  enabled: true
