"""configs/panda_wipe_sensor.toml and ur5_polish_sensor.toml (issue 9, item 6 on the arms):
the arm target under the item-6 conditions that bind (docs/results.md, "A Panda wipe for
every item-6 condition"), and the linear noise-path model of benchmarks/robustness.py
against its closed forms."""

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
    m = robustness.noise_model(_raw("panda_wipe_sensor.toml"), lam=5.0)
    b, k, kf, kep, ke, zz = 3200.0, 4000.0, 48.0, 50000.0, 25000.0, 4
    c = (b * b * (10.0 + 10.0 + 1.0) + k * k * (1.0 + 0.1)) / kep
    assert m["c"] == pytest.approx(c, rel=1e-12)  # 4652.8
    assert m["gamma"] == pytest.approx(c * ke / b, rel=1e-12)
    assert m["omega_n"] == pytest.approx(math.sqrt(c * zz * ke / b), rel=1e-12)
    assert m["zeta"] == pytest.approx((k / ke + kf) / (2 * math.sqrt(c * zz * b / ke)), rel=1e-12)
    assert m["contact_rate"] == pytest.approx((k + kf * kep) / b, rel=1e-12)  # 751.25 1/s
    assert m["terms"] == 7
    # the noise-induced RMS it predicts: panda_wipe's lightly damped fast loop carries
    # 2.5x the design's (measured with delay_window.py --noise: 0.103 and 0.042 N)
    m0 = robustness.noise_model(_raw("panda_wipe.toml"), lam=5.0)
    assert m0["rms"] > 2.4 * m["rms"]
    assert 0.035 < m["rms"] < 0.05


def test_extra_conditions_set_the_delay_and_its_compensation():
    raw = robustness.EXTRA_CONDITIONS["delay_2ms_comp"](_raw("panda_wipe_sensor.toml"))
    assert raw["sensor"]["delay"] == 2e-3 and raw["controller"]["delay_compensation"] == 2e-3
    own = _raw("panda_wipe_delay2ms.toml")
    own["controller"]["delay_compensation"] = {"delay": 2e-3, "cutoff": 150.0}
    kept = robustness.EXTRA_CONDITIONS["delay_2ms_comp"](own)
    assert kept["controller"]["delay_compensation"] == {"delay": 2e-3, "cutoff": 150.0}
    seeded = robustness.EXTRA_CONDITIONS["noise_0.2N_s3"](_raw("panda_wipe_sensor.toml"))
    assert seeded["sensor"] == {"noise_std": 0.2, "seed": 3}
    assert "delay_2ms_comp" not in robustness.CONDITIONS  # not in the scenario library


@pytest.mark.slow
@pytest.mark.parametrize("name", ["panda_wipe_sensor.toml", "ur5_polish_sensor.toml"])
def test_sensor_config_nominal_target(name):
    """Nominal: measured 0.051 N (Panda), 0.044 N (UR5)."""
    _meets_arm_target(_metrics(name, _raw(name)))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["panda_wipe_sensor.toml", "ur5_polish_sensor.toml"])
def test_sensor_config_noise_target_seed_1(name):
    """sigma = 0.2 N white sensor noise, seed 1 (robustness.py's noise_0.2N): measured
    0.182 N (Panda) and 0.166 N (UR5); the shipped panda_wipe / ur5_polish under the same
    noise: 0.461 / 0.479 N."""
    raw = robustness.CONDITIONS["noise_0.2N"](_raw(name))
    _meets_arm_target(_metrics(name, raw))


@pytest.mark.slow
def test_sensor_config_delay_with_compensation_and_1khz():
    """panda_wipe_sensor with a 2 ms late sensor and tau_c = 2 ms (measured 0.169 N;
    without the compensation it leaves a joint range, t = 0.61 s), and at 1 kHz (0.085 N)."""
    name = "panda_wipe_sensor.toml"
    _meets_arm_target(_metrics(name, robustness.EXTRA_CONDITIONS["delay_2ms_comp"](_raw(name))))
    _meets_arm_target(_metrics(name, robustness.CONDITIONS["rate_1kHz"](_raw(name))))
    m = _metrics(name, robustness.CONDITIONS["delay_2ms"](_raw(name)))
    assert m["failure"] is not None or m["z"]["force_max_error"] > 1.0
