"""The paper's two cases (Section III) meet the reproduction targets of docs/results.md.

Targets over t in [0.5, 1.0] s: max force error <= 0.1 N, y RMS error <= 0.1 mm, and the
same run with adaptation disabled has >= 10x the RMS force error. Contact: case 1 never
loses contact after first contact; case 2 bounces off once, for a few ms, at the printed
4.9 mm jump of x_e(t) at t = 0.25333 s (documented shortfall), and never after t = 0.27 s.
"""

import copy
import tomllib

import numpy as np
import pytest
from conftest import CONFIGS

from fatimp_nd import config
from fatimp_nd.results import compute_metrics
from fatimp_nd.sim import simulate

pytestmark = pytest.mark.slow


def run(name, **fat):
    raw = tomllib.loads((CONFIGS / name).read_text())
    raw = copy.deepcopy(raw)
    raw["fat"].update(fat)
    exp = config.from_dict(raw, source=CONFIGS / name)
    tr = simulate(exp)
    assert tr.failure is None
    return tr, compute_metrics(tr, 0.5, 1.0)


@pytest.fixture(scope="module")
def case1():
    return run("finger_case1.toml")


@pytest.fixture(scope="module")
def case2():
    return run("finger_case2.toml")


def test_case1_force_and_position(case1):
    tr, m = case1
    assert m["x"]["force_max_error"] <= 0.1
    assert m["x"]["force_max_error"] <= 0.03  # what the shipped gains reach (0.024 N)
    assert m["x"]["contact_losses"] == 0
    assert m["y"]["position_rms_error"] <= 1e-4
    assert m["torque_saturations"] == 0


def test_case2_force_and_position(case2):
    tr, m = case2
    assert m["x"]["force_max_error"] <= 0.1
    assert m["y"]["position_rms_error"] <= 1e-4
    # the one bounce at the printed jump of x_e; none after it
    t, f = tr["t"], tr["f"][:, 0]
    lost = (f <= 0) & (t > m["x"]["first_contact_time"])
    assert m["x"]["contact_losses"] <= 1
    assert not lost[t > 0.27].any()
    assert m["x"]["contact_loss_time"] < 0.005
    # the paper's reported overshoot near 0.24-0.26 s at the triangle's corner
    k = int(np.argmax(f))
    assert 0.24 <= t[k] <= 0.26


@pytest.mark.parametrize("name", ["finger_case1.toml", "finger_case2.toml"])
def test_adaptation_off_is_at_least_10x_worse(name, case1, case2):
    _, m_on = case1 if name.endswith("1.toml") else case2
    _, m_off = run(name, enabled=False)
    assert m_off["x"]["force_rms_error"] >= 10 * m_on["x"]["force_rms_error"]
