"""The arm configs load and run; the full runs meet the issue's quality targets (slow)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from fatimp_nd.config import load
from fatimp_nd.results import compute_metrics
from fatimp_nd.sim import Simulator

REPO = Path(__file__).parents[1]
ARM_CONFIGS = ["panda_wipe.toml", "ur5_polish.toml"]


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
    assert m["z"]["force_max_error"] <= 0.2  # [N] over t >= 0.5 s
    assert m["z"]["contact_losses"] == 0
    assert m["path_rms_error"] <= 1e-3  # [m]
    assert m["orientation_rms_error"] <= 0.01  # [rad]
    assert m["torque_saturations"] == 0
