"""A scenario's assembly cycle baked into FMUs: the player's table (the cycle's reference
and push) and the start values of all three FMUs (the scenario's arm, gains and
disturbances), so that the FMUs alone are that cycle.

The reference is the one AssemblyRun gives the controller: the pre-deflected joint path
plus, for cycle K of a finished run, the correction learned up to cycle K - 1 (read from
the run's cycle-(K-1).state.npz); the push is cycle K's magnitude on the scenario's force
profile. The plant gets the run's true arm (the nominal one perturbed as the scenario's
uncertainty says) and cycle K's noise seed. The controller starts warm, as in the run: from
the state it had at the start of cycle K (after the pre-cycle hold for cycle 1, recomputed;
after cycle K - 1 from the run's state file), which its parameter warm_state names.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..fmu_parameters import fmu_start_values
from ..fmus import KINDS, BuiltFMU, build_fmu
from ..player_table import TABLE_FILE, PlayerTable

WARM_STATE_FILE = "warm_state.bin"
from ..scenario import Scenario


class ExportError(ValueError):
    """The cycle cannot be exported as asked; the message is one line."""


@dataclass(frozen=True)
class BakedCycle:
    """One cycle of a scenario, ready to build: its table and the FMUs' start values."""

    scenario: Scenario
    cycle: int
    table: PlayerTable
    starts: dict[str, dict[str, object]]
    source: str                         # where the reference came from, for the README
    warm_state: bytes | None = None     # the controller's serialized state at the cycle's start

    @property
    def steps(self) -> int:
        return len(self.table.t)


def _sources_digest(scenario: Scenario) -> str:
    """SHA-256 over the scenario's source files, as a run's state files record it
    (AssemblyRun.sources_digest)."""
    import hashlib
    h = hashlib.sha256()
    for src in scenario.sources:
        h.update(src.path.name.encode() + b"\0" + src.text.encode() + b"\0")
    return h.hexdigest()


def run_correction(scenario: Scenario, run_dir: Path, cycle: int,
                   steps: int) -> tuple[np.ndarray, bytes | None]:
    """(u, controller state): the correction u (steps, n) rad cycle `cycle` of the run in
    `run_dir` ran with and the controller's serialized state it started from, both as
    cycle - 1 left them in its state file (cycle 1: zero and None). ExportError if the run
    did not finish that cycle or is of another scenario set-up."""
    state = run_dir / f"cycle-{cycle:02d}.state.npz"
    if not run_dir.is_dir():
        raise ExportError(f"--run {run_dir}: no such folder")
    if not state.is_file():
        done = sorted(p.name for p in run_dir.glob("cycle-*.state.npz"))
        raise ExportError(f"--run {run_dir}: cycle {cycle} did not finish there (no {state.name}; "
                          f"finished: {', '.join(done) if done else 'none'})")
    with np.load(state, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
    for key, want in (("scenario", scenario.name), ("law", scenario.controller.law), ("step", scenario.cosim.step)):
        if meta.get(key) != want:
            raise ExportError(f"--run {run_dir}: the run was made with {key} {meta.get(key)!r}, "
                              f"the scenario has {want!r}")
    if meta.get("sources_sha256") != _sources_digest(scenario):
        raise ExportError(f"--run {run_dir}: the scenario or robot file changed since the run")
    if cycle == 1:
        return np.zeros((steps, scenario.ndof)), None
    with np.load(run_dir / f"cycle-{cycle - 1:02d}.state.npz", allow_pickle=False) as z:
        u = np.array(z["u"])
        controller = np.array(z["controller"]).tobytes()
    if u.shape != (steps, scenario.ndof):
        raise ExportError(f"--run {run_dir}: its correction has shape {u.shape}, the scenario's cycle "
                          f"needs {(steps, scenario.ndof)}")
    return u, controller


def state_after_hold(scenario: Scenario) -> bytes | None:
    """The controller's serialized state after the scenario's pre-cycle hold (None: no hold),
    as a run computes it before cycle 1."""
    from ..cycle import AssemblyRun
    if scenario.cosim.hold <= 0:
        return None
    run = AssemblyRun(scenario, None, log=False)
    try:
        run.hold()
        return run.controller.serialize_state()
    finally:
        run.free()


def bake_cycle(scenario: Scenario, run_dir: Path | None = None, cycle: int = 1) -> BakedCycle:
    """Cycle `cycle` of `scenario` (of the run in `run_dir`, else unlearned) as a BakedCycle."""
    from ..cycle import build_reference
    from ..disturbances import contact_force_profile, cycle_push_magnitudes
    from ..learning import Learner
    from ..stiffness import predeflected_reference
    from ..uncertainty import perturbed_arm
    s = scenario
    if cycle < 1:
        raise ExportError(f"--cycle {cycle}: cycles count from 1")
    if run_dir is None and cycle != 1:
        raise ExportError(f"--cycle {cycle} needs --run RUN_DIR (without a run only the unlearned cycle 1 exists)")
    reference = build_reference(s, s.robot)
    ref = predeflected_reference(s.robot, reference)
    steps = len(ref.t)
    if run_dir is not None:
        u, warm = run_correction(s, Path(run_dir), cycle, steps)
        ref = ref.offset_by(Learner.offset(u, s.cosim.step, reference.periodic))
        source = f"cycle {cycle} of the run {run_dir}"
    else:
        source = "the unlearned reference (cycle 1, no run)"
        warm = None
    if cycle == 1:
        warm = state_after_hold(s)
    contact = s.disturbances.contact
    if contact is None:
        force = np.zeros((steps, 3))
    else:
        push = cycle_push_magnitudes(contact.magnitude, contact.variation, max(cycle, s.cycle.iterations),
                                     contact.seed)[cycle - 1]
        force = push * contact_force_profile(ref.t, 1.0, contact.direction, contact.ramp_on, contact.ramp_off)
    table = PlayerTable(ref.t.copy(), np.hstack([ref.q, ref.dq, ref.ddq]), force, bool(reference.periodic))
    true_arm = perturbed_arm(s.robot, s.uncertainty.inertial, s.uncertainty.seed)
    starts = fmu_start_values(s, true_arm=true_arm, first_row=table.reference[0], first_force=table.force[0],
                              periodic=table.periodic, table=TABLE_FILE)
    # the run reseeds the plant's torque noise every cycle
    starts["plant"]["noise_seed"] = s.disturbances.noise_seed + cycle
    if warm is not None:
        starts["controller"]["warm_state"] = WARM_STATE_FILE
    return BakedCycle(s, cycle, table, starts, source, warm)


def build_baked(baked: BakedCycle, build_dir: Path | None = None) -> dict[str, BuiltFMU]:
    """The three FMUs of a baked cycle: start values the cycle's, the player's table in its resources/."""
    n = baked.scenario.ndof
    resources = {"player": {TABLE_FILE: baked.table.csv().encode()},
                 "controller": {WARM_STATE_FILE: baked.warm_state} if baked.warm_state else {}}
    return {kind: build_fmu(kind, n, build_dir, starts=baked.starts[kind], resources=resources.get(kind))
            for kind in KINDS}
