"""Tests for fatimp_nd.profiles: derivatives, exact values, TOML round trip, errors."""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fatimp_nd.exceptions import ConfigError
from fatimp_nd.profiles import (
    PROFILE_TYPES,
    Constant,
    Linear,
    Piecewise,
    Product,
    Profile,
    Ramp,
    Sine,
    Smoothstep,
    Step,
    Sum,
    Triangle,
    profile_from_config,
)

from conftest import examples

EPS = 2.220446049250313e-16
T_MIN, T_MAX = -10.0, 10.0

# ---------------------------------------------------------------------------
# Hypothesis cases: a profile plus what the finite-difference check needs.


@dataclass
class Case:
    """A profile with derivative scales, a step for finite differences and its kinks."""

    profile: Profile
    s1: float  # bound on |d1|
    s2: float  # bound on |d2|
    h: float  # finite-difference step
    near_kink: Callable[[float, float], bool]  # near_kink(t, margin)
    m0: float = 0.0  # extra magnitude for round-off (e.g. amplitude inside a phase)


def _no_kink(t: float, margin: float) -> bool:
    return False


def _kinks_at(*points: float) -> Callable[[float, float], bool]:
    def near(t: float, margin: float) -> bool:
        return any(abs(t - p) <= margin for p in points)

    return near


def num(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False, allow_subnormal=False)


@st.composite
def constants(draw: st.DrawFn) -> Case:
    v = draw(num(-1e3, 1e3))
    return Case(Constant(v), 0.0, 0.0, 1e-3, _no_kink, abs(v))


@st.composite
def linears(draw: st.DrawFn) -> Case:
    slope, offset, t0 = draw(num(-1e3, 1e3)), draw(num(-1e3, 1e3)), draw(num(-10, 10))
    m0 = abs(offset) + 20 * abs(slope)
    return Case(Linear(slope, offset, t0), abs(slope), 0.0, 1e-3, _no_kink, m0)


@st.composite
def ramps(draw: st.DrawFn) -> Case:
    t0, dur = draw(num(-5, 5)), draw(num(1e-3, 5))
    v0, v1 = draw(num(-1e3, 1e3)), draw(num(-1e3, 1e3))
    p = Ramp(t0, t0 + dur, v0, v1)
    m0 = max(abs(v0), abs(v1))
    return Case(p, abs(v1 - v0) / dur, 0.0, 1e-4 * dur, _kinks_at(p.t0, p.t1), m0)


@st.composite
def sines(draw: st.DrawFn) -> Case:
    a, period = draw(num(-100, 100)), draw(num(0.01, 10))
    offset, t0, phase = draw(num(-100, 100)), draw(num(-5, 5)), draw(num(-10, 10))
    ramp = draw(st.one_of(st.just(0.0), num(1e-3, 5)))
    w = 2 * math.pi / period
    p = Sine(a, period, offset, t0, phase, ramp)
    m0 = abs(offset) + abs(a) * (2.0 + abs(phase))
    if ramp == 0.0:
        return Case(p, abs(a) * w, abs(a) * w * w, 1e-3 * period, _no_kink, m0)
    # phi' <= w, phi'' <= 1.875 w / ramp; d2 has a kink at t0 and t0 + ramp
    return Case(p, abs(a) * w, abs(a) * (w * w + 1.875 * w / ramp),
                1e-3 * min(period, ramp), _kinks_at(t0, t0 + ramp), m0)


@st.composite
def steps(draw: st.DrawFn) -> Case:
    t0, before, after = draw(num(-10, 10)), draw(num(-1e3, 1e3)), draw(num(-1e3, 1e3))
    m0 = max(abs(before), abs(after))
    return Case(Step(t0, before, after), 0.0, 0.0, 1e-4, _kinks_at(t0), m0)


@st.composite
def triangles(draw: st.DrawFn) -> Case:
    a, period = draw(num(-100, 100)), draw(num(0.01, 10))
    offset, t0 = draw(num(-100, 100)), draw(num(-5, 5))

    def near(t: float, margin: float) -> bool:
        # Corners at t0 + period/4 + k*period/2.
        d = ((t - t0) / period - 0.25) * 2.0
        return abs(d - round(d)) * period / 2.0 <= margin

    p = Triangle(a, period, offset, t0)
    return Case(p, 4 * abs(a) / period, 0.0, 1e-4 * period, near, abs(offset) + 2 * abs(a))


@st.composite
def smoothsteps(draw: st.DrawFn) -> Case:
    t0, dur = draw(num(-5, 5)), draw(num(1e-3, 5))
    v0, v1 = draw(num(-1e3, 1e3)), draw(num(-1e3, 1e3))
    p = Smoothstep(t0, t0 + dur, v0, v1)
    dv = abs(v1 - v0)
    # |S'| <= 1.875, |S''| <= 10/sqrt(3); d2 has a kink at both ends (S''' jumps)
    return Case(p, 1.875 * dv / dur, 10.0 / math.sqrt(3.0) * dv / dur**2, 1e-4 * dur,
                _kinks_at(p.t0, p.t1), max(abs(v0), abs(v1)))


LEAVES = st.one_of(constants(), linears(), ramps(), sines(), steps(), triangles(),
                   smoothsteps())


@st.composite
def sums(draw: st.DrawFn, children: st.SearchStrategy[Case]) -> Case:
    cs = draw(st.lists(children, min_size=1, max_size=4))
    return Case(
        Sum([c.profile for c in cs]),
        sum(c.s1 for c in cs),
        sum(c.s2 for c in cs),
        min(c.h for c in cs),
        lambda t, m: any(c.near_kink(t, m) for c in cs),
        sum(c.m0 for c in cs),
    )


@st.composite
def piecewises(draw: st.DrawFn, children: st.SearchStrategy[Case]) -> Case:
    cs = draw(st.lists(children, min_size=1, max_size=4))
    starts = sorted(draw(st.sets(num(-8, 8), min_size=len(cs), max_size=len(cs))))
    assume(all(b - a > 1e-3 for a, b in zip(starts, starts[1:], strict=False)))
    starts_near = _kinks_at(*starts[1:])  # before the first start the first piece is used
    return Case(
        Piecewise(starts, [c.profile for c in cs]),
        max(c.s1 for c in cs),
        max(c.s2 for c in cs),
        min(c.h for c in cs),
        lambda t, m: starts_near(t, m) or any(c.near_kink(t, m) for c in cs),
        max(c.m0 for c in cs),
    )


@st.composite
def products(draw: st.DrawFn, children: st.SearchStrategy[Case]) -> Case:
    """Bounds by the product rule with m0 bounding each factor's |value|."""
    cs = draw(st.lists(children, min_size=1, max_size=3))
    m = [max(c.m0, 1e-300) for c in cs]

    def others(*skip: int) -> float:
        return math.prod(x for j, x in enumerate(m) if j not in skip)

    s1 = sum(c.s1 * others(i) for i, c in enumerate(cs))
    s2 = sum(c.s2 * others(i) for i, c in enumerate(cs)) + 2.0 * sum(
        cs[i].s1 * cs[k].s1 * others(i, k) for i in range(len(cs)) for k in range(i + 1, len(cs)))
    return Case(Product([c.profile for c in cs]), s1, s2, min(c.h for c in cs),
                lambda t, mg: any(c.near_kink(t, mg) for c in cs), math.prod(m))


ANY = st.recursive(
    LEAVES, lambda children: st.one_of(sums(children), piecewises(children)), max_leaves=6
)
TIMES = num(T_MIN, T_MAX)


def assert_derivatives(case: Case, t: float, rtol1: float = 1e-5, rtol2: float = 1e-4) -> None:
    """Compare d1 and d2 with central finite differences at t.

    The tolerance is a relative truncation part plus a bound on floating-point
    round-off (values up to ``mag``, and the rounding of ``t +- h`` and of
    ``t - t0`` with ``|t0| <= 10``).
    """
    p, h = case.profile, case.h
    fm, f0, fp = p.value(t - h), p.value(t), p.value(t + h)
    mag = max(abs(fm), abs(f0), abs(fp)) + case.m0 + case.s1 * (abs(t) + 10.0 + h)
    fd1 = (fp - fm) / (2 * h)
    fd2 = (fp - 2 * f0 + fm) / (h * h)
    tol1 = rtol1 * case.s1 + 16 * EPS * mag / h + 1e-300
    tol2 = rtol2 * case.s2 + 32 * EPS * mag / (h * h) + 1e-300
    assert abs(p.d1(t) - fd1) <= tol1, (p, t, p.d1(t), fd1, tol1)
    assert abs(p.d2(t) - fd2) <= tol2, (p, t, p.d2(t), fd2, tol2)
    # d2 is also the derivative of d1.
    gm, gp = p.d1(t - h), p.d1(t + h)
    mag1 = max(abs(gm), abs(gp)) + case.s1 + case.s2 * (abs(t) + 10.0 + h)
    fd21 = (gp - gm) / (2 * h)
    tol21 = rtol1 * case.s2 + 16 * EPS * mag1 / h + 1e-300
    assert abs(p.d2(t) - fd21) <= tol21, (p, t, p.d2(t), fd21, tol21)


# ---------------------------------------------------------------------------
# Derivatives against finite differences


@pytest.mark.parametrize(
    "strategy",
    [constants(), linears(), ramps(), sines(), steps(), triangles(), smoothsteps()],
    ids=["constant", "linear", "ramp", "sine", "step", "triangle", "smoothstep"],
)
@settings(max_examples=examples(300), deadline=None)
@given(data=st.data())
def test_leaf_derivatives_match_finite_differences(
    strategy: st.SearchStrategy[Case], data: st.DataObject
) -> None:
    case = data.draw(strategy)
    for t in data.draw(st.lists(TIMES, min_size=1, max_size=20)):
        if not case.near_kink(t, 3 * case.h):
            assert_derivatives(case, t)


@settings(max_examples=examples(300), deadline=None)
@given(case=st.one_of(sums(LEAVES), piecewises(LEAVES)), t=TIMES)
def test_sum_and_piecewise_derivatives_match_finite_differences(case: Case, t: float) -> None:
    assume(not case.near_kink(t, 3 * case.h))
    assert_derivatives(case, t)


@settings(max_examples=examples(300), deadline=None)
@given(case=products(st.one_of(LEAVES, sums(LEAVES))), t=TIMES)
def test_product_derivatives_match_finite_differences(case: Case, t: float) -> None:
    assume(not case.near_kink(t, 3 * case.h))
    assert_derivatives(case, t)
    p = case.profile
    assert p.eval(t) == (p.value(t), p.d1(t), p.d2(t))


def test_smoothstep_closed_form_and_c2_ends() -> None:
    """S(u) = 10u^3 - 15u^4 + 6u^5: S(1/2) = 1/2, S'(1/2) = 15/8, S''(1/2) = 0; value,
    slope and curvature continuous at both ends."""
    p = Smoothstep(0.3, 0.5, 2.0, 6.0)  # dv = 4, T = 0.2 s
    v, d1, d2 = p.eval(0.4)
    assert v == pytest.approx(4.0, abs=1e-14) and d1 == pytest.approx(1.875 * 4 / 0.2, rel=1e-14)
    assert d2 == pytest.approx(0.0, abs=1e-10)
    u = (3.0 - math.sqrt(3.0)) / 6.0  # the largest S''
    assert p.d2(0.3 + 0.2 * u) == pytest.approx(10 / math.sqrt(3) * 4 / 0.04, rel=1e-9)
    assert p.eval(0.3) == (2.0, 0.0, 0.0) and p.eval(0.5) == (6.0, 0.0, 0.0)
    assert p.eval(0.2999999) == (2.0, 0.0, 0.0)
    for t, end in ((0.3 + 1e-7, 2.0), (0.5 - 1e-7, 6.0)):
        v, d1, d2 = p.eval(t)
        assert abs(v - end) < 1e-12 and abs(d1) < 1e-8 and abs(d2) < 1e-2
    assert profile_from_config({"type": "smoothstep", "t0": 0.3, "t1": 0.5}, "x") == \
        Smoothstep(0.3, 0.5, 0.0, 1.0)  # v0 = 0, v1 = 1 by default


def test_product_rule_closed_form() -> None:
    """smoothstep(0.3, 0.5) x 0.05 sin(pi (t - 0.3)): 0 with its derivatives up to 0.3 s,
    the sine from 0.5 s; between, (f g)' = f' g + f g', (f g)'' = f'' g + 2 f' g' + f g''.
    (Scaling a circle about its start point this way overshoots the circle's speed: 0.26
    m/s against 0.157; the ramped sine below does not.)"""
    s_, c = Smoothstep(0.3, 0.5, 0.0, 1.0), Sine(0.05, 2.0, t0=0.3)
    p = Product([s_, c])
    assert p.eval(0.3) == (0.0, 0.0, 0.0) and p.eval(0.1) == (0.0, 0.0, 0.0)
    assert p.eval(0.7) == c.eval(0.7)
    t = 0.41
    (a, a1, a2), (b, b1, b2) = s_.eval(t), c.eval(t)
    v, d1, d2 = p.eval(t)
    assert (v, d1) == (a * b, a1 * b + a * b1)
    assert d2 == pytest.approx(a2 * b + 2 * a1 * b1 + a * b2, rel=1e-15)
    assert max(abs(p.d1(0.3 + k * 1e-4)) for k in range(2001)) == pytest.approx(
        0.26443, rel=1e-4)


def test_ramped_sines_trace_a_circle_from_rest() -> None:
    """wipe_any_arm's circle: x = -0.05 + 0.05 sin(phi + pi/2), y = 0.05 sin(phi) with
    ramp = 0.2 s from t0 = 0.3 s: on the circle at every t, speed r phi' = 0 at t0 rising
    monotonically to r omega = 0.05 pi m/s at 0.5 s, tangential acceleration at most
    1.875 r omega / T = 1.4726 m/s^2; after the ramp the plain sine delayed by T/2."""
    r, T = 0.05, 0.2
    x = Sine(r, 2.0, -r, 0.3, math.pi / 2, T)
    y = Sine(r, 2.0, 0.0, 0.3, 0.0, T)
    assert x.eval(0.1) == (0.0, 0.0, 0.0) and y.eval(0.1) == (0.0, 0.0, 0.0)
    ts = [0.3 + k * 1e-4 for k in range(4001)]
    speed, tang = [], []
    for t in ts:
        (xv, x1, x2), (yv, y1, y2) = x.eval(t), y.eval(t)
        assert math.hypot(xv + r, yv) == pytest.approx(r, abs=1e-15)
        v = math.hypot(x1, y1)
        speed.append(v)
        tang.append((x1 * x2 + y1 * y2) / v if v > 0 else 0.0)
    assert speed[0] == 0.0 and all(b >= a - 1e-15 for a, b in zip(speed, speed[1:], strict=False))
    assert speed[2000] == pytest.approx(r * math.pi, rel=1e-14)
    assert max(tang) == pytest.approx(1.875 * r * math.pi / T, rel=1e-4)
    plain = Sine(r, 2.0, 0.0, 0.3 + T / 2)
    for t in (0.5, 0.9, 2.7):
        assert y.eval(t) == pytest.approx(plain.eval(t), abs=1e-15)
    assert profile_from_config(y.to_config(), "y") == y
    assert "ramp" not in Sine(1.0, 1.0).to_config()


@settings(max_examples=examples(200), deadline=None)
@given(case=ANY, t=TIMES)
def test_nested_derivatives_match_finite_differences(case: Case, t: float) -> None:
    assume(not case.near_kink(t, 3 * case.h))
    assert_derivatives(case, t)


@settings(max_examples=examples(300), deadline=None)
@given(case=ANY, t=TIMES)
def test_eval_equals_value_d1_d2(case: Case, t: float) -> None:
    p = case.profile
    assert p.eval(t) == (p.value(t), p.d1(t), p.d2(t))
    assert all(isinstance(x, float) for x in p.eval(t))


def test_eval_exact_at_breakpoints() -> None:
    profiles: list[Profile] = [
        Ramp(1.0, 2.0, 3.0, 5.0),
        Step(1.0, 3.0, 5.0),
        Triangle(2.0, 4.0, 1.0, 1.0),
        Piecewise([0.0, 1.0, 2.0], [Constant(1.0), Linear(2.0), Sine(1.0, 1.0)]),
    ]
    for p in profiles:
        for t in (-1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 1.0 - 1e-15, 2.0 + 1e-15):
            assert p.eval(t) == (p.value(t), p.d1(t), p.d2(t))


# ---------------------------------------------------------------------------
# Exact values


def test_constant() -> None:
    c = Constant(25.0)
    assert c.eval(-3.0) == (25.0, 0.0, 0.0)
    assert c.eval(1e6) == (25.0, 0.0, 0.0)
    assert Constant(3).value(0.0) == 3.0
    assert isinstance(Constant(3).value(0.0), float)


def test_linear() -> None:
    p = Linear(618.0, 2.0, 0.5)
    assert p.value(0.5) == 2.0
    assert p.value(1.5) == 620.0
    assert p.eval(0.0) == (2.0 - 309.0, 618.0, 0.0)
    assert Linear(3.0).value(2.0) == 6.0


def test_ramp() -> None:
    p = Ramp(1.0, 3.0, 10.0, 20.0)
    assert p.eval(0.0) == (10.0, 0.0, 0.0)
    assert p.eval(1.0) == (10.0, 5.0, 0.0)
    assert p.eval(2.0) == (15.0, 5.0, 0.0)
    assert p.eval(3.0) == (20.0, 0.0, 0.0)  # exactly v1 at the end, derivative from the right
    assert p.eval(9.0) == (20.0, 0.0, 0.0)
    # the end value is exact even when the slope does not divide evenly
    q = Ramp(0.1, 0.7, 0.3, 1.0 / 3.0)
    assert q.value(0.7) == 1.0 / 3.0
    assert q.value(0.1) == 0.3


def test_sine_quarter_and_half_period() -> None:
    a, period, offset, t0 = 10.0, 0.5, 25.0, 0.0833
    w = 2 * math.pi / period
    p = Sine(a, period, offset, t0)
    assert p.value(t0) == pytest.approx(offset, abs=1e-12)
    assert p.d1(t0) == pytest.approx(a * w, rel=1e-12)
    v, d1, d2 = p.eval(t0 + period / 4)
    assert v == pytest.approx(offset + a, rel=1e-12)
    assert d1 == pytest.approx(0.0, abs=1e-9)
    assert d2 == pytest.approx(-a * w * w, rel=1e-12)
    assert p.value(t0 + period / 2) == pytest.approx(offset, abs=1e-12)
    assert p.value(t0 + 3 * period / 4) == pytest.approx(offset - a, rel=1e-12)
    # phase in radians: a quarter-period phase turns sin into cos
    q = Sine(2.0, 1.0, phase=math.pi / 2)
    assert q.value(0.0) == pytest.approx(2.0, rel=1e-15)
    assert q.value(0.25) == pytest.approx(0.0, abs=1e-12)


def test_step() -> None:
    p = Step(1.0, 3.0, 7.0)
    assert p.eval(0.999) == (3.0, 0.0, 0.0)
    assert p.eval(1.0) == (7.0, 0.0, 0.0)
    assert p.eval(2.0) == (7.0, 0.0, 0.0)


def test_triangle_key_points() -> None:
    a, period, offset, t0 = 2.0, 4.0, 1.0, 1.0
    p = Triangle(a, period, offset, t0)
    rate = 4 * a / period
    assert p.eval(t0) == (offset, rate, 0.0)  # zero crossing, rising
    assert p.eval(t0 + 0.5) == (offset + 1.0, rate, 0.0)
    assert p.value(t0 + period / 4) == offset + a  # peak
    assert p.d1(t0 + period / 4) == -rate  # derivative from the right at the peak
    assert p.eval(t0 + period / 2) == (offset, -rate, 0.0)
    assert p.value(t0 + 3 * period / 4) == offset - a  # trough
    assert p.d1(t0 + 3 * period / 4) == rate
    assert p.value(t0 + period) == offset
    assert p.value(t0 - period / 4) == offset - a  # periodic backwards in time
    assert p.value(t0 - 10 * period + period / 4) == pytest.approx(offset + a, rel=1e-12)
    # a time just below t0 must not round the phase to 1.0 and jump
    assert p.value(t0 - 1e-17) == pytest.approx(offset, abs=1e-12)
    assert p.d1(t0 - 1e-17) == rate


def test_piecewise_selection_and_absolute_time() -> None:
    p = Piecewise([1.0, 2.0], [Constant(5.0), Linear(1.0)])
    assert p.value(-100.0) == 5.0  # before the first start: the first piece
    assert p.value(1.5) == 5.0
    assert p.eval(2.0) == (2.0, 1.0, 0.0)  # the piece starting at 2.0, at absolute t = 2.0
    assert p.value(3.0) == 3.0


def test_sum() -> None:
    p = Sum([Constant(1.0), Linear(2.0), Sine(3.0, 1.0)])
    v, d1, d2 = p.eval(0.25)
    assert v == pytest.approx(1.0 + 0.5 + 3.0, rel=1e-15)
    assert d1 == pytest.approx(2.0, abs=1e-12)
    assert d2 == pytest.approx(-3.0 * (2 * math.pi) ** 2, rel=1e-12)


PAPER_CASE_1 = """
[force.x.desired]
type = "piecewise"
segments = [
  { start = 0.0, profile = 0.0 },
  { start = 0.0833, profile = { type = "linear", slope = 618.0, t0 = 0.0833 } },
  { start = 0.13333, profile = { type = "sine", offset = 25.0, amplitude = 10.0, period = 0.5, t0 = 0.0833 } },
]
"""  # noqa: E501


def paper_fd() -> Profile:
    doc = tomllib.loads(PAPER_CASE_1)
    return profile_from_config(doc["force"]["x"]["desired"], "force.x.desired")


def test_paper_case_1_desired_force() -> None:
    fd = paper_fd()
    assert fd == Piecewise(
        [0.0, 0.0833, 0.13333],
        [Constant(0.0), Linear(618.0, 0.0, 0.0833), Sine(10.0, 0.5, 25.0, 0.0833)],
    )
    assert fd.eval(0.0) == (0.0, 0.0, 0.0)
    assert fd.eval(0.05) == (0.0, 0.0, 0.0)
    v, d1, d2 = fd.eval(0.1)
    assert v == pytest.approx(618.0 * (0.1 - 0.0833), rel=1e-12)
    assert (d1, d2) == (618.0, 0.0)
    w = 2 * math.pi / 0.5
    arg = w * (0.2 - 0.0833)
    v, d1, d2 = fd.eval(0.2)
    assert v == pytest.approx(25.0 + 10.0 * math.sin(arg), rel=1e-12)
    assert v == pytest.approx(34.9457, abs=1e-4)
    assert d1 == pytest.approx(10.0 * w * math.cos(arg), rel=1e-12)
    assert d2 == pytest.approx(-10.0 * w * w * math.sin(arg), rel=1e-12)
    # the ramp and the sine almost meet at the switch (the paper's profile is continuous)
    assert fd.value(0.13333 - 1e-12) == pytest.approx(fd.value(0.13333), abs=0.05)


# ---------------------------------------------------------------------------
# to_config round trip


def toml_inline(x: Any) -> str:
    """A minimal TOML inline-value writer for the forms to_config produces."""
    if isinstance(x, bool):
        raise TypeError("no booleans in profile configs")
    if isinstance(x, float):
        assert math.isfinite(x)
        return repr(x)
    if isinstance(x, str):
        return '"' + x + '"'
    if isinstance(x, list):
        return "[" + ", ".join(toml_inline(v) for v in x) + "]"
    if isinstance(x, dict):
        assert all(isinstance(k, str) for k in x)
        return "{" + ", ".join(f"{k} = {toml_inline(v)}" for k, v in x.items()) + "}"
    raise TypeError(f"not TOML-serialisable here: {type(x).__name__}")


@settings(max_examples=examples(300), deadline=None)
@given(case=ANY)
def test_to_config_round_trip(case: Case) -> None:
    p = case.profile
    cfg = p.to_config()
    assert profile_from_config(cfg, "p") == p
    # through actual TOML text too
    back = tomllib.loads(f"p = {toml_inline(cfg)}\n")["p"]
    q = profile_from_config(back, "p")
    assert q == p
    assert hash(q) == hash(p)
    assert q.eval(0.3) == p.eval(0.3)


def test_to_config_forms() -> None:
    assert Constant(2.0).to_config() == 2.0
    assert Sine(1.0, 2.0).to_config() == {
        "type": "sine",
        "amplitude": 1.0,
        "period": 2.0,
        "offset": 0.0,
        "t0": 0.0,
        "phase": 0.0,
    }
    fd = paper_fd()
    assert profile_from_config(fd.to_config(), "x") == fd
    assert fd.to_config()["segments"][0] == {"start": 0.0, "profile": 0.0}


def test_constant_table_form_and_integers() -> None:
    assert profile_from_config({"type": "constant", "value": 3}, "p") == Constant(3.0)
    assert profile_from_config(25, "p") == Constant(25.0)
    assert profile_from_config({"type": "sine", "amplitude": 1, "period": 2}, "p") == Sine(1, 2)


def test_equality_and_repr() -> None:
    assert Sine(1.0, 2.0) == Sine(1.0, 2.0, 0.0, 0.0, 0.0)
    assert Sine(1.0, 2.0) != Sine(1.0, 2.0, phase=0.1)
    assert Constant(1.0) != Linear(0.0, 1.0)
    assert Triangle(1.0, 2.0) != Sine(1.0, 2.0)
    assert repr(Constant(1.5)) == "Constant(1.5)"
    assert repr(Ramp(0.0, 1.0, 2.0, 3.0)) == "Ramp(t0=0.0, t1=1.0, v0=2.0, v1=3.0)"
    assert len({Sine(1.0, 2.0), Sine(1.0, 2.0), Constant(1.0)}) == 2


@pytest.mark.parametrize(
    "p",
    [
        Constant(1.0),
        Linear(1.0),
        Ramp(0.0, 1.0, 0.0, 1.0),
        Sine(1.0, 1.0),
        Step(0.0, 0.0, 1.0),
        Triangle(1.0, 1.0),
        Piecewise([0.0], [Constant(1.0)]),
        Sum([Constant(1.0)]),
        Smoothstep(0.0, 1.0, 0.0, 1.0),
        Product([Constant(1.0)]),
    ],
    ids=lambda p: type(p).__name__,
)
def test_slots_no_instance_dict(p: Profile) -> None:
    assert not hasattr(p, "__dict__")


# ---------------------------------------------------------------------------
# Errors from profile_from_config: each names the full key path


def config_error(obj: Any, path: str = "environment.x.stiffness") -> ConfigError:
    with pytest.raises(ConfigError) as info:
        profile_from_config(obj, path)
    err = info.value
    assert f"'{err.path}'" in str(err)
    return err


def test_unknown_key_suggests_and_lists_allowed() -> None:
    err = config_error({"type": "sine", "amplitud": 1.0, "period": 1.0})
    assert err.path == "environment.x.stiffness.amplitud"
    assert "did you mean 'amplitude'" in str(err)
    for key in ("amplitude", "period", "offset", "t0", "phase"):
        assert key in err.message


def test_unknown_type_lists_types() -> None:
    err = config_error({"type": "sinus", "amplitude": 1.0, "period": 1.0})
    assert err.path == "environment.x.stiffness.type"
    assert "'sinus'" in err.message
    assert "did you mean 'sine'" in err.message
    for kind in PROFILE_TYPES:
        assert kind in err.message


def test_missing_type_lists_types() -> None:
    err = config_error({"amplitude": 1.0, "period": 1.0})
    assert err.path == "environment.x.stiffness.type"
    assert "missing" in err.message
    for kind in PROFILE_TYPES:
        assert kind in err.message


def test_type_not_a_string() -> None:
    err = config_error({"type": 3})
    assert err.path == "environment.x.stiffness.type"
    assert "expected a string" in err.message


@pytest.mark.parametrize(
    ("obj", "key"),
    [
        ({"type": "constant"}, "value"),
        ({"type": "linear"}, "slope"),
        ({"type": "ramp", "t0": 0.0, "t1": 1.0, "v0": 0.0}, "v1"),
        ({"type": "sine", "amplitude": 1.0}, "period"),
        ({"type": "sine", "period": 1.0}, "amplitude"),
        ({"type": "step", "t0": 0.0, "before": 1.0}, "after"),
        ({"type": "triangle", "amplitude": 1.0}, "period"),
        ({"type": "piecewise"}, "segments"),
        ({"type": "sum"}, "terms"),
    ],
)
def test_missing_key(obj: dict[str, Any], key: str) -> None:
    err = config_error(obj, "force.x.desired")
    assert err.path == f"force.x.desired.{key}"
    assert "missing required key" in err.message


@pytest.mark.parametrize("kind", ["sine", "triangle"])
@pytest.mark.parametrize("period", [0.0, -1.0, 0])
def test_non_positive_period(kind: str, period: float) -> None:
    err = config_error({"type": kind, "amplitude": 1.0, "period": period})
    assert err.path == "environment.x.stiffness.period"
    assert "> 0" in err.message
    assert repr(period) in err.message


@pytest.mark.parametrize("t1", [1.0, 0.5])
def test_ramp_end_not_after_start(t1: float) -> None:
    err = config_error({"type": "ramp", "t0": 1.0, "t1": t1, "v0": 0.0, "v1": 1.0}, "ramp")
    assert err.path == "ramp.t1"
    assert "> t0" in err.message


@pytest.mark.parametrize("second", [0.0, -1.0])
def test_non_increasing_starts(second: float) -> None:
    obj = {
        "type": "piecewise",
        "segments": [
            {"start": 0.0, "profile": 1.0},
            {"start": second, "profile": 2.0},
        ],
    }
    err = config_error(obj, "force.x.desired")
    assert err.path == "force.x.desired.segments[1].start"
    assert "strictly increasing" in err.message


@pytest.mark.parametrize(
    ("obj", "path", "text"),
    [
        ({"type": "sine", "amplitude": "10", "period": 1.0}, "p.amplitude", "expected a number"),
        ({"type": "sine", "amplitude": True, "period": 1.0}, "p.amplitude", "expected a number"),
        ({"type": "linear", "slope": math.inf}, "p.slope", "finite"),
        ({"type": "step", "t0": math.nan, "before": 0, "after": 1}, "p.t0", "finite"),
        ("25", "p", "expected a number or a profile table"),
        (True, "p", "expected a number or a profile table"),
        ([1.0], "p", "expected a number or a profile table"),
        (math.inf, "p", "finite"),
        ({"type": "piecewise", "segments": {"start": 0.0}}, "p.segments", "array"),
        ({"type": "piecewise", "segments": []}, "p.segments", "non-empty"),
        ({"type": "piecewise", "segments": [1.0]}, "p.segments[0]", "expected a table"),
        ({"type": "piecewise", "segments": [{"start": 0.0}]}, "p.segments[0].profile", "missing"),
        ({"type": "piecewise", "segments": [{"profile": 1.0}]}, "p.segments[0].start", "missing"),
        (
            {"type": "piecewise", "segments": [{"start": "0", "profile": 1.0}]},
            "p.segments[0].start",
            "expected a number",
        ),
        (
            {"type": "piecewise", "segments": [{"start": 0.0, "profile": 1.0, "end": 2.0}]},
            "p.segments[0].end",
            "unknown key",
        ),
        ({"type": "sum", "terms": 1.0}, "p.terms", "array"),
        ({"type": "sum", "terms": []}, "p.terms", "non-empty"),
        ({"type": "sum", "terms": [1.0, "x"]}, "p.terms[1]", "expected a number or a profile"),
    ],
)
def test_wrong_value_types(obj: Any, path: str, text: str) -> None:
    err = config_error(obj, "p")
    assert err.path == path
    assert text in err.message


def test_nested_errors_name_the_full_path() -> None:
    obj = {
        "type": "piecewise",
        "segments": [
            {"start": 0.0, "profile": 0.0},
            {
                "start": 1.0,
                "profile": {
                    "type": "sum",
                    "terms": [5.0, {"type": "triangle", "amplitud": 1.0, "period": 1.0}],
                },
            },
        ],
    }
    err = config_error(obj, "force.x.desired")
    assert err.path == "force.x.desired.segments[1].profile.terms[1].amplitud"
    assert "did you mean 'amplitude'" in err.message


def test_nested_period_error_in_paper_form() -> None:
    doc = tomllib.loads(PAPER_CASE_1.replace("period = 0.5", "period = -0.5"))
    err = config_error(doc["force"]["x"]["desired"], "force.x.desired")
    assert err.path == "force.x.desired.segments[2].profile.period"


# ---------------------------------------------------------------------------
# Constructor errors (programmatic use)


@pytest.mark.parametrize(
    ("make", "text"),
    [
        (lambda: Constant(math.nan), "finite"),
        (lambda: Constant("1"), "number"),
        (lambda: Linear(1.0, t0=math.inf), "t0"),
        (lambda: Ramp(1.0, 1.0, 0.0, 1.0), "t1"),
        (lambda: Sine(1.0, 0.0), "period"),
        (lambda: Sine(1.0, -2.0), "period"),
        (lambda: Triangle(1.0, 0.0), "period"),
        (lambda: Step(0.0, True, 1.0), "before"),
        (lambda: Piecewise([], []), "at least one"),
        (lambda: Piecewise([0.0, 0.0], [Constant(1.0), Constant(2.0)]), "increasing"),
        (lambda: Piecewise([1.0, 0.0], [Constant(1.0), Constant(2.0)]), "increasing"),
        (lambda: Piecewise([0.0], [Constant(1.0), Constant(2.0)]), "pieces"),
        (lambda: Piecewise([0.0], [1.0]), "Profile"),
        (lambda: Sum([]), "at least one"),
        (lambda: Sum([Constant(1.0), 2.0]), "Profile"),
    ],
)
def test_constructor_errors(make: Callable[[], Profile], text: str) -> None:
    with pytest.raises(ValueError, match=text):
        make()


# ---------------------------------------------------------------------------
# The examples in docs/profiles.md


def test_docs_examples_parse() -> None:
    doc = Path(__file__).resolve().parents[1] / "docs" / "profiles.md"
    blocks = re.findall(r"```toml\n(.*?)```", doc.read_text(), re.S)
    assert len(blocks) >= 8
    count = 0

    def walk(table: dict[str, Any], path: str) -> None:
        nonlocal count
        for key, v in table.items():
            p = f"{path}.{key}" if path else key
            if isinstance(v, dict) and "type" not in v:
                walk(v, p)
            else:
                profile_from_config(v, p)
                count += 1

    for block in blocks:
        walk(tomllib.loads(block), "")
    assert count == len(blocks)
    assert profile_from_config(tomllib.loads(blocks[0])["stiffness"], "s") == Constant(5000.0)
