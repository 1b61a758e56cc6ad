"""Matplotlib figures of a run: the paper's Fig. 1-5 and the FAT estimates.

Each ``*_figure(traj)`` function returns a :class:`matplotlib.figure.Figure` (or None
when the run has nothing to show), for a notebook or a paper; :func:`plot_all`
writes every figure that applies into a run directory, as PNG, PDF and/or SVG.

No global state is touched: the figures are made with matplotlib's object API
(``Figure``, not ``pyplot``), so importing or using this module never selects a
backend or changes a notebook's; the shared look (:data:`STYLE`) is applied inside
a ``matplotlib.rc_context`` around each figure. Units: time [s], forces [N],
positions [m] (errors [mm]), angles [rad] (errors [mrad]).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from .exceptions import ConfigError
from .results import Trajectory, atomic_write

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: file formats plot_all writes (``fatimp run --format``)
FORMATS = ("png", "pdf", "svg")
#: raster resolution of PNG files [dots per inch] (``fatimp run --dpi``)
DEFAULT_DPI = 150
#: the look every figure of the package shares (the compare plots too)
STYLE: dict[str, Any] = {
    "font.size": 9.0,
    "axes.titlesize": 10.0,
    "axes.labelsize": 9.0,
    "legend.fontsize": 8.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "lines.linewidth": 1.0,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "legend.framealpha": 0.85,
    "pdf.fonttype": 42,  # TrueType in PDF: editable text, accepted by journals
    "svg.fonttype": "none",  # text stays text in SVG
    "savefig.facecolor": "white",
}
#: line colours and styles by role, the same in every figure
DESIRED: dict[str, Any] = {"color": "k", "ls": "--", "lw": 1.2}
ACTUAL: dict[str, Any] = {"color": "C0", "lw": 1.0}
MEASURED: dict[str, Any] = {"color": "C1", "lw": 0.5, "alpha": 0.6}
ERROR: dict[str, Any] = {"color": "C3", "lw": 0.8}
TIME_CMAP = "viridis"
#: samples of the time-coloured tip path (one segment each; keeps vector files small)
PATH_POINTS = 1500


@contextmanager
def style() -> Iterator[None]:
    """:data:`STYLE` applied within the block (matplotlib's rcParams restored after)."""
    import matplotlib

    with matplotlib.rc_context(cast(Any, STYLE)):
        yield


def new_figure(width: float, height: float) -> Figure:
    """A figure of width x height [in] with constrained layout (nothing clipped)."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def check_formats(formats: Sequence[str]) -> tuple[str, ...]:
    """The formats, checked against :data:`FORMATS` (ConfigError naming ``--format``)."""
    out = tuple(dict.fromkeys(f.strip().lower() for f in formats if f.strip()))
    bad = [f for f in out if f not in FORMATS]
    if bad or not out:
        raise ConfigError("--format", f"got {', '.join(bad) or 'nothing'}; allowed: "
                          f"{', '.join(FORMATS)} (comma-separated for several)")
    return out


def save(fig: Figure, stem: Path, formats: Sequence[str] = ("png",),
         dpi: float = DEFAULT_DPI) -> list[Path]:
    """Write ``fig`` as ``stem.<format>`` for every format, atomically; returns the paths."""
    out = []
    for fmt in formats:
        path = Path(stem).parent / f"{Path(stem).name}.{fmt}"

        def write(p: str, fmt: str = fmt) -> None:
            if fmt != "png":
                fig.savefig(p, dpi=dpi, format=fmt, metadata=_metadata(fmt))
                return
            with decimated(fig, dpi):
                if not write_png(fig, p, dpi):
                    fig.savefig(p, dpi=dpi, format=fmt, metadata=_metadata(fmt))

        atomic_write(path, write, suffix="." + fmt)
        out.append(path)
    return out


def envelope(y: Any, bins: int) -> np.ndarray:
    """Indices (sorted, unique) of a min/max envelope of y (n,) in ``bins`` runs of
    consecutive samples: per run its first and last sample, its smallest and its largest
    (first occurrence), and every non-finite sample (a gap in the line stays a gap). All
    of y's indices when n <= 4 bins. Drawn at one run per pixel column, the line covers
    the same vertical extent in every column as the full one; y's extrema are kept
    exactly (``tests/test_overhead.py``).
    """
    y = np.asarray(y, dtype=float)
    n = y.size
    if bins < 1 or n <= 4 * bins:
        return np.arange(n)
    starts = np.linspace(0, n, bins + 1).astype(np.int64)[:-1]  # (bins,) run starts
    run = np.repeat(np.arange(bins), np.diff(np.append(starts, n)))  # (n,) run of sample
    bad = ~np.isfinite(y)
    lo = np.where(bad, np.inf, y)
    hi = np.where(bad, -np.inf, y)

    def first(hit: np.ndarray) -> np.ndarray:
        i = np.flatnonzero(hit)
        return i[np.r_[True, run[i][1:] != run[i][:-1]]]

    i_lo = first(lo == np.minimum.reduceat(lo, starts)[run])
    i_hi = first(hi == np.maximum.reduceat(hi, starts)[run])
    return np.unique(np.concatenate([starts, np.append(starts[1:], n) - 1, i_lo, i_hi,
                                     np.flatnonzero(bad)]))


#: a line over time is drawn as its envelope (:func:`decimated`) from this many samples
#: per pixel column on: below it the envelope saves ~1 % of a figure's time (10^4 samples
#: of a 1 s run at 975 columns: 0.86x -> 0.85x) and is not used, so such figures are the
#: same bytes as before; at 10^5 samples 0.81x -> 0.68x (docs/performance.md)
DECIMATE_PER_COLUMN = 16


@contextmanager
def decimated(fig: Figure, dpi: float, per_column: int = DECIMATE_PER_COLUMN
              ) -> Iterator[None]:
    """Within the block, every line of ``fig`` over time (x increasing) with more than
    ``per_column`` samples per pixel column of the figure at ``dpi`` holds its
    :func:`envelope` at one run per column (at most 4 points per column); the full data
    are set back after.

    For raster output only: Agg draws a line's samples inside one pixel column as one
    vertical stroke, so the envelope draws the same extent, extrema included; what
    changes is antialiasing at the strokes' ends (docs/performance.md counts the pixels).
    Lines whose x is not increasing (a path in a plane) are left whole.
    """
    bins = int(math.ceil(fig.get_figwidth() * dpi))
    full = []
    for ax in fig.axes:
        for ln in ax.get_lines():
            x, y = (np.asarray(a) for a in ln.get_data(orig=True))
            if x.ndim != 1 or x.size <= per_column * bins or x.shape != y.shape:
                continue
            if x.dtype.kind not in "fiu" or not bool(np.all(np.diff(x) > 0)):
                continue
            k = envelope(y, bins)
            full.append((ln, x, y))
            ln.set_data(x[k], y[k])
    try:
        yield
    finally:
        for ln, x, y in full:
            ln.set_data(x, y)


def write_png(fig: Figure, target: Any, dpi: float = DEFAULT_DPI) -> bool:
    """``fig`` as PNG into ``target`` (a path or a binary file) in one drawing pass; returns
    False (nothing written) where ``savefig`` would do more than this: a ``savefig.bbox``,
    ``savefig.facecolor``, ``savefig.edgecolor`` or ``savefig.transparent`` rcParam set.

    ``savefig`` of a figure with a layout engine draws it twice: a pass with rendering
    disabled that runs the constrained layout, then the real draw with the layout engine
    switched off. An Agg canvas's ``draw()`` runs the layout and the real draw in one pass
    (``Figure.draw`` executes the layout engine first), with the same renderer at the same
    dpi, and the PNG is then encoded exactly as ``savefig`` encodes it
    (``matplotlib.image.imsave`` of the canvas' RGBA buffer, the same metadata): the file
    is byte for byte the one ``savefig`` writes (``tests/test_overhead.py``), ~0.8x the
    time (docs/performance.md, "per-run overhead, part 2").
    """
    import matplotlib
    from matplotlib import image
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    rc = matplotlib.rcParams
    if (rc["savefig.bbox"] not in (None, "standard") or rc["savefig.transparent"]
            or rc["savefig.facecolor"] != "auto" or rc["savefig.edgecolor"] != "auto"):
        return False
    old_canvas, old_dpi = fig.canvas, fig.dpi
    canvas = FigureCanvasAgg(fig)  # fig.canvas for the drawing, as savefig switches to it
    fig.dpi = dpi
    try:
        canvas.draw()
        image.imsave(target, canvas.buffer_rgba(), format="png", origin="upper", dpi=dpi,
                     metadata=_metadata("png"))
    finally:
        fig.dpi = old_dpi
        fig.set_canvas(old_canvas)
    return True


def _metadata(fmt: str) -> dict[str, Any]:
    """Reproducible files: no creation date in PDF and SVG, the creator named."""
    from ._version import __version__

    creator = f"fatimp_nd {__version__}"
    if fmt == "pdf":
        return {"Creator": creator, "CreationDate": None}
    if fmt == "svg":
        return {"Creator": creator, "Date": None}
    return {"Software": creator}


def _contact_start(ax: Axes, traj: Trajectory, k: int) -> None:
    ph = traj["phase"][:, k] if traj["phase"].size else np.zeros(0)
    if ph.size and (ph > 0).any():
        t0 = traj["t"][np.argmax(ph > 0)]
        ax.axvline(t0, color="0.6", ls=":", lw=1)


def clipped_limits(series: Sequence[Any], ref: Any, factor: float = 4.0,
                   pad: float = 0.06) -> tuple[float, float]:
    """Y limits showing every series, unless one runs far off: then clipped.

    The span allowed around the reference ``ref`` (e.g. f_d, or 0 for errors) is
    ``factor`` times the median extent of the series (each one's largest distance from
    the reference range), so that one diverging controller does not flatten the rest;
    within that, the limits fit the data, plus ``pad`` of margin.
    """
    r_lo, r_hi = float(np.min(ref)), float(np.max(ref))
    ext = []
    for y in series:
        y = np.asarray(y, dtype=float)
        y = y[np.isfinite(y)]
        if y.size:
            ext.append(max(r_lo - float(y.min()), float(y.max()) - r_hi, 0.0))
    typical = float(np.median(ext)) if ext else 0.0
    span = max(typical, 0.05 * max(r_hi - r_lo, abs(r_hi), abs(r_lo)), 1e-9)
    lo_allowed, hi_allowed = r_lo - factor * span, r_hi + factor * span
    vals = [np.asarray(y, dtype=float) for y in series] + [np.asarray(ref, dtype=float)]
    finite = np.concatenate([v[np.isfinite(v)] for v in vals]) if vals else np.zeros(1)
    lo = max(float(finite.min()), lo_allowed)
    hi = min(float(finite.max()), hi_allowed)
    m = pad * max(hi - lo, 1e-9)
    return lo - m, hi + m


def mark_clipped(ax: Axes, t: Any, y: Any, lim: tuple[float, float], label: str,
                  color: str, unit: str = "N") -> bool:
    """An arrow at the panel's edge where ``y`` runs off ``lim`` farthest, naming the
    extreme value and its time; returns whether ``y`` was clipped.
    """
    y = np.asarray(y, dtype=float)
    lo, hi = lim
    over, under = np.nanmax(y) > hi, np.nanmin(y) < lo
    if not (over or under):
        return False
    up = over and (not under or np.nanmax(y) - hi >= lo - np.nanmin(y))
    k = int(np.nanargmax(y) if up else np.nanargmin(y))
    edge = hi if up else lo
    inward = (hi - lo) * (0.16 if up else -0.16)
    ax.annotate(f"{label}: {float(y[k]):.3g} {unit} at t = {float(t[k]):.3g} s",
                xy=(float(t[k]), edge), xytext=(float(t[k]), edge - inward), color=color,
                fontsize=7, ha="center", va="center", annotation_clip=False,
                bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": color, "lw": 0.6,
                      "alpha": 0.9},
                arrowprops={"arrowstyle": "-|>", "color": color, "lw": 0.8})
    return True


def force_figure(traj: Trajectory, window_start: float | None = None) -> Figure | None:
    """Force tracking on every force axis (paper Fig. 1 and 4), with the error below.

    The error panel is scaled to the metric window (t >= window_start, default the
    run's ``metrics.window_start``), where the figures in metrics.json are measured;
    larger transients before it run off the panel (the title says so).
    """
    fa = traj.force_axes
    if not fa:
        return None
    t = traj["t"]
    with style():
        fig = new_figure(6.5 * len(fa), 5.2)
        axs = fig.subplots(2, len(fa), sharex=True, squeeze=False,
                           gridspec_kw={"height_ratios": [3, 2]})
        for k, name in enumerate(fa):
            i = traj.axes.index(name)
            f, fd = traj["f"][:, i], traj["fd"][:, k]
            a0, a1 = axs[0, k], axs[1, k]
            a0.plot(t, fd, label="desired $f_d$", **DESIRED)
            a0.plot(t, f, label="actual $f_e$", **ACTUAL)
            if "f_meas" in traj and not np.allclose(traj["f_meas"][:, i], f):
                a0.plot(t, traj["f_meas"][:, i], label="measured", **MEASURED)
            a0.set_ylabel(f"force along {name} [N]")
            a0.set_title(f"Force tracking in {name}: {traj.meta.get('name', '')}")
            a0.legend(loc="best")
            err = f - fd
            a1.plot(t, err, **ERROR)
            a1.axhline(0, color="k", lw=0.5)
            ws = window_start if window_start is not None else traj.meta.get(
                "window_start", min(0.5, float(t[-1]) / 2))
            win = t >= ws
            if win.any():
                lim = 1.5 * float(np.max(np.abs(err[win]))) + 1e-6
                a1.set_ylim(-lim, lim)
                mark_clipped(a1, t, err, (-lim, lim), "transient", ERROR["color"])
                a1.axvspan(ws, t[-1], color="C2", alpha=0.08, lw=0)
                a1.set_title(f"error, scaled to the metric window t >= {ws:g} s (shaded)",
                             fontsize=STYLE["legend.fontsize"])
            a1.set_ylabel("$f_e - f_d$ [N]")
            a1.set_xlabel("t [s]")
            for a in (a0, a1):
                _contact_start(a, traj, k)
    return fig


def position_figure(traj: Trajectory) -> Figure | None:
    """Position tracking on every position axis (paper Fig. 2), with the error below."""
    fa = set(traj.force_axes)
    pa = [a for a in traj.axes if a not in fa]
    if not pa:
        return None
    t = traj["t"]
    with style():
        fig = new_figure(5.0 * len(pa), 5.2)
        axs = fig.subplots(2, len(pa), sharex=True, squeeze=False,
                           gridspec_kw={"height_ratios": [3, 2]})
        for k, name in enumerate(pa):
            i = traj.axes.index(name)
            unit, eunit = ("rad", "mrad") if name.startswith("r") else ("m", "mm")
            x, xd = traj["x"][:, i], traj["xd"][:, i]
            axs[0, k].plot(t, xd, label="desired", **DESIRED)
            axs[0, k].plot(t, x, label="actual", **ACTUAL)
            axs[0, k].set_ylabel(f"{name} [{unit}]")
            axs[0, k].set_title(f"Position tracking in {name}")
            axs[0, k].legend(loc="best")
            axs[1, k].plot(t, (x - xd) * 1e3, **ERROR)
            axs[1, k].axhline(0, color="k", lw=0.5)
            axs[1, k].set_ylabel(f"error [{eunit}]")
            axs[1, k].set_xlabel("t [s]")
    return fig


def path_figure(traj: Trajectory) -> Figure | None:
    """The tip path in the plane of the first two axes with the moving surface
    (paper Fig. 3 and 5): the surface drawn at 12 instants and the tip path, both
    coloured by time (the colour bar), the desired path dashed where there is one.
    """
    if len(traj.axes) < 2:
        return None
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize

    fa = traj.force_axes
    axes = traj.axes
    if fa:
        i_f = axes.index(fa[0])
        i_p = next(i for i, a in enumerate(axes) if i != i_f)
    else:
        i_f, i_p = 0, 1
    x, t = traj["x"], traj["t"]
    with style():
        import matplotlib

        cmap = matplotlib.colormaps[TIME_CMAP]
        norm = Normalize(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
        fig = new_figure(5.6, 5.2)
        ax = fig.subplots()
        if fa:
            xe = traj["xe"][:, 0]
            lo, hi = float(np.min(x[:, i_p])), float(np.max(x[:, i_p]))
            pad = 0.1 * (hi - lo + 1e-3)
            for j in np.linspace(0, len(t) - 1, 12).astype(int):
                ax.plot([xe[j], xe[j]], [lo - pad, hi + pad], color=cmap(norm(t[j])),
                        lw=1.0, alpha=0.55)
            ax.plot(xe, x[:, i_p], color="0.5", lw=0.8, ls=":",
                    label="surface $x_e$ under the tip")
        else:
            ax.plot(traj["xd"][:, i_f], traj["xd"][:, i_p], label="desired path", **DESIRED)
        keep = np.unique(np.linspace(0, len(t) - 1, min(len(t), PATH_POINTS)).astype(int))
        pts = np.column_stack([x[keep, i_f], x[keep, i_p]])  # (K, 2)
        segs = np.stack([pts[:-1], pts[1:]], axis=1)  # (K-1, 2, 2)
        lc = LineCollection(list(segs), cmap=cmap, norm=norm, lw=1.8,
                            label="tip path (colour: time)")
        lc.set_array(t[keep][:-1])
        ax.add_collection(lc)
        ax.plot(x[0, i_f], x[0, i_p], "ko", ms=4, label="start")
        ax.set_xlabel(f"{axes[i_f]} [m]")
        ax.set_ylabel(f"{axes[i_p]} [m]")
        ax.set_title(f"Tip path and the moving surface: {traj.meta.get('name', '')}")
        ax.legend(loc="best")
        ax.set_aspect("equal", adjustable="datalim")
        ax.autoscale_view()
        bar = fig.colorbar(lc, ax=ax, shrink=0.85, pad=0.02)
        bar.set_label("t [s] (tip path; surface lines: the surface at that time)")
    return fig


def estimates_figure(traj: Trajectory) -> Figure | None:
    """The contact reference's estimates (FAT: g_hat, gdot_hat, dke_hat) per force axis."""
    names = [d for d in traj.meta.get("diagnostics", []) if d in traj]
    if not names or not traj.force_axes:
        return None
    t = traj["t"]
    units = {"g_hat": "N", "gdot_hat": "N/s", "dke_hat": "N/m", "omega": "N"}
    with style():
        fig = new_figure(6.5, 1.9 * len(names) + 0.6)
        axs = fig.subplots(len(names), 1, sharex=True, squeeze=False)
        for r, nm in enumerate(names):
            for k, fa in enumerate(traj.force_axes):
                axs[r, 0].plot(t, traj[nm][:, k], color=f"C{k}", label=fa)
            axs[r, 0].set_ylabel(f"{nm} [{units.get(nm, '-')}]")
        axs[0, 0].set_title(f"Contact-reference estimates: {traj.meta.get('name', '')}")
        axs[0, 0].legend(loc="best")
        axs[-1, 0].set_xlabel("t [s]")
    return fig


#: figure name (the file stem) -> the function making it
FIGURES: dict[str, Callable[[Trajectory], Figure | None]] = {
    "force": force_figure,
    "position": position_figure,
    "path": path_figure,
    "estimates": estimates_figure,
}


def figures(traj: Trajectory) -> dict[str, Figure]:
    """Every figure that applies to the run, by name (for a notebook)."""
    out = {}
    for name, make in FIGURES.items():
        fig = make(traj)
        if fig is not None:
            out[name] = fig
    return out


def plot_all(traj: Trajectory, directory: Path, formats: Sequence[str] = ("png",),
             dpi: float = DEFAULT_DPI) -> list[Path]:
    """Every figure that applies to the run, into directory as ``<name>.<format>``;
    returns the paths written.
    """
    formats = check_formats(formats)
    out: list[Path] = []
    for name, make in FIGURES.items():
        fig = make(traj)
        if fig is not None:
            out += save(fig, Path(directory) / name, formats, dpi)
    return out


def plot_force(traj: Trajectory, path: Path, window_start: float | None = None
               ) -> Path | None:
    """:func:`force_figure` written to ``path`` (its suffix is the format)."""
    return _write_one(force_figure(traj, window_start), path)


def plot_position(traj: Trajectory, path: Path) -> Path | None:
    """:func:`position_figure` written to ``path``."""
    return _write_one(position_figure(traj), path)


def plot_path(traj: Trajectory, path: Path) -> Path | None:
    """:func:`path_figure` written to ``path``."""
    return _write_one(path_figure(traj), path)


def plot_estimates(traj: Trajectory, path: Path) -> Path | None:
    """:func:`estimates_figure` written to ``path``."""
    return _write_one(estimates_figure(traj), path)


def _write_one(fig: Figure | None, path: Path) -> Path | None:
    if fig is None:
        return None
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    return save(fig, path.parent / path.stem, check_formats([fmt]))[0]
