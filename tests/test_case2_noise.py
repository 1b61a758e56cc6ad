"""configs/finger_case2_lownoise.toml (issue 9, item 6 on case 2): the finger target (max
|f - f_d| <= 0.1 N over [0.5, 1] s, no contact loss across the printed 4.9 mm surface step,
y RMS <= 0.5 mm) nominally and under sigma = 0.2 N white sensor noise (docs/results.md,
"Case 2 under sensor noise: the step against the noise budget")."""

from __future__ import annotations

import sys
import tomllib

import pytest

from fatimp_nd.check import findings
from fatimp_nd.results import compute_metrics
from fatimp_nd.sim import simulate

from conftest import CONFIGS, load_raw

sys.path.insert(0, str(CONFIGS.parent / "benchmarks"))
import robustness  # noqa: E402

NAME = "finger_case2_lownoise.toml"


def _raw() -> dict:
    return tomllib.loads((CONFIGS / NAME).read_text())


def _meets_finger_target(m: dict) -> None:
    assert m["failure"] is None
    assert m["x"]["force_max_error"] <= 0.1  # [N] over [0.5, 1] s
    assert m["x"]["contact_losses"] == 0
    assert m["y"]["position_rms_error"] <= 0.5e-3  # [m]


def test_no_load_time_warning():
    assert findings(load_raw(_raw(), NAME)) == []


def test_noise_bandwidth_of_the_constant_basis():
    """With F_e = f_d the true force damps the loop through R = b_d / (Lambda s + K) and the
    measured force passes only where the bank's integrator c Z.Z / s exceeds b_d / K:
    omega_B = c Z.Z K / b_d (73 rad/s here, Z.Z = 1), so the predicted noise-induced RMS
    is ~ sigma sqrt(T omega_B / pi) (0.0096 N), and the paper's 11 terms (Z.Z = 6) carry
    sqrt(6) x more (noise-model 0.012 N against 0.030 N)."""
    raw = _raw()
    m = robustness.noise_model(raw, lam=0.0051)  # [kg] Lambda_xx at the step
    b, k, K = 3200.0, 4000.0, 24.0
    c = (b * b * (10.0 + 10.0 + 10.0) + k * k * (1.0 + 10.0)) / 50000.0
    assert m["c"] == pytest.approx(c, rel=1e-12)  # 9664
    w_b = c * 1 * K / b  # [rad/s]
    assert 0.7 < m["rms"] / (0.2 * (1e-4 * w_b / 3.141592653589793) ** 0.5) < 1.5
    raw["fat"]["terms"] = 11
    m11 = robustness.noise_model(raw, lam=0.0051)
    assert m11["rms"] > 2.0 * m["rms"]


@pytest.mark.slow
def test_case2_lownoise_nominal():
    """Ideal sensor: measured 0.0142 N max (finger_case2.toml: 0.0773 N)."""
    _meets_finger_target(compute_metrics(simulate(load_raw(_raw(), NAME)), 0.5))


@pytest.mark.slow
def test_case2_lownoise_under_sensor_noise():
    """sigma = 0.2 N, seed 1: measured 0.0477 N max (finger_case2.toml 0.405 N,
    finger_case2_robust.toml 0.209 N)."""
    r = _raw()
    r["sensor"] = {"noise_std": 0.2, "seed": 1}
    _meets_finger_target(compute_metrics(simulate(load_raw(r, NAME)), 0.5))
