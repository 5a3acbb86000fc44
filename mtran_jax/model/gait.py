"""Gait analysis: oscillation frequency, phase difference, speed; plots; playback export."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .fitness import WORST


def frequency(signal: np.ndarray, dt: float) -> float:
    """Dominant frequency (Hz) of a 1-D signal: mean period between upward mean crossings."""
    x = np.asarray(signal, float) - np.mean(signal)
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    if len(up) < 2:
        return 0.0
    t = up + (-x[up] / (x[up + 1] - x[up]))  # linear interpolation of the crossing
    return float(1.0 / (np.mean(np.diff(t)) * dt))


def phase_difference(a: np.ndarray, b: np.ndarray, dt: float) -> float:
    """Phase of b relative to a (rad, in [0, 2 pi)) from the cross-spectrum at a's frequency."""
    a = np.asarray(a, float) - np.mean(a)
    b = np.asarray(b, float) - np.mean(b)
    f = frequency(a, dt)
    if f <= 0:
        return float("nan")
    t = np.arange(len(a)) * dt
    z = np.exp(-2j * np.pi * f * t)
    return float(np.mod(np.angle(np.sum(a * z)) - np.angle(np.sum(b * z)), 2 * np.pi))


def instantaneous_phase(signal: np.ndarray) -> np.ndarray:
    """Unwrapped phase (rad) of the analytic signal (FFT Hilbert transform) of a 1-D signal."""
    x = np.asarray(signal, float) - np.mean(signal)
    n = len(x)
    h = np.zeros(n)
    h[0] = 1.0
    h[1 : (n + 1) // 2] = 2.0
    if n % 2 == 0:
        h[n // 2] = 1.0
    return np.unwrap(np.angle(np.fft.ifft(np.fft.fft(x) * h)))


def speed_cm_s(com: np.ndarray, seconds: float) -> float:
    """Average horizontal COM speed, cm/s."""
    return float(100.0 * np.linalg.norm(com[-1, :2] - com[0, :2]) / seconds)


def write_playback(
    path: str | Path, time_s: np.ndarray, angles: np.ndarray, names: list[str], signals=None, inputs=()
) -> Path:
    """Joint angles every 15 ms for hardware: header time_s, then one column per joint (rad); with
    sensory ``inputs``, then what each joint's CPG feels of its block (``signals`` (T, num, S)), one
    column per axis: ``<joint>_attitude_x`` (unit up vector), ``<joint>_gyro_x`` (rad/s), ..."""
    cols = [f"{n}_{i}_{a}" for n in names for i in inputs for a in "xyz"]
    rows = angles if signals is None else np.concatenate([angles, np.reshape(signals, (len(angles), -1))], axis=1)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_s", *names, *cols])
        for t, row in zip(time_s, rows, strict=True):
            w.writerow([f"{t:.3f}", *(f"{a:.6f}" for a in row)])
    return Path(path)


def plot_fitness(
    path: str | Path, histories: list[list[dict]], labels: list[str] | None = None, title: str = "", robust=None
) -> Path:
    """Best and mean fitness versus generation (like Fig. 8); with ``robust`` (a robustness record per
    run, or None), the best gait's median over fresh worlds marked after the last generation, its q10
    to q90 as a bar."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=100)
    for i, h in enumerate(histories):
        g = [r["generation"] for r in h]
        lab = labels[i] if labels else f"run {i}"
        line = ax.plot(g, [r["best"] for r in h], label=f"{lab} best")[0]
        ax.plot(g, [r["mean"] for r in h], "--", color=line.get_color(), alpha=0.6, label=f"{lab} mean")
        rec = (robust or [None] * len(histories))[i]
        if rec and rec.get("worlds") and g and rec["median"] > WORST:  # not where most worlds failed
            lo, hi = rec["median"] - rec["q10"], rec["q90"] - rec["median"]
            ax.errorbar([g[-1] + 0.5], [rec["median"]], yerr=[[max(lo, 0)], [max(hi, 0)]], fmt="D", ms=4,
                        color=line.get_color(), capsize=3, label=f"{lab} fresh worlds (median, q10-q90)")  # fmt: skip
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness (eq. 7)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def plot_trajectory(path: str | Path, traj, names: list[str], title: str = "") -> Path:
    """Joint angles and CPG outputs over time (like Figs. 5 and 9b)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(7, 5), dpi=100, sharex=True)
    for j, n in enumerate(names):
        axes[0].plot(traj.time, np.degrees(traj.angles[:, j]), lw=0.8, label=n)
        axes[1].plot(traj.time, traj.output[:, j], lw=0.8)
    axes[0].set_ylabel("joint angle (deg)")
    axes[1].set_ylabel("CPG output (eq. 5)")
    axes[1].set_xlabel("time (s)")
    axes[0].set_title(title)
    if len(names) <= 8:
        axes[0].legend(fontsize=7, ncol=4)
    for a in axes:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)
