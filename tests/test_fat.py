"""FAT basis and update laws (eq. 20): derivatives, signs and the Lyapunov function (eq. 17)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fatimp_nd.controllers.fat import RATE_NAMES, FatBank, FourierBasis

from conftest import examples, slow_except


@given(st.floats(0.0, 5.0), st.sampled_from([1, 3, 11, 21]), st.floats(0.3, 3.0))
@settings(max_examples=examples(60), deadline=None)
def test_basis_derivative_matches_finite_difference(t, n, period):
    b = FourierBasis(n, period)
    h = 1e-6
    b.update(t + h)
    zp = b.Z.copy()
    b.update(t - h)
    zm = b.Z.copy()
    b.update(t)
    np.testing.assert_allclose(b.Zd, (zp - zm) / (2 * h), atol=1e-6 * (n * 2 * math.pi / period))
    assert b.Z[0] == 1.0
    k = (n - 1) // 2
    if k:
        assert b.Z[2 * k - 1] == pytest.approx(math.cos(k * 2 * math.pi / period * t))
        assert b.Z[2 * k] == pytest.approx(math.sin(k * 2 * math.pi / period * t))


def test_basis_rejects_bad_sizes():
    with pytest.raises(ValueError):
        FourierBasis(10, 1.4)
    with pytest.raises(ValueError):
        FourierBasis(11, 0.0)


def _bank(n_axes=1, rates=None, **kw):
    rates = np.ones((n_axes, 6)) if rates is None else rates
    return FatBank(n_axes, FourierBasis(11, 1.4), rates, np.full(n_axes, 100.0),
                   np.full(n_axes, 4000.0), np.full(n_axes, 4.0), **kw)


def test_update_law_signs_match_eq20():
    """Wdot = rate * sign * gain * Z * e_f (k row: e_f^2), signs (-, -, +, +, +, -)."""
    rates = np.array([[2.0, 3.0, 5.0, 7.0, 11.0, 13.0]])
    bank = _bank(rates=rates)
    bank.estimate(0.3)
    e_f = np.array([0.5])
    bank.rates_of_change(e_f)
    Z = bank.basis.Z
    b, k, kf = 100.0, 4000.0, 4.0
    expect = {
        "kxd": -2.0 * b * 0.5, "kx": -3.0 * k * 0.5, "kdd": 5.0 * b * 0.5,
        "kd": 7.0 * k * 0.5, "kxx": 11.0 * b * 0.5, "k": -13.0 * kf * 0.25,
    }
    for r, name in enumerate(RATE_NAMES):
        np.testing.assert_allclose(bank.Wdot[0, r], expect[name] * Z, rtol=1e-14)


def test_estimates_combine_rows():
    bank = _bank()
    rng = np.random.default_rng(1)
    bank.W[:] = rng.normal(size=bank.W.shape)
    bank.estimate(0.7)
    e = bank.W[0] @ bank.basis.Z
    assert bank.g_hat[0] == pytest.approx(e[1] - e[3])
    assert bank.gdot_hat[0] == pytest.approx(e[0] - e[2] - e[4])
    assert bank.dke_hat[0] == pytest.approx(e[5])


def test_estimate_derivatives_match_finite_difference():
    bank = _bank()
    rng = np.random.default_rng(2)
    bank.W[:] = rng.normal(size=bank.W.shape)
    e_f = np.array([0.3])
    t, h = 0.41, 1e-6

    def at(tt):
        bank.estimate(tt)
        return np.array([bank.g_hat[0], bank.gdot_hat[0], bank.dke_hat[0]])

    W0 = bank.W.copy()
    bank.estimate(t)
    bank.rates_of_change(e_f)
    bank.derivatives()
    d = np.array([bank.g_hat_dot[0], bank.gdot_hat_dot[0], bank.dke_hat_dot[0]])
    Wdot = bank.Wdot.copy()
    bank.W[:] = W0 + h * Wdot
    ep = at(t + h)
    bank.W[:] = W0 - h * Wdot
    em = at(t - h)
    np.testing.assert_allclose(d, (ep - em) / (2 * h), rtol=1e-6, atol=1e-6)


def test_disabled_bank_never_adapts():
    bank = _bank(enabled=False)
    bank.estimate(0.1)
    bank.rates_of_change(np.array([3.0]))
    bank.integrate(1e-3)
    assert not bank.W.any()


def test_inactive_axis_does_not_adapt():
    bank = _bank(n_axes=2)
    bank.estimate(0.1)
    bank.rates_of_change(np.array([3.0, 3.0]), np.array([True, False]))
    bank.integrate(1e-3)
    assert bank.W[0].any() and not bank.W[1].any()


def test_projection_bounds_weight_norm():
    bank = _bank(max_norm=2.0)
    bank.estimate(0.0)
    for _ in range(100):
        bank.rates_of_change(np.array([5.0]))
        bank.integrate(1e-3)
    assert np.linalg.norm(bank.W, axis=2).max() <= 2.0 + 1e-12


def test_leakage_decays_weights_without_error():
    bank = _bank(leakage=10.0)
    bank.W[:] = 1.0
    bank.estimate(0.0)
    for _ in range(100):
        bank.rates_of_change(np.array([0.0]))
        bank.integrate(1e-3)
    np.testing.assert_allclose(bank.W, (1 - 1e-2) ** 100, rtol=1e-12)


def _assert_close(actual, expected, rel, abs_):
    """``actual == pytest.approx(expected, rel=rel, abs=abs_)`` (the same tolerance,
    max(rel |expected|, abs_)), without approx's per-call cost in a 20000-step loop."""
    assert abs(actual - expected) <= max(rel * abs(expected), abs_), \
        f"{actual!r} != {expected!r} within rel {rel:g}, abs {abs_:g}"


@pytest.mark.parametrize("seed", slow_except([0, 1, 2], keep={0}))  # same path, other draws
def test_lyapunov_function_never_increases(seed):
    """1-D closed loop with the target impedance met exactly (eq. 16 with true W).

    The unknowns are W_true . Z(t) with random constant W_true; the force error obeys
    eq. (16); the weights follow eq. (20). Then V (eq. 17, with the k_f fix) never
    increases: Vdot = -(k_d + k_f k_e) e_f^2 <= 0.
    """
    rng = np.random.default_rng(seed)
    b, k, kf, ke = 100.0, 4000.0, 4.0, 25000.0
    rates = rng.uniform(0.1, 10.0, size=(1, 6))
    bank = FatBank(1, FourierBasis(11, 1.4), rates, np.array([b]), np.array([k]),
                   np.array([kf]))
    W_true = rng.normal(scale=0.05, size=(6, 11))
    # dke (row 5) must leave k_e' = k_e + dke consistent: any constant works for V
    e_f = 2.0
    dt = 1e-6
    Q = 1.0 / rates[0]

    def V(ef):
        Wt = W_true - bank.W[0]
        return 0.5 * b * ef * ef + 0.5 * float(np.sum(Q[:, None] * Wt * Wt))

    v_prev = V0 = V(e_f)
    t = 0.0
    for _ in range(20000):
        bank.estimate(t)
        Z = bank.basis.Z
        Wt = W_true - bank.W[0]
        # eq. (16): b ef' + (k + kf ke) ef + b Wt_kxd Z + k Wt_kx Z - b Wt_kdd Z - k Wt_kd Z
        #           - b Wt_kxx Z + kf Wt_k Z ef = 0
        wz = Wt @ Z
        ef_dot = -((k + kf * ke) * e_f + b * wz[0] + k * wz[1] - b * wz[2] - k * wz[3]
                   - b * wz[4] + kf * wz[5] * e_f) / b
        bank.rates_of_change(np.array([e_f]))
        # analytic Vdot with the current state, must be -(k + kf ke) ef^2
        vdot = b * e_f * ef_dot - float(np.sum(Q[:, None] * Wt * bank.Wdot[0]))
        _assert_close(vdot, -(k + kf * ke) * e_f * e_f, rel=1e-9, abs_=1e-9)
        # V is quadratic, so one explicit Euler step changes it by exactly
        # dt Vdot + dt^2/2 (b ef'^2 + sum Q Wdot^2): continuous-time decrease plus the
        # (positive) discretisation term, nothing else
        quad = 0.5 * dt * dt * (b * ef_dot**2 + float(np.sum(Q[:, None] * bank.Wdot[0] ** 2)))
        bank.integrate(dt)
        e_f += dt * ef_dot
        t += dt
        v = V(e_f)
        _assert_close(v - v_prev, dt * vdot + quad, rel=1e-6, abs_=1e-12)
        assert vdot <= 0.0
        v_prev = v
    assert v_prev < V0
    assert abs(e_f) < 0.2


def test_basis_rotation_path_matches_exact():
    """Stepping t by a fixed dt uses the rotation shortcut; it stays within 1e-11 of the
    exact cos/sin and resynchronises on any other step."""
    b = FourierBasis(11, 1.4)
    ref = FourierBasis(11, 1.4)
    rotated = 0
    for k in range(5000):
        t = k * 1e-4 - 0.0833
        b.update(t)
        ref._exact(t)
        rotated += b._nrot > 0
        # assert_allclose's own test (rtol 1e-7), its per-call cost only if that fails
        if not np.all(np.abs(b.ZZd - ref.ZZd) <= 1e-11 + 1e-7 * np.abs(ref.ZZd)):
            np.testing.assert_allclose(b.ZZd, ref.ZZd, atol=1e-11)
    assert rotated > 4900
    b.update(0.123456)  # a jump: exact again
    ref._exact(0.123456)
    np.testing.assert_array_equal(b.ZZd, ref.ZZd)
