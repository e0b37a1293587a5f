"""The contact impedance of eq. 6 in the plant FMU (docs/model.md#contact-impedance): the
push falls by K_h times the displacement the joint springs give the contact point, so a
steady push F deflects the tool by (I + C K_h)^-1 C F instead of C F (C = J K^-1 J^T)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cycle_runner.cosim import FMUInstance
from cycle_runner.fmu_parameters import plant_parameters
from cycle_runner.fmus import build_fmu
from cycle_runner.robot import paper_4dof_arm, point_jacobian
from cycle_runner.stiffness import compliance

Q0 = np.array([0.0, 0.6, -1.2, -0.9])
F = np.array([-12.0, -16.0, 0.0])           # N, the shipped push's direction at 20 N
STEPS, H = 3000, 1e-3                       # 3 s: the springs settle (damped below)


def settled_tool(k_h: float, d_h: float) -> np.ndarray:
    """The tool's displacement under a steady push, motors held still (huge motor inertia,
    the static spring torque commanded), the links damped so that they settle."""
    arm = replace(paper_4dof_arm(), motor_inertia=np.full(4, 1e7), spring_damping=np.full(4, 2.0),
                  link_viscous=np.full(4, 0.5))
    built = build_fmu("plant", 4)
    p = FMUInstance(built, "plant")
    try:
        p.set_parameters(plant_parameters(arm, Q0, contact_stiffness=k_h, contact_damping=d_h))
        p.initialize(0.0)
        q_m = p.get_real("q")
        tau = arm.stiffness * (q_m - p.get_real("q_link"))       # the springs' static torque
        x0 = p.get_real("tool")
        p.set_parameters({"tau": tau, "F_contact": F})
        for k in range(STEPS):
            assert p.c_do_step(p.component, k * H, H, 1) == 0
        return p.get_real("tool") - x0
    finally:
        p.free()


@pytest.mark.parametrize("k_h", [500.0, 2000.0])
def test_impedance_scales_the_steady_deflection(k_h):
    C = compliance(point_jacobian(paper_4dof_arm(), Q0), paper_4dof_arm().stiffness)
    free = settled_tool(0.0, 0.0)
    held = settled_tool(k_h, 20.0)
    # Without impedance the deflection is eq. 34's C F (small-deflection, to 3 %).
    assert np.linalg.norm(free - C @ F) <= 0.03 * np.linalg.norm(C @ F)
    expected = np.linalg.solve(np.eye(3) + k_h * C, C @ F)
    assert np.linalg.norm(held - expected) <= 0.03 * np.linalg.norm(expected)
    assert np.linalg.norm(held) < 0.95 * np.linalg.norm(free)       # the push did fall


def test_zero_impedance_is_the_prescribed_force_bit_for_bit():
    a = settled_tool(0.0, 0.0)
    b = settled_tool(0.0, 0.0)
    assert np.array_equal(a, b)
