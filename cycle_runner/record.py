"""One assembly cycle's signals, recorded by the co-simulation loop into preallocated arrays.

The step loop writes row k of each array in place (``rec.q[k] = ...`` or through views it
took once before the loop) and bumps ``steps_done``; it never allocates, encodes or writes.
Everything downstream (metrics, learning, the MCAP log) reads ``[:steps_done]`` only, so a
cycle that stopped early (an FMU error) is still a valid, shorter record.

Units: s, rad, rad/s, rad/s^2, m, N m, N, J. Joint arrays are (N, n); task-space arrays are
(N, 3) in the base frame.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

# name -> shape kind: "t" (N,), "n" (N, ndof), "3" (N, 3); dtype float64 unless listed in _BOOL.
_LAYOUT: dict[str, str] = {
    "t": "t",
    "q": "n",              # motor side (encoders), what the controller sees
    "dq": "n",
    "q_link": "n",         # link side, where the arm really is
    "dq_link": "n",
    "q_ref": "n",          # reference given to the controller (motor side, pre-deflected)
    "dq_ref": "n",
    "ddq_ref": "n",
    "tool": "3",           # true tool position (plant output, includes deflection)
    "tool_ref": "3",       # the curve the tool should trace
    "tau": "n",            # commanded torque (controller output)
    "tau_applied": "n",    # torque after saturation (plant)
    "sigma": "n",          # sliding variable
    "gain": "n",           # adaptive gain L
    "fuzzy": "n",          # fuzzy compensation P
    "disturbance": "n",    # controller's disturbance estimate, joint torque
    "F_contact": "3",      # human contact force, world frame
    "saturated": "n",      # bool: the joint's torque hit its limit in this step
    "energy": "t",         # plant total energy
}
_BOOL = {"saturated"}


@dataclass
class CycleRecord:
    """Signals of one cycle; row k is step k. See the module docstring for units."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    q_link: np.ndarray
    dq_link: np.ndarray
    q_ref: np.ndarray
    dq_ref: np.ndarray
    ddq_ref: np.ndarray
    tool: np.ndarray
    tool_ref: np.ndarray
    tau: np.ndarray
    tau_applied: np.ndarray
    sigma: np.ndarray
    gain: np.ndarray
    fuzzy: np.ndarray
    disturbance: np.ndarray
    F_contact: np.ndarray
    saturated: np.ndarray
    energy: np.ndarray
    steps_done: int = 0

    @classmethod
    def allocate(cls, steps: int, ndof: int) -> "CycleRecord":
        """Arrays for ``steps`` rows, zero-filled (NaN would hide nothing useful and zeros keep
        an unfinished row harmless); ``steps_done`` starts at 0."""
        if steps < 1 or ndof < 1:
            raise ValueError(f"CycleRecord.allocate needs steps >= 1 and ndof >= 1, got {steps}, {ndof}")
        shapes = {"t": (steps,), "n": (steps, ndof), "3": (steps, 3)}
        arrays = {
            name: np.zeros(shapes[kind], dtype=bool if name in _BOOL else np.float64)
            for name, kind in _LAYOUT.items()
        }
        return cls(**arrays, steps_done=0)

    @property
    def capacity(self) -> int:
        """Rows allocated."""
        return int(self.t.shape[0])

    @property
    def ndof(self) -> int:
        return int(self.q.shape[1])

    def done(self) -> "CycleRecord":
        """A view holding only the rows written so far (no copy)."""
        n = self.steps_done
        if not 0 <= n <= self.capacity:
            raise ValueError(f"steps_done = {n} outside 0..{self.capacity}")
        arrays = {f.name: getattr(self, f.name)[:n] for f in fields(self) if f.name != "steps_done"}
        return CycleRecord(**arrays, steps_done=n)

    @staticmethod
    def signal_names() -> tuple[str, ...]:
        return tuple(_LAYOUT)
