# FASTSMC gain grid on the paper's 2-link case (20 s of q_d = [cos 0.5t, 2 sin 0.5t] under the
# 20 % pulsed torque error), started on the reference so that the figures are the tracking under
# the torque error, not the paper's initial transient: the sliding surface's slope lambda, the
# adaptive gain's floor eps and the surface's boundary layer eps_phi, 4 x 3 x 3 = 36 runs.
#   cycle-runner sweep sweeps/gains.yaml
name: gains
description: two_link, FASTSMC lambda x eps x eps_phi.
scenario: ../scenarios/two_link.yaml
set:
  controller.law: fastsmc
  cycle.iterations: 1
  trajectory.initial_q: [1.0, 0.0]    # q_d(0)
combine: grid
axes:
  - field: controller.gains_by_law.fastsmc.lambda
    values: [2.5, 5.0, 10.0, 20.0]
  - field: controller.gains_by_law.fastsmc.eps
    linspace: [1.5, 6.0, 3]
  - field: controller.gains_by_law.fastsmc.eps_phi
    values: [1.0e-4, 3.0e-4, 1.0e-3]
report:
  group_by: controller.gains_by_law.fastsmc.lambda
  figures: [last_joint_rms_mrad, last_torque_variation]
  tolerance:
    last_joint_rms_mrad: 5.0          # joint RMS error under the torque error
