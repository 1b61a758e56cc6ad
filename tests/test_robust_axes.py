"""Per-axis robust bounds (``controller.auto_bounds = "per_axis"``): the row bounds of
eq. (28)-(29) and the per-axis lambda_low of the sampled boundary layer (build.axis_floor),
which let the paper's robust law run on a 6-axis arm whose translational and rotational
apparent inertias differ by three orders of magnitude (docs/derivation.md, "Per-axis
bounds"; docs/results.md, "The robust law on an arm")."""

import copy
import math
import tomllib

import numpy as np
import pinocchio as pin
import pytest

from fatimp_nd.build import auto_bounds, axis_floor, build, configuration
from fatimp_nd.exceptions import ConfigError
from fatimp_nd.results import compute_metrics
from fatimp_nd.sim import simulate

from conftest import CONFIGS, load_raw


def _raw(name):
    return copy.deepcopy(tomllib.loads((CONFIGS / name).read_text()))


def _robust(raw, **kw):
    r = copy.deepcopy(raw)
    r["controller"].update({"mode": "robust", "delta_z": "sampled", **kw})
    return r


def test_axis_floor_closed_forms():
    # diagonal Lambda^-1: no coupling (c = 1), l_i = min over samples of 1 / (Lambda^-1)_ii
    li = [np.diag([2.0, 0.5]), np.diag([1.0, 4.0])]
    np.testing.assert_allclose(axis_floor(li, 1.0), [0.5, 0.25], rtol=1e-15)
    np.testing.assert_allclose(axis_floor(li, 1.5), [0.5 / 1.5, 0.25 / 1.5], rtol=1e-15)
    # unit diagonal, coupling r: l0 = 1, lambda_max(Lambda^-1) = 1 + |r|, l = 1 / (1 + |r|)
    for r in (0.0, 0.3, -0.9):
        np.testing.assert_allclose(axis_floor([np.array([[1.0, r], [r, 1.0]])], 1.0),
                                   [1.0 / (1.0 + abs(r))] * 2, rtol=1e-14)


def _ur5():
    raw = _robust(_raw("ur5_polish.toml"), auto_bounds="per_axis")
    return load_raw(raw, "ur5_polish.toml")


def test_per_axis_bounds_on_fresh_samples():
    """The per-axis bounds are sampled (400 configurations of a 6-D box), not guaranteed:
    on fresh configurations of the auto box (another seed) each axis' row of Lambda, of
    C_x xdot (|xdot| = 1) and of the task-space gravity p stays under K1_i, K2_i, K3_i in
    >= 97 % of them and exceeds a bound by < 1.5x (measured on 1316 configurations: 0.8 %,
    0.4 %, 0.15 % exceed, by at most 1.26x, 1.36x, 1.13x; docs/derivation.md). What the
    sampled layer's stability needs holds everywhere: one control period of its linear law,
    Z -> (I - T Lambda^-1 G) Z with G = diag(K_i + g_i), has lambda_max(T Lambda^-1 G) <=
    loop_gain (1) < 2 (measured <= 0.66). The scalar lambda_low would ask K < 47 N s/m of
    the translations."""
    exp = _ur5()
    parts = build(exp)
    c = parts.controller
    law = c.law
    K1, K2, K3 = law.K1, law.K2, law.K3
    T = exp.simulation.control_dt
    G = c.K + 1.0 / law.layer_inv_gain  # (m,) [N s/m | N m s/rad] the small-signal gain
    ell = G * T / exp.controller.loop_gain  # (m,) the per-axis lambda_low
    assert ell[:3].min() > 100 * ell[3:].max()  # translations vs the wrist's rotations
    model = parts.robot.model
    data = model.createData()
    ts = c.ts
    q0 = configuration(exp.robot.q0, parts.robot, "robot.q0")
    r = exp.controller.auto_radius
    lo = np.maximum(model.lowerPositionLimit, q0 - r)
    hi = np.minimum(model.upperPositionLimit, q0 + r)
    rng = np.random.default_rng(23)
    worst_loop, worst_ratio, exceed, checked = 0.0, 0.0, 0, 0
    s = np.sqrt(G)
    for _ in range(300):
        q = lo + (hi - lo) * rng.random(model.nq)
        ts.update_kinematics(q, np.zeros(model.nv))
        J = ts.J.copy()
        sv = np.linalg.svd(J, compute_uv=False)
        if sv[-1] < 0.05 * sv[0]:
            continue
        Minv = pin.computeMinverse(model, data, q)
        Linv = J @ Minv @ J.T
        Lam = np.linalg.inv(Linv)
        Jst = Lam @ J @ Minv
        g = pin.computeGeneralizedGravity(model, data, q)
        xd = rng.standard_normal(6)
        xd /= np.linalg.norm(xd)
        v = np.linalg.solve(J, xd)
        ts.update_kinematics(q, v)
        mu = Jst @ (pin.nonLinearEffects(model, data, q, v) - g) - Lam @ ts.Jdv
        ratio = max((np.linalg.norm(Lam, axis=1) / K1).max(), (np.abs(mu) / K2).max(),
                    (np.abs(Jst @ g) / K3).max())
        exceed += ratio > 1.0
        worst_ratio = max(worst_ratio, ratio)
        worst_loop = max(worst_loop, float(np.linalg.eigvalsh(T * Linv * np.outer(s, s))[-1]))
        checked += 1
    assert checked >= 150
    assert exceed <= 0.03 * checked and worst_ratio < 1.5
    assert 0.0 < worst_loop <= exp.controller.loop_gain


def test_norm_bounds_unchanged_by_the_per_axis_collection():
    """auto_bounds with the per-axis dict gives the same norms, bit for bit (same stream)."""
    exp = _ur5()
    parts = build(exp)
    robot, ts = parts.robot, parts.controller.ts
    q0 = configuration(exp.robot.q0, robot, "robot.q0")
    a = auto_bounds(robot, ts, n_samples=40, q_center=q0, radius=1.0, lower=True)
    extra: dict = {}
    b = auto_bounds(robot, ts, n_samples=40, q_center=q0, radius=1.0, lower=True, axes=extra)
    assert a == b
    # each axis' row bound is below the spectral norm; the largest row reaches 1/sqrt(m) of it
    assert (extra["K1"] <= a[0] * (1 + 1e-12)).all()
    assert extra["K1"].max() >= a[0] / math.sqrt(6)
    assert (extra["K3"] <= a[2] * (1 + 1e-12)).all()
    assert len(extra["linv"]) >= 20


def test_scalar_lambda_low_error_names_the_per_axis_option():
    with pytest.raises(ConfigError) as e:
        build(load_raw(_robust(_raw("ur5_polish.toml")), "ur5_polish.toml"))
    msg = str(e.value)
    assert "controller.K" in msg and "auto_bounds = \"per_axis\"" in msg
    assert "\n" not in msg


@pytest.mark.parametrize("value", ["per_axis", [0.1, 0.1, 0.1], [0.1, -1.0], "sampled"])
def test_lambda_min_errors(case1_raw, value):
    """A word other than "auto", a list of the wrong length or a value <= 0: one line
    naming controller.lambda_min."""
    with pytest.raises(ConfigError) as e:
        load_raw(_robust(case1_raw, lambda_min=value))
    assert "controller.lambda_min" in str(e.value) and "\n" not in str(e.value)


def test_auto_bounds_error(case1_raw):
    with pytest.raises(ConfigError) as e:
        load_raw(_robust(case1_raw, auto_bounds="rows"))
    assert "controller.auto_bounds" in str(e.value) and "per_axis" in str(e.value)


def test_lambda_min_per_axis_list(case1_raw):
    """lambda_min = [l_x, l_y] [kg]: the layer's small-signal gain is loop_gain l_i / T."""
    exp = load_raw(_robust(case1_raw, K=4.0, lambda_min=[0.01, 0.02]))
    c = build(exp).controller
    T = exp.simulation.control_dt
    np.testing.assert_allclose((c.K + 1.0 / c.law.layer_inv_gain) * T, [0.01, 0.02],
                               rtol=1e-12)


@pytest.mark.slow
def test_ur5_polish_robust_meets_the_arm_target():
    """configs/ur5_polish_robust.toml (the robust law, per-axis bounds) within 0.2 N, no
    contact loss, path RMS <= 1 mm, orientation RMS <= 0.01 rad (measured 0.0426 N,
    0.0086 mm, 0.14 mrad)."""
    exp = load_raw(_raw("ur5_polish_robust.toml"), "ur5_polish_robust.toml")
    tr = simulate(exp)
    m = compute_metrics(tr, exp.metrics.window_start)
    z = m["z"]
    assert m["failure"] is None
    assert z["force_max_error"] <= 0.2 and z["contact_losses"] == 0
    assert m["path_rms_error"] <= 1e-3 and m["orientation_rms_error"] <= 0.01


@pytest.mark.slow
def test_ur5_polish_robust_meets_the_arm_target_at_1khz():
    """The same config with the controller at 1 kHz (robustness.py's rate_1kHz, its own
    gains) within the arm target (measured 0.0844 N, 0.19 mrad, no saturation); with the
    paper's case-1 rates (1x, the former ones) and the 1 rad bounds box it diverged
    (t = 0.71 s): P = (lambda_max / G) c0 / c1 = 3.3 of the load-time check."""
    raw = _raw("ur5_polish_robust.toml")
    raw["simulation"]["control_dt"] = 1e-3
    exp = load_raw(raw, "ur5_polish_robust.toml")
    m = compute_metrics(simulate(exp), exp.metrics.window_start)
    z = m["z"]
    assert m["failure"] is None
    assert z["force_max_error"] <= 0.2 and z["contact_losses"] == 0
    assert m["path_rms_error"] <= 1e-3 and m["orientation_rms_error"] <= 0.01
    raw["fat"]["rates"] = {"kdd": 10.0, "kd": 0.1, "kxd": 10.0, "kx": 1.0, "k": 0.1,
                           "kxx": 1.0}
    raw["controller"]["auto_radius"] = 1.0
    m1 = compute_metrics(simulate(load_raw(raw, "ur5_polish_robust.toml")), 0.5)
    assert m1["failure"] is not None
