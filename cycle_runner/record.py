"""One assembly cycle's signals, row k describing step k (t_k = k h).

How a cycle's record is filled: the co-simulation loop (cosim.CoSimulation.run) writes the
FMUs' outputs into two preallocated blocks, the plant's (S + 1 rows: its outputs at t_0..t_S)
and the controller's (S rows: its outputs of steps 0..S-1). After the cycle,
cycle.AssemblyRun.record copies them, with the reference and the push, into a CycleRecord of
``rows = S + 1`` rows, S the steps completed (all of them, or those before an FMU error):

- state signals (q, dq, q_link, dq_link, tool, energy): the plant's output row k, the state
  at t_k;
- step signals: the controller's outputs of step k (tau, sigma, adaptive_gain, fuzzy,
  disturbance, F_hat) and what the plant applied over step k (tau_applied, saturated), which the
  plant reports in its output row k + 1; so sat(tau[k]) == tau_applied[k] (under Gauss-Seidel
  coupling; under Jacobi the plant applies the previous step's command, tau_applied[k] =
  sat(tau[k - 1]));
- inputs (q_ref, dq_ref, ddq_ref, tool_ref, F_contact): what step k was given.

The last row (k = S) is the state at the end; no step starts there, so its step signals repeat
step S - 1's. Metrics and learning read the steps, rows ``[:rows - 1]``; the MCAP log reads
every row.

Units: s, rad, rad/s, rad/s^2, m, N m, N, J. Joint arrays are (rows, n); task-space arrays are
(rows, 3) in the base frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

# Shape kinds: "t" (rows,), "n" (rows, ndof), "3" (rows, 3).
_SHAPE_KINDS = ("t", "n", "3")


def _signal(shape: str, doc: str, dtype: type = np.float64):
    """A CycleRecord array field; its shape kind, dtype and meaning live in the field's metadata."""
    assert shape in _SHAPE_KINDS
    return field(metadata={"shape": shape, "dtype": dtype, "doc": doc})


@dataclass
class CycleRecord:
    """Signals of one cycle; row k is step k (see the module docstring for units and rows).

    The fields below are the one list of the record's signals: allocate, done and
    signal_names follow from them.
    """

    t: np.ndarray = _signal("t", "time t_k = k h, s")
    q: np.ndarray = _signal("n", "motor side angle (encoders), what the controller sees")
    dq: np.ndarray = _signal("n", "motor side velocity")
    q_link: np.ndarray = _signal("n", "link side angle, where the arm really is")
    dq_link: np.ndarray = _signal("n", "link side velocity")
    q_ref: np.ndarray = _signal("n", "reference given to the controller (motor side, pre-deflected)")
    dq_ref: np.ndarray = _signal("n", "its velocity")
    ddq_ref: np.ndarray = _signal("n", "its acceleration")
    tool: np.ndarray = _signal("3", "true tool position (plant output, includes deflection)")
    tool_ref: np.ndarray = _signal("3", "the curve the tool should trace")
    tau: np.ndarray = _signal("n", "commanded torque of step k (controller output)")
    tau_applied: np.ndarray = _signal("n", "torque the plant applied over step k, sat(tau)")
    sigma: np.ndarray = _signal("n", "sliding variable")
    adaptive_gain: np.ndarray = _signal("n", "adaptive gain L of the FASTSMC law")
    fuzzy: np.ndarray = _signal("n", "fuzzy compensation P")
    disturbance: np.ndarray = _signal("n", "controller's disturbance estimate, joint torque")
    F_contact: np.ndarray = _signal("3", "human contact force, world frame")
    F_hat: np.ndarray = _signal("3", "controller's push estimate of step k (filtered), world frame")
    saturated: np.ndarray = _signal("n", "the joint's torque hit its limit over step k", bool)
    energy: np.ndarray = _signal("t", "plant total energy")
    rows: int = 0

    @classmethod
    def allocate(cls, capacity: int, ndof: int) -> "CycleRecord":
        """Arrays for ``capacity`` rows, zero-filled (NaN would hide nothing useful and zeros keep
        an unfinished row harmless); ``rows`` (the rows filled) starts at 0."""
        if capacity < 1 or ndof < 1:
            raise ValueError(f"CycleRecord.allocate needs capacity >= 1 and ndof >= 1, got {capacity}, {ndof}")
        shapes = {"t": (capacity,), "n": (capacity, ndof), "3": (capacity, 3)}
        arrays = {f.name: np.zeros(shapes[f.metadata["shape"]], dtype=f.metadata["dtype"])
                  for f in _SIGNAL_FIELDS}
        return cls(**arrays, rows=0)

    @property
    def capacity(self) -> int:
        """Rows allocated."""
        return int(self.t.shape[0])

    @property
    def ndof(self) -> int:
        return int(self.q.shape[1])

    def done(self) -> "CycleRecord":
        """A view holding only the rows filled (no copy)."""
        n = self.rows
        if not 0 <= n <= self.capacity:
            raise ValueError(f"rows = {n} outside 0..{self.capacity}")
        return CycleRecord(**{f.name: getattr(self, f.name)[:n] for f in _SIGNAL_FIELDS}, rows=n)

    @staticmethod
    def signal_names() -> tuple[str, ...]:
        return SIGNALS


_SIGNAL_FIELDS = tuple(f for f in fields(CycleRecord) if "shape" in f.metadata)
SIGNALS: tuple[str, ...] = tuple(f.name for f in _SIGNAL_FIELDS)
