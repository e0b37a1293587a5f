"""The stiffness model of the cycle service (cycle_runner.stiffness, eq. 34) against the
plant FMU's true deflection at a static pose under a known force."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from cycle_runner.cosim import FMUInstance
from cycle_runner.fmu_parameters import plant_parameters
from cycle_runner.fmus import build_fmu
from cycle_runner.robot import gravity_torque, paper_4dof_arm, point_jacobian
from cycle_runner.stiffness import tool_deflection

Q0 = np.array([0.0, 0.9, -1.5, -0.97])  # near the closed curve's start pose, tool down


def test_predicted_tool_deflection_matches_the_plant_within_2_percent():
    # Motors held still by a huge inertia; springs damped near critical so the links settle.
    arm = replace(paper_4dof_arm(), motor_inertia=np.full(4, 1e7),
                  spring_damping=np.array([1.0, 1.0, 0.5, 0.1]))
    plant = FMUInstance(build_fmu("plant", 4), "deflection")
    plant.set_parameters(plant_parameters(arm, Q0))
    plant.initialize()
    plant.set_parameters({"tau": gravity_torque(arm, Q0)})
    tool0 = plant.get_real("tool")
    F = 20.0 * np.array([-0.6, -0.8, 0.0])
    plant.set_parameters({"F_contact": F})
    for k in range(1500):
        plant.slave.doStep(k * 1e-3, 1e-3)
    true = plant.get_real("tool") - tool0
    plant.free()
    predicted = tool_deflection(point_jacobian(arm, Q0), arm.stiffness, F)
    assert np.linalg.norm(true) > 1e-3  # millimetres
    # measured: 2.76 mm, predicted within 0.41 % (the rest: gravity and geometric stiffness)
    assert np.linalg.norm(predicted - true) / np.linalg.norm(true) < 0.02
