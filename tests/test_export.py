"""`cycle-runner export`: the files it writes, the SSP archive's wiring and parameter values,
the player's table, and its one-line errors (exit 2)."""
from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from _short_scenarios import short_closed_curve
from cycle_runner.cli import main
from cycle_runner.export.bake import bake_cycle
from cycle_runner.fmus import build_fmu, validate
from cycle_runner.scenario import load_scenario

SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("export")
    path = short_closed_curve(tmp)
    out = tmp / "out"
    assert main(["export", str(path), "--out", str(out)]) == 0
    return path, out


def test_the_folder_holds_three_fmus_the_archive_a_readme_and_two_scripts(exported):
    _, out = exported
    assert sorted(p.name for p in out.iterdir()) == [
        "CycleRunnerController.fmu", "CycleRunnerPlant.fmu", "CycleRunnerPlayer.fmu", "README.md",
        "run_ecos.py", "run_libcosim.py", "short_cycle-cycle01.ssp"]
    readme = (out / "README.md").read_text()
    for text in ("## libcosim", "## Ecos", "## Other tools", "python run_libcosim.py short_cycle-cycle01.ssp",
                 "1000 rows every 0.001 s", "the unlearned reference"):
        assert text in readme, text
    with zipfile.ZipFile(out / "short_cycle-cycle01.ssp") as ssp:
        inside = {n: ssp.read(n) for n in ssp.namelist() if n.endswith(".fmu")}
    for fmu in ("CycleRunnerController.fmu", "CycleRunnerPlant.fmu", "CycleRunnerPlayer.fmu"):
        assert validate(out / fmu) == []
        # the archive holds the delivered FMUs, reference results included
        assert inside[f"resources/{fmu}"] == (out / fmu).read_bytes()
        with zipfile.ZipFile(out / fmu) as z:
            assert f"documentation/cross-check/{fmu[:-4]}_ref.csv" in z.namelist()
    # the scripts import only their engine and the standard library
    for script in ("run_libcosim.py", "run_ecos.py"):
        assert "cycle_runner" not in (out / script).read_text()


def test_the_system_structure_wires_the_three_fmus_name_for_name(exported):
    _, out = exported
    with zipfile.ZipFile(out / "short_cycle-cycle01.ssp") as z:
        names = set(z.namelist())
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    assert names == {"SystemStructure.ssd", "resources/plant.ssv", "resources/controller.ssv",
                     "resources/player.ssv", "resources/CycleRunnerPlant.fmu",
                     "resources/CycleRunnerController.fmu", "resources/CycleRunnerPlayer.fmu"}
    assert root.get("version") == "1.0"
    wires = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in root.iter(SSD + "Connection")}
    assert len(wires) == 6 * 4 + 3
    assert ("player", "q_ref[3]", "controller", "q_ref[3]") in wires
    assert ("player", "F_contact[2]", "plant", "F_contact[2]") in wires
    assert ("plant", "dq[4]", "controller", "dq[4]") in wires
    assert ("controller", "tau[1]", "plant", "tau[1]") in wires
    assert all(se == "player" or ec == sc for se, sc, ee, ec in wires)
    experiment = root.find(SSD + "DefaultExperiment")
    assert float(experiment.get("stopTime")) == 1.0
    step = next(e for e in experiment.iter() if e.tag.endswith("FixedStepAlgorithm"))
    assert float(step.get("baseStepSize")) == 0.001


def test_the_parameter_values_are_the_scenarios(exported):
    path, out = exported
    baked = bake_cycle(load_scenario(path))
    with zipfile.ZipFile(out / "short_cycle-cycle01.ssp") as z:
        for kind in ("plant", "controller", "player"):
            root = ET.fromstring(z.read(f"resources/{kind}.ssv"))
            assert root.get("name") == "scenario"
            got = {p.get("name"): p[0] for p in root.iter(SSV + "Parameter")}
            model = build_fmu(kind, 4).model
            params = {k: v for k, v in baked.starts[kind].items() if model.variable(k).causality == "parameter"}
            want = dict((s.name, v) for s, v in model.assignments(params))
            assert set(got) == set(want), kind
            for name, v in want.items():
                text = got[name].get("value")
                if isinstance(v, bool):
                    assert text == ("true" if v else "false")
                elif isinstance(v, str):
                    assert text == v
                else:
                    assert float(text) == v, name
    # the plant's true arm: the nominal masses perturbed within the scenario's 15 %
    nominal = load_scenario(path).robot.mass
    true = np.array([float(got) for got in baked.starts["plant"]["mass"]])
    assert np.all(np.abs(true / nominal - 1) <= 0.15) and np.any(true != nominal)


def test_the_players_table_is_the_cycles_reference_and_push(exported):
    path, out = exported
    with zipfile.ZipFile(out / "CycleRunnerPlayer.fmu") as z:
        lines = z.read("resources/reference.csv").decode().splitlines()
    data = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    baked = bake_cycle(load_scenario(path))
    assert data.shape == (1000, 1 + 12 + 3)
    assert np.array_equal(data[:, 0], baked.table.t)
    assert np.array_equal(data[:, 1:13], baked.table.reference)
    assert np.array_equal(data[:, 13:], baked.table.force)
    # the push: cycle 1's magnitude (20 N +/- 2 N) along (-0.6, -0.8, 0) between the ramps
    push = np.linalg.norm(data[:, 13:], axis=1)
    assert 18.0 <= push.max() <= 22.0 and push[0] == 0.0 and push[999] == 0.0


@pytest.mark.parametrize("args, message", [
    (["--cycle", "2"], "error: cycle-runner export: --cycle 2 needs --run RUN_DIR (without a run only the "
                       "unlearned cycle 1 exists)"),
    (["--run", "{tmp}/nowhere"], "error: --run {tmp}/nowhere: no such folder"),
    (["--run", "{tmp}/empty", "--cycle", "3"], "error: --run {tmp}/empty: cycle 3 did not finish there "
                                               "(no cycle-03.state.npz; finished: none)"),
    (["--cycle", "0", "--run", "{tmp}/empty"], "error: --cycle 0: cycles count from 1"),
])
def test_bad_arguments_are_one_line_and_exit_2(tmp_path, capsys, args, message):
    path = short_closed_curve(tmp_path)
    (tmp_path / "empty").mkdir()
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    assert main(["export", str(path), "--out", str(tmp_path / "out"), *args]) == 2
    assert capsys.readouterr().err.strip() == message.replace("{tmp}", str(tmp_path))
    assert not (tmp_path / "out").exists()


def test_a_missing_out_or_a_bad_scenario_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["export", "scenarios/closed_curve.yaml"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: cycle-runner export: the following arguments are required: --out") \
        and "\n" not in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [\n")
    assert main(["export", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {bad}:") and "\n" not in err


def test_a_run_of_another_set_up_is_refused(tmp_path, capsys):
    import json
    path = short_closed_curve(tmp_path)
    run = tmp_path / "run"
    run.mkdir()
    meta = {"scenario": "short_cycle", "law": "fastsmc", "step": 0.001, "sources_sha256": "0" * 64}
    np.savez(run / "cycle-01.state.npz", u=np.zeros((1000, 4)), meta=np.array(json.dumps(meta)))
    assert main(["export", str(path), "--out", str(tmp_path / "out"), "--run", str(run), "--cycle", "1"]) == 2
    assert capsys.readouterr().err.strip() == f"error: --run {run}: the scenario or robot file changed since the run"
    np.savez(run / "cycle-01.state.npz", u=np.zeros((1000, 4)), meta=np.array(json.dumps(dict(meta, law="smc"))))
    assert main(["export", str(path), "--out", str(tmp_path / "out"), "--run", str(run)]) == 2
    assert capsys.readouterr().err.strip() == (f"error: --run {run}: the run was made with law 'smc', "
                                               "the scenario has 'fastsmc'")
