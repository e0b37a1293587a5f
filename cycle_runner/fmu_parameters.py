"""FMU parameter sets from an arm description: the plant gets the true arm,
the controller the nominal one. Pure functions from data to {variable: value}."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .robot import ArmModel

if TYPE_CHECKING:
    from .scenario import Scenario


def arm_parameters(arm: ArmModel) -> dict[str, object]:
    """DH table, inertial parameters and motors, as both FMUs name them."""
    return {
        "dh_a": arm.dh[:, 0], "dh_alpha": arm.dh[:, 1], "dh_d": arm.dh[:, 2],
        "dh_offset": arm.dh[:, 3], "dh_modified": int(arm.modified),
        "mass": arm.mass, "com": arm.com, "inertia": arm.inertia, "gravity": arm.gravity,
        "motor_inertia": arm.motor_inertia, "motor_viscous": arm.motor_viscous,
        "motor_coulomb": arm.motor_coulomb, "coulomb_velocity": arm.coulomb_velocity,
    }


def plant_parameters(arm: ArmModel, q0: np.ndarray, *, substeps: int = 4,
                     torque_error_amplitude: float = 0.0, torque_error_shape: int = 0,
                     torque_error_period: float = 2.0, torque_error_width: float = 0.5,
                     torque_noise: float = 0.0, noise_seed: int = 1, encoder_counts: int = 0,
                     contact_link: int | None = None,
                     contact_point: np.ndarray | None = None, contact_stiffness: float = 0.0,
                     contact_damping: float = 0.0, force_sensor_noise: float = 0.0,
                     force_sensor_bias: np.ndarray | None = None) -> dict[str, object]:
    """Parameters of the plant FMU for the true arm `arm`, starting at rest at q0."""
    p = arm_parameters(arm)
    p.update({
        "link_viscous": arm.link_viscous, "link_coulomb": arm.link_coulomb,
        "stiffness": arm.stiffness, "spring_damping": arm.spring_damping, "tau_max": arm.tau_max,
        "q0": np.asarray(q0, float), "tool_point": arm.tool_point,
        "contact_point": arm.tool_point if contact_point is None else contact_point,
        "contact_link": arm.ndof if contact_link is None else int(contact_link),
        "rigid": bool(arm.rigid), "substeps": int(substeps),
        "torque_error_amplitude": torque_error_amplitude, "torque_error_shape": int(torque_error_shape),
        "torque_error_period": torque_error_period, "torque_error_width": torque_error_width,
        "torque_noise": torque_noise, "noise_seed": int(noise_seed),
        "encoder_counts": int(encoder_counts),
        "contact_stiffness": float(contact_stiffness), "contact_damping": float(contact_damping),
        "force_sensor_noise": float(force_sensor_noise),
        "force_sensor_bias": np.zeros(3) if force_sensor_bias is None else np.asarray(force_sensor_bias, float),
    })
    return p


def controller_parameters(nominal: ArmModel, law: int, gains: dict[str, float],
                          push: dict[str, object] | None = None) -> dict[str, object]:
    """Parameters of the controller FMU: the nominal arm, the law and its gains, and the push
    observer's (push: push_compensation, contact_link, contact_point, ...; the nominal joint
    stiffness always). A rigid arm is not pre-deflected: its compensation is off."""
    p = arm_parameters(nominal)
    p["tau_max"] = nominal.tau_max
    p["stiffness"] = nominal.stiffness
    p["law"] = int(law)
    p.update(gains)
    p.update(push or {})
    if nominal.rigid:
        p["push_compensation"] = 0
    return p


def scenario_parameters(scenario: "Scenario", true_arm: ArmModel,
                        q0: np.ndarray) -> tuple[dict[str, object], dict[str, object]]:
    """(plant, controller) parameters of a scenario's run: the plant gets the true arm
    `true_arm` starting at rest at q0, the controller the scenario's nominal arm, law and gains."""
    s = scenario
    d, te, contact = s.disturbances, s.disturbances.torque_error, s.disturbances.contact
    plant = plant_parameters(
        true_arm, q0, substeps=s.cosim.substeps,
        torque_error_amplitude=te.amplitude, torque_error_shape=te.shape_code,
        torque_error_period=te.period, torque_error_width=te.width,
        torque_noise=d.torque_noise, noise_seed=d.noise_seed, encoder_counts=d.encoder_counts,
        contact_link=contact.link if contact else None,
        contact_point=np.asarray(contact.point) if contact else None,
        contact_stiffness=contact.stiffness if contact else 0.0,
        contact_damping=contact.damping if contact else 0.0,
        force_sensor_noise=s.cycle.force_sensor_noise, force_sensor_bias=np.asarray(s.cycle.force_sensor_bias))
    from .laws import LAWS
    from .learning import LEARNERS
    gains = LAWS[s.controller.law].fmu_gains(s.controller, s.cosim.step, s.robot.ndof)
    push: dict[str, object] = {"contact_link": plant["contact_link"], "contact_point": plant["contact_point"],
                               **LEARNERS[s.cycle.learning].controller_parameters}
    return plant, controller_parameters(s.robot, s.controller.law_code, gains, push)
