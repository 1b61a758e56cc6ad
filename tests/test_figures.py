"""The figures: titles inside the figure, a time colour bar on the path, clipping that is
marked, the desired-path tube and a camera that sees a planar task path face on."""

from __future__ import annotations

import math

import numpy as np
import pytest

import fatimp_nd
from fatimp_nd.plots import STYLE, clipped_limits, figures, mark_clipped, new_figure
from fatimp_nd.replay.scene import MIN_PATH_ELEVATION, _onto_path_plane, tube_mesh


@pytest.fixture(scope="module")
def case1_short():
    exp = fatimp_nd.load("finger_case1")
    from dataclasses import replace

    return fatimp_nd.run(exp.with_changes(simulation=replace(exp.simulation, duration=0.3)))


def _inside(fig, artist) -> bool:
    """artist's box within the figure's, 0.5 px of slack (fig drawn on an Agg canvas)."""
    r = fig.canvas.get_renderer()
    box = artist.get_window_extent(r)
    W, H = fig.bbox.width, fig.bbox.height
    return box.x0 >= -0.5 and box.y0 >= -0.5 and box.x1 <= W + 0.5 and box.y1 <= H + 0.5


def test_every_title_fits_in_its_figure(case1_short):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    figs = figures(case1_short.trajectory)
    assert set(figs) == {"force", "position", "path", "estimates"}
    for name, fig in figs.items():
        FigureCanvasAgg(fig)
        fig.canvas.draw()
        for ax in fig.axes:
            t = ax.title
            if t.get_text():
                assert _inside(fig, t), (name, t.get_text())


def test_path_has_a_time_colour_bar(case1_short):
    fig = figures(case1_short.trajectory)["path"]
    main, bar = fig.axes  # the path and its colour bar
    assert "t [s]" in bar.get_ylabel()
    lo, hi = bar.get_ylim()
    t = case1_short.trajectory["t"]
    assert (lo, hi) == pytest.approx((t[0], t[-1]))
    assert "finger_case1" in main.get_title()


def test_clipped_limits_fit_the_data_unless_one_runs_far_off():
    t = np.linspace(0, 1, 200)
    fd = np.full_like(t, 25.0)
    good = [fd + 0.5 * np.sin(7 * t), fd - 0.3 * np.cos(5 * t), fd + 1.0 * t]
    lo, hi = clipped_limits(good, fd)
    every = np.concatenate(good)
    assert lo < every.min() and hi > every.max()  # all shown ...
    assert hi - lo < 1.2 * (every.max() - every.min())  # ... and tightly
    wild = fd + 1e4 * t ** 2  # a controller that diverges
    lo2, hi2 = clipped_limits([*good, wild], fd)
    assert hi2 < 100.0  # clipped: the good ones stay readable
    fig = new_figure(4, 3)
    ax = fig.subplots()
    assert mark_clipped(ax, t, wild, (lo2, hi2), "wild", "C3")
    (ann,) = ax.texts
    assert ann.get_text() == "wild: 1e+04 N at t = 1 s"
    assert not mark_clipped(ax, t, good[0], (lo2, hi2), "good", "C0")


def test_style_makes_vector_text_editable():
    assert STYLE["pdf.fonttype"] == 42 and STYLE["svg.fonttype"] == "none"


def test_tube_mesh_is_a_tube_around_the_path():
    s = np.linspace(0, 2 * np.pi, 50)
    path = np.column_stack([0.1 * np.cos(s), 0.1 * np.sin(s), 0.02 * s])  # a helix [m]
    verts, faces = tube_mesh(path, 0.005, sides=8)
    assert verts.shape == (50 * 8, 3) and faces.shape == (2 * 8 * 49, 3)
    assert faces.max() == len(verts) - 1
    # every ring vertex is one radius from its centre point, perpendicular to the path
    rings = verts.reshape(50, 8, 3) - path[:, None, :]
    np.testing.assert_allclose(np.linalg.norm(rings, axis=2), 0.005, rtol=1e-5)
    tang = np.gradient(path, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    assert np.abs(np.einsum("kjc,kc->kj", rings, tang)).max() < 1e-7
    assert tube_mesh(np.zeros((5, 3)), 0.01) is None  # a point is no tube


def test_camera_looks_onto_a_planar_task_path():
    s = np.linspace(0, 2 * np.pi, 100)
    circle = np.column_stack([0.1 * np.cos(s), 0.1 * np.sin(s), np.zeros_like(s)])  # table
    edge_on = np.array([1.0, 0.0, 0.05]) / math.hypot(1.0, 0.05)
    v = _onto_path_plane(edge_on, circle)
    assert np.linalg.norm(v) == pytest.approx(1.0)
    assert math.degrees(math.asin(v[2])) == pytest.approx(MIN_PATH_ELEVATION)
    assert v[1] == pytest.approx(0.0) and v[0] > 0  # tilted, not turned
    steep = np.array([0.3, 0.0, 1.0]) / math.hypot(0.3, 1.0)
    np.testing.assert_array_equal(_onto_path_plane(steep, circle), steep)  # already onto it
    line = np.column_stack([s, 0 * s, 0 * s])
    np.testing.assert_array_equal(_onto_path_plane(edge_on, line), edge_on)  # not planar
