"""configs/panda_wipe.toml, ur5_polish.toml and panda_corner.toml, whose contact gains
and FAT basis are the real-sensor design (issue 9, item 6 on the arms; they were
panda_wipe_sensor.toml, ur5_polish_sensor.toml and panda_corner_sensor.toml until the
design was adopted in the shipped configs): the arm target under the item-6 conditions that bind
(docs/results.md, "A Panda wipe for every item-6 condition" and "The Panda corner for the
item-6 conditions"), and the linear noise-path model of benchmarks/robustness.py against
its closed forms."""

from __future__ import annotations

import math
import sys
import tomllib
from pathlib import Path

import pytest

from fatimp_nd import config
from fatimp_nd.results import compute_metrics
from fatimp_nd.sim import simulate

REPO = Path(__file__).parents[1]
CONFIGS = REPO / "configs"
sys.path.insert(0, str(REPO / "benchmarks"))
import robustness  # noqa: E402


def _raw(name: str) -> dict:
    return tomllib.loads((CONFIGS / name).read_text())


#: the former contact gains and basis of panda_wipe.toml (before the real-sensor design)
WIPE_FORMER = ["axes.z.contact.b_d=100.0", "axes.z.contact.k_d=8000.0",
               "axes.z.contact.k_f=4.0", "fat.terms=11"]
#: the former gains of panda_corner.toml, on both force axes
CORNER_FORMER = ["axes.x.contact.b_d=300.0", "axes.x.contact.k_d=8000.0",
                 "axes.x.contact.k_f=4.0", "axes.z.contact.b_d=300.0",
                 "axes.z.contact.k_d=8000.0", "axes.z.contact.k_f=4.0", "fat.terms=11",
                 "controller.force_derivative_cutoff=300.0"]


def _metrics(name: str, raw: dict) -> dict:
    return compute_metrics(simulate(config.from_dict(raw, source=CONFIGS / name)), 0.5)


def _meets_arm_target(m: dict) -> None:
    assert m["failure"] is None
    assert m["z"]["force_max_error"] <= 0.2  # [N] over [0.5, end]
    assert m["z"]["contact_losses"] == 0
    assert m["path_rms_error"] <= 1e-3  # [m]
    assert m["orientation_rms_error"] <= 0.01  # [rad]
    assert m["torque_saturations"] == 0


def test_noise_model_closed_forms():
    """c = (b_d^2 (q_kxd + q_kdd + q_kxx) + k_d^2 (q_kx + q_kd)) / k_e', the FAT loop
    (b_d / k_e) s^2 + (k_d / k_e + k_f) s + c Z.Z (Z.Z = 1 + h), gamma = c k_e / b_d."""
    m = robustness.noise_model(_raw("panda_wipe.toml"), lam=5.0)
    b, k, kf, kep, ke, zz = 3200.0, 4000.0, 48.0, 50000.0, 25000.0, 4
    c = (b * b * (10.0 + 10.0 + 1.0) + k * k * (1.0 + 0.1)) / kep
    assert m["c"] == pytest.approx(c, rel=1e-12)  # 4652.8
    assert m["gamma"] == pytest.approx(c * ke / b, rel=1e-12)
    assert m["omega_n"] == pytest.approx(math.sqrt(c * zz * ke / b), rel=1e-12)
    assert m["zeta"] == pytest.approx((k / ke + kf) / (2 * math.sqrt(c * zz * b / ke)), rel=1e-12)
    assert m["contact_rate"] == pytest.approx((k + kf * kep) / b, rel=1e-12)  # 751.25 1/s
    assert m["terms"] == 7
    # the noise-induced RMS it predicts: the former gains' lightly damped fast loop carries
    # 2.5x the design's (measured with delay_window.py --noise: 0.103 and 0.042 N)
    m0 = robustness.noise_model(robustness._set(_raw("panda_wipe.toml"), WIPE_FORMER), lam=5.0)
    assert m0["rms"] > 2.4 * m["rms"]
    assert 0.035 < m["rms"] < 0.05


def test_extra_conditions_set_the_delay_and_its_compensation():
    raw = robustness.EXTRA_CONDITIONS["delay_2ms_comp"](_raw("panda_wipe.toml"))
    assert raw["sensor"]["delay"] == 2e-3 and raw["controller"]["delay_compensation"] == 2e-3
    own = _raw("panda_wipe_delay2ms.toml")
    own["controller"]["delay_compensation"] = {"delay": 2e-3, "cutoff": 150.0}
    kept = robustness.EXTRA_CONDITIONS["delay_2ms_comp"](own)
    assert kept["controller"]["delay_compensation"] == {"delay": 2e-3, "cutoff": 150.0}
    seeded = robustness.EXTRA_CONDITIONS["noise_0.2N_s3"](_raw("panda_wipe.toml"))
    assert seeded["sensor"] == {"noise_std": 0.2, "seed": 3}
    assert "delay_2ms_comp" not in robustness.CONDITIONS  # not in the scenario library


@pytest.mark.slow
@pytest.mark.parametrize("name", ["panda_wipe.toml", "ur5_polish.toml"])
def test_sensor_config_nominal_target(name):
    """Nominal: measured 0.051 N (Panda), 0.044 N (UR5)."""
    _meets_arm_target(_metrics(name, _raw(name)))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["panda_wipe.toml", "ur5_polish.toml"])
def test_sensor_config_noise_target_seed_1(name):
    """sigma = 0.2 N white sensor noise, seed 1 (robustness.py's noise_0.2N): measured
    0.182 N (Panda) and 0.166 N (UR5); with their former gains under the same noise:
    0.461 / 0.479 N."""
    raw = robustness.CONDITIONS["noise_0.2N"](_raw(name))
    _meets_arm_target(_metrics(name, raw))


@pytest.mark.slow
def test_sensor_config_delay_with_compensation_and_1khz():
    """panda_wipe with a 2 ms late sensor and tau_c = 2 ms (measured 0.169 N;
    without the compensation it leaves a joint range, t = 0.61 s), and at 1 kHz (0.085 N)."""
    name = "panda_wipe.toml"
    _meets_arm_target(_metrics(name, robustness.EXTRA_CONDITIONS["delay_2ms_comp"](_raw(name))))
    _meets_arm_target(_metrics(name, robustness.CONDITIONS["rate_1kHz"](_raw(name))))
    m = _metrics(name, robustness.CONDITIONS["delay_2ms"](_raw(name)))
    assert m["failure"] is not None or m["z"]["force_max_error"] > 1.0


# ---- configs/panda_corner.toml: the design on both force axes ----------------------------

CORNER = "panda_corner.toml"


def _corner_axis(raw: dict, axis: str) -> dict:
    """raw with only ``axis`` force-controlled, for the single-axis noise model (which
    takes the first force axis)."""
    raw = robustness._set(raw, [])
    for name, a in raw["axes"].items():
        if a.get("control") == "force" and name != axis:
            a["control"] = "position"
    return raw


def _meets_corner_target(m: dict) -> None:
    assert m["failure"] is None
    for ax in ("x", "z"):  # the wall and the table
        assert m[ax]["force_max_error"] <= 0.2  # [N] over [0.5, end]
        assert m[ax]["contact_losses"] == 0
    assert m["path_rms_error"] <= 1e-3  # [m]
    assert m["orientation_rms_error"] <= 0.01  # [rad]
    assert m["torque_saturations"] == 0


def test_corner_sensor_config_loads_with_the_design_on_both_axes():
    """Both force axes carry the noise design (b_d 3200, k_d 4000, k_f 48), one 5-term
    basis; the noise model per axis: c = 4652.8 on both (k_e' 50 kN/m), the FAT loop
    omega_n = sqrt(c Z.Z k_e / b_d) with Z.Z = 3 and each surface's mean k_e (wall 20,
    table 25 kN/m)."""
    raw = _raw(CORNER)
    exp = config.from_dict(raw, source=CONFIGS / CORNER)
    force = [a for a in exp.task.axes if a.is_force]
    assert [a.name for a in force] == ["x", "z"]
    for a in force:
        assert (a.contact.b_d, a.contact.k_d, a.contact.k_f) == (3200.0, 4000.0, 48.0)
    assert raw["fat"]["terms"] == 5 and raw["fat"]["period"] == 2.0
    b, k, kf, kep = 3200.0, 4000.0, 48.0, 50000.0
    c = (b * b * (10.0 + 10.0 + 1.0) + k * k * (1.0 + 0.1)) / kep
    for axis, ke in (("x", 20000.0), ("z", 25000.0)):
        m = robustness.noise_model(_corner_axis(raw, axis), lam=5.0)
        assert m["c"] == pytest.approx(c, rel=1e-12)
        assert m["omega_n"] == pytest.approx(math.sqrt(c * 3 * ke / b), rel=1e-12)
        assert m["zeta"] == pytest.approx((k / ke + kf) / (2 * math.sqrt(c * 3 * b / ke)),
                                          rel=1e-12)
        # the former gains (b_d 300, k_f 4, 11 terms) carry ~2x the noise on each axis
        m0 = robustness.noise_model(_corner_axis(robustness._set(raw, CORNER_FORMER), axis),
                                    lam=5.0)
        assert m0["rms"] > 1.8 * m["rms"]
        assert 0.03 < m["rms"] < 0.045  # [N]; measured e_n RMS 0.039 (x), 0.040 (z)


def test_corner_axes_couple_weakly_through_lambda():
    """The two force axes' noise paths with the full task-space Lambda(q0) (6 x 6) in the
    Z loop, (Lambda s + K) Z = d: the 2 x 2 transfer G(s) from the noise on (x, z) to the
    true force errors. The other axis' noise carries < 5 % of each axis' RMS, and the own
    part equals the single-axis model with m = 1 / (Lambda^-1)_ii within 3 %."""
    import numpy as np

    from fatimp_nd.build import build
    from fatimp_nd.check import lambda_inverse

    raw = _raw(CORNER)
    exp = config.from_dict(raw, source=CONFIGS / CORNER)
    Linv = lambda_inverse(build(exp), exp)
    lam = np.linalg.inv(Linv)  # (6, 6) [kg, kg m, kg m^2]
    fi = [0, 2]  # task x (wall), z (table)
    T = raw["simulation"]["control_dt"]
    K = np.diag(raw["controller"]["K"])
    wf = 2 * math.pi * raw["controller"]["force_derivative_cutoff"]
    q, h = raw["fat"]["rates"], (raw["fat"]["terms"] - 1) // 2
    wb = 2 * math.pi / raw["fat"]["period"]  # [rad/s] the basis' fundamental
    n = 4000
    df = 0.5 / T / n
    s = 2j * math.pi * (np.arange(n) + 0.5) * df  # (n,)
    kF = 1 / s + sum(s / (s * s + (j * wb) ** 2) for j in range(1, h + 1))
    P, C, D, B = (np.zeros((n, 2, 2), complex) for _ in range(4))
    for i, name in enumerate(("x", "z")):
        con, env = raw["axes"][name]["contact"], raw["axes"][name]["environment"]
        b, k, kf, kep = con["b_d"], con["k_d"], con["k_f"], con["ke_estimate"]
        ke = robustness._mean(env["stiffness"])
        c = (b * b * (q["kxd"] + q["kdd"] + q["kxx"]) + k * k * (q["kx"] + q["kd"])) / kep
        P[:, i, i], C[:, i, i] = (b * s + k) / ke, kf + c * kF
        D[:, i, i], B[:, i, i] = kf / b * (1 - wf / (s + wf)) * s, b
    A = np.linalg.inv(lam[None] * s[:, None, None] + K[None])  # (n, 6, 6)
    R = B @ A[:, fi][:, :, fi]
    M = B @ (A @ lam)[:, fi][:, :, fi] @ D
    G = np.linalg.solve(P + C - M, R - C + M)  # (n, 2, 2)
    g2 = np.abs(G) ** 2
    own = 0.2 * np.sqrt(T * 2 * df * g2[:, [0, 1], [0, 1]].sum(0))  # (2,) [N]
    cross = 0.2 * np.sqrt(T * 2 * df * g2[:, [0, 1], [1, 0]].sum(0))
    assert np.all(cross < 0.05 * own)  # measured 1.3e-3 / 1.5e-3 N against 0.036 / 0.042
    for i, axis in enumerate(("x", "z")):
        single = robustness.noise_model(_corner_axis(raw, axis), lam=1 / Linv[fi[i], fi[i]])
        assert own[i] == pytest.approx(single["rms"], rel=0.03)


@pytest.mark.slow
def test_corner_sensor_config_nominal_target():
    """Nominal: measured 0.016 / 0.0065 N (x / z)."""
    _meets_corner_target(_metrics(CORNER, _raw(CORNER)))


@pytest.mark.slow
def test_corner_sensor_config_noise_target_seed_1():
    """sigma = 0.2 N on every force axis, seed 1: measured 0.124 / 0.127 N (x / z), no
    saturated torque; the former gains under the same noise 0.266 / 0.269 N and 551 saturated
    samples."""
    _meets_corner_target(_metrics(CORNER, robustness.CONDITIONS["noise_0.2N"](_raw(CORNER))))
