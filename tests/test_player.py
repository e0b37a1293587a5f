"""The reference-player FMU (fmu/player/): plays a table from its resources/ exactly on the
table's grid, interpolates between rows, repeats (periodic) or holds its last row
(one-shot), and refuses a bad table at initialisation with fmi2Error and a message."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cycle_runner.cosim import CosimError, FMUInstance
from cycle_runner.fmus import build_fmu, validate
from cycle_runner.player_table import PlayerTable, columns

N = 2
T = np.arange(4) * 0.01
REF = np.array([[0.1 * k + j for j in range(3 * N)] for k in range(4)])  # row k, column j
FORCE = np.array([[-k, 2.0 * k, 0.5] for k in range(4)], float)
TABLE = PlayerTable(T, REF, FORCE, periodic=True)


def player(csv: str | None = None, periodic: bool | None = None, name: str = "player") -> FMUInstance:
    built = build_fmu("player", N, resources={"reference.csv": (csv or TABLE.csv()).encode()},
                      starts=None if periodic is None else {"periodic": periodic})
    return FMUInstance(built, name)


def outputs(p: FMUInstance) -> np.ndarray:
    return np.concatenate([p.get_real(b) for b in ("q_ref", "dq_ref", "ddq_ref", "F_contact")])


def test_rows_on_the_grid_exactly_interpolated_between_and_periodic():
    p = player()
    try:
        p.initialize(0.0)
        row = lambda k: np.concatenate([REF[k % 4], FORCE[k % 4]])
        assert np.array_equal(outputs(p), row(0))
        seen = []
        t = 0.0
        for k in range(1, 10):   # 0.01 s steps: rows 1, 2, 3, then 0, 1, ... (period 0.04 s)
            p.slave.doStep(t, 0.01)
            t = k * 0.01
            seen.append(np.array_equal(outputs(p), row(k)))
        assert seen == [True] * 9
        p.slave.doStep(t, 0.005)  # t = 0.095: halfway between row 9 % 4 = 1 and row 2
        assert np.allclose(outputs(p), 0.5 * (row(1) + row(2)), rtol=0, atol=1e-14)
        p.slave.doStep(t + 0.005, 0.01)  # t = 0.105: halfway between rows 2 and 3
        assert np.allclose(outputs(p), 0.5 * (row(2) + row(3)), rtol=0, atol=1e-14)
    finally:
        p.free()


def test_one_shot_holds_the_last_row():
    p = player(periodic=False)
    try:
        p.initialize(0.0)
        for k in range(8):
            p.slave.doStep(k * 0.01, 0.01)
        assert np.array_equal(outputs(p), np.concatenate([REF[3], FORCE[3]]))
    finally:
        p.free()


def test_a_table_on_another_grid_starts_where_its_time_starts():
    later = PlayerTable(T + 1.0, REF, FORCE, periodic=False)
    p = player(later.csv())
    try:
        p.initialize(0.0)            # before the first row: the first row
        assert np.array_equal(outputs(p), np.concatenate([REF[0], FORCE[0]]))
        p.slave.doStep(0.0, 1.02)    # t = 1.02: row 2
        assert np.array_equal(outputs(p), np.concatenate([REF[2], FORCE[2]]))
    finally:
        p.free()


def _bad(text: str) -> str:
    # one build; the bad table is written beside the good one in the instance's resources/
    p = player(name="bad")
    (Path(p._unzip) / "resources" / "bad.csv").write_text(text)
    p.set_parameters({"table": "bad.csv"})
    try:
        with pytest.raises(CosimError) as e:
            p.initialize(0.0)
        assert e.value.status == 3   # fmi2Error
        return p.log.last_error()
    finally:
        p.free()


HEADER = ",".join(columns(N))
ROW = ",".join(["0.0"] * (3 * N + 4))


@pytest.mark.parametrize("text, message", [
    ("time,q[1]\n0,1\n", "table bad.csv line 1: the header must be time,q_ref[1],...,F_contact[3] "
                         "(the 9 outputs in order)"),
    (HEADER + "\n", "table bad.csv has no rows after its header"),
    (HEADER + "\n" + ROW + "\n0.001,1,2\n", "table bad.csv line 3: 3 values, 10 expected "
                                            "(time and 9 columns)"),
    (HEADER + "\n" + ROW + ",7\n", "table bad.csv line 2: more than 10 values"),
    (HEADER + "\n" + ROW.replace("0.0", "x", 2) + "\n", "table bad.csv line 2: a value is not a finite number"),
    (HEADER + "\n" + ROW + "\n" + ROW + "\n", "table bad.csv line 3: time 0 does not increase (previous 0)"),
    (HEADER + "\n" + ROW + "\n" + ROW.replace("0.0", "0.1", 1) + "\n" + ROW.replace("0.0", "0.25", 1) + "\n",
     "table bad.csv line 4: time 0.25 is off the uniform grid 0 + 2 * 0.1"),
    (HEADER + "\n" + ROW.replace("0.0", "nan") + "\n", "table bad.csv line 2: a value is not a finite number"),
])
def test_a_bad_table_is_refused_at_initialisation_with_its_line(text, message):
    assert _bad(text) == message


def test_a_missing_table_or_a_name_outside_resources_is_refused():
    for name, message in (("missing.csv", "cannot open the table missing.csv (looked for "),
                          ("../x.csv", "the table '../x.csv' must be a file name inside the FMU's resources/ folder")):
        p = player(name="bad-name")
        try:
            p.set_parameters({"table": name})
            with pytest.raises(CosimError):
                p.initialize(0.0)
            assert p.log.last_error().startswith(message)
        finally:
            p.free()


def test_state_round_trip_and_reset_replay_the_same():
    p = player()
    try:
        p.initialize(0.0)
        p.slave.doStep(0.0, 0.01)
        data = p.serialize_state()
        p.slave.doStep(0.01, 0.015)
        after = outputs(p)
        p.deserialize_state(data)
        assert np.array_equal(outputs(p), np.concatenate([REF[1], FORCE[1]]))
        p.slave.doStep(0.01, 0.015)
        assert np.array_equal(outputs(p), after)
        p.slave.reset()              # reads its table again at the next initialisation
        p.initialize(0.0)
        assert np.array_equal(outputs(p), np.concatenate([REF[0], FORCE[0]]))
    finally:
        p.free()


def test_fmpy_validates_the_player():
    assert validate(build_fmu("player", 4).path) == []
