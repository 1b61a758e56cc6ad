"""The finger configs under the issue-9 item-6 conditions, the 1 kHz controller included
(docs/results.md, "1 kHz: the encoder feed-forward" and "Case 2 at 1 kHz: the step bound").

Target (issue 9, item 4): max |f - f_d| <= 0.1 N over [0.5, 1] s, y RMS <= 0.5 mm, no
contact loss, no failure. The conditions are benchmarks/robustness.py's, each alone, the
config's own gains (no per-condition retune)."""

from __future__ import annotations

import math
import sys
import tomllib

import numpy as np
import pytest

from fatimp_nd import config
from fatimp_nd.exceptions import ConfigError

from conftest import CONFIGS

sys.path.insert(0, str(CONFIGS.parent / "benchmarks"))
import finger_1khz  # noqa: E402
import robustness  # noqa: E402

SHIPPED = ("finger_case1_delay2ms.toml", "finger_case1_lownoise.toml")


def _raw(name: str, sets=()) -> dict:
    return robustness._set(tomllib.loads((CONFIGS / name).read_text()), list(sets))


def _run(name: str, cond: str | None = None, sets=()) -> dict:
    raw = _raw(name, sets)
    if cond is not None:
        raw = {**robustness.CONDITIONS, **robustness.EXTRA_CONDITIONS}[cond](raw)
    return robustness.run_raw(raw, CONFIGS / name)


def _meets(r: dict) -> bool:
    ax = r["force_axes"][0]
    return (r["failure"] is None and ax["max"] <= 0.1 and ax["losses"] == 0
            and r["path_rms"] <= 0.5e-3)


# ---- the key -----------------------------------------------------------------------------

def test_encoder_feedforward_key():
    """Off by default; the shipped case-1 configs set k_c = 4000 N/m at 160 Hz; it needs
    F_e = s f_d and both of its keys (one-line errors at the key)."""
    exp = config.from_dict(_raw("finger_case1.toml"), source=CONFIGS / "finger_case1.toml")
    assert exp.controller.encoder_stiffness == 0.0
    for name in SHIPPED:
        c = config.from_dict(_raw(name), source=CONFIGS / name).controller
        assert (c.encoder_stiffness, c.encoder_cutoff) == (4000.0, 160.0)
    raw = _raw("finger_case1_lownoise.toml")
    raw["controller"]["force_feedforward"] = "measured"
    with pytest.raises(ConfigError, match="controller.encoder_feedforward.*desired"):
        config.from_dict(raw)
    raw = _raw("finger_case1_lownoise.toml")
    raw["controller"]["encoder_feedforward"] = {"stiffness": 4000.0}
    with pytest.raises(ConfigError, match="encoder_feedforward"):
        config.from_dict(raw)


def test_encoder_term_is_zero_in_free_space():
    """s = 0 before the contact (t = 0.0833 s): the high-pass states follow x, so the run up
    to the contact is bit for bit the one without the term."""
    from fatimp_nd.sim import simulate

    name = "finger_case1_lownoise.toml"
    out = []
    for k in (4000.0, 0.0):
        raw = _raw(name, [f"controller.encoder_feedforward={{stiffness={k},cutoff=160.0}}",
                          "simulation.duration=0.08", "metrics.window_start=0.0"])
        out.append(simulate(config.from_dict(raw, source=CONFIGS / name)).arrays)
    for key in ("q", "v", "tau", "f"):
        assert np.array_equal(out[0][key], out[1][key]), key


def test_the_rate_condition_keeps_every_configs_gains():
    """robustness.py's 1 kHz condition changes control_dt only (it used to set K = 0.4 on
    the robust finger configs; they now ship it)."""
    for name in ("finger_case1_robust.toml", "finger_case2_robust.toml", *SHIPPED):
        raw = _raw(name)
        r = robustness.CONDITIONS["rate_1kHz"](raw)
        assert r["simulation"]["control_dt"] == 1e-3
        assert r["controller"] == raw["controller"]
    assert _raw("finger_case1_robust.toml")["controller"]["K"] == 0.4


# ---- the bounds (benchmarks/finger_1khz.py) ---------------------------------------------

def test_case1_contact_mode_crosses_the_1khz_nyquist_frequency():
    """Along case 1's contact path sqrt(k_e / m_x) T reaches pi at 1 kHz over t ~ 0.15-0.25 s
    (m_x ~ 3.0-3.3 g, k_e up to 35 kN/m; max 3.33 at t = 0.2 s) and stays below it from
    0.3 s on; at 10 kHz it is ten times smaller."""
    rows = {r["t"]: r["omegaT"] for r in finger_1khz.case1(1e-3)}
    assert all(rows[t] >= math.pi for t in (0.15, 0.2, 0.25))
    assert all(v < math.pi for t, v in rows.items() if t >= 0.3 or t <= 0.1)
    assert 3.3 < rows[0.2] < 3.4
    assert max(r["omegaT"] for r in finger_1khz.case1(1e-4)) < 0.34


def test_case2_step_loses_the_contact_before_the_next_1khz_sample():
    """Case 2's printed step (x_e 4.93 mm towards the finger at t_s = 0.25333 s, k_e 29.9
    kN/m, m_x 3.45 g): with the torque held the tip leaves the surface acos(-p0 / d) / omega
    = 0.60 ms after the step, before the first 1 kHz sample after it (0.67 ms), at ~14 m/s:
    no law acting at the samples keeps that contact. At 10 kHz the next sample is 0.07 ms
    after the step."""
    c = finger_1khz.case2(1e-3)
    assert c["step_mm"] == pytest.approx(4.93, abs=0.01)
    assert 3.3 < c["m_x_g"] < 3.6
    assert 0.58 < c["t_loss_ms"] < 0.63 and c["t_next_sample_ms"] == pytest.approx(0.67)
    assert c["t_loss_ms"] < c["t_next_sample_ms"]
    assert finger_1khz.case2(1e-4)["t_next_sample_ms"] < 0.1


# ---- the shipped configs, measured (slow) ------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_case1_meets_the_target_at_1khz(name):
    """The 1 kHz controller (measured 0.0379 N with the 2 ms sensor and its compensation /
    0.0292 N, no loss, y RMS 0.009 mm)."""
    assert _meets(_run(name, "rate_1kHz"))


@pytest.mark.slow
def test_without_the_encoder_term_1khz_loses_contact():
    """The same config with k_c = 0 (measured 6.93 N, 51 losses) and with k_c = 2000 N/m
    below the stable range (measured 20 losses)."""
    name = "finger_case1_delay2ms.toml"
    for k in (0.0, 2000.0):
        r = _run(name, "rate_1kHz", [f"controller.encoder_feedforward={{stiffness={k},"
                                     "cutoff=160.0}"])
        assert r["force_axes"][0]["losses"] > 0, k


@pytest.mark.slow
@pytest.mark.parametrize("cond", ["noise_0.2N", "model_+20", "model_-20", "filter_500Hz"])
def test_shipped_delay2ms_meets_the_target(cond):
    """finger_case1_delay2ms (its 2 ms sensor, tau_c 2 ms) under the other conditions
    (measured 0.0640 / 0.0400 / 0.0396 / 0.0500 N)."""
    assert _meets(_run("finger_case1_delay2ms.toml", cond))


@pytest.mark.slow
def test_robust_case1_runs_1khz_with_its_own_gains():
    """finger_case1_robust's K = 0.4 N s/m fits the sampled layer at both rates (measured
    0.0483 N at 1 kHz, 0.0478 N at 10 kHz)."""
    assert _meets(_run("finger_case1_robust.toml", "rate_1kHz"))
    assert _meets(_run("finger_case1_robust.toml"))


def test_sampled_loop_with_the_encoder_term():
    """check.sampled_fat_loop's ``encoder`` (k_c, w_c): off = the 4-state loop bit for bit;
    at case 1's t = 0.2 s (m_x 3.14 g, k_e 34.9 kN/m, omega T = 3.33 at 1 kHz) the shipped
    gains' loop has rho 1.04 without the term and 0.999 with k_c >= 2000 N/m."""
    from fatimp_nd.check import sampled_fat_loop

    rates = {"kdd": 5.0, "kd": 0.05, "kxd": 5.0, "kx": 0.5, "k": 0.05, "kxx": 0.5}
    args = (1e-3, 3.14e-3, 34946.0, 2.5, 3200.0, 8000.0, 4.0, 5e4, rates, 6, 1.0, "model",
            "desired", 0)
    r0 = sampled_fat_loop(*args)
    assert sampled_fat_loop(*args, encoder=(0.0, 1005.0)) == r0
    assert 1.03 < r0 < 1.05
    for kc in (2000.0, 4000.0):
        assert sampled_fat_loop(*args, encoder=(kc, 2 * math.pi * 160.0)) < 1.0
