"""The arm configs load and run; the full runs meet the issue's quality targets (slow)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from fatimp_nd.config import load
from fatimp_nd.results import compute_metrics
from fatimp_nd.sim import Simulator

REPO = Path(__file__).parents[1]
ARM_CONFIGS = ["panda_wipe.toml", "ur5_polish.toml", "panda_corner.toml", "panda_wipe_1khz.toml"]


@pytest.mark.parametrize("name", ARM_CONFIGS)
def test_arm_config_loads_and_starts(name):
    exp = load(REPO / "configs" / name)
    short = exp.with_changes(
        simulation=dataclasses.replace(exp.simulation, duration=0.15),
        metrics=dataclasses.replace(exp.metrics, window_start=0.12))
    traj = Simulator(short).run()
    assert traj.failure is None
    m = compute_metrics(traj, 0.12)
    assert m["torque_saturations"] == 0
    assert m["z"]["first_contact_time"] is not None  # reached the surface on schedule
    assert abs(m["z"]["first_contact_time"] - 0.1) < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("name", ARM_CONFIGS)
def test_arm_quality_targets(name):
    exp = load(REPO / "configs" / name)
    traj = Simulator(exp).run()
    m = compute_metrics(traj, exp.metrics.window_start)
    assert m["failure"] is None
    for ax in traj.force_axes:
        assert m[ax]["force_max_error"] <= 0.2  # [N] over t >= 0.5 s
        assert m[ax]["contact_losses"] == 0
    assert m["path_rms_error"] <= 1e-3  # [m]
    assert m["orientation_rms_error"] <= 0.01  # [rad]
    assert m["torque_saturations"] == 0


def test_two_force_axes_at_once_on_the_finger():
    """x presses on the case-1 surface and y on a second, stiffening/softening surface."""
    import copy
    import tomllib

    src = (REPO / "configs" / "finger_case1.toml").resolve()
    raw = tomllib.loads(src.read_text())
    y = copy.deepcopy(raw["axes"]["x"])
    y["desired_position"] = {"type": "linear", "slope": 0.03, "offset": 0.015}
    y["environment"] = {"position": 0.0175, "stiffness": {
        "type": "sine", "offset": 20000.0, "amplitude": 5000.0, "period": 0.5, "t0": 0.0833}}
    y["contact"]["xe_estimate"] = 0.021
    y["desired_force"] = {"type": "piecewise", "segments": [
        {"start": 0.0, "profile": 0.0},
        {"start": 0.0833, "profile": {"type": "ramp", "t0": 0.0833, "t1": 0.1833,
                                      "v0": 0.0, "v1": 10.0}},
        {"start": 0.1833, "profile": {"type": "sine", "offset": 10.0, "amplitude": 3.0,
                                      "period": 0.5, "t0": 0.1833}}]}
    raw["axes"]["y"] = y
    from fatimp_nd.config import from_dict

    exp = from_dict(raw, src)
    assert [a.name for a in exp.force_axes] == ["x", "y"]
    traj = Simulator(exp).run()
    m = compute_metrics(traj, 0.5)
    assert m["failure"] is None and m["torque_saturations"] == 0
    assert m["x"]["force_max_error"] < 0.15
    assert m["y"]["force_max_error"] < 0.1
    assert traj["g_hat"].shape[1] == 2  # one FAT estimator row set per force axis
