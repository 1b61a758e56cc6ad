"""Per-run overhead cuts (issue 10, deliverable 5): the faster writers give the same
files' content as the plain ones they replace (speed: benchmarks/bench_run.py)."""

from __future__ import annotations

import numpy as np
import pytest

from fatimp_nd import config, results
from fatimp_nd.results import Trajectory

from conftest import CONFIGS


def _reference_csv(traj: Trajectory) -> str:
    """The CSV writer before the cut: one f-string per number."""
    cols = traj.columns()
    lines = [",".join(n for n, _ in cols)]
    data = np.column_stack([c for _, c in cols])
    lines += [",".join(f"{x:.9g}" for x in row) for row in data]
    return "\n".join(lines) + "\n"


def _traj(n: int, rng: np.random.Generator) -> Trajectory:
    """A trajectory of n samples, 2 task axes (x force, y position), 2 joints, holding
    awkward numbers: nan, +-inf, -0, subnormals, huge and tiny magnitudes, integers."""
    special = np.array([np.nan, np.inf, -np.inf, -0.0, 0.0, 5e-324, 1.7976931348623157e308,
                        1e16, 123456789.0, 1234567890123.0, 0.1, 1 / 3, -2.5e-7, 42.0])

    def col(k):
        x = rng.standard_normal((n, k)) * 10.0 ** rng.integers(-12, 12, (n, k))
        flat = x.ravel()
        flat[rng.integers(0, flat.size, min(flat.size, 3 * special.size))] = np.resize(
            special, min(flat.size, 3 * special.size))
        return x

    a = {"t": np.arange(n) * 1e-4, "x": col(2), "xd": col(2), "f": col(2), "fd": col(1),
         "xe": col(1), "ke": col(1), "tau": col(2),
         "phase": rng.integers(0, 3, (n, 1)).astype(np.int8)}
    return Trajectory(a, {"axes": ["x", "y"], "force_axes": ["x"]})


@pytest.mark.parametrize("n", [0, 1, 7, results.CSV_BLOCK, 2 * results.CSV_BLOCK + 3])
def test_csv_text_is_byte_identical_to_the_per_number_writer(n, monkeypatch):
    rng = np.random.default_rng(n)
    traj = _traj(n, rng)
    ref = _reference_csv(traj)
    if n == 0:  # the old writer gave the header alone for an empty log too
        assert ref == traj.to_csv()
        return
    assert traj.to_csv() == ref
    monkeypatch.setattr(results, "CSV_BLOCK", 5)  # many blocks: the joins are right
    assert traj.to_csv() == ref
    if n > 100:  # the awkward numbers are exercised
        tokens = set(ref.replace("\n", ",").split(","))
        assert {"nan", "inf", "-inf", "-0", "0", "4.94065646e-324", "1e+16", "42"} <= tokens


def test_npz_is_stored_and_reads_back_every_array_exactly(tmp_path):
    import zipfile

    rng = np.random.default_rng(1)
    traj = _traj(500, rng)
    traj.meta.update({"name": "t", "nq": 2, "nv": 2})
    traj.save_npz(tmp_path)
    with zipfile.ZipFile(tmp_path / "trajectory.npz") as zf:
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_STORED}
    back = Trajectory.load(tmp_path)
    assert set(back.arrays) == set(traj.arrays) and back.meta == traj.meta
    for k, v in traj.arrays.items():
        assert back[k].dtype == v.dtype
        np.testing.assert_array_equal(back[k], v)  # nan == nan here, bit for bit otherwise


def test_a_urdf_is_parsed_once_per_process_and_every_load_gets_its_own_model(tmp_path,
                                                                          monkeypatch):
    import shutil

    from fatimp_nd import robot as robot_mod
    from fatimp_nd.robot import RobotModel
    from fatimp_nd.shipped import robot_urdf

    src = tmp_path / "finger.urdf"
    shutil.copy(robot_urdf("finger2dof"), src)
    robot_mod.clear_load_cache()
    parses = []
    real = robot_mod.checked_urdf
    monkeypatch.setattr(robot_mod, "checked_urdf", lambda p: parses.append(p) or real(p))
    a = RobotModel.from_urdf(src)
    b = RobotModel.from_urdf(src)
    assert len(parses) == 1  # the second load came from the cache
    assert a.model is not b.model and a.model == b.model  # equal, not shared
    a.model.armature = np.full(a.nv, 0.25)  # what build_robot does with robot.armature
    a.notices.append("x")
    a.mimics["j"] = ("k", 1.0, 0.0)
    c = RobotModel.from_urdf(src)
    np.testing.assert_array_equal(c.model.armature, np.zeros(c.nv))
    assert c.model == b.model and "x" not in c.notices and "j" not in c.mimics
    np.testing.assert_array_equal(c.model.gravity.linear, [0.0, 0.0, -9.81])
    g = RobotModel.from_urdf(src, gravity=(0.0, 0.0, -1.62))  # another key: parsed again
    assert len(parses) == 2
    np.testing.assert_array_equal(g.model.gravity.linear, [0.0, 0.0, -1.62])
    # an edited file is read again (its bytes changed), and gives the edited model
    text = src.read_text()
    assert text.count('effort="') >= 1
    src.write_text(text.replace('effort="', 'effort="1', 1))
    d = RobotModel.from_urdf(src)
    assert len(parses) == 3 and d.model != b.model
    robot_mod.clear_load_cache()
    RobotModel.from_urdf(src)
    assert len(parses) == 4


# --------------------------------------------------------------- per-run overhead, part 2
# (branch overhead4): memoised layouts and planned paths, the checks' reuse of the path's
# Jacobians, PNG in one drawing pass, min/max envelopes of long lines

def _reference_build(lay):
    """Layout.build before the plan memo: every offset computed from the block list."""
    from fatimp_nd.kernels import slots as s
    from fatimp_nd.kernels.jit import address

    w_ = dict(lay._w)
    sc = np.zeros(s.N_SC)
    for k, v in lay._sc.items():
        sc[getattr(s, "S_" + k)] = v
    w_["SC"] = sc
    off, o = {}, 0
    for name in s.WBLOCKS:
        off[name] = o
        o += (w_[name].size if name in w_ else 0) + 1
    w = np.zeros(o)
    for name, a in w_.items():
        w[off[name]:off[name] + a.size] = a
    iw = np.zeros(s.N_HEADER + sum(a.size + 1 for a in lay._i.values()) + len(s.IBLOCKS),
                  dtype=np.int64)
    ioff, io = {}, s.N_HEADER
    for name in s.IBLOCKS:
        ioff[name] = io
        iw[getattr(s, "IO_" + name)] = io
        ai = lay._i.get(name)
        if ai is not None:
            iw[io:io + ai.size] = ai
            io += ai.size
        io += 1
    for name in s.WBLOCKS:
        iw[getattr(s, "O_" + name)] = off[name]
    for name, v in lay._scal.items():
        iw[getattr(s, name)] = v
    for name, a in lay._ptr.items():
        iw[s.ptr_slot(name)] = address(a)
    return w, iw, off, ioff


def _layout(sizes, rng):
    from fatimp_nd.kernels.layout import Layout

    lay = Layout()
    for name, n in sizes.items():
        lay.block(name, rng.standard_normal(n))
    lay.iblock("FIL", np.arange(sizes.get("CX", 2)))
    lay.set("NV", 7)
    lay.sc("DT", 1e-4)
    buf = np.zeros(5)
    lay.ptr("LOG", buf)
    return lay, buf


def test_layouts_built_from_the_memoised_plan_equal_the_plain_build():
    from fatimp_nd.kernels import layout

    rng = np.random.default_rng(3)
    layout._PLANS.clear()
    specs = [{"CX": 2, "Q": 7, "V": 7}, {"CX": 2, "Q": 7, "V": 7}, {"CX": 3, "Q": 7, "V": 7},
             {"CX": 2, "Q": 6, "V": 7, "KZ": 4}]
    got = []
    for sizes in specs:
        lay, _buf = _layout(sizes, rng)
        ref = _reference_build(lay)
        w, iw = lay.build()
        assert w.tobytes() == ref[0].tobytes() and iw.tobytes() == ref[1].tobytes()
        assert lay.off == ref[2] and lay.ioff == ref[3]
        got.append((w.size, iw.size, dict(lay.off)))
        lay.w[:] = 1.0  # a built workspace is its own: the memoised plan is untouched
        lay.iw[:] = 1
        lay.off["Q"] = -1
    assert len(layout._PLANS) == 3  # the first two specs share one plan
    # a changed size is a new plan with other offsets
    assert got[0] == got[1] and got[2] != got[0] and got[3] != got[0]
    assert got[2][0] == got[0][0] + 1  # one more float in CX: w one longer
    lay, _buf = _layout(specs[0], rng)  # and the plan after the writes above is intact
    ref = _reference_build(lay)
    w, iw = lay.build()
    assert iw.tobytes() == ref[1].tobytes() and lay.off == ref[2]


def test_a_compiled_run_layout_equals_the_plain_build():
    from fatimp_nd.compiled import CompiledRun

    exp = config.load(CONFIGS / "finger_case1.toml")
    cr = CompiledRun(exp, notice=lambda m: None)
    lay = cr.lay
    w0, iw0 = lay.w.copy(), lay.iw.copy()
    ref = _reference_build(lay)
    assert w0.tobytes() == ref[0].tobytes() and iw0.tobytes() == ref[1].tobytes()


def test_the_planned_path_memo_gives_copies_and_follows_the_key(tmp_path, monkeypatch):
    import dataclasses

    from fatimp_nd import check
    from fatimp_nd.build import build

    monkeypatch.setattr(check, "path_cache_dir", lambda: tmp_path)
    monkeypatch.delenv("FATIMP_PATH_CACHE", raising=False)
    check._PATH_MEMO.clear()
    exp = config.load(CONFIGS / "finger_case1.toml")
    parts = build(exp)
    ref = check._planned_path_j(exp, parts, 30)
    first = check._path(exp, parts, 30)
    assert all(a.tobytes() == b.tobytes() for a, b in zip(first, ref, strict=True))
    first[1][:] = np.nan  # the caller's copy: the memo keeps its own
    calls = []
    real = check._planned_path_j
    monkeypatch.setattr(check, "_planned_path_j", lambda *a: calls.append(a) or real(*a))
    (tmp_path / f"{check.path_cache_key(exp, parts, 30)}.npz").unlink()  # not from disk
    second = check._path(exp, parts, 30)
    assert not calls and all(a.tobytes() == b.tobytes() for a, b in zip(second, ref,
                                                                           strict=True))
    assert all(a.tobytes() == b.tobytes() for a, b in
               zip(check.planned_path(exp, parts, 30), ref[:5], strict=True))
    # a changed estimate is another key: computed, and another path
    i = next(k for k, a in enumerate(exp.task.axes) if a.is_force)
    ax = exp.task.axes[i]
    moved = dataclasses.replace(ax, contact=dataclasses.replace(
        ax.contact, xe_estimate=ax.contact.xe_estimate + 2e-3))
    exp2 = exp.with_changes(task=dataclasses.replace(
        exp.task, axes=exp.task.axes[:i] + (moved,) + exp.task.axes[i + 1:]))
    third = check._path(exp2, parts, 30)
    assert len(calls) == 1 and third[1].tobytes() != ref[1].tobytes()
    # another cache directory: the memo does not answer for it
    other = tmp_path / "other"
    monkeypatch.setattr(check, "path_cache_dir", lambda: other)
    check._path(exp, parts, 30)
    assert len(calls) == 2 and len(list(other.glob("*.npz"))) == 1


def _path_findings_per_sample(exp, parts):
    """The effort-along-the-path number as path_findings computed it before: one kinematics
    update per sample, the desired force by value(t), the worst sample in the loop."""
    import pinocchio as pin

    from fatimp_nd import check
    from fatimp_nd.build import resolve_auto, start_relative, task_space

    robot = parts.robot
    m = robot.model
    data = m.createData()
    times, Q, _, _, _ = check.planned_path(exp, parts)
    rexp = resolve_auto(start_relative(exp, robot, parts.q0), robot, parts.q0)
    ts = task_space(rexp, robot)
    eff = np.asarray(parts.effort, dtype=float)
    worst = (0.0, 0, 0.0)
    for k, t in enumerate(times):
        ts.update_kinematics(Q[k], np.zeros(robot.nv))
        F = np.zeros(len(rexp.task.axes))
        for i, a in enumerate(rexp.task.axes):
            if a.is_force and t >= rexp.contact.time:
                F[i] = a.desired_force.value(float(t))
        r = np.abs(pin.computeGeneralizedGravity(m, data, Q[k]) + ts.J.T @ F) / eff
        j = int(np.argmax(r))
        if r[j] > worst[0]:
            worst = (float(r[j]), j, float(t))
    return worst


@pytest.mark.parametrize("name", ["finger_case1.toml", "panda_corner.toml",
                                  "ur5_polish.toml"])
def test_path_findings_reuse_of_the_path_jacobians_changes_no_number(name):
    from fatimp_nd import check
    from fatimp_nd.build import build, resolve_auto, start_relative, task_space

    exp = config.load(CONFIGS / name)
    parts = build(exp)
    times, Q, _, _, _, JS = check._path(exp, parts)
    rexp = resolve_auto(start_relative(exp, parts.robot, parts.q0), parts.robot, parts.q0)
    got = check._worst_effort(rexp, parts, task_space(rexp, parts.robot), times, Q, JS)
    assert got == _path_findings_per_sample(exp, parts) and got[0] > 0.0
    # the Jacobians stored with the path are the ones a fresh update gives at each Q[k],
    # where _worst_effort uses them: no rotation axis, a configured reference rotation, or
    # the path starting at q0 (else the rotation reference of a fresh task space is taken
    # at Q[0], not at q0 as on the path: the arms here, whose J rows differ at 1 ulp)
    ts = task_space(rexp, parts.robot)
    if ts.has_rotation and ts.R_ref is None and not np.array_equal(Q[0], parts.q0):
        assert name in ("panda_corner.toml", "ur5_polish.toml")
        return
    for k in range(times.size):
        ts.update_kinematics(Q[k], np.zeros(parts.robot.nv))
        assert ts.J.tobytes() == JS[k].tobytes(), k


@pytest.fixture(scope="module")
def short_run():
    import dataclasses

    import fatimp_nd

    exp = fatimp_nd.load("finger_case1")
    return fatimp_nd.run(exp.with_changes(simulation=dataclasses.replace(
        exp.simulation, duration=0.3))).trajectory


def test_png_in_one_pass_is_byte_identical_to_savefig(short_run):
    import io

    from fatimp_nd import plots

    for name, make in plots.FIGURES.items():
        a, b = io.BytesIO(), io.BytesIO()
        make(short_run).savefig(a, dpi=110, format="png", metadata=plots._metadata("png"))
        fig = make(short_run)
        canvas, dpi = fig.canvas, fig.dpi
        assert plots.write_png(fig, b, 110)
        assert a.getvalue() == b.getvalue(), name
        assert fig.canvas is canvas and fig.dpi == dpi  # the figure as it was


def test_png_falls_back_to_savefig_where_an_rcparam_asks_for_more(short_run):
    import io

    import matplotlib

    from fatimp_nd import plots

    fig = plots.force_figure(short_run)
    for k, v in (("savefig.bbox", "tight"), ("savefig.transparent", True),
                 ("savefig.facecolor", "0.5")):
        with matplotlib.rc_context({k: v}):
            assert not plots.write_png(fig, io.BytesIO())


@pytest.mark.parametrize("n, bins", [(10, 3), (12, 3), (13, 3), (10001, 975), (50000, 7)])
def test_the_envelope_keeps_every_extremum_ends_and_gap(n, bins):
    from fatimp_nd.plots import envelope

    rng = np.random.default_rng(n)
    y = np.cumsum(rng.standard_normal(n))
    y[rng.integers(0, n, 3)] = [np.nan, np.inf, -np.inf]
    k = envelope(y, bins)
    if n <= 4 * bins:
        np.testing.assert_array_equal(k, np.arange(n))
        return
    assert np.all(np.diff(k) > 0) and k[0] == 0 and k[-1] == n - 1
    assert set(np.flatnonzero(~np.isfinite(y))) <= set(k.tolist())
    starts = np.linspace(0, n, bins + 1).astype(np.int64)
    for b in range(bins):  # per run: its first, last, smallest and largest finite sample
        lo, hi = starts[b], starts[b + 1]
        seg = y[lo:hi]
        fin = np.isfinite(seg)
        inside = k[(k >= lo) & (k < hi)]
        assert lo in inside and hi - 1 in inside and inside.size <= 4 + (~fin).sum()
        if fin.any():
            assert np.min(y[inside][np.isfinite(y[inside])]) == np.min(seg[fin])
            assert np.max(y[inside][np.isfinite(y[inside])]) == np.max(seg[fin])
    fy = np.isfinite(y)
    assert np.min(y[k][np.isfinite(y[k])]) == np.min(y[fy])  # the extrema exactly
    assert np.max(y[k][np.isfinite(y[k])]) == np.max(y[fy])


def test_decimated_lines_are_the_envelope_within_and_whole_after(short_run):
    from fatimp_nd import plots

    fig = plots.force_figure(short_run)
    lines = [ln for ax in fig.axes for ln in ax.get_lines()]
    before = [tuple(np.asarray(a).copy() for a in ln.get_data()) for ln in lines]
    dpi = 2  # a narrow raster: 13 columns, so the 3001 samples are decimated
    bins = int(np.ceil(fig.get_figwidth() * dpi))
    with plots.decimated(fig, dpi):
        n_dec = 0
        for ln, (x, y) in zip(lines, before, strict=True):
            xd, yd = (np.asarray(a) for a in ln.get_data())
            if x.size > plots.DECIMATE_PER_COLUMN * bins and np.all(np.diff(x) > 0):
                k = plots.envelope(y, bins)
                np.testing.assert_array_equal(xd, x[k])
                np.testing.assert_array_equal(yd, y[k])
                assert np.nanmax(yd) == np.nanmax(y) and np.nanmin(yd) == np.nanmin(y)
                n_dec += 1
            else:  # short lines (the zero line, the contact marker) untouched
                assert xd.size == x.size
        assert n_dec >= 3  # f_d, f, the error
    for ln, (x, y) in zip(lines, before, strict=True):
        np.testing.assert_array_equal(np.asarray(ln.get_data()[0]), x)
        np.testing.assert_array_equal(np.asarray(ln.get_data()[1]), y)


def test_auto_gains_f_ref_by_eval_many_equals_the_per_time_values():
    from fatimp_nd.build import _desired_force

    for name in ("finger_case1.toml", "finger_case2.toml", "panda_wipe.toml"):
        exp = config.load(CONFIGS / name)
        ts = np.linspace(exp.contact.time, exp.simulation.duration, 200)
        for a in exp.task.axes:
            if a.is_force:
                fd = _desired_force(a)
                assert max(abs(float(f)) for f in fd.eval_many(ts)[:, 0]) == \
                    max(abs(fd.value(t)) for t in ts)


def test_a_1s_run_at_the_default_dpi_is_not_decimated(short_run):
    """10^4 samples in 975 columns: below DECIMATE_PER_COLUMN, the lines stay whole (the
    PNG the same bytes as savefig's)."""
    from fatimp_nd import plots

    fig = plots.force_figure(short_run)
    n = fig.get_figwidth() * plots.DEFAULT_DPI * plots.DECIMATE_PER_COLUMN
    assert n > 10001
    with plots.decimated(fig, plots.DEFAULT_DPI):
        assert all(len(ln.get_xdata()) == len(short_run["t"]) or len(ln.get_xdata()) <= 2
                   for ax in fig.axes for ln in ax.get_lines())


def test_the_memos_are_bounded(monkeypatch):
    from fatimp_nd.kernels import layout

    monkeypatch.setattr(layout, "PLAN_ENTRIES", 3)
    layout._PLANS.clear()
    rng = np.random.default_rng(0)
    offs = []
    for n in range(1, 6):
        lay, _buf = _layout({"CX": n}, rng)
        lay.build()
        offs.append(dict(lay.off))
        assert len(layout._PLANS) <= 3
    lay, _buf = _layout({"CX": 1}, rng)  # dropped: planned again, the same offsets
    lay.build()
    assert lay.off == offs[0] and lay.w.size == _reference_build(lay)[0].size
    layout._PLANS.clear()
