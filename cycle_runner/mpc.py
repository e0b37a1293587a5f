"""Gains of the MPC baseline (docs/control-laws.md#mpc).

The controller FMU linearises the arm by computed torque, so each joint's error
e = q - q_d obeys the double integrator e'' = u. The MPC baseline is a
receding-horizon linear-quadratic MPC on that model; without constraints its
first move is a fixed linear state feedback, computed here once and passed to
the FMU as the parameters ``mpc_kp`` and ``mpc_kd`` (the FMU only saturates the
resulting torque at ``tau_max``). That is all this baseline is: a discrete LQ
gain of finite horizon, no constraint handling inside the horizon.
"""
from __future__ import annotations

import numpy as np


def double_integrator(step: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation of e'' = u at step h: x = (e, e')."""
    h = float(step)
    a = np.array([[1.0, h], [0.0, 1.0]])
    b = np.array([[0.5 * h * h], [h]])
    return a, b


def mpc_gains(step: float, horizon: int, q_weight: float, qd_weight: float,
              r_weight: float) -> tuple[float, float]:
    """First-move feedback gains (Kp, Kd) of the unconstrained receding-horizon MPC.

    Model (per joint, ZOH at step h):  x_{k+1} = A x_k + B u_k,  x = (e, e'),
    A = [[1, h], [0, 1]], B = [h^2/2, h]^T. At every step the MPC minimises

        J = sum_{k=0}^{N-1} (x_k^T Q x_k + R u_k^2) + x_N^T Q x_N,
        Q = diag(q_weight, qd_weight), R = r_weight, N = horizon,

    and applies u_0 only. Unconstrained, u_0 = -K_0 x_0 with K_0 from the
    finite-horizon Riccati recursion, started at P_N = Q:

        K_k = (R + B^T P_{k+1} B)^-1 B^T P_{k+1} A,
        P_k = Q + A^T P_{k+1} (A - B K_k),

    so u = -Kp e - Kd e' with (Kp, Kd) = K_0. As N grows K_0 tends to the
    infinite-horizon discrete LQR gain (the solution of the discrete algebraic
    Riccati equation).
    """
    h = float(step)
    if not (np.isfinite(h) and h > 0.0):
        raise ValueError(f"step must be > 0, got {step!r}")
    if int(horizon) != horizon or horizon < 1:
        raise ValueError(f"horizon must be an integer >= 1, got {horizon!r}")
    if not (q_weight >= 0.0 and qd_weight >= 0.0):
        raise ValueError(f"q_weight and qd_weight must be >= 0, got {q_weight!r}, {qd_weight!r}")
    if not r_weight > 0.0:
        raise ValueError(f"r_weight must be > 0, got {r_weight!r}")

    a, b = double_integrator(h)
    q = np.diag([float(q_weight), float(qd_weight)])
    r = float(r_weight)
    p = q.copy()
    k = np.zeros((1, 2))
    for _ in range(int(horizon)):
        k = (b.T @ p @ a) / (r + (b.T @ p @ b).item())
        p = q + a.T @ p @ (a - b @ k)
        p = 0.5 * (p + p.T)  # keep it symmetric against round-off
    return float(k[0, 0]), float(k[0, 1])


def impedance_mpc_gains(step: float, k: float, d: float, horizon: int) -> tuple[float, float]:
    """First-move gains (k_x, d_x) of the task-space impedance MPC (eqs. 35-36,
    docs/control-laws.md#tsmpc), per task axis.

    The sliding vector's rate is the impedance error of eq. 6 with the inertia normalised
    (M = 1; k = K/M, d = D/M; the contact force is not measured, F_e = 0 in the prediction):

        sigma'_j = eps''_j + d eps'_j + k eps_j,   eps = x_r - x,   eps'' = w,

    w the task-space error acceleration, held over the horizon (the integrator chain
    driven by v). From eps, eps' at j = 0 and t_j = j h:

        sigma'_j = alpha_j w + beta_j,  alpha_j = 1 + d t_j + k t_j^2 / 2,
        beta_j = d eps' + k (eps + t_j eps').

    v = argmin sum_{j=0}^{horizon} sigma'_j^2 (eq. 35, unconstrained) gives
    w = -sum alpha_j beta_j / sum alpha_j^2 = -(k_x eps + d_x eps'), with

        k_x = k sum alpha_j / sum alpha_j^2,   d_x = sum alpha_j (d + k t_j) / sum alpha_j^2.

    horizon = 0 is the one-step minimum sigma' = 0, k_x = k, d_x = d. -> (1/s^2, 1/s).
    """
    h = float(step)
    if not (np.isfinite(h) and h > 0.0):
        raise ValueError(f"step must be > 0, got {step!r}")
    if int(horizon) != horizon or horizon < 0:
        raise ValueError(f"horizon must be an integer >= 0, got {horizon!r}")
    t = np.arange(int(horizon) + 1) * h
    alpha = 1.0 + d * t + 0.5 * k * t * t
    s2 = float(np.sum(alpha * alpha))
    return float(k * np.sum(alpha) / s2), float(np.sum(alpha * (d + k * t)) / s2)
