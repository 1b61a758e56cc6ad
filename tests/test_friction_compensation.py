"""``controller.friction_compensation``: the controller's joint-friction estimate in the
model-based inner law (kernels.control.inner_law, kernels.friction).

Closed forms: the law with the compensation differs from the law without by exactly
b v + c tanh(v / v_eps) at the joints (a square J; and a redundant arm with the posture,
whose tau_0 carries the same h); runs: the xArm7's URDF friction (10-2 N m s/rad, 1 N m
per joint) breaks the wipe's orientation target without it and not with it; the load-time
check flags a compensation above the plant's friction.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from fatimp_nd.build import build
from fatimp_nd.check import friction_findings
from fatimp_nd.compiled import CompiledRun
from fatimp_nd.config import from_dict
from fatimp_nd.exceptions import ConfigError
from fatimp_nd.kernels import jit
from fatimp_nd.results import compute_metrics
from fatimp_nd.sim import Simulator

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import wipe_any_arm as W  # noqa: E402

needs_numba = pytest.mark.skipif(not jit.JIT, reason="numba not installed or disabled")


def _exp(arm, changes=None, condition=None):
    return from_dict(W.raw_config(arm, changes, condition),
                     source=ROOT / "configs" / "wipe_any_arm.toml")


def _tau(exp, q, v, t=0.05):
    parts = build(exp)
    f = np.zeros(parts.controller.m)
    return np.array(parts.controller.step(t, q, v, f)), parts


@pytest.mark.parametrize("arm", ["ur5", "xarm7"])
def test_compensation_adds_exactly_the_friction_estimate(arm):
    """tau(on) - tau(off) = b v + c tanh(v / v_eps) (nv,): on the UR5 (J square) and on
    the redundant xArm7 (the posture torque carries h = nle - tau_f,hat too)."""
    rng = np.random.default_rng(3)
    parts = build(_exp(arm))
    nv = parts.robot.nv
    b = rng.uniform(0.5, 3.0, nv)  # [N m s/rad]
    c = rng.uniform(0.2, 1.0, nv)  # [N m]
    veps = 0.02  # [rad/s]
    fc = {"urdf": False, "viscous": b.tolist(), "coulomb": c.tolist(), "velocity": veps}
    q = parts.q0 + rng.uniform(-0.05, 0.05, parts.robot.nq)
    v = rng.uniform(-0.3, 0.3, nv)
    v[0] = 0.004  # inside the tanh's linear range
    off, _ = _tau(_exp(arm), q, v)
    on, pon = _tau(_exp(arm, {"controller.friction_compensation": fc}), q, v)
    want = b * v + c * np.tanh(v / veps)  # (nv,) [N m]
    assert pon.controller.posture_on == (nv > 6)
    np.testing.assert_allclose(on - off, want, rtol=1e-9, atol=1e-9 * np.abs(off).max())


def test_urdf_values_and_scale():
    """"urdf" takes the URDF's <dynamics damping friction>; scale multiplies both."""
    parts = build(_exp("xarm7", {"controller.friction_compensation": {"scale": 0.8}}))
    b, c, veps = parts.controller.law.friction
    np.testing.assert_array_equal(b, 0.8 * np.asarray(parts.robot.model.damping))
    np.testing.assert_array_equal(c, 0.8 * np.asarray(parts.robot.model.friction))
    assert veps == 0.01 and b.max() == pytest.approx(8.0) and c.max() == pytest.approx(0.8)


def test_off_by_default():
    assert build(_exp("xarm7")).controller.law.friction is None


@pytest.mark.parametrize("value, match", [
    ({"mode": "robust", "friction_compensation": "urdf"}, "has no model"),
    ({"friction_compensation": "all"}, "allowed: none, urdf"),
    ({"friction_compensation": {"scale": 2.0}}, "<= 1.5"),
    ({"friction_compensation": {"velocity": 0.0}}, "velocity"),
    ({"friction_compensation": {"damping": 1.0}}, "damping"),
    ({"friction_compensation": 1}, "expected \"none\", \"urdf\" or a table"),
])
def test_config_errors(value, match):
    with pytest.raises(ConfigError, match=match):
        _exp("xarm7", {f"controller.{k}": x for k, x in value.items()})


def test_nothing_to_compensate_is_an_error():
    """The UR5's URDF has no joint friction: "urdf" alone compensates nothing."""
    with pytest.raises(ConfigError, match="nothing to compensate"):
        build(_exp("ur5", {"controller.friction_compensation": "urdf"}))


def test_check_flags_compensation_above_the_plant():
    """No [plant] table: the ideal plant has no friction, every joint is over-compensated;
    a [plant] with the URDF's friction (robustness.py's model condition): no finding;
    scale 1.2 on that plant: flagged."""
    f = friction_findings(e := _exp("xarm7", {"controller.friction_compensation": "urdf"}),
                          build(e))
    assert len(f) == 1 and "no [plant] table" in str(f[0]) and "7 of 7" in str(f[0])
    e = _exp("xarm7", {"controller.friction_compensation": "urdf"}, "model_-20")
    assert friction_findings(e, build(e)) == []
    e = _exp("xarm7", {"controller.friction_compensation": {"scale": 1.2}}, "model_-20")
    (f,) = friction_findings(e, build(e))
    assert f.value == pytest.approx(0.2 * 10.0 + 0.2 * 1.0)  # joint1: b 12 / 10, c 1.2 / 1


def _score(exp):
    m = compute_metrics(Simulator(exp).run(), 0.5)
    return m["z"]["force_max_error"], m["orientation_rms_error"], m["failure"]


def test_xarm7_friction_breaks_orientation_without_and_not_with_compensation():
    """The wipe on the xArm7 whose plant has the URDF's joint friction and -20 % links
    (robustness.py's model_-20): the orientation target 10 mrad is missed without the
    compensation (measured 48.5 mrad) and met with it (0.25 mrad); force within 0.2 N."""
    fe0, ro0, fail0 = _score(_exp("xarm7", None, "model_-20"))
    fe1, ro1, fail1 = _score(_exp("xarm7", {"controller.friction_compensation": "urdf"},
                                  "model_-20"))
    assert fail0 is None and fail1 is None
    assert ro0 > 0.02 and ro1 < 0.002
    assert fe1 <= 0.2 and fe1 < fe0
    assert math.isfinite(fe0)


@needs_numba
def test_compiled_equals_plain_python():
    """The xArm7 wipe with the compensation over 0.2 s: the compiled kernels and the same
    source as Python give the same run bit for bit (plant friction on as well)."""
    raw = W.raw_config("xarm7", {"controller.friction_compensation": "urdf",
                                 "simulation.duration": 0.2,
                                 "metrics.window_start": 0.1}, "model_-20")
    exp = from_dict(raw, source=ROOT / "configs" / "wipe_any_arm.toml")
    quiet = {"notice": lambda m: None}
    a = CompiledRun(exp, **quiet).run()
    b = CompiledRun(exp, python=True, **quiet).run()
    for k in a.arrays:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_check_reads_the_mujoco_plants_friction():
    """The MuJoCo plant holds its b, c too: configs/panda_wipe_mujoco.toml with the Panda
    URDF's damping in its plant (plant.urdf_dynamics = true) and "urdf" compensation has no
    finding; scale 1.5 does, and so does the config's own frictionless plant."""
    pytest.importorskip("mujoco")
    from fatimp_nd.config import load

    src = ROOT / "configs" / "panda_wipe_mujoco.toml"
    exp = load(src)
    raw = dict(exp.raw)
    raw["controller"] = {**raw["controller"], "friction_compensation": "urdf"}
    e = from_dict(raw, source=src)
    assert len(friction_findings(e, build(e))) == 1  # urdf_dynamics = false: b = c = 0
    raw["plant"] = {**raw["plant"], "urdf_dynamics": True}
    e = from_dict(raw, source=src)
    parts = build(e)
    assert parts.plant.engine == "mujoco"
    np.testing.assert_array_equal(parts.plant.b, np.asarray(parts.robot.model.damping))
    assert parts.plant.b.max() > 0.0 and friction_findings(e, parts) == []
    raw["controller"]["friction_compensation"] = {"scale": 1.5}
    e = from_dict(raw, source=src)
    (f,) = friction_findings(e, build(e))
    assert "the plant's friction is lower" in str(f)
