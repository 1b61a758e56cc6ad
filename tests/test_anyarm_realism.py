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


#: the contact gains as shipped before the noise design: the automatic rule
#: (config.auto_contact) at contact.bandwidth = 200 1/s, the 11-term basis
AUTO_200 = {"axes.z.contact.b_d": "auto", "axes.z.contact.k_d": "auto",
            "axes.z.contact.k_f": "auto", "axes.z.contact.bandwidth": 200.0, "fat.terms": 11}
#: the automatic rule at its 10 kHz default, 0.2 / T = 2000 1/s, the 11-term basis
AUTO_2000 = {**AUTO_200, "axes.z.contact.bandwidth": "auto"}


def _gains(changes: dict | None = None) -> tuple[float, float, float]:
    """(b_d [N s/m], k_d [N/m], k_f) of the loaded wipe (Panda row) after the changes."""
    from fatimp_nd.config import from_dict

    exp = from_dict(wipe.raw_config("panda", changes))
    c = next(a for a in exp.task.axes if a.name == "z").contact
    return c.b_d, c.k_d, c.k_f


def test_contact_gains_are_the_noise_design():
    """The shipped contact target is panda_wipe.toml's (b_d 3200, k_d 4000, k_f 48,
    7 terms; contact.bandwidth unused, so absent), and the FAT force-loop noise model
    (benchmarks/robustness.py noise-model, K = 200 Lambda at the auto inner omega) gives
    it omega_n 381 rad/s, zeta 0.49 and 0.042 N predicted RMS for sigma 0.2 N, against
    the automatic rule at 200 1/s (as shipped before: b_d = 1000, k_d = 200 b_d / 26,
    k_f k_e' = 25 k_d): omega_n 508 rad/s, zeta 0.10, 0.073 N (docs/robots.md)."""
    import tomllib

    rob = _module("robustness")
    raw = wipe.raw_config("panda")
    con = raw["axes"]["z"]["contact"]
    assert "bandwidth" not in con and raw["fat"]["terms"] == 7
    sensor = tomllib.loads((REPO / "configs" / "panda_wipe.toml").read_text())
    for k in ("b_d", "k_d", "k_f"):
        assert con[k] == sensor["axes"]["z"]["contact"][k]
    assert raw["fat"]["terms"] == sensor["fat"]["terms"]
    assert _gains() == (3200.0, 4000.0, 48.0)
    b, kd, kf = _gains(AUTO_200)
    assert b == pytest.approx(1000.0, rel=1e-12)
    assert kd == pytest.approx(200.0 * 1000.0 / 26.0, rel=1e-12)
    assert kf * 50000.0 == pytest.approx(25.0 * kd, rel=1e-12)

    def model(changes=None, lam=5.0):
        r = wipe.raw_config("panda", changes)
        r["axes"]["z"]["contact"].update(zip(("b_d", "k_d", "k_f"), _gains(changes), strict=True))
        r["controller"]["K"] = 200.0 * lam
        return rob.noise_model(r, lam)

    new, old = model(), model(AUTO_200)
    assert new["omega_n"] == pytest.approx(381.31, abs=0.01)
    assert new["zeta"] == pytest.approx(0.4934, abs=1e-4)
    assert new["contact_rate"] == pytest.approx(751.25, rel=1e-12)
    assert old["omega_n"] == pytest.approx(508.20, abs=0.01)
    assert old["zeta"] == pytest.approx(0.1022, abs=1e-4)
    assert old["contact_rate"] == pytest.approx(200.0, rel=1e-12)
    assert 0.040 < new["rms"] < 0.045 and 0.070 < old["rms"] < 0.076
    assert old["peak"] > 3.0 * new["peak"]  # 4.8 at 83 Hz against 1.5 at 60 Hz


@pytest.mark.slow
def test_panda_noise_and_filter_with_the_noise_design():
    """The Panda row under sigma 0.2 N sensor noise (seed 1) and the 500 Hz filter: the
    shipped contact gains meet the arm bar under both (measured 0.178 and 0.052 N); the
    automatic rule at 200 1/s (as shipped before) misses the noise by the force error
    alone (0.271 N, no saturation), and the rule's 10 kHz default, 2000 1/s, saturates
    under the filter's lag (omega_c tau = 0.64 rad; the run stops at t = 0.48 s)."""
    for cond in ("noise_0.2N", "filter_500Hz"):
        m = wipe.row("panda", condition=cond)
        assert m["failure"] is None and m["torque_saturations"] == 0, cond
        assert m["contact_losses"] == 0 and m["speed_violations"] == 0, cond
        assert m["max_force_error_N"] <= 0.2 and m["path_rms_mm"] <= 1.0, cond
        assert m["orientation_rms_mrad"] <= 10.0, cond
    old = wipe.row("panda", AUTO_200, "noise_0.2N")
    assert old["failure"] is None and old["torque_saturations"] == 0
    assert old["max_force_error_N"] > 0.25
    assert wipe.row("panda", AUTO_2000, "filter_500Hz")["torque_saturations"] > 100
