"""The FMUs' Windows binaries (binaries/win64/*.dll, cross-compiled with mingw-w64): a small
C host (tests/win64/host.c) loads the DLLs with LoadLibrary / GetProcAddress, steps the
controller and the plant for 1000 steps and prints every output's bits; under wine its
outputs are those of the same host built for Linux with the linux64 binaries, to the bounds
(and for the reason) BOUNDS gives.

Needs x86_64-w64-mingw32-gcc and wine (`apt-get install mingw-w64 wine wine64`). Outside CI
the test skips, saying so, when either is missing; with CI set it fails instead."""
from __future__ import annotations

import os
import shutil
import struct
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cycle_runner.fmu_parameters import controller_parameters, plant_parameters
from cycle_runner.fmus import DEFAULT_BUILD_DIR, FMU_ROOT, build_fmu, find_compiler, find_cross_compiler
from cycle_runner.robot import two_link_arm
from cycle_runner.variables import LAWS

HOST = Path(__file__).parent / "win64" / "host.c"
STEPS = 1000
H = 1e-3
N = 2
GAINS = {"fastsmc": {"lambda": 5.0}, "pd": {}}


def _missing() -> str | None:
    if not find_cross_compiler():
        return "x86_64-w64-mingw32-gcc not found (apt-get install mingw-w64)"
    if not shutil.which("wine"):
        return "wine not found (apt-get install wine wine64)"
    return None


@pytest.fixture(scope="module")
def tools():
    why = _missing()
    if why:
        if os.environ.get("CI"):
            pytest.fail(f"the win64 test must run in CI: {why}")
        pytest.skip(why)


def _bits(x: float) -> str:
    return "%016x" % struct.unpack("<Q", struct.pack("<d", float(x)))[0]


def case_file(controller, plant, law: str) -> str:
    """The host's case: GUIDs, joint-vector value references and every parameter and the
    constant reference (`law` on the 2-link arm, sine torque error on the plant)."""
    arm = two_link_arm()
    lines = [f"g c {controller.guid}", f"g p {plant.guid}", f"n {N}"]
    for who, built in (("c", controller), ("p", plant)):
        first = built.model.base_vr()
        lines += [f"m {who} {base} {first[base]}" for base in ("q", "dq", "tau")]
    values = {
        "c": controller_parameters(arm, LAWS[law], GAINS[law])
        | {"q_ref": [0.9, 0.1], "dq_ref": [0.0, 0.0], "ddq_ref": [0.0, 0.0]},
        "p": plant_parameters(arm, [0.5, 0.5], torque_error_amplitude=0.2, torque_error_shape=1),
    }
    for who, built in (("c", controller), ("p", plant)):
        for s, v in built.model.assignments(values[who]):
            code = {"Real": "r", "Integer": "i", "Boolean": "b"}[s.type]
            text = _bits(v) if code == "r" else str(int(v))
            lines.append(f"s {who} {code} {s.vr} {text}")
    return "\n".join(lines) + "\n"


def _library(built, folder: str, suffix: str, out: Path) -> Path:
    with zipfile.ZipFile(built.path) as z:
        data = z.read(f"binaries/{folder}/{built.model.model_name}{suffix}")
    out.write_bytes(data)
    return out


def parse(text: str) -> np.ndarray:
    rows = [line.split() for line in text.splitlines()]
    assert [int(r[0]) for r in rows] == list(range(1, STEPS + 1))
    return np.array([[struct.unpack("<d", struct.pack("<Q", int(x, 16)))[0] for x in r[1:]] for r in rows])


@pytest.fixture(scope="module")
def hosts(tools, tmp_path_factory):
    """The host built for linux64 and for win64, beside both platforms' libraries."""
    out = tmp_path_factory.mktemp("win64")
    controller, plant = build_fmu("controller", N), build_fmu("plant", N)
    assert "win64" in controller.platforms and "win64" in plant.platforms
    include = str(FMU_ROOT / "include" / "fmi2")
    flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", include]
    subprocess.run([find_compiler(), *flags, str(HOST), "-o", str(out / "host"), "-ldl"],
                   check=True, capture_output=True)
    subprocess.run([find_cross_compiler(), *flags, "-static", str(HOST), "-o", str(out / "host.exe")],
                   check=True, capture_output=True)
    for built, name in ((controller, "controller"), (plant, "plant")):
        _library(built, "linux64", ".so", out / f"{name}.so")
        _library(built, "win64", ".dll", out / f"{name}.dll")
    return out, controller, plant


def run_both(hosts, law: str) -> tuple[np.ndarray, np.ndarray]:
    """1000 steps of `law` by the Linux host (linux64 .so) and under wine (win64 .dll)."""
    out, controller, plant = hosts
    case = f"case-{law}.txt"
    (out / case).write_text(case_file(controller, plant, law))
    tail = [str(STEPS), _bits(H)]
    linux = subprocess.run([str(out / "host"), case, "./controller.so", "./plant.so", *tail],
                           cwd=out, check=True, capture_output=True, text=True).stdout
    # a wine prefix of its own, kept with the build cache: wine's first start sets it up (~20 s)
    prefix = DEFAULT_BUILD_DIR.parent / "wine-prefix"
    prefix.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, WINEPREFIX=str(prefix), WINEDEBUG="-all", WINEDLLOVERRIDES="mscoree,mshtml=")
    windows = subprocess.run(["wine", "host.exe", case, "controller.dll", "plant.dll", *tail],
                             cwd=out, env=env, check=True, capture_output=True, text=True,
                             timeout=300).stdout.replace("\r\n", "\n")
    return parse(linux), parse(windows)


# Not bit for bit: the DLLs' C library (mingw-w64 on msvcrt) rounds sin, cos, tanh, atan and
# log differently from glibc, by 1 to 19 ulp on some arguments (sqrt and the arithmetic are
# the same IEEE operations). A smooth law keeps that at the ulp level; the sliding-mode law's
# switching amplifies it, by how much depending on the order of the arithmetic as well (the
# same model code with its loops unrolled moves the figures by 10x). Measured over 1000 steps:
# PD |dq| 0 rad, |d dq| 1.1e-16 rad/s, |d tau| 1.1e-14 N.m; FASTSMC |dq| 5.8e-8 rad, |d dq|
# 7.6e-6 rad/s, |d tau| 9.9e-3 N.m (before the arm's loops were unrolled: 2.0e-8, 9.7e-7,
# 2.6e-3).
BOUNDS = {"pd": (1e-15, 1e-14, 1e-12), "fastsmc": (5e-7, 5e-5, 5e-2)}


@pytest.mark.parametrize("law", sorted(BOUNDS))
def test_win64_dlls_under_wine_match_the_linux64_run(hosts, law):
    a, b = run_both(hosts, law)
    assert a.shape == b.shape == (STEPS, 3 * N)
    # the loop did something: the arm moved toward the reference under a working controller
    assert abs(a[-1, 0] - 0.5) > 0.1 and np.max(np.abs(a[:, 2 * N:])) > 1.0
    assert np.all(np.isfinite(b))
    d = np.abs(a - b)
    bound_q, bound_dq, bound_tau = BOUNDS[law]
    assert d[:, :N].max() <= bound_q
    assert d[:, N:2 * N].max() <= bound_dq
    assert d[:, 2 * N:].max() <= bound_tau


def test_win64_dlls_need_only_windows_own_libraries(hosts):
    """The DLLs import only KERNEL32 and msvcrt (libgcc linked in statically) and export
    the FMI 2.0 API: they load on any 64-bit Windows without the mingw runtime."""
    out, controller, plant = hosts
    objdump = shutil.which("x86_64-w64-mingw32-objdump")
    assert objdump, "x86_64-w64-mingw32-objdump (binutils-mingw-w64) comes with mingw-w64"
    for built, name in ((controller, "controller"), (plant, "plant")):
        dump = subprocess.run([objdump, "-p", str(out / f"{name}.dll")], check=True, capture_output=True,
                              text=True).stdout
        imported = sorted(line.split(":", 1)[1].strip() for line in dump.splitlines() if "DLL Name:" in line)
        assert imported == ["KERNEL32.dll", "msvcrt.dll"]
        for function in ("fmi2Instantiate", "fmi2DoStep", "fmi2GetReal", "fmi2SerializeFMUstate"):
            assert function in dump
        assert ("fmi2GetDerivatives" in dump) == bool(built.model.states)
