"""benchmarks/wipe_any_arm.py --condition: the item-6 conditions of benchmarks/robustness.py
applied to configs/wipe_any_arm.toml (docs/robots.md, "Under the item-6 conditions")."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _module(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


wipe = _module("wipe_any_arm")


def test_conditions_are_robustness_py_definitions():
    """Every condition is robustness.CONDITIONS' function applied after the --set keys; the
    parsed keys are the standard ones (plant x0.8 / x1.2 on masses and inertias, 0.2 N noise
    seed 1, 2 ms delay, first-order 500 Hz filter, 1 kHz controller)."""
    rob = _module("robustness")
    conds = wipe.conditions()
    assert set(conds) == {"nominal", *rob.CONDITIONS}
    base = wipe.raw_config("ur5")
    assert wipe.raw_config("ur5", condition="nominal") == base
    for name, f in rob.CONDITIONS.items():
        assert wipe.raw_config("ur5", condition=name) == f(base), name
    assert wipe.raw_config("ur5", condition="model_-20")["plant"] == {
        "mass_scale": 0.8, "inertia_scale": 0.8}
    assert wipe.raw_config("ur5", condition="model_+20")["plant"] == {
        "mass_scale": 1.2, "inertia_scale": 1.2}
    assert wipe.raw_config("ur5", condition="noise_0.2N")["sensor"] == {
        "noise_std": 0.2, "seed": 1}
    assert wipe.raw_config("ur5", condition="delay_2ms")["sensor"] == {"delay": 2e-3}
    assert wipe.raw_config("ur5", condition="filter_500Hz")["sensor"] == {
        "cutoff": 500.0, "order": 1}
    r = wipe.raw_config("ur5", condition="rate_1kHz")
    assert r["simulation"]["control_dt"] == 1e-3 and r["simulation"]["dt"] == 1e-4
    assert "plant" not in base and "sensor" not in base
    # --set first, then the condition: model_-20 multiplies a given scale
    r = wipe.raw_config("ur5", {"plant.mass_scale": 0.5}, "model_-20")
    assert r["plant"]["mass_scale"] == pytest.approx(0.4, rel=1e-15)
    assert r["plant"]["inertia_scale"] == pytest.approx(0.8, rel=1e-15)


def test_unknown_condition_is_a_one_line_usage_error():
    p = subprocess.run([sys.executable, str(REPO / "benchmarks" / "wipe_any_arm.py"), "panda",
                        "--condition", "model_+30"], capture_output=True, text=True)
    assert p.returncode == 2 and p.stdout == ""
    assert "invalid choice: 'model_+30'" in p.stderr


@pytest.mark.slow
def test_panda_filter_saturates_with_the_10khz_contact_rate_not_at_200():
    """The 500 Hz sensor filter on the Panda wipe: with the automatic contact rate
    omega_c = 0.2 / T = 2000 1/s (``bandwidth = "auto"``) the filter's lag (tau = 0.32 ms,
    omega_c tau = 0.64 rad) saturates joints (with F_e measured and no integral: 1914
    samples; as shipped otherwise: the run stops at a joint limit, docs/robots.md); with
    omega_c = 200 1/s, the shipped value (the 1 kHz rule's), none, max force error <= 0.2 N."""
    fast = wipe.row("panda", {"axes.z.contact.bandwidth": "auto"}, "filter_500Hz")
    slow = wipe.row("panda", condition="filter_500Hz")
    assert wipe.raw_config("panda")["axes"]["z"]["contact"]["bandwidth"] == 200.0
    assert fast["torque_saturations"] > 100
    assert slow["failure"] is None and slow["torque_saturations"] == 0
    assert slow["contact_losses"] == 0 and slow["max_force_error_N"] <= 0.2
    assert slow["path_rms_mm"] <= 1.0
