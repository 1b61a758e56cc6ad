"""The inner law's integral action on Z (``controller.integral``) against controller-model
error (issue 9, item 6): closed forms on the 1-DOF slider, the clamp, the config checks,
and the Panda wipe under plant masses x1.2 (slow).

The slider (urdf/slider1dof.urdf, m = 0.1 kg, task x = q, Lambda = m) with gravity along
its axis and the plant's mass x sigma: the nominal model compensates m g, the plant needs
sigma m g, so the inner loop sees the constant d = (1 - sigma) m g [N] (docs/derivation.md,
"Integral action on Z", eq. (*)); with Z = edot + lambda e (eq. 32, lambda = 100 1/s) the
position error settles at e = d / (K lambda) without the integral and at 0 with it, where
the torque equals the plant's gravity sigma m g exactly.
"""

from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
import pytest
from slider import slider_raw

from fatimp_nd.config import from_dict
from fatimp_nd.exceptions import ConfigError
from fatimp_nd.results import compute_metrics
from fatimp_nd.sim import simulate

from conftest import CONFIGS

G = 9.81
M = 0.1  # [kg] the slider's block
K = 100.0  # [N s/m] slider_raw's controller.K
LAM = 100.0  # [1/s] free-space lambda: b_d / (2 m_d) = sqrt(k_d / m_d) = 100
SIGMA = 1.2  # the plant's mass scale
XD = 0.01  # [m] held position


def _slider(omega_i=None, duration=0.5, **ctrl):
    r = slider_raw("fat", duration=duration)
    r["robot"]["gravity"] = [-G, 0.0, 0.0]
    r["axes"]["x"] = {"control": "position", "desired_position": XD}
    r["task"]["free_space"] = {"m_d": 1.0, "b_d": 200.0, "k_d": 1.0e4, "k_f": 1.0}
    r["plant"] = {"mass_scale": SIGMA}
    if omega_i is not None:
        r["controller"]["integral"] = omega_i
    r["controller"].update(ctrl)
    return from_dict(r, source=CONFIGS / "finger_case1.toml")


def test_without_integral_the_position_error_is_d_over_K_lambda():
    a = simulate(_slider()).arrays
    d = (1.0 - SIGMA) * M * G  # [N] -0.1962
    e = a["x"][-1, 0] - XD
    assert e == pytest.approx(d / (K * LAM), rel=1e-6)  # -1.962e-5 m
    assert a["Z"][-1, 0] == pytest.approx(d / K, rel=1e-6)


@pytest.mark.parametrize("omega_i", [50.0, 100.0])  # the mode decays as exp(-omega_i t)
def test_the_integral_removes_the_constant_disturbance_exactly(omega_i):
    a = simulate(_slider(omega_i, duration=1.0)).arrays
    assert abs(a["x"][-1, 0] - XD) < 1e-12  # [m]
    assert abs(a["Z"][-1, 0]) < 1e-10  # [m/s]


def test_the_clamp_limits_the_integral_force():
    lim = 0.1  # [N] below the 0.1962 N needed
    a = simulate(_slider(50.0, duration=1.0, integral_limit=lim)).arrays
    d = (1.0 - SIGMA) * M * G + lim  # [N] what is left after the clamped integral
    assert a["x"][-1, 0] - XD == pytest.approx(d / (K * LAM), rel=1e-6)  # -9.62e-6 m
    assert a["Z"][-1, 0] == pytest.approx(d / K, rel=1e-6)


def test_integral_zero_is_the_law_without_it():
    a = simulate(_slider(duration=0.05)).arrays
    b = simulate(_slider(0.0, duration=0.05)).arrays
    for k in ("tau", "x", "Z"):
        assert np.array_equal(a[k], b[k])


@pytest.mark.parametrize("key,value,msg", [("integral", -1.0, "controller.integral"),
                                           ("integral_contact", "keep",
                                            "controller.integral_contact"),
                                           ("integral_limit", [1.0, 2.0],
                                            "controller.integral_limit")])
def test_bad_integral_keys_name_the_key(key, value, msg):
    with pytest.raises(ConfigError, match=msg.replace(".", r"\.")):
        _slider(10.0, **{key: value})


def _panda_wipe(mass_scale, integral=None):
    raw = tomllib.loads((CONFIGS / "panda_wipe.toml").read_text())
    raw = copy.deepcopy(raw)
    raw["plant"] = {"mass_scale": mass_scale}
    if integral is not None:  # else the shipped config's (100 1/s)
        raw["controller"]["integral"] = integral
    exp = from_dict(raw, source=CONFIGS / "panda_wipe.toml")
    tr = simulate(exp)
    return compute_metrics(tr, exp.metrics.window_start, exp.metrics.window_end)


def _meets_arm_target(m: dict) -> bool:
    """The arm target (issue 9, item 6): no failure, max |f - f_d| <= 0.2 N over the window,
    no contact loss, path RMS <= 1 mm, orientation RMS <= 0.01 rad."""
    return (m["failure"] is None and m["z"]["force_max_error"] <= 0.2
            and m["z"]["contact_losses"] == 0 and m["path_rms_error"] <= 1e-3
            and m["orientation_rms_error"] <= 0.01)


@pytest.mark.slow
def test_panda_wipe_masses_x1_2_within_target_with_the_shipped_integral_only():
    """Plant masses x1.2: without the integral the uncompensated gravity torque costs the
    arm target (former gains b_d 100, 11 terms: joint limit at t = 0.306 s; the shipped
    slow contact loop no longer diverges but loses contact once and tilts the tool,
    measured 0.138 N, 1 loss, orientation RMS 0.0107 rad); with it the target holds."""
    m = _panda_wipe(1.2, 0.0)
    assert not _meets_arm_target(m)
    m = _panda_wipe(1.2)
    assert _meets_arm_target(m)
    z = m["z"]  # measured 0.0648 N, path RMS 2.3e-5 m, orientation RMS 5.0e-4 rad
    assert math.isfinite(z["force_rms_error"])


def _slider_force_axis(mode, duration):
    """The slider's force axis (slider_raw: approach at 0.1 m/s, surface at 5 mm, contact
    by threshold) with gravity along the axis and the plant's mass x1.2."""
    from fatimp_nd.sim import Simulator

    r = slider_raw("fat", duration=duration)
    r["robot"]["gravity"] = [-G, 0.0, 0.0]
    r["plant"] = {"mass_scale": SIGMA}
    r["controller"].update(integral=50.0, integral_contact=mode)
    sim = Simulator(from_dict(r, source=CONFIGS / "finger_case1.toml"))
    tr = sim.run()
    return sim.ctrl.z_integral.copy(), tr


def test_a_force_axis_integral_is_held_or_reset_at_contact():
    s1, tr = _slider_force_axis("hold", 0.3)
    s2, _ = _slider_force_axis("hold", 0.5)
    ph = tr.arrays["phase"][:, 0]
    assert ph[-1] == 2  # in contact, blend over
    # the approach's integral (free space) stays as it was at the contact: held, not zero
    assert s1[0] != 0.0 and s1[0] == s2[0]
    s3, _ = _slider_force_axis("reset", 0.3)
    assert s3[0] == 0.0
