"""Figures in the manner of the paper's (matplotlib, Agg): tracking and errors of every law
overlaid, per joint (Figs 2-4, 6-11), the ten closed curves with their start and end points
(Fig 13), and the sensitivity sweep. Each PNG has beside it an .npz of the arrays it
plots, so a reader (and the tests) can check them."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from .runs import Run
from .sweep import Sweep

LAW_STYLE = {"smc": ("tab:orange", "-"), "stsmc": ("tab:green", "-"), "fastsmc": ("tab:red", "-"),
             "mpc": ("tab:blue", "--"), "pd": ("tab:purple", ":"), "tsmpc": ("tab:cyan", "-.")}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _style(law: str) -> tuple[str, str]:
    return LAW_STYLE.get(law, ("tab:gray", "-"))


def _save(fig, path: Path, arrays: dict[str, np.ndarray]) -> Path:
    fig.savefig(path, dpi=100, metadata={"Software": None})
    np.savez(path.with_suffix(".npz"), **arrays)
    _plt().close(fig)
    return path


def joint_tracking(path: Path, runs: Sequence[Run], title: str) -> Path:
    """Figs 2-4 (and the joint panels of 6-11): per joint, q of every law over q_d, and e = q - q_d."""
    plt = _plt()
    runs = [r for r in runs if len(r.t)]
    n = runs[0].q.shape[1]
    fig, ax = plt.subplots(n, 2, figsize=(11, 2.2 * n + 0.8), sharex=True, squeeze=False)
    arrays = {}
    ref = runs[0]
    for i in range(n):
        ax[i, 0].plot(ref.t, ref.q_ref[:, i], color="black", lw=2.2, alpha=0.35, label="reference q_d")
        for r in runs:
            c, ls = _style(r.law)
            ax[i, 0].plot(r.t, r.q[:, i], color=c, ls=ls, lw=1, label=r.law.upper())
            ax[i, 1].plot(r.t, r.q[:, i] - r.q_ref[:, i], color=c, ls=ls, lw=1, label=r.law.upper())
            arrays[f"{r.law}_q{i + 1}"] = r.q[:, i]
            arrays[f"{r.law}_e{i + 1}"] = r.q[:, i] - r.q_ref[:, i]
        ax[i, 0].set_ylabel(f"q{i + 1} (rad)")
        ax[i, 1].set_ylabel(f"e{i + 1} (rad)")
        ax[i, 1].axhline(0, color="black", lw=0.5)
    ax[0, 0].legend(fontsize=7, ncol=2)
    ax[-1, 0].set_xlabel("t (s)")
    ax[-1, 1].set_xlabel("t (s)")
    fig.suptitle(title, fontsize=10)
    # Fixed margins: tight_layout costs seconds a figure and the layout is the same every time.
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.08, top=0.92, wspace=0.25, hspace=0.15)
    return _save(fig, path, arrays)


def tool_tracking(path: Path, runs: Sequence[Run], title: str) -> Path:
    """Figs 6, 8, 10: the tool path of every law over the reference (top view), and the tool
    error |x - x_ref| against time."""
    plt = _plt()
    runs = [r for r in runs if len(r.t)]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    ref = runs[0]
    ax[0].plot(ref.tool_ref[:, 0] * 1e3, ref.tool_ref[:, 1] * 1e3, color="black", lw=2.5, alpha=0.3,
               label="reference")
    arrays = {"reference_x": ref.tool_ref}
    for r in runs:
        c, ls = _style(r.law)
        ax[0].plot(r.tool[:, 0] * 1e3, r.tool[:, 1] * 1e3, color=c, ls=ls, lw=1, label=r.law.upper())
        err = np.linalg.norm(r.tool - r.tool_ref, axis=1)
        ax[1].semilogy(r.t, np.maximum(err, 1e-9) * 1e3, color=c, ls=ls, lw=1, label=r.law.upper())
        arrays[f"{r.law}_tool"] = r.tool
        arrays[f"{r.law}_tool_error"] = err
    ax[0].set_aspect("equal", adjustable="datalim")
    ax[0].set_xlabel("x (mm)")
    ax[0].set_ylabel("y (mm)")
    ax[0].legend(fontsize=7)
    ax[1].set_xlabel("t (s)")
    ax[1].set_ylabel("|x - x_ref| (mm)")
    fig.suptitle(title, fontsize=10)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.12, top=0.9, wspace=0.25)
    return _save(fig, path, arrays)


def closed_curves(path: Path, run: Run, title: str) -> Path:
    """Fig 13: every cycle's tool path (top view) with its start (o) and end (x) point."""
    plt = _plt()
    import matplotlib.cm as cm
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.6))
    k = len(run.tools)
    arrays = {}
    for i, tool in enumerate(run.tools):
        c = cm.viridis(i / max(k - 1, 1))
        ax[0].plot(tool[:, 0] * 1e3, tool[:, 1] * 1e3, color=c, lw=0.9, label=f"cycle {i + 1}")
        ax[0].plot(tool[0, 0] * 1e3, tool[0, 1] * 1e3, "o", color=c, ms=5, mfc="none")
        ax[0].plot(tool[-1, 0] * 1e3, tool[-1, 1] * 1e3, "x", color=c, ms=6)
        arrays[f"cycle{i + 1}"] = tool
    if len(run.tool_ref):
        ax[0].plot(run.tool_ref[:, 0] * 1e3, run.tool_ref[:, 1] * 1e3, color="black", lw=2.5, alpha=0.25,
                   label="reference")
    ax[0].set_aspect("equal", adjustable="datalim")
    ax[0].set_xlabel("x (mm)")
    ax[0].set_ylabel("y (mm)")
    ax[0].legend(fontsize=6, ncol=2)
    cyc = np.arange(1, len(run.cycles) + 1)
    gaps = np.array([f.closure_gap for f in run.cycles]) * 1e3
    rms = np.array([f.tool_rms for f in run.cycles]) * 1e3
    ax[1].semilogy(cyc, np.maximum(gaps, 1e-6), "o-", label="closure gap |x(T) - x(0)|")
    ax[1].semilogy(cyc, np.maximum(rms, 1e-6), "s-", label="tool RMS error")
    ax[1].set_xlabel("cycle")
    ax[1].set_ylabel("mm")
    ax[1].legend(fontsize=8)
    arrays |= {"closure_gap_mm": gaps, "tool_rms_mm": rms}
    fig.suptitle(title, fontsize=10)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.12, top=0.9, wspace=0.25)
    return _save(fig, path, arrays)


def sensitivity(path: Path, sweeps: Sequence[Sweep], references: dict[str, float]) -> Path:
    """Settling time and RMS error after 5 s of each swept law against the swept gain, with
    the other laws' settling times (at their scenario gains) as lines."""
    plt = _plt()
    fig, ax = plt.subplots(1, len(sweeps), figsize=(5.5 * len(sweeps), 4.2), squeeze=False)
    arrays = {}
    for a, sw in zip(ax[0], sweeps):
        settle = np.array([r.joint.settling_time if r.joint is not None and r.error is None else np.nan
                           for r in sw.runs])
        steady = np.array([r.joint.steady_rms_error if r.joint is not None and r.error is None else np.nan
                           for r in sw.runs])
        top = np.nanmax(np.where(np.isfinite(settle), settle, np.nan)) if np.isfinite(settle).any() else 1.0
        shown = np.where(np.isfinite(settle), settle, 1.1 * top)     # "never" drawn above the rest
        a.plot(sw.values, shown, "o-", color=_style(sw.law)[0], label=f"{sw.law.upper()} settling time")
        for v, s in zip(sw.values, settle):
            if not np.isfinite(s):
                a.annotate("never", (v, 1.1 * top), fontsize=7, ha="center", va="bottom")
        for law, t in references.items():
            if law != sw.law and np.isfinite(t):
                a.axhline(t, color=_style(law)[0], ls="--", lw=1, label=f"{law.upper()} ({t:.3g} s)")
        a.set_xscale("log")
        from matplotlib.ticker import FixedLocator, NullLocator
        a.xaxis.set_major_locator(FixedLocator(sw.values))
        a.xaxis.set_minor_locator(NullLocator())
        a.set_xticklabels([f"{v:g}" for v in sw.values])
        a.set_xlabel(sw.gain)
        a.set_ylabel("settling time, all |e_i| < 1e-3 rad (s)")
        b = a.twinx()
        b.semilogy(sw.values, steady, "s:", color="gray", label="RMS error after 5 s")
        b.set_ylabel("RMS error after 5 s (rad)", color="gray")
        a.legend(fontsize=7, loc="upper right")
        a.set_title(f"{sw.law.upper()}: {sw.gain} on the 2-link case", fontsize=10)
        arrays |= {f"{sw.law}_{sw.gain}_values": np.array(sw.values),
                   f"{sw.law}_{sw.gain}_settling_shown": shown,
                   f"{sw.law}_{sw.gain}_steady_rms": np.nan_to_num(steady, nan=0.0)}
    fig.subplots_adjust(left=0.08, right=0.92, bottom=0.12, top=0.9, wspace=0.45)
    return _save(fig, path, arrays)
