"""The serial arm in numpy: its description and the kinematics used by inverse
kinematics and the stiffness model.

Standard (distal) DH: T_i(q_i) = Rz(q_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i),
the same convention as the FMUs' C model (fmu/arm/arm.h). Units: m, rad, kg.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np


@dataclass(frozen=True)
class ArmModel:
    """An n-joint revolute arm with elastic joints and motors.

    Arrays are numpy, shapes given per field; per-joint values have shape (n,).
    """

    dh: np.ndarray                 # (n, 4): a, alpha, d, offset  (m, rad, m, rad)
    mass: np.ndarray               # (n,) kg
    com: np.ndarray                # (n, 3) centre of mass of link i in frame i, m
    inertia: np.ndarray            # (n, 6) Ixx Iyy Izz Ixy Ixz Iyz about the com, frame i, kg m^2
    gravity: np.ndarray            # (3,) m/s^2, base frame
    tool_point: np.ndarray         # (3,) tool point in the last link frame, m
    stiffness: np.ndarray          # (n,) joint stiffness k_theta, N m/rad
    spring_damping: np.ndarray     # (n,) N m s/rad
    motor_inertia: np.ndarray      # (n,) kg m^2
    motor_viscous: np.ndarray      # (n,) N m s/rad
    motor_coulomb: np.ndarray      # (n,) N m
    link_viscous: np.ndarray       # (n,) N m s/rad
    link_coulomb: np.ndarray       # (n,) N m
    tau_max: np.ndarray            # (n,) N m
    joint_limits: np.ndarray       # (n, 2) rad, lower and upper
    coulomb_velocity: float = 0.01  # rad/s, smoothing of tanh(v / v_c)
    rigid: bool = False
    name: str = "arm"
    extra: dict = field(default_factory=dict)

    @property
    def ndof(self) -> int:
        return int(self.dh.shape[0])

    def with_inertials(self, mass: np.ndarray, com: np.ndarray, inertia: np.ndarray) -> "ArmModel":
        """The same arm with other inertial parameters (e.g. the perturbed plant)."""
        return replace(self, mass=np.asarray(mass, float), com=np.asarray(com, float),
                       inertia=np.asarray(inertia, float))
