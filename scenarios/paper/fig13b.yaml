# Fig 13(b) of the paper: as fig13a.yaml with other link lengths (links 2 and 3 at 0.20 m).
name: paper_fig13b
description: Fig 13(b), closed ellipse, 10 iterations, stiffness model, links 2-3 at 0.20 m.

robot:                # paper_4dof with links 2 and 3 lengthened to 0.20 m (an assumption:
                      # the paper does not give 13(b)'s lengths); masses as Table 3
  name: paper_4dof_long
  joint_model: elastic

  #     [a,    alpha, d,    offset]       (m, rad)  -- lengths 0.25 / 0.20 / 0.20 / 0.05 m
  dh:
    - [0.0,  pi/2,  0.25, 0.0]    # 1: base yaw, the column; frame 1: x horizontal, y up, z = -y0
    - [0.20, 0.0,   0.0,  0.0]    # 2: shoulder pitch (0.20 m here, 0.15 m in Table 3)
    - [0.20, 0.0,   0.0,  0.0]    # 3: elbow pitch (0.20 m here)
    - [0.05, 0.0,   0.0,  0.0]    # 4: wrist pitch (tool link)

  # Masses: the paper's Table 3 (link + servo); the 0.10 kg tool link and the centres of mass are
  # assumptions (docs/defaults.md#robot).
  # com: link 1 is 0.15 m up the column = 0.10 m below the frame-1 origin (at z = 0.25); frame 1's
  # y axis points up (alpha1 = pi/2 maps y1 onto z0), so that is (0, -0.10, 0). Links 2-4: c m along
  # the link from its joint is x = c - a_i in the distal frame.
  # Inertias: ASSUMPTION, no source gives them. Each link is a uniform box about its com,
  # I = m (b^2 + c^2) / 12: link 1 a 0.05 x 0.25 x 0.05 m column along y1, links 2-3 0.20 x 0.04 x
  # 0.04 m bars along x, link 4 a 0.05 x 0.02 x 0.02 m bar.
  # They are small beside the motor inertias.
  links:
    - mass: 0.45
      com: [0.0, -0.10, 0.0]
      inertia: ["0.45*(0.25**2 + 0.05**2)/12", "0.45*(0.05**2 + 0.05**2)/12", "0.45*(0.05**2 + 0.25**2)/12", 0, 0, 0]
    - mass: 0.30
      com: [-0.100, 0.0, 0.0]
      inertia: ["0.30*(0.04**2 + 0.04**2)/12", "0.30*(0.20**2 + 0.04**2)/12", "0.30*(0.20**2 + 0.04**2)/12", 0, 0, 0]
    - mass: 0.50
      com: [-0.080, 0.0, 0.0]
      inertia: ["0.50*(0.04**2 + 0.04**2)/12", "0.50*(0.20**2 + 0.04**2)/12", "0.50*(0.20**2 + 0.04**2)/12", 0, 0, 0]
    - mass: 0.10
      com: [-0.020, 0.0, 0.0]
      inertia: ["0.10*(0.02**2 + 0.02**2)/12", "0.10*(0.05**2 + 0.02**2)/12", "0.10*(0.05**2 + 0.02**2)/12", 0, 0, 0]

  gravity: [0.0, 0.0, -9.81]
  tool_point: [0.0, 0.0, 0.0]     # the tip of link 4
  tool_axis: [1.0, 0.0, 0.0]      # along link 4: the trajectory's tool_pitch aims it

  # Servo stall torques: MX-64 6.0 N m, MX-106 8.4 N m (joint 2 carries the arm).
  tau_max: [6.0, 8.4, 6.0, 6.0]
  # No datasheet gives joint stiffness: sized so stall torque winds a joint up 20 mrad (docs/defaults.md#robot).
  stiffness: [300.0, 420.0, 300.0, 300.0]       # N m/rad
  spring_damping: [0.2, 0.3, 0.2, 0.02]         # N m s/rad
  motor_inertia: [0.02, 0.03, 0.02, 0.02]       # kg m^2, reflected through the gears
  # Motor friction 0.05 v + 0.05 tanh(v / 0.01) N m (an assumption, docs/defaults.md#robot); no link-side friction.
  motor_viscous: [0.05, 0.05, 0.05, 0.05]       # N m s/rad
  motor_coulomb: [0.05, 0.05, 0.05, 0.05]       # N m
  coulomb_velocity: 0.01                        # rad/s
  link_viscous: [0.0, 0.0, 0.0, 0.0]
  link_coulomb: [0.0, 0.0, 0.0, 0.0]
  # About +/-150 deg of servo travel, as robot.paper_4dof_arm() has it.
  joint_limits:
    - [-2.6, 2.6]
    - [-2.6, 2.6]
    - [-2.6, 2.6]
    - [-2.6, 2.6]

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
  iterations: 10
  learning: stiffness   # the paper's stiffness-model correction between iterations (eq. 34)
  tool_sensor_noise: 0.0

logging:
  dir: logs
  rate_3d: 50.0
  enabled: true
