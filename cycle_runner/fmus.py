"""Build the controller and plant FMUs from fmu/ and cache them by content hash.

An FMU is built per (kind, number of joints): its modelDescription.xml and C
variable tables are generated from cycle_runner.variables, its C sources are
copied flat into ``sources/`` (so any importer can rebuild it, e.g. with
``fmpy compile``), and the system C compiler makes ``binaries/linux64``.
"""
from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from . import codegen
from .variables import ModelVariables, controller_variables, plant_variables, player_variables

def _fmu_root() -> Path:
    """fmu/ of the checkout, or the copy installed as the package data cycle_runner.fmu."""
    checkout = Path(__file__).resolve().parent.parent / "fmu"
    if checkout.is_dir():
        return checkout
    return Path(__file__).resolve().parent / "fmu"


FMU_ROOT = _fmu_root()

def _default_build_dir() -> Path:
    """build/fmus/ in a checkout; the user's cache folder for an installed package."""
    checkout = Path(__file__).resolve().parent.parent
    if (checkout / "fmu").is_dir():
        return checkout / "build" / "fmus"
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return cache / "cycle-runner" / "fmus"


DEFAULT_BUILD_DIR = _default_build_dir()
# The player plays one cycle's reference and contact force from a table in its resources/.
KINDS = ("plant", "controller", "player")
ARM_KINDS = ("plant", "controller")   # the kinds built with fmu/arm/
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden",
          "-Wall", "-Wextra", "-Werror"]
FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")


class BuildError(RuntimeError):
    """An FMU could not be built; the message says why and what to do."""


@dataclass(frozen=True)
class BuiltFMU:
    kind: str
    ndof: int
    path: Path
    guid: str
    model: ModelVariables


def model_variables(kind: str, ndof: int, starts: Mapping[str, object] | None = None) -> ModelVariables:
    """The variables of a kind of FMU; start values `starts`, else the working arm's."""
    if kind == "plant":
        return plant_variables(ndof, starts)
    if kind == "controller":
        return controller_variables(ndof, starts)
    if kind == "player":
        return player_variables(ndof, starts)
    raise ValueError(f"unknown FMU kind {kind!r}; allowed: {', '.join(KINDS)}")


def _fmi2_header_dir() -> Path:
    import fmpy
    return Path(fmpy.__file__).resolve().parent / "c-code"


def _source_files(kind: str) -> list[Path]:
    if not FMU_ROOT.is_dir():
        raise BuildError(f"FMU sources not found at {FMU_ROOT}; reinstall cycle-runner "
                         "('pip install .' or 'pip install -e .' from its checkout)")
    files: list[Path] = []
    for folder in ("fmi2", *(("arm",) if kind in ARM_KINDS else ()), kind):  # with subfolders (controller/laws/), copied flat
        files += sorted(p for p in (FMU_ROOT / folder).rglob("*") if p.suffix in (".c", ".h"))
    headers = _fmi2_header_dir()
    files += [headers / name for name in FMI2_HEADERS]
    return files


def find_compiler() -> str:
    """The C compiler: $CC, else cc, gcc or clang on PATH."""
    for candidate in ([os.environ["CC"]] if os.environ.get("CC") else []) + ["cc", "gcc", "clang"]:
        found = shutil.which(candidate)
        if found:
            return found
    raise BuildError("no C compiler found (looked for $CC, cc, gcc, clang); install one, "
                     "e.g. 'apt-get install gcc', or set CC")


def _content_hash(kind: str, ndof: int, files: list[Path], model: ModelVariables,
                  resources: Mapping[str, bytes]) -> str:
    h = hashlib.sha256()
    for name in sorted(resources):
        h.update(b"resource:" + name.encode() + b"\0" + resources[name])
    h.update(f"{kind}:{ndof}:fmi2:{platform.machine()}:".encode())
    h.update(repr(model.variables).encode())
    h.update(repr(model.relations).encode())
    h.update(Path(codegen.__file__).read_bytes())
    h.update(" ".join(CFLAGS).encode())
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def default_resources(kind: str, model: ModelVariables) -> dict[str, bytes]:
    """The files of an FMU's resources/ when none are given: the player's table holds the
    start pose its variables' controller counterparts start from (the working arm's)."""
    if kind != "player":
        return {}
    from .player_table import TABLE_FILE, hold_table
    from .variables import WORKING_ARMS
    q = WORKING_ARMS.get(model.ndof, {}).get("controller", {}).get("q_ref", [0.0] * model.ndof)
    return {TABLE_FILE: hold_table(q).csv().encode()}


def build_fmu(kind: str, ndof: int, build_dir: Path | None = None,
              starts: Mapping[str, object] | None = None,
              resources: Mapping[str, bytes] | None = None) -> BuiltFMU:
    """Build (or take from the cache) the `kind` FMU for `ndof` joints, with start values
    `starts` (variable -> value; default the working arm's) and the files `resources`
    (name -> bytes) in its resources/ folder (default: default_resources)."""
    model = model_variables(kind, ndof, starts)
    resources = default_resources(kind, model) if resources is None else dict(resources)
    files = _source_files(kind)
    digest = _content_hash(kind, ndof, files, model, resources)
    guid = codegen.model_guid(model, digest)
    build_dir = Path(build_dir or os.environ.get("CYCLE_RUNNER_BUILD_DIR") or DEFAULT_BUILD_DIR)
    target = build_dir / f"{kind}-n{ndof}-{digest[:16]}" / f"{model.model_name}.fmu"
    if target.is_file():
        return BuiltFMU(kind, ndof, target, guid, model)

    compiler = find_compiler()
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        root = Path(tmp) / "fmu"
        sources = root / "sources"
        binaries = root / "binaries" / "linux64"
        sources.mkdir(parents=True)
        binaries.mkdir(parents=True)
        for f in files:
            shutil.copyfile(f, sources / f.name)
        for name, data in resources.items():
            (root / "resources" / name).parent.mkdir(parents=True, exist_ok=True)
            (root / "resources" / name).write_bytes(data)
        (sources / "variables.h").write_text(codegen.variables_header(model, guid))
        (sources / "variables.c").write_text(codegen.variables_source(model))
        c_files = sorted(p.name for p in sources.glob("*.c"))
        (root / "modelDescription.xml").write_text(
            codegen.model_description(model, guid, model.model_name, c_files))
        library = binaries / f"{model.model_name}.so"
        cmd = [compiler, *CFLAGS, f"-DNDOF={ndof}", "-I", str(sources),
               *[str(sources / c) for c in c_files], "-o", str(library), "-lm"]
        result = subprocess.run(cmd, capture_output=True, text=True)
        if result.returncode != 0:
            raise BuildError(f"compiling the {kind} FMU failed:\n{result.stderr.strip()}")
        # Written under a name of this process's own (inside its temporary folder), then
        # renamed over the target in one step: processes building the same FMU at once
        # each write their own archive, and a reader only ever sees a whole one.
        part = Path(tmp) / f"{target.name}.part"
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
            for p in sorted(root.rglob("*")):
                if p.is_file():
                    z.write(p, p.relative_to(root).as_posix())
        os.replace(part, target)
    return BuiltFMU(kind, ndof, target, guid, model)


def export_fmus(ndof: int, out_dir: Path) -> list[Path]:
    """Build both FMUs for `ndof` joints and copy them into `out_dir`."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for kind in KINDS:
        built = build_fmu(kind, ndof)
        dest = out_dir / built.path.name
        shutil.copyfile(built.path, dest)
        paths.append(dest)
    return paths


def validate(path: Path) -> list[str]:
    """Static checks of an FMU by fmpy (schema, naming, structure): the problems found."""
    from fmpy.validation import validate_fmu
    return list(validate_fmu(str(path)))
