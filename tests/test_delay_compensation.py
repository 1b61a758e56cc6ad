"""The sensor-delay compensation (``controller.delay_compensation``, kernels/delay.py):
the predictor's closed forms on the kernel itself (the ring returns x from k control
periods earlier; a static surface with k_e = k_e' gives the undelayed force to rounding
for every model; g = W_g . Z exactly gives it for the "fat" model; a surface moving at
constant speed gives it for "extrapolate" once its derivative filter has settled), the
key's validation, key absent / 0 = the trajectory of before, compiled == plain Python.
"""

import math
import tomllib

import numpy as np
import pytest

from fatimp_nd import config
from fatimp_nd.compiled import CompiledRun
from fatimp_nd.exceptions import ConfigError
from fatimp_nd.kernels import jit
from fatimp_nd.kernels import slots as s
from fatimp_nd.kernels.layout import Layout

from conftest import CONFIGS

K = jit.python_kernels()
needs_numba = pytest.mark.skipif(not jit.JIT, reason="numba not installed or disabled")

T = 1e-4  # [s] control period
KE, XE = 50000.0, 0.042  # [N/m] k_e' (= k_e below), [m] x_e'
MODES = {"fat": 0, "stiffness": 1, "extrapolate": 2}


def _predictor(k, mode, nt=5, wb=2.0 * math.pi / 1.4, cutoff=100.0, W=None, curvature=0.0):
    """A workspace with just what ``delay_correction`` reads: one force axis (task axis
    0 of m = 1), tau_c = k T, the FAT basis of nt terms at frequency wb [rad/s], the
    curvature term's cutoff [Hz] (0: off)."""
    h = (nt - 1) // 2
    lay = Layout()
    for name, v in (("NF", 1), ("M", 1), ("DC_K", k), ("DC_HEAD", 0), ("DCOMP", 1),
                    ("DC_MODE", MODES[mode]), ("NT", nt), ("H", h)):
        lay.set(name, v)
    lay.iblock("FIL", [0])
    lay.iblock("IC", [1])
    lay.iblock("DCON", [0])
    lay.block("CX", 1)
    lay.block("FMEAS", 1)
    lay.block("FXE", [XE])
    lay.block("FIKE", [1.0 / KE])
    lay.block("W", np.zeros(6 * nt) if W is None else W)
    lay.block("ZZD", 2 * nt)
    ang = wb * k * T * np.arange(1, h + 1)
    lay.block("DCROT", np.concatenate([np.cos(ang), np.sin(ang)]))
    lay.block("DCRING", k + 1)
    lay.block("DCORR", 1)
    lay.block("DCUF", 3)
    lay.sc("DT", T)
    lay.sc("DCWC", 2.0 * math.pi * cutoff)
    lay.sc("DCWC2", 2.0 * math.pi * curvature)
    w, iw = lay.build()
    return lay, w, iw


def _basis(t, nt, wb):
    """Z(t) (nt,): 1, cos(w t), sin(w t), ..., as kernels.fat.basis_exact."""
    z = [1.0]
    for q in range(1, (nt - 1) // 2 + 1):
        z += [math.cos(q * wb * t), math.sin(q * wb * t)]
    return np.array(z)


def _run(k, mode, x, f, **kw):
    """Step the predictor over x[n] [m] with the measured force f[n - k] [N] (the first
    value before the start): f_pred[n] [N]."""
    lay, w, iw = _predictor(k, mode, **kw)
    cx, fm, dc = iw[s.O_CX], iw[s.O_FMEAS], iw[s.O_DCORR]
    out = np.empty(len(x))
    for n in range(len(x)):
        w[cx] = x[n]
        w[fm] = f[max(n - k, 0)]
        K.delay.delay_correction(w, iw)
        out[n] = w[fm] + w[dc]
    return out


def test_ring_returns_the_value_k_periods_earlier():
    k, n = 7, 40
    x = 0.04 + 1e-3 * np.random.default_rng(3).standard_normal(n)
    f0 = 1000.0  # [N] f_meas constant: f_pred = f0 + k_e' (x_n - x_{n-k})
    out = _run(k, "stiffness", x, np.full(n, f0))
    old = x[np.maximum(np.arange(n) - k, 0)]  # filled with the first value at the start
    np.testing.assert_allclose(out - f0, KE * (x - XE) - KE * (old - XE), rtol=0, atol=1e-9)


@pytest.mark.parametrize("mode", ["fat", "stiffness"])
def test_a_predicted_separation_is_zero_force(mode):
    """x moving away: f_meas + k_e' (x(t) - x(t - tau_c)) < 0 is clamped to 0."""
    k, n = 5, 30
    x = 0.040 - 1e-3 * np.arange(n)  # [m], 1 mm per period away from the surface
    out = _run(k, mode, x, np.full(n, 20.0))  # 20 N measured, k_e' dx = -250 N per 5 periods
    assert out[0] == 20.0 and (out[k:] == 0.0).all()


def test_no_prediction_while_the_late_sensor_sees_no_contact():
    """A static surface, k_e = k_e': the robot presses, lifts off (x < x_e) and comes back.
    While the late sensor reads zero (the loss, seen tau_c late) nothing is predicted,
    f_pred = f_meas = 0; once it reads a contact again f_pred = max(0, k_e (x - x_e)) = f(t)
    exactly (udot restarts from zero at the touch)."""
    k, n, xe = 20, 1200, 0.0375
    t = np.arange(n) * T
    x = xe + 4e-4 * np.cos(2 * math.pi * 12 * t)  # [m], out of contact for part of each cycle
    f = KE * np.maximum(x - xe, 0.0)
    fm = f[np.maximum(np.arange(n) - k, 0)]  # what the late sensor reads
    assert (fm == 0.0).sum() > 300 and (fm > 1.0).sum() > 300
    for mode in MODES:
        out = _run(k, mode, x, f)
        np.testing.assert_allclose(out, np.where(fm > 0.0, f, 0.0), rtol=0, atol=1e-9)


@pytest.mark.parametrize("mode", list(MODES))
def test_static_surface_exact_stiffness_gives_the_undelayed_force(mode):
    """k_e = k_e', x_e fixed: f = k_e (x - x_e), f_meas = f(t - tau_c) -> f_pred = f(t)."""
    k, n = 20, 600
    t = np.arange(n) * T
    x = 0.0385 + 4e-4 * np.sin(2 * math.pi * 30 * t) + 0.02 * t  # [m], in contact
    f = KE * (x - 0.0375)
    out = _run(k, mode, x, f)
    np.testing.assert_allclose(out[k:], f[k:], rtol=0, atol=1e-9)  # rounding of ~50 N


def test_fat_model_exact_when_g_is_W_dot_Z():
    """g = W_g . Z(t) with constant W (FAT's premise): f = k_e' (x - x_e') - g, and with
    ZZD = Z(t) at each call the "fat" model returns f(t) (the window W_g . dZ exact)."""
    k, n, nt, wb = 20, 400, 5, 2.0 * math.pi / 0.3
    W = np.zeros(6 * nt)
    rng = np.random.default_rng(5)
    W[nt:2 * nt] = rng.standard_normal(nt)  # W_kx
    W[3 * nt:4 * nt] = rng.standard_normal(nt)  # W_kd
    wg = W[nt:2 * nt] - W[3 * nt:4 * nt]
    lay, w, iw = _predictor(k, "fat", nt=nt, wb=wb, W=W)
    t = np.arange(n) * T
    x = 0.0425 + 3e-4 * np.sin(2 * math.pi * 40 * t)  # f ~ 25 N - g, in contact
    f = KE * (x - XE) - np.array([wg @ _basis(tt, nt, wb) for tt in t])
    cx, fm, dc, z = iw[s.O_CX], iw[s.O_FMEAS], iw[s.O_DCORR], iw[s.O_ZZD]
    err = []
    for i in range(n):
        w[cx] = x[i]
        w[fm] = f[max(i - k, 0)]
        w[z:z + 2 * nt:2] = _basis(t[i], nt, wb)  # the Z column of ZZD
        K.delay.delay_correction(w, iw)
        if i >= k:
            err.append(w[fm] + w[dc] - f[i])
    assert max(abs(e) for e in err) < 1e-9
    # the "stiffness" model misses exactly g's change over the window
    out = _run(k, "stiffness", x, f, nt=nt, wb=wb)
    g = KE * (x - XE) - f
    np.testing.assert_allclose(out[k:] - f[k:], g[k:] - g[:-k], rtol=0, atol=1e-9)


def test_extrapolate_exact_for_a_surface_moving_at_constant_speed():
    """x_e = x_e0 + v t, k_e = k_e': u = -k_e x_e(t - tau_c) is a ramp, its dirty
    derivative settles to the slope exactly (u - u_f -> slope / w_c), f_pred -> f(t)."""
    k, n, v = 20, 3000, 0.03  # [m/s] surface speed
    t = np.arange(n) * T
    xe = 0.0375 + v * t
    x = xe + 5e-4 + 2e-4 * np.sin(2 * math.pi * 25 * t)
    f = KE * (x - xe)
    out = _run(k, "extrapolate", x, f, cutoff=100.0)
    # the filter's transient: e^{-a n}, a = w_c T = 0.0628 -> < 1e-9 N after 2000 periods
    np.testing.assert_allclose(out[2000:], f[2000:], rtol=0, atol=1e-8)
    stiff = _run(k, "stiffness", x, f)  # without the extrapolation: k_e v tau_c missing
    np.testing.assert_allclose(stiff[2000:] - f[2000:], KE * v * k * T, rtol=1e-9)


@pytest.mark.parametrize("cutoff,curvature", [(25.0, 20.0), (150.0, 10.0)])
def test_extrapolate_with_curvature_exact_for_a_surface_at_constant_acceleration(
        cutoff, curvature):
    """x_e = x_e0 + v t + a t^2 / 2, k_e = k_e': u = -k_e x_e(t - tau_c) is a parabola. The
    dirty derivative settles to u' - (1/w_u - T/2) u'' (the discrete filter's lag, exact
    on a parabola), so the first-order extrapolation misses exactly (tau_c (1/w_u - T/2) +
    tau_c^2 / 2) u''; with the curvature term (u'' from a dirty derivative of udot and a
    low-pass, both at w_2, which settle to u'' exactly) f_pred -> f(t)."""
    k, n, v, acc = 20, 8000, 0.01, 0.3  # [m/s], [m/s^2]: u'' = -k_e acc = -15 kN/s^2
    t = np.arange(n) * T
    xe = 0.0375 + v * t + 0.5 * acc * t * t
    x = xe + 5e-4 + 2e-4 * np.sin(2 * math.pi * 25 * t)
    f = KE * (x - xe)
    out = _run(k, "extrapolate", x, f, cutoff=cutoff, curvature=curvature)
    # slowest transient: n e^{-w_2 T n}, w_2 T = 0.0126 at 20 Hz: < 1e-9 N after 5000
    np.testing.assert_allclose(out[6000:], f[6000:], rtol=0, atol=1e-7)
    plain = _run(k, "extrapolate", x, f, cutoff=cutoff)
    tau, wu = k * T, 2.0 * math.pi * cutoff
    miss = (tau * (1.0 / wu - 0.5 * T) + 0.5 * tau * tau) * (-KE * acc)  # [N]
    np.testing.assert_allclose(plain[6000:] - f[6000:], -miss, rtol=1e-6)
    assert abs(miss) > 0.05  # the term matters: 0.13 N at 25 Hz, 0.06 N at 150 Hz


def test_curvature_term_high_frequency_gain():
    """Sensor noise passes f_pred with the gain 1 + tau_c w_u above w_u (the first-order
    term); the curvature term adds almost nothing there (its low-pass at w_2). At the
    Nyquist frequency (f_meas alternating +-1 N about 50 N) the dirty derivative's gain is
    w_u (1 - z^-1) / (1 - (1 - w_u T) z^-1) at z = -1, 2 w_u / (2 - w_u T): f_pred alternates
    by 1 + tau_c 2 w_u / (2 - w_u T) = 1.32 N at 25 Hz, and by < 1 % more with the term."""
    k, n = 20, 20000
    x = np.full(n, 0.0385)
    f = KE * (x - 0.0375) + np.where(np.arange(n) % 2, 1.0, -1.0)  # 50 N +- 1 N
    a = _run(k, "extrapolate", x, f, cutoff=25.0)
    b = _run(k, "extrapolate", x, f, cutoff=25.0, curvature=20.0)
    amp_a = 0.5 * np.ptp(a[-2000:] - 50.0)
    amp_b = 0.5 * np.ptp(b[-2000:] - 50.0)
    wuT = 2.0 * math.pi * 25.0 * T
    # the dirty derivative at z = -1: w_u (1 - z^-1) / (1 - (1 - w_u T) z^-1) = 2 w_u / (2 - w_u T)
    np.testing.assert_allclose(amp_a, 1.0 + k * T * 2.0 * (2.0 * math.pi * 25.0) / (2.0 - wuT),
                               rtol=1e-9)
    assert abs(amp_b - amp_a) < 0.01 * amp_a  # the curvature term: < 1 % at Nyquist


def _raw(name="finger_case1_lownoise.toml"):
    return tomllib.loads((CONFIGS / name).read_text())


def _load(comp, name="finger_case1_lownoise.toml", **controller):
    raw = _raw(name)
    raw["controller"] = {**raw["controller"], "delay_compensation": comp, **controller}
    return config.from_dict(raw, source=CONFIGS / name)


def test_config_values():
    cc = _load(2e-3).controller
    assert (cc.delay_compensation, cc.delay_model, cc.delay_cutoff) == (2e-3, "extrapolate",
                                                                        100.0)
    cc = _load({"delay": 1e-3, "model": "fat", "cutoff": 50.0}).controller
    assert (cc.delay_compensation, cc.delay_model, cc.delay_cutoff) == (1e-3, "fat", 50.0)
    assert cc.delay_curvature == 0.0
    cc = _load({"delay": 2e-3, "cutoff": 25.0, "curvature": 20.0}).controller
    assert (cc.delay_cutoff, cc.delay_curvature) == (25.0, 20.0)


@pytest.mark.parametrize("comp,msg", [
    (-1e-3, "controller.delay_compensation"),
    (2.05e-3, "20.5 control periods"),
    (0.2, "limited to 1000"),
    (3e-5, "use 0.0001 (1 period)"),
    ("2 ms", "expected the compensated sensor delay"),
    ({"delay": 2e-3, "model": "smith"}, "controller.delay_compensation.model"),
    ({"model": "fat"}, "delay"),
    ({"delay": 2e-3, "model": "fat", "curvature": 20.0}, "the \"extrapolate\" model only"),
    ({"delay": 2e-3, "curvature": -1.0}, "controller.delay_compensation.curvature"),
])
def test_config_errors_are_one_line(comp, msg):
    with pytest.raises(ConfigError) as e:
        _load(comp)
    assert msg in str(e.value) and "\n" not in str(e.value)


def test_baselines_refuse_the_key():
    from fatimp_nd.compare import configure

    raw = configure(_raw("finger_case1.toml"), "seraji_indirect")
    raw["controller"] = {**raw["controller"], "delay_compensation": 2e-3}
    with pytest.raises(ConfigError, match="applies to controller.kind = \"fat\""):
        config.from_dict(raw, source=CONFIGS / "finger_case1.toml")


def _short(comp=None, duration=0.15, **sensor):
    raw = _raw()
    raw["simulation"] = {**raw["simulation"], "duration": duration, "dt": 1e-4}
    raw["metrics"] = {"window_start": 0.0}
    raw["sensor"] = {**raw.get("sensor", {}), **sensor}
    if comp is not None:
        raw["controller"] = {**raw["controller"], "delay_compensation": comp}
    return config.from_dict(raw, source=CONFIGS / "finger_case1_lownoise.toml")


def _quiet(**kw):
    return {"notice": lambda m: None, **kw}


def test_key_absent_or_zero_is_the_run_of_before():
    a = CompiledRun(_short(None, delay=2e-3), **_quiet(python=True)).run()
    b = CompiledRun(_short(0.0, delay=2e-3), **_quiet(python=True)).run()
    for k in a.arrays:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    c = CompiledRun(_short(2e-3, delay=2e-3), **_quiet(python=True)).run()
    assert not np.array_equal(a["f"], c["f"])  # and the key does act


@needs_numba
@pytest.mark.parametrize("comp", [2e-3, {"delay": 2e-3, "model": "fat"},
                                  {"delay": 1e-3, "model": "stiffness"},
                                  {"delay": 2e-3, "cutoff": 25.0, "curvature": 20.0}])
def test_compiled_equals_plain_python(comp):
    exp = _short(comp, delay=2e-3, noise_std=0.1, seed=2)
    a = CompiledRun(exp, **_quiet()).run()
    b = CompiledRun(exp, **_quiet(python=True)).run()
    for k in a.arrays:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.mark.slow
def test_shipped_delay_config_meets_the_target():
    """configs/finger_case1_delay2ms.toml (issue 9 item 6, the 2 ms sensor delay): max force
    error <= 0.1 N over [0.5, 1] s, no contact loss, y RMS <= 0.5 mm (measured 0.0397 N,
    0.003 mm); the same run without the compensation misses it (measured 0.171 N)."""
    from fatimp_nd.results import compute_metrics
    from fatimp_nd.sim import simulate

    name = "finger_case1_delay2ms.toml"
    raw = _raw(name)
    assert raw["sensor"]["delay"] == 2e-3
    m = compute_metrics(simulate(config.from_dict(raw, source=CONFIGS / name)), 0.5)
    assert m["failure"] is None
    assert m["x"]["force_max_error"] <= 0.1 and m["x"]["contact_losses"] == 0
    assert m["y"]["position_rms_error"] <= 0.5e-3
    raw["controller"]["delay_compensation"] = 0.0
    m0 = compute_metrics(simulate(config.from_dict(raw, source=CONFIGS / name)), 0.5)
    assert m0["x"]["force_max_error"] > 0.15


@pytest.mark.slow
def test_shipped_delay_config_meets_the_target_under_sensor_noise():
    """finger_case1_delay2ms.toml with white sensor noise sigma 0.2 N (seed 1, the item-6
    condition): max force error <= 0.1 N, no loss, y RMS <= 0.5 mm (measured 0.0594 N;
    seeds 2-5: 0.058-0.067 N); without the curvature term at the former cutoff 150 Hz it
    misses it (measured 0.114 N): the first-order extrapolation's high-frequency gain
    1 + tau_c w_u (2.9 there, 1.3 at 25 Hz) and its lag (docs/results.md)."""
    from fatimp_nd.results import compute_metrics
    from fatimp_nd.sim import simulate

    name = "finger_case1_delay2ms.toml"
    raw = _raw(name)
    raw["sensor"] = {**raw["sensor"], "noise_std": 0.2, "seed": 1}
    m = compute_metrics(simulate(config.from_dict(raw, source=CONFIGS / name)), 0.5)
    assert m["failure"] is None
    assert m["x"]["force_max_error"] <= 0.1 and m["x"]["contact_losses"] == 0
    assert m["y"]["position_rms_error"] <= 0.5e-3
    raw["controller"]["delay_compensation"] = {"delay": 2e-3, "cutoff": 150.0}
    m0 = compute_metrics(simulate(config.from_dict(raw, source=CONFIGS / name)), 0.5)
    assert m0["x"]["force_max_error"] > 0.105


@pytest.mark.slow
def test_shipped_arm_delay_config_meets_the_target():
    """configs/panda_wipe_delay2ms.toml (issue 9 item 6 on an arm, the 2 ms sensor delay): max
    force error <= 0.2 N over [0.5, 3] s, no contact loss, path RMS <= 1 mm (measured
    0.142 N, 0.015 mm); with the former panda_wipe.toml's fast contact loop (b_d = 100 N s/m)
    and the same compensation it misses it (measured 0.558 N)."""
    from fatimp_nd.results import compute_metrics
    from fatimp_nd.sim import simulate

    name = "panda_wipe_delay2ms.toml"
    raw = _raw(name)
    assert raw["sensor"]["delay"] == 2e-3 and raw["controller"]["delay_compensation"] == 2e-3
    m = compute_metrics(simulate(config.from_dict(raw, source=CONFIGS / name)), 0.5)
    assert m["failure"] is None
    assert m["z"]["force_max_error"] <= 0.2 and m["z"]["contact_losses"] == 0
    assert m["path_rms_error"] <= 1e-3
    raw["axes"]["z"]["contact"]["b_d"] = 100.0
    m0 = compute_metrics(simulate(config.from_dict(raw, source=CONFIGS / name)), 0.5)
    assert m0["failure"] is not None or m0["z"]["force_max_error"] > 0.4


def test_lag_finding_says_the_compensation_is_not_credited():
    """The shipped delay config: the load-time FAT-loop-vs-lag check still fires (it is
    computed on the uncompensated loop, deliberately: docs/derivation.md) and says so;
    without the compensation the same finding has no such note."""
    from fatimp_nd.check import findings

    exp = config.load(CONFIGS / "finger_case1_delay2ms.toml")
    lag = [f for f in findings(exp) if f.check.startswith("FAT loop vs sensor")]
    assert lag and all("not credited" in f.message for f in lag)
    assert all(f.value > 0.0 for f in lag)  # minus the phase margin [deg]
    raw = tomllib.loads((CONFIGS / "finger_case1_delay2ms.toml").read_text())
    raw["controller"]["delay_compensation"] = 0.0
    off = [f for f in findings(config.from_dict(raw, source=CONFIGS / "x.toml"))
           if f.check.startswith("FAT loop vs sensor")]
    assert off and not any("not credited" in f.message for f in off)
