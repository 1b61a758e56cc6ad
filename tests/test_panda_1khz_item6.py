"""configs/panda_wipe_1khz.toml (issue 9, item 6 at the Panda's 1 kHz control rate): the
arm target under the item-6 conditions it meets, the noise margin it documents, and its
FAT loop against the closed forms of the linear noise model (docs/results.md, "The 1 kHz
Panda wipe for every item-6 condition")."""

from __future__ import annotations

import math
import sys
import tomllib
from pathlib import Path

import pytest

from fatimp_nd import config
from fatimp_nd.check import findings
from fatimp_nd.results import compute_metrics
from fatimp_nd.sim import simulate

REPO = Path(__file__).parents[1]
CONFIG = REPO / "configs" / "panda_wipe_1khz.toml"
sys.path.insert(0, str(REPO / "benchmarks"))
import robustness  # noqa: E402


def _raw() -> dict:
    return tomllib.loads(CONFIG.read_text())


def _metrics(raw: dict) -> dict:
    return compute_metrics(simulate(config.from_dict(raw, source=CONFIG)), 0.5)


def _meets_arm_target(m: dict) -> None:
    """The arm target of issue 9, item 6, over the config's window [0.5, 3] s."""
    assert m["failure"] is None
    assert m["z"]["force_max_error"] <= 0.2  # [N]
    assert m["z"]["contact_losses"] == 0
    assert m["path_rms_error"] <= 1e-3  # [m]
    assert m["orientation_rms_error"] <= 0.01  # [rad]
    assert m["torque_saturations"] == 0


def test_fat_loop_closed_forms():
    """c = (b_d^2 (q_kxd + q_kdd + q_kxx) + k_d^2 (q_kx + q_kd)) / k_e' and the FAT loop
    (b_d / k_e) s^2 + (k_d / k_e + k_f) s + c Z.Z with 3 terms (Z.Z = 2), at T = 1 ms."""
    raw = _raw()
    assert raw["simulation"]["control_dt"] == 1e-3
    m = robustness.noise_model(raw, lam=5.0)
    b, k, kf, kep, ke, zz = 6400.0, 500.0, 28.0, 50000.0, 25000.0, 2
    c = (b * b * (3.9 + 3.9 + 0.39) + k * k * (0.39 + 0.039)) / kep
    assert m["c"] == pytest.approx(c, rel=1e-12)  # 6711
    wn = math.sqrt(c * zz * ke / b)
    zeta = (k / ke + kf) / (2 * math.sqrt(c * zz * b / ke))
    assert m["omega_n"] == pytest.approx(wn, rel=1e-12)  # 229 rad/s
    assert m["zeta"] == pytest.approx(zeta, rel=1e-12)  # 0.24
    assert m["terms"] == 3
    # the noise-induced RMS at sigma 0.2 N per 1 kHz sample: within 10 % of the
    # second-order loop's sigma sqrt(T omega_n (1 + 4 zeta^2) / (4 zeta)), and above
    # the 0.057 N a 0.2 N max allows (max / RMS ~3.5, measured): the noise bound
    approx = 0.2 * math.sqrt(1e-3 * wn * (1 + 4 * zeta**2) / (4 * zeta))
    assert m["rms"] == pytest.approx(approx, rel=0.1)
    assert m["rms"] > 0.2 / 3.5


def test_b_d_is_a_scale_of_the_noise_path():
    """b_d, k_d, k_f x8 and the rates / 8 leave omega_n, zeta and the noise path unchanged
    (the runs too: docs/results.md), so the design is omega_n and zeta, not b_d."""
    raw = _raw()
    big = robustness._set(raw, [
        "axes.z.contact.b_d=51200.0", "axes.z.contact.k_d=4000.0", "axes.z.contact.k_f=224.0",
        "fat.rates={kdd=0.4875,kd=0.004875,kxd=0.4875,kx=0.04875,k=0.004875,kxx=0.04875}"])
    m, m8 = robustness.noise_model(raw, lam=5.0), robustness.noise_model(big, lam=5.0)
    for key in ("omega_n", "zeta", "contact_rate"):
        assert m8[key] == pytest.approx(m[key], rel=1e-9)
    # the inner-loop path R = b_d / (Lambda s + K) is not scaled: < 1 % on the RMS
    assert m8["rms"] == pytest.approx(m["rms"], rel=0.01)


def test_no_load_time_findings():
    assert findings(config.load(CONFIG)) == []


@pytest.mark.slow
def test_nominal_meets_the_arm_target():
    _meets_arm_target(_metrics(_raw()))  # measured 0.105 N


@pytest.mark.slow
def test_model_plus_20_meets_the_arm_target():
    _meets_arm_target(_metrics(robustness.CONDITIONS["model_+20"](_raw())))  # 0.127 N


@pytest.mark.slow
def test_plain_2ms_delay_meets_the_arm_target():
    """No compensation: measured 0.177 N (the previous gains failed at t = 0.407 s)."""
    _meets_arm_target(_metrics(robustness.CONDITIONS["delay_2ms"](_raw())))


@pytest.mark.slow
def test_noise_within_the_target_up_to_sigma_0_06():
    """The documented noise margin: sigma 0.06 N per 1 kHz sample (seed 1: 0.186 N)."""
    raw = robustness._set(_raw(), ["sensor.noise_std=0.06", "sensor.seed=1"])
    _meets_arm_target(_metrics(raw))


@pytest.mark.slow
def test_noise_0_2N_keeps_contact_and_the_motion_targets():
    """sigma 0.2 N, seed 1 (item 6): the motion targets hold and contact is kept; the force
    error is not within 0.2 N (measured 0.384 N: the bound of docs/results.md)."""
    m = _metrics(robustness.CONDITIONS["noise_0.2N"](_raw()))
    assert m["failure"] is None
    assert m["z"]["contact_losses"] == 0
    assert m["path_rms_error"] <= 1e-3
    assert m["orientation_rms_error"] <= 0.01
    assert m["torque_saturations"] == 0
