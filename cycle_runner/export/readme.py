"""README.md of an export folder: what is in it and how to run it in other tools."""
from __future__ import annotations

from .bake import BakedCycle


def readme(baked: BakedCycle, ssp_name: str, fmu_names: dict[str, str]) -> str:
    s = baked.scenario
    n, h, steps = s.ndof, s.cosim.step, baked.steps
    kind = "repeats (a closed cycle)" if baked.table.periodic else "holds its last row after the end"
    warm = ("The controller starts from the state in its `resources/warm_state.bin`, which its "
            "parameter `warm_state` names: the state the run's controller had at this cycle's start "
            "(set `warm_state` to \"\" for a cold start)." if baked.warm_state else
            "The controller starts cold, as the run's did (no pre-cycle hold).")
    return f"""\
# {s.name}, cycle {baked.cycle}: three FMUs and an SSP archive

Exported by `cycle-runner export` from `{s.path.name}`: {s.description.strip() or s.name}
The reference and push are {baked.source}.

| File | What it is |
|---|---|
| `{ssp_name}` | SSP 1.0 archive: `SystemStructure.ssd` (the wiring), `resources/*.ssv` (the scenario's parameter values, parameter set `scenario`), the three FMUs |
| `{fmu_names['player']}` | reference player: plays `q_ref`, `dq_ref`, `ddq_ref` ({n} joints each) and `F_contact` (3) from `resources/reference.csv`, {steps} rows every {h!r} s; the table {kind} |
| `{fmu_names['controller']}` | trajectory controller ({s.controller.law}), the nominal arm and the scenario's gains as start values |
| `{fmu_names['plant']}` | elastic-joint arm: the scenario's true arm and disturbances as start values, at rest at the start pose |
| `run_libcosim.py`, `run_ecos.py` | run the `.ssp` alone in libcosim or Ecos and write the plant's `q` to a CSV file |

All three are FMI 2.0 co-simulation FMUs (binaries for linux64, C sources in `sources/`). Their
start values are this cycle, so the FMUs alone, wired name for name, run it: no parameter needs
setting. One cycle lasts {steps * h!r} s ({steps} steps of {h!r} s); the SSP's default experiment
runs exactly that.

## Wiring (name for name)

| From | To |
|---|---|
| player `q_ref[i]`, `dq_ref[i]`, `ddq_ref[i]` | controller `q_ref[i]`, `dq_ref[i]`, `ddq_ref[i]` |
| player `F_contact[1..3]` | plant `F_contact[1..3]` |
| plant `q[i]`, `dq[i]` (motor side) | controller `q[i]`, `dq[i]` |
| controller `tau[i]` | plant `tau[i]` |

Every variable of each FMU: the cycle-runner documentation, `docs/fmus/`.

## libcosim (Open Simulation Platform)

```
pip install libcosimpy
python run_libcosim.py {ssp_name} --out q_libcosim.csv
```

or with the `cosim` command-line tool: `cosim run {ssp_name}`. libcosim reads the fixed
step from the default experiment's `com.opensimulationplatform` annotation ({h!r} s) and
applies the parameter set. Its coupling is Jacobi (every FMU steps from t_k on the others'
outputs at t_k, so the plant holds the controller's previous torque), and it counts time in
whole nanoseconds, as cycle-runner's own master does: with `cosim.coupling: jacobi` the
run's cycle and libcosim's agree bit for bit.

## Ecos

```
pip install ecospy
python run_ecos.py {ssp_name} --out q_ecos.csv
```

The script creates `EcosSimulation(step_size={h!r}, ssp_path=...)` and initialises with the
parameter set `scenario`. Ecos is Jacobi too but keeps a floating-point clock
(t_k+1 = t_k + h): its communication points differ from the nanosecond grid by rounding,
which the sliding-mode laws amplify to a small difference from cycle-runner (measured on a
1 s cycle: 2e-12 rad in cycle 1, 7e-6 rad in cycle 2 after the push); on a step that
is a power of two (e.g. 2^-9 s) both clocks are exact and the runs agree bit for bit.

## Other tools

Any SSP 1.0 importer (not tested here; e.g. OMSimulator: `OMSimulator {ssp_name}`) or any
FMI 2.0 co-simulation master can run the three FMUs: connect them as above and step at
{h!r} s. {warm}
The player's outputs depend on time only, so its place in a Gauss-Seidel order does not
matter; put the controller before the plant for cycle-runner's default coupling
(`gauss-seidel`), or step all at once for Jacobi.
"""
