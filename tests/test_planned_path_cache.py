"""The planned path of the load-time checks: its disk cache returns what the computation
gives, bit for bit; the key follows what the path reads (and not the gains); a damaged
file is computed again; the per-sample reference loop gives the same arrays.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from fatimp_nd import check, config
from fatimp_nd.build import build, resolve_auto, start_relative, task_space

from conftest import CONFIGS


@pytest.fixture(scope="module")
def case1():
    exp = config.load(CONFIGS / "finger_case1.toml")
    return exp, build(exp)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setattr(check, "path_cache_dir", lambda: tmp_path)
    monkeypatch.delenv("FATIMP_PATH_CACHE", raising=False)
    return tmp_path


def _same(a, b) -> bool:
    return all(x.shape == y.shape and x.tobytes() == y.tobytes() for x, y in zip(a, b,
                                                                                 strict=True))


def test_a_hit_returns_the_computed_path_bit_for_bit(case1, cache, monkeypatch):
    exp, parts = case1
    ref = check._planned_path(exp, parts, 40)
    first = check.planned_path(exp, parts, 40)
    assert len(list(cache.glob("*.npz"))) == 1
    assert _same(first, ref)

    def boom(*a, **k):
        raise AssertionError("computed again on a hit")

    monkeypatch.setattr(check, "_planned_path", boom)
    second = check.planned_path(exp, parts, 40)
    assert _same(second, ref)


def test_the_key_follows_the_inputs_not_the_gains(case1):
    exp, parts = case1
    key = check.path_cache_key(exp, parts, 40)
    ax = exp.task.axes
    i = next(k for k, a in enumerate(ax) if a.is_force)
    c = ax[i].contact

    def with_axis(a):
        axes = ax[:i] + (a,) + ax[i + 1:]
        return exp.with_changes(task=dataclasses.replace(exp.task, axes=axes))

    # what the path reads: a new key each
    changed = [
        check.path_cache_key(exp, parts, 41),
        check.path_cache_key(with_axis(dataclasses.replace(
            ax[i], contact=dataclasses.replace(c, ke_estimate=c.ke_estimate * 2))), parts, 40),
        check.path_cache_key(with_axis(dataclasses.replace(
            ax[i], contact=dataclasses.replace(c, xe_estimate=c.xe_estimate + 1e-3))), parts, 40),
        check.path_cache_key(exp, dataclasses.replace(parts, q0=parts.q0 + 1e-9), 40),
        check.path_cache_key(exp.with_changes(contact=dataclasses.replace(
            exp.contact, time=exp.contact.time + 0.01)), parts, 40),
        check.path_cache_key(exp.with_changes(simulation=dataclasses.replace(
            exp.simulation, duration=exp.simulation.duration / 2)), parts, 40),
    ]
    assert key not in changed and len(set(changed)) == len(changed)
    # the contact gains are not read: the same key
    same = with_axis(dataclasses.replace(ax[i], contact=dataclasses.replace(c, k_d=c.k_d * 3)))
    assert check.path_cache_key(same, parts, 40) == key


def test_a_damaged_file_is_computed_again(case1, cache):
    exp, parts = case1
    ref = check._planned_path(exp, parts, 30)
    f = cache / f"{check.path_cache_key(exp, parts, 30)}.npz"
    f.write_bytes(b"not a zip file")
    assert _same(check.planned_path(exp, parts, 30), ref)
    assert _same(check.planned_path(exp, parts, 30), ref)  # and stored whole this time


def test_off_by_environment(case1, cache, monkeypatch):
    exp, parts = case1
    monkeypatch.setenv("FATIMP_PATH_CACHE", "0")
    check.planned_path(exp, parts, 20)
    assert not list(cache.glob("*.npz"))


@pytest.mark.parametrize("name", ["finger_case1.toml", "panda_corner.toml"])
def test_the_computation_equals_the_per_sample_loop(name):
    """_planned_path (targets by eval_many, one kinematics update per configuration, the
    SVDs stacked) against the plain loop it replaced: the same arrays bit for bit.
    """
    exp = config.load(CONFIGS / name)
    parts = build(exp)
    n = 25
    got = check._planned_path(exp, parts, n)

    robot = parts.robot
    m = robot.model
    rexp = resolve_auto(start_relative(exp, robot, parts.q0), robot, parts.q0)
    ts = task_space(rexp, robot)
    axes = rexp.task.axes
    L = check.characteristic_length(robot, parts.q0, rexp.task.frame)
    scale = np.array([L if a.name.startswith("r") else 1.0 for a in axes])
    times = np.linspace(0.0, rexp.simulation.duration, n)
    tc = rexp.contact.time
    q = parts.q0.copy()
    ts.update_kinematics(q, np.zeros(robot.nv))
    x_start = ts.x.copy()
    Q, V = np.zeros((n, robot.nq)), np.zeros((n, robot.nv))
    ratio, X = np.zeros(n), np.zeros((n, len(axes)))
    for k, t in enumerate(times):
        t = float(t)
        x_t, xd_t = np.empty(len(axes)), np.empty(len(axes))
        for i, a in enumerate(axes):
            if a.is_force and t >= tc:
                x_t[i] = a.contact.xe_estimate + a.desired_force.value(t) / a.contact.ke_estimate
                xd_t[i] = a.desired_force.d1(t) / a.contact.ke_estimate
            elif a.desired_position is None:
                x_t[i], xd_t[i] = x_start[i], 0.0
            else:
                x_t[i], xd_t[i], _ = a.desired_position.eval(t)
        for _ in range(5):
            ts.update_kinematics(q, np.zeros(robot.nv))
            dx = x_t - ts.x
            if float(np.max(np.abs(dx))) < 1e-9:
                break
            q = pin.integrate(m, q, np.linalg.pinv(ts.J, rcond=1e-6) @ dx)
        ts.update_kinematics(q, np.zeros(robot.nv))
        sv = np.linalg.svd(ts.J * scale[:, None], compute_uv=False)
        ratio[k] = sv[-1] / sv[0] if sv[0] > 0 else 0.0
        V[k] = np.linalg.pinv(ts.J, rcond=1e-6) @ xd_t
        Q[k], X[k] = q, ts.x
    assert _same(got, (times, Q, V, ratio, X))
