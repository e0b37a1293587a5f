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
    # Every push-observer parameter set: a run never takes the FMU's start values (the working
    # arm's, whose default method compensates the push), only the declared defaults and the
    # learning method's own settings.
    from .variables import push_observer_variables
    push: dict[str, object] = {v.name: (v.scalar_starts() if v.shape else v.start)
                               for v in push_observer_variables(s.robot.ndof)
                               if v.name not in ("stiffness", "contact_link", "contact_point")}
    push.update({"contact_link": plant["contact_link"], "contact_point": plant["contact_point"],
                 **LEARNERS[s.cycle.learning].controller_parameters})
    return plant, controller_parameters(s.robot, s.controller.law_code,
                                        {**generic_gains(s.robot.ndof), **gains}, push)


def generic_gains(ndof: int) -> dict[str, object]:
    """Every gain of every law at the value a scenario falls back to (the laws' defaults,
    cycle_runner.laws), so that a run does not depend on the FMU's start values (the
    working arm of its number of joints, variables.WORKING_ARMS)."""
    from .laws import law_variables
    return {v.name: (v.scalar_starts() if v.shape else v.start) for v in law_variables(ndof)
            if v.name != "law"}


# ---------------------------------------------------------------------------------------------
# Start values: a scenario's parameters and first inputs, baked into the FMUs' start values
# (`cycle-runner build --scenario`, `cycle-runner export`) so that each FMU alone is that arm.

def start_pose(arm: ArmModel, q0: np.ndarray) -> np.ndarray:
    """The motor angles at rest with the links at q0: q_m = q0 + K^-1 g(q0) (rigid: q0). (n,) rad."""
    from .stiffness import gravity_predeflection
    q0 = np.asarray(q0, float)
    z = np.zeros((1, len(q0)))
    return q0 + gravity_predeflection(arm, q0[None, :], z, z)[0]


def scenario_start_q(scenario: "Scenario") -> np.ndarray:
    """The links' start pose of a scenario: its initial_q, or the curve's first IK sample."""
    from .cycle import build_reference
    from .scenario import JointTrajectory
    if isinstance(scenario.trajectory, JointTrajectory):
        return np.asarray(scenario.trajectory.initial_q, float)
    return build_reference(scenario, scenario.robot).q[0]


def fmu_start_values(scenario: "Scenario", *, true_arm: ArmModel | None = None,
                     first_row: np.ndarray | None = None, first_force: np.ndarray | None = None,
                     periodic: bool = True, table: str = "reference.csv") -> dict[str, dict[str, object]]:
    """{kind: {variable: start value}} of the three FMUs for `scenario`.

    The plant: the true arm `true_arm` (default: the nominal one), the scenario's
    disturbances, at rest at the start pose; its input F_contact `first_force` (default 0;
    tau keeps its start value 0: an importer sets it from the controller). The controller: the nominal arm, law and
    gains; its measured inputs the start pose's motor angles, its reference inputs
    `first_row` [q_ref, dq_ref, ddq_ref] (3n,) (default: holding the start pose). The
    player: its table's file name and whether it repeats."""
    s = scenario
    n = s.robot.ndof
    arm = s.robot if true_arm is None else true_arm
    q0 = scenario_start_q(s)
    plant, controller = scenario_parameters(s, arm, q0)
    q_m0 = start_pose(arm, q0)
    row = (np.concatenate([start_pose(s.robot, q0), np.zeros(2 * n)]) if first_row is None
           else np.asarray(first_row, float))
    plant["F_contact"] = np.zeros(3) if first_force is None else np.asarray(first_force, float)
    controller.update({"q": q_m0, "dq": np.zeros(n), "q_ref": row[:n], "dq_ref": row[n:2 * n],
                       "ddq_ref": row[2 * n:]})
    return {"plant": plant, "controller": controller, "player": {"table": table, "periodic": bool(periodic)}}


def _literal(value: object) -> str:
    """A start value as Python source: floats by repr (round trip), arrays as nested lists."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_literal(x) for x in value) + "]"
    if isinstance(value, (bool, np.bool_)):
        return repr(bool(value))
    if isinstance(value, (int, np.integer)):
        return repr(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return '"' + str(value).replace("\\", "\\\\").replace('"', '\\"') + '"'


# The scenarios whose arms are the FMUs' start values, by number of joints (variables.WORKING_ARMS).
WORKING_ARM_SCENARIOS = {2: "two_link.yaml", 4: "closed_curve.yaml"}


def working_arms(scenario_dir: "Path") -> dict[int, dict[str, dict[str, object]]]:
    """WORKING_ARMS as the scenarios in `scenario_dir` give it: fmu_start_values with the
    nominal arm holding the start pose (the player plays its own hold table)."""
    from .scenario import load_scenario
    out = {}
    for n, name in WORKING_ARM_SCENARIOS.items():
        starts = fmu_start_values(load_scenario(scenario_dir / name))
        out[n] = {kind: starts[kind] for kind in ("plant", "controller")}
    return out


def working_arms_source(scenario_dir: "Path") -> str:
    """The WORKING_ARMS assignment of cycle_runner/variables.py, as Python source."""
    lines = ["WORKING_ARMS: dict[int, dict[str, dict[str, object]]] = {"]
    for n, kinds in working_arms(scenario_dir).items():
        lines.append(f"    {n}: {{")
        for kind, values in kinds.items():
            lines.append(f"        {_literal(kind)}: {{")
            lines += [f"            {_literal(name)}: {_literal(v)}," for name, v in values.items()]
            lines.append("        },")
        lines.append("    },")
    lines.append("}")
    return "\n".join(lines)


def update_working_arms(variables_py: "Path", scenario_dir: "Path") -> bool:
    """Rewrite the WORKING_ARMS block of variables.py from the scenarios; True if it changed."""
    text = variables_py.read_text()
    head, rest = text.split("# BEGIN WORKING_ARMS\n", 1)
    _, tail = rest.split("# END WORKING_ARMS\n", 1)
    new = head + "# BEGIN WORKING_ARMS\n" + working_arms_source(scenario_dir) + "\n# END WORKING_ARMS\n" + tail
    if new != text:
        variables_py.write_text(new)
    return new != text


if __name__ == "__main__":  # python -m cycle_runner.fmu_parameters: regenerate WORKING_ARMS
    from pathlib import Path
    root = Path(__file__).resolve().parent.parent
    changed = update_working_arms(root / "cycle_runner" / "variables.py", root / "scenarios")
    print("cycle_runner/variables.py: WORKING_ARMS " + ("updated" if changed else "up to date"))
