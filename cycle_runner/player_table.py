"""The reference player's table: one cycle's controller reference and contact force as
the CSV file the player FMU reads from its resources/ (fmu/player/model.c).

Header ``time,q_ref[1],..,q_ref[n],dq_ref[1],..,ddq_ref[n],F_contact[1],..,F_contact[3]``,
then one row per sample t_k = k h. Values are written with Python's shortest round-trip
repr, so the C library's strtod reads back the same doubles, bit for bit.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

TABLE_FILE = "reference.csv"


def columns(ndof: int) -> list[str]:
    """The table's header names, time first, then the player's outputs in order."""
    names = ["time"]
    for base in ("q_ref", "dq_ref", "ddq_ref"):
        names += [f"{base}[{k + 1}]" for k in range(ndof)]
    return names + [f"F_contact[{k + 1}]" for k in range(3)]


@dataclass(frozen=True)
class PlayerTable:
    """One cycle's inputs: t (N,) s; reference (N, 3n) rows [q_ref, dq_ref, ddq_ref] in
    rad, rad/s, rad/s2; force (N, 3) N in the base frame; periodic: the cycle repeats
    (a closed curve) or the last row holds (an open reference)."""

    t: np.ndarray
    reference: np.ndarray
    force: np.ndarray
    periodic: bool

    @property
    def ndof(self) -> int:
        return self.reference.shape[1] // 3

    @property
    def step(self) -> float:
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else 0.0

    def csv(self) -> str:
        """The table as the player reads it."""
        rows = np.column_stack([self.t, self.reference, self.force])
        lines = [",".join(columns(self.ndof))]
        lines += [",".join(repr(float(x)) for x in row) for row in rows]
        return "\n".join(lines) + "\n"


def hold_table(q: np.ndarray) -> PlayerTable:
    """A one-row table that holds the pose q (rad): zero rates, accelerations and force."""
    q = np.asarray(q, float)
    n = len(q)
    ref = np.concatenate([q, np.zeros(2 * n)])[None, :]
    return PlayerTable(np.zeros(1), ref, np.zeros((1, 3)), periodic=True)


def read_table(path: Path, periodic: bool = True) -> PlayerTable:
    """A table file back as arrays (for checks and tests); ValueError on a wrong header."""
    lines = Path(path).read_text().splitlines()
    header = lines[0].split(",")
    n = (len(header) - 4) // 3
    if header != columns(n):
        raise ValueError(f"{path}: the header is not a player table's")
    data = np.array([[float(x) for x in line.split(",")] for line in lines[1:] if line.strip()])
    return PlayerTable(data[:, 0], data[:, 1:1 + 3 * n], data[:, 1 + 3 * n:], periodic)
