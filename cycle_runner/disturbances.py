"""The human's push: a smooth force window repeated every cycle, its magnitude
drawn per cycle. Units: s, N."""
from __future__ import annotations

from typing import Sequence

import numpy as np


def smoothstep(u: np.ndarray) -> np.ndarray:
    """Quintic smoothstep, S(u) = 10 u^3 - 15 u^4 + 6 u^5 on [0, 1], 0 below, 1 above (C2)."""
    u = np.clip(np.asarray(u, float), 0.0, 1.0)
    return u**3 * (10 - 15 * u + 6 * u**2)


def push_window(t: np.ndarray, ramp_on: Sequence[float], ramp_off: Sequence[float]) -> np.ndarray:
    """w(t) = S((t - t0)/(t1 - t0)) - S((t - t2)/(t3 - t2)), rising over [t0, t1], falling over [t2, t3].

    Twice continuously differentiable, 0 outside [t0, t3], 1 on [t1, t2]. t (N,) s -> (N,).
    """
    t0, t1 = map(float, ramp_on)
    t2, t3 = map(float, ramp_off)
    if not (t0 < t1 <= t2 < t3):
        raise ValueError(f"push ramps must satisfy t0 < t1 <= t2 < t3, got on {ramp_on}, off {ramp_off}")
    t = np.asarray(t, float)
    return smoothstep((t - t0) / (t1 - t0)) - smoothstep((t - t2) / (t3 - t2))


def contact_force_profile(t: np.ndarray, magnitude: float, direction: Sequence[float],
                          ramp_on: Sequence[float] = (4.8, 5.2),
                          ramp_off: Sequence[float] = (8.2, 8.6)) -> np.ndarray:
    """F_e(t) = magnitude * w(t) * d / |d| (push_window): world-frame force, (N,) s -> (N, 3) N."""
    d = np.asarray(direction, float).reshape(3)
    norm = np.linalg.norm(d)
    if norm == 0:
        raise ValueError("push direction must be a non-zero 3-vector")
    return float(magnitude) * np.multiply.outer(push_window(t, ramp_on, ramp_off), d / norm)


def cycle_push_magnitudes(nominal: float = 20.0, variation: float = 2.0, cycles: int = 10,
                          seed: int | None = 0) -> np.ndarray:
    """Per-cycle push magnitude, nominal + U(-variation, variation) from default_rng(seed). -> (cycles,) N."""
    rng = np.random.default_rng(seed)
    return nominal + rng.uniform(-variation, variation, int(cycles))


def cycle_torque_error_phases(period: float, cycles: int, seed: int, random_phase: bool) -> np.ndarray:
    """Per-cycle time shift of the torque error p(t + phi_k): U(0, period) from
    default_rng(seed) when random_phase, else 0 (the error repeats every cycle). -> (cycles,) s."""
    if not random_phase:
        return np.zeros(int(cycles))
    return np.random.default_rng(seed).uniform(0.0, float(period), int(cycles))
