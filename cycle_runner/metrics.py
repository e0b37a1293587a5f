"""Figures of one cycle and of a run. Pure functions of recorded arrays.

Units: errors in rad (joints) and m (tool), times in s, torques in N m.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


def rms(x: np.ndarray, axis=None) -> np.ndarray:
    """sqrt(mean(x^2)) over `axis`; nan for no samples (a cycle stopped at its first step)."""
    x = np.asarray(x, float)
    if x.size == 0:
        return np.float64("nan")
    return np.sqrt(np.mean(np.square(x), axis=axis))


def total_variation(u: np.ndarray) -> float:
    """Chattering measure: sum_k sum_i |u_i(k+1) - u_i(k)|, u (N, n) -> N m."""
    return float(np.abs(np.diff(u, axis=0)).sum())


def settling_time(t: np.ndarray, error: np.ndarray, threshold: float) -> float:
    """First time after which every |e_i| stays below threshold; inf if it never does.

    t (N,), error (N, n)."""
    above = np.any(np.abs(error) >= threshold, axis=1)
    if not above.any():
        return float(t[0])
    last = int(np.nonzero(above)[0][-1])
    return float(t[last + 1]) if last + 1 < len(t) else float("inf")


def tool_error(tool: np.ndarray, tool_ref: np.ndarray) -> np.ndarray:
    """|x - x_ref| per sample, (N, 3) -> (N,) m."""
    return np.linalg.norm(tool - tool_ref, axis=1)


@dataclass(frozen=True)
class JointFigures:
    """Figures of a joint-space tracking run (the 2-link law comparison, scenarios/two_link.yaml)."""

    rms_error: float            # rad, RMS over joints and time of q - q_d
    max_error: float            # rad
    settling_time: float        # s, until every |e_i| < threshold for good
    torque_variation: float     # N m, total variation of tau
    saturation_time: float      # s with any joint saturated
    rms_torque: float           # N m
    steady_rms_error: float     # rad, RMS of q - q_d from t = steady_from on
    steady_torque_variation: float  # N m per s, total variation of tau per second from steady_from


def joint_figures(t: np.ndarray, q: np.ndarray, q_ref: np.ndarray, tau: np.ndarray,
                  saturated: np.ndarray, step: float, threshold: float = 1e-3,
                  steady_from: float = 5.0) -> JointFigures:
    """Tracking figures of a run; the steady ones leave out the initial transient, which
    dominates whole-run RMS and total variation when the arm starts off the reference."""
    e = q - q_ref
    steady = t >= steady_from
    span = max(float(steady.sum()) * step, step)
    return JointFigures(
        rms_error=float(rms(e)), max_error=float(np.abs(e).max()),
        settling_time=settling_time(t, e, threshold), torque_variation=total_variation(tau),
        saturation_time=float(np.any(saturated > 0.5, axis=1).sum() * step),
        rms_torque=float(rms(tau)),
        steady_rms_error=float(rms(e[steady])) if steady.any() else float("nan"),
        steady_torque_variation=total_variation(tau[steady]) / span if steady.sum() > 1 else float("nan"))


def path_curvature(x: np.ndarray, step: float) -> np.ndarray:
    """Curvature of a sampled path, kappa = |x' x x''| / |x'|^3 (1/m).

    x (N, 3) m sampled every `step` s (central differences, periodic ends) -> (N,). Where the
    path moves slower than 5 % of its top speed (starting, stopping) it is taken as 0: there
    the sampled direction is rounding noise, not a corner."""
    d1 = (np.roll(x, -1, axis=0) - np.roll(x, 1, axis=0)) / (2 * step)
    d2 = (np.roll(x, -1, axis=0) - 2 * x + np.roll(x, 1, axis=0)) / step**2
    speed = np.linalg.norm(d1, axis=1)
    moving = speed > 0.05 * max(float(speed.max()), 1e-12)
    kappa = np.zeros(len(x))
    kappa[moving] = np.linalg.norm(np.cross(d1[moving], d2[moving]), axis=1) / speed[moving] ** 3
    return kappa


def corner_windows(x_ref: np.ndarray, step: float, min_curvature: float = 50.0) -> list[tuple[int, int]]:
    """Rows [start, end) where the reference turns tighter than 1 / min_curvature (default 20 mm)."""
    tight = path_curvature(x_ref, step) > min_curvature
    edges = np.flatnonzero(np.diff(np.concatenate([[0], tight.astype(int), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def corner_settling_times(error: np.ndarray, windows: list[tuple[int, int]], step: float,
                          tolerance: float = 1e-5) -> list[float]:
    """Time to converge after each corner: from the corner's start until the error (N,),
    past its peak in the corner, first falls below `tolerance` again (before the next corner
    starts); 0 where it never leaves the tolerance, inf where it does not come back. s."""
    out = []
    for i, (start, end) in enumerate(windows):
        stop = windows[i + 1][0] if i + 1 < len(windows) else len(error)
        if start >= len(error):  # a cycle that stopped before this corner
            out.append(float("nan"))
            continue
        if error[start:end].max() < tolerance:
            out.append(0.0)
            continue
        peak = start + int(np.argmax(error[start:end]))
        below = np.flatnonzero(error[peak:stop] < tolerance)
        out.append(float((peak - start + below[0]) * step) if below.size else float("inf"))
    return out


@dataclass(frozen=True)
class CycleFigures:
    """Figures of one assembly cycle (the push-variation floor: docs/learning.md#push-variation-floor)."""

    cycle: int
    tool_rms: float             # m, RMS of |x - x_ref|
    tool_max: float             # m
    closure_gap: float          # m, |x(T) - x(0)|, T the time the curve closes
    closure_to_reference: float  # m, |x(T) - x_ref(0)|
    joint_rms: float            # rad, RMS of the encoder-side error q_m - q_d, q_d the reference
                                # the controller tracks (metrics.tracked_reference)
    encoder_error_at_tool: float  # m, RMS of |J (q_m - q_d)|: what the encoders see, at the tool
    torque_rms: float           # N m
    torque_variation: float     # N m
    saturation_time: float      # s
    correction_rms: float       # rad, RMS of the learning correction applied in this cycle
    push: float                 # N, the push magnitude of this cycle (0 without contact)
    corner_settling_max: float  # s, the longest time to converge after a corner (0: no corners):
                                # encoder-side error at the tool back below 10 um
    completed: bool = True
    corner_settling: tuple[float, ...] = ()  # s, time to converge after each corner
    push_estimate: float = 0.0  # N, the controller's F_hat along the push, mean over its full window

    def as_dict(self) -> dict:
        return asdict(self)


def cycle_figures(cycle: int, tool: np.ndarray, tool_ref: np.ndarray, q: np.ndarray,
                  q_ref: np.ndarray, jacobians: np.ndarray, tau: np.ndarray, saturated: np.ndarray,
                  correction: np.ndarray, step: float, push: float, closure_row: int,
                  corners: list[tuple[int, int]] = (), completed: bool = True) -> CycleFigures:
    """tool, tool_ref (N+1, 3) with row N the end of the cycle; q, q_ref (N, n);
    jacobians (N, 3, n) tool Jacobians along the reference; tau, saturated (N, n);
    closure_row the row where the curve is back at its start (before any dwell);
    corners the reference's corner windows (corner_windows)."""
    err = tool_error(tool, tool_ref)
    e = q - q_ref
    at_tool = np.linalg.norm(np.einsum("kij,kj->ki", jacobians, e), axis=1)
    # After a corner the controller's own transient is what converges: the encoder-side error
    # seen at the tool (the push's deflection is not the controller's to remove).
    settling = tuple(corner_settling_times(at_tool, list(corners), step))
    return CycleFigures(
        cycle=cycle, tool_rms=float(rms(err)), tool_max=float(err.max()),
        closure_gap=float(np.linalg.norm(tool[closure_row] - tool[0])),
        closure_to_reference=float(np.linalg.norm(tool[closure_row] - tool_ref[0])),
        joint_rms=float(rms(e)), encoder_error_at_tool=float(rms(at_tool)),
        torque_rms=float(rms(tau)), torque_variation=total_variation(tau),
        saturation_time=float(np.any(saturated > 0.5, axis=1).sum() * step),
        correction_rms=float(rms(correction)) if correction.size else 0.0,
        push=float(push), corner_settling_max=max((x for x in settling if x == x), default=0.0),
        completed=completed,
        corner_settling=settling)


def push_estimate_along(F_hat: np.ndarray, F_contact: np.ndarray, full: float = 0.99) -> float:
    """The push estimate beside the true push: the mean of F_hat . F / |F| over the samples
    where |F| >= full * max |F| (the push's plateau), N; 0 without a push.
    F_hat, F_contact (N, 3) N -> float."""
    F = np.asarray(F_contact, float)
    norm = np.linalg.norm(F, axis=1)
    if not norm.size or norm.max() <= 0.0:
        return 0.0
    on = norm >= full * norm.max()
    return float(np.mean(np.einsum("ki,ki->k", np.asarray(F_hat, float)[on], F[on]) / norm[on]))


def tracked_reference(q_ref: np.ndarray, J_contact: np.ndarray, F_hat: np.ndarray,
                      stiffness: np.ndarray) -> np.ndarray:
    """The reference a controller that compensates the push inside the cycle tracks: the one
    it was given, pre-deflected for its push estimate (fmu/controller/push_observer.c),
        q_d = q_ref - K^-1 J_c(q_ref)^T F_hat.
    q_ref (N, n) rad; J_contact (N, 3, n) m/rad, the contact point's Jacobian at q_ref; F_hat
    (N, 3) N, the controller's estimate of each step; stiffness (n,) N m/rad -> (N, n) rad."""
    return q_ref - np.einsum("kin,ki->kn", J_contact, F_hat) / np.asarray(stiffness, float)


def push_variation_floor(pushes: np.ndarray, first_tool_rms: float) -> np.ndarray:
    """What between-cycle learning must leave from the per-cycle push variation alone.

    A correction learned on cycle k-1 removes the deflection of push F_(k-1); cycle k is
    pushed with F_k, so about |F_k - F_(k-1)| / F_k of the uncorrected error remains:
        floor_k = |F_k - F_(k-1)| / F_k * e_1   (m),  k >= 2;  floor_1 = e_1.
    pushes (K,) N -> (K,) m."""
    p = np.asarray(pushes, float)
    out = np.full(p.shape, float(first_tool_rms))
    if p.size > 1:
        with np.errstate(divide="ignore", invalid="ignore"):
            out[1:] = np.where(p[1:] > 0, np.abs(np.diff(p)) / p[1:], 0.0) * first_tool_rms
    return out
