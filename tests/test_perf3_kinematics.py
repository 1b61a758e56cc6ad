"""The aba loop's contact kinematics read from the controller's computeAllTerms (one
``computeJointJacobians`` per step fewer where the plant's kinematic tree is the
controller's): the same runs bit for bit as with the plant's own call, the plant's own
pointers back after the run, and ``same_kinematics`` exact.
"""

import numpy as np
import pinocchio as pin
import pytest

from fatimp_nd import config
from fatimp_nd.build import build
from fatimp_nd.compiled import CompiledRun, same_kinematics
from fatimp_nd.config import from_dict
from fatimp_nd.kernels import jit
from fatimp_nd.kernels import slots as s

from conftest import CONFIGS


def _short(name, duration, **sections):
    exp = config.load(CONFIGS / name)
    raw = dict(exp.raw)
    raw["simulation"] = {**raw.get("simulation", {}), "duration": duration}
    for sec, tab in sections.items():
        raw[sec] = {**raw.get(sec, {}), **tab}
    raw["metrics"] = {**raw.get("metrics", {}), "window_start": 0.0}
    return from_dict(raw, source=exp.source)


def _run(exp, kin):
    cr = CompiledRun(exp, forward="aba", notice=lambda m: None)
    if kin is not None:
        cr.kin_from_ctrl = kin and cr.kin_from_ctrl
    return cr, cr.run()


@pytest.mark.parametrize("name,dur,sec", [
    ("panda_wipe.toml", 0.2, {}),
    ("ur5_polish.toml", 0.15, {}),
    ("panda_corner.toml", 0.15, {}),
    # a [plant] table: perturbed masses (the same kinematics), joint friction
    ("finger_case1_realistic.toml", 0.15, {}),
    # control slower than the plant: the plant's own computeJointJacobians every step
    ("panda_wipe_1khz.toml", 0.2, {}),
])
def test_kinematics_from_the_controller_give_the_same_run(name, dur, sec):
    exp = _short(name, dur, **sec)
    cr, fast = _run(exp, None)
    assert cr.kin_from_ctrl == (cr.c_every == 1)
    cr2, own = _run(exp, False)
    assert not cr2.kin_from_ctrl
    assert set(fast.arrays) == set(own.arrays)
    for k in fast.arrays:
        np.testing.assert_array_equal(fast[k], own[k], err_msg=k)
    # outside the loop the plant's slots point at its own Data again
    for n in ("R", "P", "J"):
        assert cr.iw[s.ptr_slot(f"P_{n}")] == jit.address(cr._views["P"][n])


def test_same_kinematics_is_exact():
    exp = config.load(CONFIGS / "panda_wipe.toml")
    m = build(exp).robot.model
    other = m.copy()
    assert same_kinematics(m, other)
    other.inertias[3] = pin.Inertia.Random()  # inertias are not kinematics
    assert same_kinematics(m, other)
    moved = m.copy()
    pl = moved.jointPlacements[4]
    pl.translation = pl.translation + np.array([0.0, 0.0, 1e-12])
    moved.jointPlacements[4] = pl
    assert not same_kinematics(m, moved)
