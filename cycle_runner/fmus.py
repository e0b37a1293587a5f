"""Build the FMUs from fmu/ and cache them by content hash.

An FMU is built per (kind, number of joints, FMI version): its modelDescription.xml
and C variable tables are generated from cycle_runner.variables, its C sources (the
FMI layer of its version, the call bodies and checks both layers share from fmu/common/, fmu/arm/, the
kind's model and the official FMI headers vendored in fmu/include/) are copied flat into
``sources/`` (so any importer can
rebuild it: ``fmpy compile`` reads the FMI 2.0 SourceFiles and the FMI 3.0
``sources/buildDescription.xml``), and the system C compiler makes the Linux binary.
Where Debian's mingw-w64 cross-compiler is installed the FMU also carries the Windows
binary (``binaries/win64`` in FMI 2.0, ``binaries/x86_64-windows`` in FMI 3.0).

Warnings are errors only where CYCLE_RUNNER_WERROR=1 (the tests and CI set it), so a
newer compiler's new warning never stops an end user's build.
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
from .package_data import shipped_folder
from .variables import ModelVariables, controller_variables, plant_variables, player_variables

FMU_ROOT = shipped_folder("fmu", "fmu")   # the FMUs' C sources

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
FMI_VERSIONS = ("2.0", "3.0")
CFLAGS = ["-std=c99", "-O2", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra"]
# Per platform: the flags it adds, the library suffix, its binaries/ folder by FMI version.
PLATFORM_CFLAGS = {"linux64": ["-fPIC"], "win64": ["-static-libgcc"]}
LIBRARY_SUFFIX = {"linux64": ".so", "win64": ".dll"}
PLATFORM_DIR = {("2.0", "linux64"): "linux64", ("2.0", "win64"): "win64",
                ("3.0", "linux64"): "x86_64-linux", ("3.0", "win64"): "x86_64-windows"}
MINGW_CC = "x86_64-w64-mingw32-gcc"
# The FMI layer's folder and the official headers (fmu/include/<folder>/) of each version.
FMI_LAYER = {"2.0": "fmi2", "3.0": "fmi3"}


def werror() -> bool:
    """Warnings are errors (CYCLE_RUNNER_WERROR=1: the tests and CI), not in a user's build."""
    return os.environ.get("CYCLE_RUNNER_WERROR", "") not in ("", "0")


def compile_flags(platform_name: str) -> list[str]:
    """The compiler flags of one platform's binary."""
    return [*CFLAGS, *PLATFORM_CFLAGS[platform_name], *(["-Werror"] if werror() else [])]


class BuildError(RuntimeError):
    """An FMU could not be built; the message says why and what to do."""


@dataclass(frozen=True)
class BuiltFMU:
    kind: str
    ndof: int
    path: Path
    guid: str
    model: ModelVariables
    fmi_version: str = "2.0"
    platforms: tuple[str, ...] = ("linux64",)


def model_variables(kind: str, ndof: int, starts: Mapping[str, object] | None = None) -> ModelVariables:
    """The variables of a kind of FMU; start values `starts`, else the working arm's."""
    if kind == "plant":
        return plant_variables(ndof, starts)
    if kind == "controller":
        return controller_variables(ndof, starts)
    if kind == "player":
        return player_variables(ndof, starts)
    raise ValueError(f"unknown FMU kind {kind!r}; allowed: {', '.join(KINDS)}")


def _source_files(kind: str, fmi_version: str = "2.0") -> list[Path]:
    if not FMU_ROOT.is_dir():
        raise BuildError(f"FMU sources not found at {FMU_ROOT}; reinstall cycle-runner "
                         "('pip install .' or 'pip install -e .' from its checkout)")
    layer = FMI_LAYER[fmi_version]
    files: list[Path] = []
    for folder in (layer, "common", *(("arm",) if kind in ARM_KINDS else ()), kind):  # with subfolders (controller/laws/), copied flat
        files += sorted(p for p in (FMU_ROOT / folder).rglob("*") if p.suffix in (".c", ".h"))
    files += sorted((FMU_ROOT / "include" / layer).glob("*.h"))
    return files


def find_cross_compiler() -> str | None:
    """The mingw-w64 compiler of the Windows binaries ($CYCLE_RUNNER_MINGW_CC, else
    x86_64-w64-mingw32-gcc on PATH), or None: the FMUs then carry the Linux binary only."""
    name = os.environ.get("CYCLE_RUNNER_MINGW_CC") or MINGW_CC
    return shutil.which(name)


def _platforms() -> dict[str, str]:
    """Platform -> the compiler that builds it, for the platforms this machine can build."""
    found = {"linux64": find_compiler()}
    cross = find_cross_compiler()
    if cross:
        found["win64"] = cross
    return found


def find_compiler() -> str:
    """The C compiler: $CC, else cc, gcc or clang on PATH."""
    for candidate in ([os.environ["CC"]] if os.environ.get("CC") else []) + ["cc", "gcc", "clang"]:
        found = shutil.which(candidate)
        if found:
            return found
    raise BuildError("no C compiler found (looked for $CC, cc, gcc, clang); install one, "
                     "e.g. 'apt-get install gcc', or set CC")


def _content_hash(kind: str, ndof: int, files: list[Path], model: ModelVariables,
                  fmi_version: str = "2.0", platforms: tuple[str, ...] = ("linux64",),
                  resources: Mapping[str, bytes] | None = None) -> str:
    h = hashlib.sha256()
    for name in sorted(resources or {}):
        h.update(b"resource:" + name.encode() + b"\0" + resources[name])
    h.update(f"{kind}:{ndof}:fmi{fmi_version}:{platform.machine()}:".encode())
    h.update(repr(model.variables).encode())
    h.update(repr(model.relations).encode())
    h.update(repr(model.states).encode())
    h.update(Path(codegen.__file__).read_bytes())
    for p in platforms:
        h.update(f"{p}:{' '.join(compile_flags(p))}:".encode())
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
              fmi_version: str = "2.0", starts: Mapping[str, object] | None = None,
              resources: Mapping[str, bytes] | None = None) -> BuiltFMU:
    """Build (or take from the cache) the `kind` FMU for `ndof` joints, FMI 2.0 or 3.0, with
    start values `starts` (variable -> value; default the working arm's) and the files
    `resources` (name -> bytes) in its resources/ folder (default: default_resources)."""
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"unknown FMI version {fmi_version!r}; allowed: {', '.join(FMI_VERSIONS)}")
    model = model_variables(kind, ndof, starts)
    resources = default_resources(kind, model) if resources is None else dict(resources)
    files = _source_files(kind, fmi_version)
    compilers = _platforms()
    platforms = tuple(compilers)
    digest = _content_hash(kind, ndof, files, model, fmi_version, platforms, resources)
    guid = codegen.model_guid(model, digest)
    build_dir = Path(build_dir or os.environ.get("CYCLE_RUNNER_BUILD_DIR") or DEFAULT_BUILD_DIR)
    tag = "" if fmi_version == "2.0" else "-fmi3"
    target = build_dir / f"{kind}-n{ndof}{tag}-{digest[:16]}" / f"{model.model_name}.fmu"
    built = BuiltFMU(kind, ndof, target, guid, model, fmi_version, platforms)
    if target.is_file():
        return built

    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        root = Path(tmp) / "fmu"
        sources = root / "sources"
        sources.mkdir(parents=True)
        for f in files:
            shutil.copyfile(f, sources / f.name)
        for name, data in resources.items():
            (root / "resources" / name).parent.mkdir(parents=True, exist_ok=True)
            (root / "resources" / name).write_bytes(data)
        (sources / "variables.h").write_text(codegen.variables_header(model, guid))
        (sources / "variables.c").write_text(codegen.variables_source(model))
        if fmi_version == "3.0":
            (sources / "fmi3_vr.h").write_text(codegen.fmi3_header(model))
        c_files = sorted(p.name for p in sources.glob("*.c"))
        if fmi_version == "2.0":
            description = codegen.model_description(model, guid, model.model_name, c_files)
        else:
            description = codegen.model_description_fmi3(model, guid, model.model_name)
            (sources / "buildDescription.xml").write_text(
                codegen.build_description(model, model.model_name, c_files))
        (root / "modelDescription.xml").write_text(description)
        _compile(kind, model.model_name, ndof, fmi_version, sources, c_files, root, compilers)
        # Written under a name of this process's own (inside its temporary folder), then
        # renamed over the target in one step: processes building the same FMU at once
        # each write their own archive, and a reader only ever sees a whole one.
        part = Path(tmp) / f"{target.name}.part"
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
            for p in sorted(root.rglob("*")):
                if p.is_file():
                    z.write(p, p.relative_to(root).as_posix())
        os.replace(part, target)
    return built


def _compile(kind: str, name: str, ndof: int, fmi_version: str, sources: Path, c_files: list[str],
             root: Path, compilers: dict[str, str]) -> None:
    """Compile every platform's binary, the compilers running at once (a cross build costs
    no extra wall time on a machine with a core to spare)."""
    running = []
    for plat, compiler in compilers.items():
        out_dir = root / "binaries" / PLATFORM_DIR[(fmi_version, plat)]
        out_dir.mkdir(parents=True)
        library = out_dir / f"{name}{LIBRARY_SUFFIX[plat]}"
        cmd = [compiler, *compile_flags(plat), f"-DNDOF={ndof}", "-I", str(sources),
               *[str(sources / c) for c in c_files], "-o", str(library), "-lm"]
        running.append((plat, subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                               text=True)))
    failed = []
    for plat, proc in running:
        _, err = proc.communicate()
        if proc.returncode != 0:
            failed.append(f"[{plat}] {err.strip()}")
    if failed:
        raise BuildError(f"compiling the {kind} FMU (FMI {fmi_version}) failed:\n" + "\n".join(failed))


def validate(path: Path) -> list[str]:
    """Static checks of an FMU by fmpy (schema, naming, structure): the problems found."""
    from fmpy.validation import validate_fmu
    return list(validate_fmu(str(path)))
