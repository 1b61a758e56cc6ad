"""Matplotlib figures of a run: the paper's Fig. 1-5 and the FAT estimates.

Every function takes a :class:`~fatimp_nd.results.Trajectory` and writes one PNG
(atomically). Matplotlib runs with the non-interactive Agg backend.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .results import Trajectory, atomic_write  # noqa: E402


def _save(fig, path: Path) -> Path:
    atomic_write(path, lambda p: fig.savefig(p, dpi=110, format="png"), suffix=".png")
    plt.close(fig)
    return path


def _contact_span(ax, traj: Trajectory, k: int) -> None:
    ph = traj["phase"][:, k] if traj["phase"].size else np.zeros(0)
    if ph.size and (ph > 0).any():
        t0 = traj["t"][np.argmax(ph > 0)]
        ax.axvline(t0, color="0.6", ls=":", lw=1)


def plot_force(traj: Trajectory, path: Path, window_start: float | None = None) -> Path | None:
    """Force tracking on every force axis (paper Fig. 1 and 4), with the error below.

    The error panel is scaled to the metric window (t >= window_start, default 0.5 s or
    half the run), where the figures in metrics.json are measured; larger transients
    before it run off the panel.
    """
    fa = traj.force_axes
    if not fa:
        return None
    t = traj["t"]
    fig, axs = plt.subplots(2, len(fa), figsize=(7 * len(fa), 6), sharex=True, squeeze=False)
    for k, name in enumerate(fa):
        i = traj.axes.index(name)
        f, fd = traj["f"][:, i], traj["fd"][:, k]
        a0, a1 = axs[0, k], axs[1, k]
        a0.plot(t, fd, "k--", lw=1.2, label="desired $f_d$")
        a0.plot(t, f, "C0", lw=1.0, label="actual $f_e$")
        if "f_meas" in traj and not np.allclose(traj["f_meas"][:, i], f):
            a0.plot(t, traj["f_meas"][:, i], "C1", lw=0.5, alpha=0.6, label="measured")
        a0.set_ylabel(f"force along {name} [N]")
        a0.set_title(f"Force tracking in {name} ({traj.meta.get('name', '')})")
        a0.legend(loc="best", fontsize=8)
        err = f - fd
        a1.plot(t, err, "C3", lw=0.8)
        a1.axhline(0, color="k", lw=0.5)
        ws = window_start if window_start is not None else traj.meta.get(
            "window_start", min(0.5, float(t[-1]) / 2))
        win = t >= ws
        if win.any():
            lim = 1.5 * float(np.max(np.abs(err[win]))) + 1e-6
            a1.set_ylim(-lim, lim)
            a1.axvspan(ws, t[-1], color="C2", alpha=0.08, lw=0)
            a1.set_title(f"error, scaled to the metric window t >= {ws:g} s (shaded)",
                         fontsize=9)
        a1.set_ylabel("$f_e - f_d$ [N]")
        a1.set_xlabel("t [s]")
        for a in (a0, a1):
            _contact_span(a, traj, k)
            a.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_position(traj: Trajectory, path: Path) -> Path | None:
    """Position tracking on every position axis (paper Fig. 2), with the error below."""
    fa = set(traj.force_axes)
    pa = [a for a in traj.axes if a not in fa]
    if not pa:
        return None
    t = traj["t"]
    fig, axs = plt.subplots(2, len(pa), figsize=(6 * len(pa), 6), sharex=True, squeeze=False)
    for k, name in enumerate(pa):
        i = traj.axes.index(name)
        unit, scale, eunit = ("rad", 1.0, "mrad") if name.startswith("r") else ("m", 1.0, "mm")
        x, xd = traj["x"][:, i], traj["xd"][:, i]
        axs[0, k].plot(t, xd * scale, "k--", lw=1.2, label="desired")
        axs[0, k].plot(t, x * scale, "C0", lw=1.0, label="actual")
        axs[0, k].set_ylabel(f"{name} [{unit}]")
        axs[0, k].set_title(f"Position tracking in {name}")
        axs[0, k].legend(fontsize=8)
        axs[1, k].plot(t, (x - xd) * 1e3, "C3", lw=0.8)
        axs[1, k].set_ylabel(f"error [{eunit}]")
        axs[1, k].set_xlabel("t [s]")
        for a in axs[:, k]:
            a.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_path(traj: Trajectory, path: Path) -> Path | None:
    """The tip path in the plane of the first two axes with the moving surface
    (paper Fig. 3 and 5): the surface drawn at several instants, coloured by time.
    """
    if len(traj.axes) < 2:
        return None
    fa = traj.force_axes
    axes = traj.axes
    if fa:
        i_f = axes.index(fa[0])
        i_p = next(i for i, a in enumerate(axes) if i != i_f)
    else:
        i_f, i_p = 0, 1
    x, t = traj["x"], traj["t"]
    fig, ax = plt.subplots(figsize=(6, 6))
    if fa:
        xe = traj["xe"][:, 0]
        n = len(t)
        cmap = plt.get_cmap("viridis")
        lo, hi = np.min(x[:, i_p]), np.max(x[:, i_p])
        pad = 0.1 * (hi - lo + 1e-3)
        for j in np.linspace(0, n - 1, 12).astype(int):
            ax.plot([xe[j], xe[j]], [lo - pad, hi + pad], color=cmap(j / max(n - 1, 1)),
                    lw=1.0, alpha=0.5)
        # the surface point under the tip over time
        ax.plot(xe, x[:, i_p], color="0.5", lw=1.0, ls="--", label="surface $x_e$ at the tip")
    if not fa:
        ax.plot(traj["xd"][:, i_f], traj["xd"][:, i_p], "k--", lw=1.0, label="desired path")
    ax.plot(x[:, i_f], x[:, i_p], "C3", lw=1.5, label="tip path")
    ax.plot(x[0, i_f], x[0, i_p], "ko", ms=4, label="start")
    ax.set_xlabel(f"{axes[i_f]} [m]")
    ax.set_ylabel(f"{axes[i_p]} [m]")
    ax.set_title("Cartesian path and the moving surface (lines: surface, early → late)")
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    ax.set_aspect("equal", adjustable="datalim")
    fig.tight_layout()
    return _save(fig, path)


def plot_estimates(traj: Trajectory, path: Path) -> Path | None:
    """The contact reference's estimates (FAT: g_hat, gdot_hat, dke_hat) per force axis."""
    names = [d for d in traj.meta.get("diagnostics", []) if d in traj]
    if not names or not traj.force_axes:
        return None
    t = traj["t"]
    units = {"g_hat": "N", "gdot_hat": "N/s", "dke_hat": "N/m", "omega": "N"}
    fig, axs = plt.subplots(len(names), 1, figsize=(7, 2.2 * len(names)), sharex=True,
                            squeeze=False)
    for r, nm in enumerate(names):
        for k, fa in enumerate(traj.force_axes):
            axs[r, 0].plot(t, traj[nm][:, k], lw=1.0, label=fa)
        axs[r, 0].set_ylabel(f"{nm} [{units.get(nm, '-')}]")
        axs[r, 0].grid(alpha=0.3)
    axs[0, 0].set_title("Contact-reference estimates")
    axs[0, 0].legend(fontsize=8)
    axs[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    return _save(fig, path)


PLOTS = {
    "force.png": plot_force,
    "position.png": plot_position,
    "path.png": plot_path,
    "estimates.png": plot_estimates,
}


def plot_all(traj: Trajectory, directory: Path) -> list[Path]:
    """Every figure that applies to the run, into directory; returns the paths written."""
    out = []
    for name, fn in PLOTS.items():
        p = fn(traj, Path(directory) / name)
        if p is not None:
            out.append(p)
    return out
