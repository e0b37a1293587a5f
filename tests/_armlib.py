"""Test helpers: the C arm model (fmu/arm/arm.c) compiled for a given NDOF and
called through ctypes, plus the two reference arms of the tests."""
from __future__ import annotations

import ctypes
import math
import pathlib
import subprocess
from dataclasses import dataclass

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
ARM_C = ROOT / "fmu" / "arm" / "arm.c"
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared"]


@dataclass(frozen=True)
class ArmSpec:
    """Standard DH table and inertials, numpy arrays with per-link rows."""

    a: np.ndarray
    alpha: np.ndarray
    d: np.ndarray
    offset: np.ndarray
    mass: np.ndarray
    com: np.ndarray       # (n, 3), frame i
    inertia: np.ndarray   # (n, 6) Ixx Iyy Izz Ixy Ixz Iyz about the com, frame i
    gravity: np.ndarray   # (3,)

    @property
    def n(self) -> int:
        return len(self.a)


def two_link() -> ArmSpec:
    """Vertical-plane 2-link arm: 1 kg, 1 m links, com at mid-link, gravity -y
    of the base frame (the arm moves in the x-y plane of the base frame)."""
    inertia = np.array([[0.002, 1.0 / 12.0, 1.0 / 12.0, 0.0, 0.0, 0.0]] * 2)
    return ArmSpec(a=np.array([1.0, 1.0]), alpha=np.zeros(2), d=np.zeros(2), offset=np.zeros(2),
                   mass=np.ones(2), com=np.array([[-0.5, 0, 0], [-0.5, 0, 0]]),
                   inertia=inertia, gravity=np.array([0.0, -9.81, 0.0]))


def paper_arm() -> ArmSpec:
    """The 4-DOF arm (docs/defaults.md#robot): base yaw, then three pitch joints.

    Link 1 is the 0.25 m column (alpha = pi/2); its com 0.15 m above the base
    is y1 = -0.10 in frame 1 (y1 is the base z axis, origin at the column top).
    Links 2-4 have their com c along the link from the joint: x_i = c - a_i.
    Inertias are plausible, deliberately non-diagonal, positive definite."""
    a = np.array([0.0, 0.15, 0.15, 0.05])
    com = np.array([[0.0, -0.10, 0.0], [0.075 - 0.15, 0.0, 0.0],
                    [0.090 - 0.15, 0.0, 0.0], [0.030 - 0.05, 0.0, 0.0]])
    inertia = np.array([
        [6.0e-4, 3.0e-4, 5.5e-4, 2.0e-5, -1.0e-5, 3.0e-5],
        [8.0e-5, 7.0e-4, 6.8e-4, 1.5e-5, 1.0e-5, -2.0e-5],
        [1.1e-4, 1.2e-3, 1.15e-3, -3.0e-5, 2.0e-5, 1.0e-5],
        [2.0e-5, 4.0e-5, 4.5e-5, 2.0e-6, -1.0e-6, 1.5e-6],
    ])
    return ArmSpec(a=a, alpha=np.array([math.pi / 2, 0.0, 0.0, 0.0]),
                   d=np.array([0.25, 0.0, 0.0, 0.0]), offset=np.zeros(4),
                   mass=np.array([0.45, 0.30, 0.50, 0.10]), com=com, inertia=inertia,
                   gravity=np.array([0.0, 0.0, -9.81]))


def build(tmp: pathlib.Path, n: int) -> pathlib.Path:
    """Compile arm.c with -DNDOF=n into tmp/libarm<n>.so, warnings as errors."""
    out = tmp / f"libarm{n}.so"
    subprocess.run(["gcc", *CFLAGS, f"-DNDOF={n}", str(ARM_C), "-o", str(out), "-lm"], check=True)
    return out


class CArm:
    """ctypes front end of one compiled arm.c: numpy in, numpy out."""

    def __init__(self, lib_path: pathlib.Path, spec: ArmSpec):
        n = spec.n
        self.n = n
        D = ctypes.c_double

        class ArmParams(ctypes.Structure):
            _fields_ = [("a", D * n), ("alpha", D * n), ("d", D * n), ("offset", D * n),
                        ("mass", D * n), ("com", (D * 3) * n), ("inertia", (D * 6) * n),
                        ("gravity", D * 3), ("cos_alpha", D * n), ("sin_alpha", D * n)]

        p = ArmParams()
        for name in ("a", "alpha", "d", "offset", "mass"):
            getattr(p, name)[:] = [float(x) for x in getattr(spec, name)]
        for i in range(n):
            p.com[i][:] = [float(x) for x in spec.com[i]]
            p.inertia[i][:] = [float(x) for x in spec.inertia[i]]
        p.gravity[:] = [float(x) for x in spec.gravity]
        self.params = p
        self.lib = ctypes.CDLL(str(lib_path))
        self.lib.arm_prepare(ctypes.byref(p))  # the fields derived from alpha
        self.lib.arm_kinetic_energy.restype = D
        self.lib.arm_potential_energy.restype = D
        self.lib.arm_cholesky.restype = ctypes.c_int

    @staticmethod
    def _ptr(x: np.ndarray):
        return x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def _vec(self, x) -> np.ndarray:
        return np.ascontiguousarray(x, dtype=float)

    def fk(self, q) -> np.ndarray:
        q = self._vec(q)
        T = np.zeros((self.n, 4, 4))
        self.lib.arm_forward_kinematics(ctypes.byref(self.params), self._ptr(q), self._ptr(T))
        return T

    def point(self, q, link: int, p) -> np.ndarray:
        q, p, x = self._vec(q), self._vec(p), np.zeros(3)
        self.lib.arm_point_position(ctypes.byref(self.params), self._ptr(q), ctypes.c_int(link),
                                    self._ptr(p), self._ptr(x))
        return x

    def jacobian(self, q, link: int, p) -> np.ndarray:
        q, p, J = self._vec(q), self._vec(p), np.zeros((3, self.n))
        self.lib.arm_point_jacobian(ctypes.byref(self.params), self._ptr(q), ctypes.c_int(link),
                                    self._ptr(p), self._ptr(J))
        return J

    def rnea(self, q, dq, ddq, g_scale: float) -> np.ndarray:
        q, dq, ddq, tau = self._vec(q), self._vec(dq), self._vec(ddq), np.zeros(self.n)
        self.lib.arm_rnea(ctypes.byref(self.params), self._ptr(q), self._ptr(dq), self._ptr(ddq),
                          ctypes.c_double(g_scale), self._ptr(tau))
        return tau

    def mass_matrix(self, q) -> np.ndarray:
        q, M = self._vec(q), np.zeros((self.n, self.n))
        self.lib.arm_mass_matrix(ctypes.byref(self.params), self._ptr(q), self._ptr(M))
        return M

    def gravity(self, q) -> np.ndarray:
        q, G = self._vec(q), np.zeros(self.n)
        self.lib.arm_gravity(ctypes.byref(self.params), self._ptr(q), self._ptr(G))
        return G

    def coriolis(self, q, dq) -> np.ndarray:
        q, dq, c = self._vec(q), self._vec(dq), np.zeros(self.n)
        self.lib.arm_coriolis(ctypes.byref(self.params), self._ptr(q), self._ptr(dq), self._ptr(c))
        return c

    def kinetic_energy(self, q, dq) -> float:
        q, dq = self._vec(q), self._vec(dq)
        return self.lib.arm_kinetic_energy(ctypes.byref(self.params), self._ptr(q), self._ptr(dq))

    def potential_energy(self, q) -> float:
        q = self._vec(q)
        return self.lib.arm_potential_energy(ctypes.byref(self.params), self._ptr(q))

    def cholesky(self, A) -> tuple[int, np.ndarray]:
        L = np.array(A, dtype=float, order="C")
        rc = self.lib.arm_cholesky(self._ptr(L), ctypes.c_int(self.n))
        return rc, np.tril(L)

    def cholesky_solve(self, L, b) -> np.ndarray:
        L, x = np.ascontiguousarray(L, dtype=float), np.array(b, dtype=float)
        self.lib.arm_cholesky_solve(self._ptr(L), ctypes.c_int(self.n), self._ptr(x))
        return x
