"""The kernels (fatimp_nd.kernels) piece by piece, against independent references:
Pinocchio (frames, log3, Jlog3), numpy/LAPACK (inverses, determinants, eigenvalues,
Cholesky), finite differences (the log-map Jacobian's derivative), closed forms (the
contact force, the sensor chain, every profile type's program), and,
for the classes that run on the kernels (TaskController, the contact references, the
sensor), the same object stepped on its own workspace against the run's workspace (the
packers and the state they carry). That the switched classes give today's numbers is
``benchmarks/trajectory_regression.py check`` against a recording made on main.

The kernels run here as plain Python (``jit.python_kernels()``: the same source with
compilation off), so no test waits for numba; ``test_compiled_path.py`` checks that the
compiled kernels give the same numbers. Tolerances: bit equality where the arithmetic
is the same operation for operation; ~1e-12 (relative) where only the summation order
or the algorithm of a factorisation differs (BLAS, LAPACK, Pinocchio's Cholesky).
"""

import math

import numpy as np
import pinocchio as pin
import pytest

from fatimp_nd import config, controllers, profiles
from fatimp_nd.build import build
from fatimp_nd.compare import configure
from fatimp_nd.compiled import CompiledRun
from fatimp_nd.kernels import jit
from fatimp_nd.kernels import slots as s
from fatimp_nd.kernels.control import KIND_IDS

from conftest import CONFIGS, slow_except

K = jit.python_kernels()
RNG = np.random.default_rng(7)


def _exp(name, kind=None, **sections):
    exp = config.load(CONFIGS / name)
    if kind is not None:
        exp = config.from_dict(configure(exp.raw, kind), source=exp.source)
    return exp


def _packed(exp, **kw):
    """A CompiledRun on the Python kernels (numpy workspace) and its parts."""
    return CompiledRun(exp, python=True, lists=False, check_views=False,
                       notice=lambda m: None, **kw)


def _random_state(model, rng=RNG):
    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -np.pi)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, np.pi)
    q = lo + (hi - lo) * rng.random(model.nq)
    return q, rng.standard_normal(model.nv)


def _close(a, b, rel=1e-12):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(1.0, float(np.max(np.abs(b))) if b.size else 1.0)
    # numpy.testing's per-call cost only when the plain check fails (NaN, shapes): it decides
    if a.shape != b.shape or not np.all(np.abs(a - b) <= rel * scale):
        np.testing.assert_allclose(a, b, rtol=0, atol=rel * scale)


def _equal(a, b):
    """numpy.testing.assert_array_equal, its per-call cost only when the arrays differ."""
    if not np.array_equal(a, b):
        np.testing.assert_array_equal(a, b)


ROBOTS = ["finger_case1.toml", "panda_wipe.toml", "ur5_polish.toml"]


# ------------------------------------------------------------------ frame and task map
@pytest.mark.parametrize("name", ROBOTS)
def test_frame_from_data_views_equals_pinocchio(name):
    cr = _packed(_exp(name))
    model, data, fid, lay = cr.cmodel, cr.cdata, cr.cfid, cr.lay
    nv = model.nv
    for _ in range(50):
        q, v = _random_state(model)
        pin.computeAllTerms(model, data, q, v)
        K.sim.frame_only(cr.w, cr.iw)
        pin.updateFramePlacement(model, data, fid)
        J6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED).reshape(6, nv)
        np.testing.assert_array_equal(lay.view("J6").reshape(6, nv), J6)
        np.testing.assert_array_equal(lay.view("J6P").reshape(6, nv), J6)
        vel = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector
        _close(lay.view("VEL6"), vel, 1e-15)
        _close(lay.view("ACC6"), acc, 1e-14)
        oMf = data.oMf[fid]
        _close(lay.view("RF")[:9], np.asarray(oMf.rotation).ravel(order="F"), 1e-15)
        _close(lay.view("RF")[9:], oMf.translation, 1e-15)


def _rotations():
    axes = RNG.standard_normal((40, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    angles = np.concatenate([np.logspace(-9, 0, 20) * np.pi,
                             np.pi - np.logspace(-9, -1, 15), [np.pi, 0.0, 1e-12]])
    for i, th in enumerate(angles):
        yield pin.exp3(axes[i % 40] * th)
    for _ in range(30):  # products of rotations: not exactly orthonormal
        yield pin.exp3(RNG.standard_normal(3)) @ pin.exp3(RNG.standard_normal(3))


def test_log3_equals_pinocchio_from_zero_to_pi():
    w = np.zeros(12)
    worst = 0.0
    for R in _rotations():
        w[:9] = np.asarray(R).ravel(order="F")
        K.frame.log3(w, 0, 9)
        ref = pin.log3(R)
        worst = max(worst, float(np.max(np.abs(w[9:12] - ref))))
    assert worst <= 2e-14


def test_log3_singular_branch_near_pi_is_exercised_and_equal():
    prec = np.finfo(float).eps ** (1 / 3)
    w = np.zeros(12)
    n = 0
    for ax in np.eye(3).tolist() + RNG.standard_normal((10, 3)).tolist():
        ax = np.array(ax) / np.linalg.norm(ax)
        for d in (0.0, 1e-9, 1e-7, 1e-6):
            R = pin.exp3(ax * (np.pi - d))
            if (np.trace(R) - 1) / 2 < -1 + prec:
                n += 1
            w[:9] = np.asarray(R).ravel(order="F")
            K.frame.log3(w, 0, 9)
            r, ref = w[9:12], pin.log3(R)
            # at pi, r and -r are the same rotation; Pinocchio's sign convention is followed
            assert np.max(np.abs(r - ref)) <= 1e-9, (ax, d, r, ref)
    assert n >= 10


def _log_jac(r, om):
    w = np.zeros(24)
    w[:3], w[3:6] = r, om
    K.frame.log_jacobian(w, 0, 3, 6, 15)
    return w[6:15].reshape(3, 3).copy(), w[15:18].copy()


def test_log_jacobian_is_pinocchio_jlog3_and_its_derivative_finite_differences():
    """T = Jl^-1(r) = Jlog3(exp3(r))^T (rdot = T omega for R' = [omega] R), and
    dJw = (d/dt Jl^-1(r)) omega along r(t) = log3(exp3(omega t) exp3(r)), by central
    differences (h = 1e-5: truncation ~1e-10, rounding ~1e-11).
    """
    n = 0
    for scale in (1e-5, 1e-3, 0.1, 1.0, 2.5):
        for _ in range(10):
            r = RNG.standard_normal(3) * scale
            if np.linalg.norm(r) > 3.0:
                continue
            om = RNG.standard_normal(3)
            T, dJw = _log_jac(r, om)
            # Pinocchio's Jlog3 switches to a shorter series below th ~ 1e-2 (~4e-11 off
            # at th = 1e-3, where the kernel's series matches the differences to 1e-13)
            _close(T, pin.Jlog3(pin.exp3(r)).T, 1e-9)
            h = 1e-5
            for j, e in enumerate(np.eye(3)):  # column by column: exact to the differences
                rp = pin.log3(pin.exp3(e * h) @ pin.exp3(r))
                rm = pin.log3(pin.exp3(-e * h) @ pin.exp3(r))
                _close(T[:, j], (rp - rm) / (2 * h), 1e-9)
            rp = pin.log3(pin.exp3(om * h) @ pin.exp3(r))
            rm = pin.log3(pin.exp3(-om * h) @ pin.exp3(r))
            fd = (_log_jac(rp, om)[0] - _log_jac(rm, om)[0]) @ om / (2 * h)
            _close(dJw, fd, 1e-7)
            n += 1
    assert n >= 40


@pytest.mark.parametrize("name", ROBOTS)
def test_task_map_equals_pinocchio_and_plant_contact_equals_environment(name):
    """x = S [p; log3(R R_ref^T)], J = S blockdiag(I, Jlog3^T) J6 (LWA), xdot = J v, for
    the controller's and the plant's roles; FTRUE, XE, KE: the spring-damper's closed form.
    """
    exp = _exp(name)
    cr = _packed(exp)
    cts = cr.ctrl.ts
    model, data, fid, lay = cr.cmodel, cr.cdata, cr.cfid, cr.lay
    nv = model.nv
    q0, v0 = cr.parts.q0, cr.parts.v0
    env = cr.parts.environment
    S = cts.S
    rr = lay.view("R_REF")
    for k in range(40):
        q, v = (q0, v0) if k == 0 else _random_state(model)
        q = q0 + 0.3 * (q - q0) if k else q  # near the start: log3 away from pi
        lay.view("V")[:] = v
        pin.computeAllTerms(model, data, q, v)
        K.control.ctrl_task(cr.w, cr.iw)
        K.plant.plant_contact(cr.w, cr.iw, 0.01 * k)
        pin.updateFramePlacement(model, data, fid)
        oMf = data.oMf[fid]
        J6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED).reshape(6, nv)
        for pre, o in (("C", 0), ("P", 9)):
            T = np.eye(6)
            x6 = np.zeros(6)
            x6[:3] = oMf.translation
            if cts.has_rotation:
                Rref = rr[o:o + 9].reshape(3, 3, order="F")
                Rr = oMf.rotation @ Rref.T
                x6[3:] = pin.log3(Rr)
                T[3:, 3:] = pin.Jlog3(Rr).T
            J = S @ T @ J6
            _close(lay.view(pre + "X"), S @ x6, 1e-12)
            _close(lay.view(pre + "J").reshape(cts.m, nv), J, 1e-12)
            _close(lay.view(pre + "XDOT"), J @ v, 1e-12)
            _close(lay.view(pre + "POS"), oMf.translation, 1e-15)
        # the unilateral spring-damper (eq. 8) in closed form, x_e, k_e from Profile.eval
        px, pxd = lay.view("PX"), lay.view("PXDOT")
        for srf in env.surfaces:
            i = srf.axis
            xe, xe_d, _ = srf.position.eval(0.01 * k)
            ke = srf.stiffness.value(0.01 * k)
            pen = px[i] - xe
            want = max(0.0, ke * pen + srf.damping * (pxd[i] - xe_d)) if pen > 0 else 0.0
            assert lay.view("FTRUE")[i] == pytest.approx(want, rel=1e-14, abs=1e-300)
            assert (lay.view("XE")[i], lay.view("KE")[i]) == (xe, ke)


# ------------------------------------------------------------------ linear algebra
def _spd(n, cond=10.0):
    Q, _ = np.linalg.qr(RNG.standard_normal((n, n)))
    e = np.logspace(0, math.log10(cond), n)
    return (Q * e) @ Q.T


@pytest.mark.parametrize("n", [1, 2, 3, 6, 7, 12, 32])
def test_cholesky_solve_and_inverse(n):
    A = _spd(n, 1e4)
    b = RNG.standard_normal(n)
    w = np.zeros(5 * n * n + 2 * n + 8)
    A_o, L_o, b_o, inv_o, tmp_o = 0, n * n, 2 * n * n, 2 * n * n + n, 3 * n * n + n
    w[A_o:A_o + n * n] = A.ravel()
    assert K.linalg.cholesky(w, w, A_o, n, L_o)
    L = w[L_o:L_o + n * n].reshape(n, n)
    _close(L, np.linalg.cholesky(A), 1e-11)
    w[b_o:b_o + n] = b
    K.linalg.chol_solve(w, L_o, n, b_o)
    np.testing.assert_allclose(w[b_o:b_o + n], np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)
    assert K.linalg.chol_inverse(w, A_o, n, L_o, inv_o, tmp_o)
    np.testing.assert_allclose(w[inv_o:inv_o + n * n].reshape(n, n), np.linalg.inv(A),
                               rtol=1e-10, atol=1e-12)
    G = RNG.standard_normal((n, n))  # general (not symmetric): LU with pivoting
    w[A_o:A_o + n * n] = G.ravel()
    assert K.linalg.lu_inverse(w, A_o, n, L_o, inv_o, tmp_o)
    _close(w[inv_o:inv_o + n * n].reshape(n, n) @ G, np.eye(n), 1e-10)
    w[A_o:A_o + n * n] = 0.0
    assert not K.linalg.lu_inverse(w, A_o, n, L_o, inv_o, tmp_o)
    # F-order data.M: the factor reads only one triangle
    w[A_o:A_o + n * n] = np.triu(A).ravel(order="F")
    assert K.linalg.cholesky(w, w, A_o, n, L_o)
    _close(w[L_o:L_o + n * n].reshape(n, n), np.linalg.cholesky(A), 1e-11)
    w[A_o:A_o + n * n] = (-A).ravel()
    assert not K.linalg.cholesky(w, w, A_o, n, L_o)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_small_inverse_and_determinant_against_lapack(n):
    for _ in range(100):
        A = _spd(n, 10.0) if n > 1 else RNG.standard_normal((1, 1))
        A = A + 0.3 * RNG.standard_normal((n, n))  # not symmetric either
        w = np.zeros(2 * n * n)
        w[:n * n] = A.ravel()
        K.linalg.inv_small(w, 0, n, n * n)
        Ai = w[n * n:].reshape(n, n)
        cond = np.linalg.cond(A)
        _close(Ai, np.linalg.inv(A), 1e-14 * cond * cond)
        _close(Ai @ A, np.eye(n), 1e-14 * cond)
        if n > 1:
            d = K.linalg.det_small(w, 0, n)
            assert d == pytest.approx(np.linalg.det(A), rel=1e-13 * cond, abs=1e-15)


@pytest.mark.parametrize("n", [2, 3, 6, 12])
def test_jacobi_eigh_against_numpy(n):
    for cond in (1.0, 1e3, 1e12):
        A = _spd(n, cond)
        if cond == 1.0:  # a double eigenvalue
            A = _spd(n, 10.0)
            e, U = np.linalg.eigh(A)
            e[1] = e[0]
            A = (U * e) @ U.T
        w = np.zeros(4 * n * n + n)
        w[:n * n] = A.ravel()
        K.linalg.jacobi_eigh(w, 0, n, n * n, 2 * n * n, 2 * n * n + n)
        V = w[n * n:2 * n * n].reshape(n, n)
        E = w[2 * n * n:2 * n * n + n]
        ref = np.linalg.eigvalsh(A)
        np.testing.assert_allclose(E, ref, rtol=0, atol=1e-13 * ref[-1])
        _close(V.T @ V, np.eye(n), 1e-13)
        _close((V * E) @ V.T, A, 1e-13)


def _lambda_oracle(A, cond_max, damping):
    """Lambda of the guard by numpy: (A^-1, False) if cond(A) <= cond_max, else the
    damped inverse U diag(s / (s^2 + rho^2)) U^T, rho^2 = damping s_max^2 (and True).
    For m >= 4 the guard first accepts A^-1 when 0 < tr(A) tr(A^-1) <= cond_max (a bound
    of cond_2 for SPD A; an indefinite A can pass it, as it did before the kernels).
    """
    m = A.shape[0]
    if m >= 4:
        try:
            Ai = np.linalg.inv(A)
            if 0.0 < np.trace(A) * np.trace(Ai) <= cond_max:
                return Ai, False, math.nan
        except np.linalg.LinAlgError:
            pass
    s_, U = np.linalg.eigh(A)
    smax = s_[-1] if s_[-1] > 0.0 else 1.0
    cond = smax / s_[0] if s_[0] > 0.0 else math.inf
    if cond > cond_max:
        return (U * (s_ / (s_ * s_ + damping * smax * smax))) @ U.T, True, cond
    return np.linalg.inv(A), False, cond


@pytest.mark.parametrize("m", [1, 2, 3, 4, 6])
def test_lambda_guard_and_damping_against_numpy(m):
    cr = _packed(_exp("panda_wipe.toml"))  # blocks sized for m <= 6
    w, iw, lay = cr.w, cr.iw, cr.lay
    cond_max, damping = 1e6, 1e-4
    sc = lay.off["SC"]
    w[sc + s.S_DETR], w[sc + s.S_CONDMAX] = m**m / cond_max, cond_max
    w[sc + s.S_SDAMPING], w[sc + s.S_MAXCOND] = damping, 1.0
    iw[s.DAMPED] = 0
    n_damped, worst_damped = 0, 1.0
    for cond in (1.0, 10.0, 1e3, 1e5, 1e7, 1e10, 0.0, -1.0):
        if cond > 0.0:
            A = _spd(m, cond) * 10.0 ** RNG.uniform(-3, 2)
        else:  # singular (Lambda^-1 = 0) or indefinite: damped, never NaN
            A = np.full((m, m), cond) if m == 1 else cond * np.eye(m)
        lay.view("LINV")[:m * m] = A.ravel()
        K.control.lambda_(w, iw, m)
        got = lay.view("LAM")[:m * m].reshape(m, m)
        ref, damped, c = _lambda_oracle(A, cond_max, damping)
        n_damped += damped
        if damped and math.isfinite(c):
            worst_damped = max(worst_damped, c)
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
        assert iw[s.DAMPED] == n_damped
        assert np.isfinite(got).all()
    # the largest condition met is recorded where an eigen-decomposition ran (at least
    # every damped case); the smallest eigenvalue is known to eps * cond
    assert w[sc + s.S_MAXCOND] >= worst_damped * (1 - 1e-6)
    assert n_damped >= 1


# ------------------------------------------------------------------ profiles
def _examples():
    """At least one profile of every type in PROFILE_TYPES, and nestings of them."""
    P = profiles
    ex = {
        "constant": [P.Constant(3.5), P.Constant(-0.0)],
        "linear": [P.Linear(618.0, t0=0.0833), P.Linear(-0.06, 0.015)],
        "ramp": [P.Ramp(0.1, 0.2, 0.0, 20.0), P.Ramp(-1.0, 1e-3, 5.0, -5.0)],
        "sine": [P.Sine(10.0, 0.5, 25.0, 0.0833), P.Sine(0.004, 2 / 3, 0.0375, 0.0833, 1.3),
                 P.Sine(0.05, 2.0, -0.05, 0.3, 1.5707963267948966, 0.2)],
        "step": [P.Step(0.3, 1.0, 2.0)],
        "triangle": [P.Triangle(0.002, 0.4, 0.04, 0.1), P.Triangle(1.0, 1.0, 0.0, -0.25)],
    }
    ex["piecewise"] = [
        P.Piecewise([0.0, 0.0833, 0.13333], [P.Constant(0.0), ex["linear"][0], ex["sine"][0]]),
        P.Piecewise([0.5], [ex["triangle"][0]]),
    ]
    ex["sum"] = [P.Sum([P.Constant(0.256871), P.Sine(0.05, 2.0, t0=0.3, phase=1.57)]),
                 P.Sum([ex["piecewise"][0], P.Sum([ex["ramp"][0], ex["triangle"][1]]),
                        P.Piecewise([0.0, 0.2], [P.Sum([ex["step"][0], ex["sine"][1]]),
                                                 ex["constant"][0]])])]
    ex["smoothstep"] = [P.Smoothstep(0.3, 0.6, 0.0, 1.0), P.Smoothstep(-0.2, 0.35, 2.0, -3.5)]
    ex["product"] = [P.Product([ex["smoothstep"][0], ex["sum"][0]]),
                     P.Product([ex["sine"][1], P.Sum([ex["ramp"][0], ex["smoothstep"][1]]),
                                ex["triangle"][0]])]
    return ex


def _smooth(u):
    """S(u) = 10u^3 - 15u^4 + 6u^5 and its first two derivatives."""
    return (10 * u**3 - 15 * u**4 + 6 * u**5, 30 * u**2 - 60 * u**3 + 30 * u**4,
            60 * u - 180 * u**2 + 120 * u**3)


def _closed(p, t):
    """(value, d1, d2) of p at t from the defining formulas (docs/profiles.md), written
    independently of the programs (public parameters only, other operations)."""
    P = profiles
    if isinstance(p, P.Constant):
        return p.to_config(), 0.0, 0.0
    if isinstance(p, P.Linear):
        return p.offset + p.slope * (t - p.t0), p.slope, 0.0
    if isinstance(p, P.Ramp):
        if p.t0 <= t < p.t1:
            k = (p.v1 - p.v0) / (p.t1 - p.t0)
            return p.v0 + k * (t - p.t0), k, 0.0
        return (p.v0 if t < p.t0 else p.v1), 0.0, 0.0
    if isinstance(p, P.Smoothstep):
        if p.t0 <= t < p.t1:
            T = p.t1 - p.t0
            s0, s1, s2 = _smooth((t - p.t0) / T)
            dv = p.v1 - p.v0
            return p.v0 + dv * s0, dv * s1 / T, dv * s2 / T**2
        return (p.v0 if t < p.t0 else p.v1), 0.0, 0.0
    if isinstance(p, P.Sine):
        w, T, tau = 2 * math.pi / p.period, p.ramp, t - p.t0
        if T == 0.0:
            ph, p1, p2 = w * tau, w, 0.0
        elif tau < 0.0:
            ph, p1, p2 = 0.0, 0.0, 0.0
        elif tau < T:
            u = tau / T
            s0, s1, _ = _smooth(u)
            ph, p1, p2 = w * T * (2.5 * u**4 - 3 * u**5 + u**6), w * s0, w * s1 / T
        else:
            ph, p1, p2 = w * (tau - T / 2), w, 0.0
        a, x = p.amplitude, ph + p.phase
        return (p.offset + a * math.sin(x), a * p1 * math.cos(x),
                a * (p2 * math.cos(x) - p1 * p1 * math.sin(x)))
    if isinstance(p, P.Step):
        return (p.before if t < p.t0 else p.after), 0.0, 0.0
    if isinstance(p, P.Triangle):
        x = (t - p.t0) / p.period + 0.25
        ph = x - math.floor(x)  # 0 at a trough, 1/2 at a peak
        r = 4 * p.amplitude / p.period
        return (p.offset + p.amplitude * (1 - 4 * abs(ph - 0.5)),
                r if ph < 0.5 else -r, 0.0)
    if isinstance(p, P.Piecewise):
        i = max([0] + [k for k, s0 in enumerate(p.starts) if s0 <= t])
        return _closed(p.pieces[i], t)
    if isinstance(p, P.Sum):
        parts = [_closed(q, t) for q in p.terms]
        return tuple(math.fsum(x[i] for x in parts) for i in range(3))
    if isinstance(p, P.Product):
        v, a, b = 1.0, 0.0, 0.0
        for q in p.terms:
            x, y, z = _closed(q, t)
            v, a, b = v * x, a * x + v * y, b * x + 2 * a * y + v * z
        return v, a, b
    raise AssertionError(type(p))


def _kinks(p):
    """Times where p or a derivative jumps (or the closed form's floor/abs turns)."""
    P = profiles
    if isinstance(p, P.Ramp | P.Smoothstep):
        return [p.t0, p.t1]
    if isinstance(p, P.Sine):
        return [p.t0, p.t0 + p.ramp]
    if isinstance(p, P.Step):
        return [p.t0]
    if isinstance(p, P.Triangle):
        return [p.t0 + p.period * (0.25 + 0.5 * k) for k in range(-20, 20)]
    if isinstance(p, P.Piecewise):
        return list(p.starts) + [k for q in p.pieces for k in _kinks(q)]
    if isinstance(p, P.Sum | P.Product):
        return [k for q in p.terms for k in _kinks(q)]
    return []


TS = np.concatenate([np.linspace(-0.5, 2.0, 2501), np.arange(0, 3.0, 1e-4)[::7],
                     [0.0833, 0.13333, 0.1, 0.2, 0.3, 0.35, 0.25, 0.5, -0.25, 1e-3]])


def test_profile_program_of_every_type_equals_its_closed_form():
    """Profile.eval (the kernel program on the profile's own workspace) against the
    defining formulas, away from breakpoints (at them, the right-hand derivatives are
    test_profiles' exact cases): 1e-12 of the magnitude (1e-9 for d2: the closed forms
    reach it by other roundings of amplitude x w^2)."""
    ex = _examples()
    assert set(ex) == set(profiles.PROFILE_TYPES), "a profile type has no example here"
    for p in (p for ps in ex.values() for p in ps):
        kinks = np.array(_kinks(p) or [np.inf])
        near = np.min(np.abs(kinks[:, None] - TS[None, :]), axis=0) < 1e-9  # (len(TS),)
        for t in TS[~near].tolist():
            got, ref = p.eval(t), _closed(p, t)
            scale = [max(1.0, abs(x)) for x in ref]
            for i, tol in enumerate((1e-12, 1e-11, 1e-9)):
                assert abs(got[i] - ref[i]) <= tol * scale[i], (p, t, i, got, ref)


# slow: 40 000 evaluations on the Python copy; the quick run has whole runs compiled ==
# Python kernels bit for bit, profiles included (test_compiled_path.py)
@pytest.mark.slow
def test_profile_python_and_compiled_kernels_agree_bit_for_bit():
    """The same prof_eval source run as Python (the kernel copy, on list workspaces) and
    as Profile.eval runs it (compiled when numba is present); eval_many row by row too."""
    allp = [p for ps in _examples().values() for p in ps]
    for p in allp:
        w, iw = K.profiles.standalone(p)
        assert isinstance(w, list) and isinstance(iw, list)  # the Python copy's form
        many = p.eval_many(TS)  # (n, 3)
        out = [0.0] * (3 * TS.size)
        K.profiles.prof_eval_many(w, iw, 0, TS.tolist(), out)
        assert many.shape == (TS.size, 3)
        for i, t in enumerate(TS.tolist()):
            got = K.profiles.prof_eval(w, iw, 0, t)
            assert got == p.eval(t), (p, t)
            assert tuple(many[i]) == got and tuple(out[3 * i:3 * i + 3]) == got, (p, t)


def test_profile_programs_in_one_block_equal_each_on_its_own():
    """The run's program block (every profile of a run, one stack) gives each profile's
    numbers on its own workspace: entries, jumps and the shared stack are right."""
    allp = [p for ps in _examples().values() for p in ps]
    prog, entries, depth = K.profiles.compile_profiles(allp)
    lay = K.layout.Layout()
    lay.block("PROG", prog)
    lay.iblock("PENTRY", entries)
    lay.block("PSTK", 3 * depth)
    w, iw = lay.build()
    for j, p in enumerate(allp):
        alone = K.profiles.standalone(p)
        for t in TS[::5].tolist():
            assert K.profiles.prof_eval(w, iw, j, t) == K.profiles.prof_eval(*alone, 0, t), \
                (p, t)


def test_profile_without_a_program_is_refused():
    class Custom(profiles.Constant):
        pass

    with pytest.raises(NotImplementedError, match="Custom"):
        K.profiles.compile_profiles([Custom(1.0)])
    with pytest.raises(NotImplementedError, match="Custom"):
        profiles.Sum([profiles.Constant(2.0), Custom(1.0)]).eval(0.0)


# ------------------------------------------------------------------ contact references
def test_every_controller_kind_has_a_kernel_and_packs_into_its_branch():
    assert set(controllers.KINDS) <= set(KIND_IDS), "a kind has no kernel branch"
    assert len(set(KIND_IDS.values())) == len(KIND_IDS)
    for kind in controllers.KINDS:
        cref = build(_exp("scenarios/static_stiff.toml", kind)).controller.cref
        assert cref.kernel_id() == KIND_IDS[kind], kind
        cr = _packed(_exp("scenarios/static_stiff.toml", kind))
        assert cr.iw[s.KIND] == KIND_IDS[kind]
        assert cr.iw[s.DIAGW] == len(cref.diagnostics)


def _drive_reference(cr, steps=700, contact_at=40, seed=3):
    """Feed the same random inputs to the reference stepped on its own workspace (the
    class' step) and to the kernel on the run's workspace (packed by CompiledRun); compare.
    """
    rng = np.random.default_rng(seed)
    ctrl, lay, w, iw = cr.ctrl, cr.lay, cr.w, cr.iw
    cref = ctrl.cref
    nf, fil = ctrl.n_f, ctrl.force_idx
    dt = ctrl.dt
    ffwd = ctrl.feedforward
    iw[s.ANYC] = 1
    ic = np.zeros(nf, dtype=bool)
    worst = 0.0
    for k in range(steps):
        t = k * dt
        if k == contact_at:
            ic[0] = True
        if k == contact_at + 13:
            ic[:] = True
        x = 0.04 + 1e-3 * rng.standard_normal(nf)
        xdot = 0.01 * rng.standard_normal(nf)
        f = np.where(rng.random(nf) < 0.1, 0.0, 20.0 + 5 * rng.standard_normal(nf))
        fdot = 100 * rng.standard_normal(nf)
        fd = 20.0 + rng.standard_normal(nf)
        fd_d, fd_dd = rng.standard_normal(nf), rng.standard_normal(nf)
        tau = np.where(ic, t - contact_at * dt, 0.0)
        vr, ar = cref.step_lists(t, tau.tolist(), x.tolist(), xdot.tolist(), f.tolist(),
                                 fdot.tolist(), fd.tolist(), fd_d.tolist(), fd_dd.tolist(),
                                 ic.tolist(), ffwd, dt)
        lay.view("CX")[fil] = x
        lay.view("CXDOT")[fil] = xdot
        for name, a in (("FF", f), ("FDOT", fdot), ("FD", fd), ("FDD", fd_d),
                        ("FDDD", fd_dd), ("TAUC", tau)):
            lay.view(name)[:] = a
        lay.ints("IC")[:] = ic
        K.control.contact_reference(w, iw, t, dt)
        got_v, got_a = lay.view("CVR"), lay.view("CAR")
        diag = np.concatenate([cref.diag[n] for n in cref.diagnostics])
        yield np.asarray(vr), np.asarray(ar), got_v.copy(), got_a.copy(), diag, \
            lay.view("REFS").copy()
    del worst


BASELINE_CASES = [
    ("impedance", {}), ("impedance", {"form": "force_error", "m": 0.5}),
    ("seraji_indirect", {}), ("seraji_indirect", {"estimator": "gradient", "m": 0.2}),
    ("seraji_direct", {"delta2": 1e-5, "alpha1": 1e-6, "alpha2": 1e-7, "beta2": 1e-3}),
    ("jung", {}), ("lee_buss", {}), ("lee_buss", {"m": 0.3, "k_max": 9000.0}),
    ("duan_avic", {}), ("duan_avic", {"eps_mode": "paper", "eps": 1e-3}),
    ("cao_dahi", {}), ("cao_dahi", {"mode": "reciprocal", "derivative": "filtered"}),
]


# quick: each kind with its default options; the option variants in the full suite
@pytest.mark.parametrize("kind,opts", slow_except(BASELINE_CASES, keep={0, 2, 4, 5, 6, 8, 10}))
def test_baseline_reference_on_its_own_equals_the_run_workspace_bit_for_bit(kind, opts):
    exp = _exp("scenarios/static_stiff.toml", kind)
    if opts:
        raw = dict(exp.raw)
        raw["controller"] = {**raw["controller"], kind: {**raw["controller"].get(kind, {}),
                                                          **opts}}
        exp = config.from_dict(raw, source=exp.source)
    cr = _packed(exp)
    n = 0
    exact = True
    for vr, ar, gv, ga, diag, refs in _drive_reference(cr):
        if exact:
            _equal(gv, vr)
            _equal(ga, ar)
            _equal(refs, diag)
        else:
            _close(gv, vr, 1e-13)
            _close(ga, ar, 1e-13)
            np.testing.assert_allclose(refs, diag, rtol=1e-13, atol=1e-300)
        n += 1
    assert n == 700


@pytest.mark.parametrize("fat", slow_except([  # quick: the default; the options in the full suite
    {}, {"time_origin": "start", "terms": 21, "period": 0.7},
    {"leakage": 2.0, "max_weight_norm": 0.05, "freeze_out_of_contact": True},
    {"enabled": False}], keep={0}))
def test_fat_reference_on_its_own_equals_the_run_workspace(fat):
    exp = _exp("finger_case1.toml")
    raw = dict(exp.raw)
    raw["fat"] = {**raw["fat"], **fat}
    exp = config.from_dict(raw, source=exp.source)
    cr = _packed(exp)
    for vr, ar, gv, ga, diag, refs in _drive_reference(cr, steps=900):
        _close(gv, vr, 1e-12)
        _close(ga, ar, 1e-12)
        _close(refs, diag, 1e-12)
    bank = cr.ctrl.cref.bank
    _close(cr.lay.view("W"), bank.W.ravel(), 1e-12)
    assert cr.iw[s.NROT] == bank.basis._nrot


# ------------------------------------------------------------------ controller, sensor
CONTROLLER_CASES = [
    ("finger_case1.toml", {}),
    ("finger_case1.toml", {"controller": {"mode": "robust", "K1": 0.05, "K2": 0.01,
                                          "K3": 0.5}}),
    ("finger_case1.toml", {"contact": {"detection": "threshold", "threshold": 0.5,
                                       "blend_time": 0.0}}),
    ("finger_case1.toml", {"controller": {"xddot_r": "zero"}}),
    # the arms: 2-5 s each, in the full suite (the finger cases above cover every code path
    # of the step but the 6-D frame and the posture)
    pytest.param("panda_wipe.toml", {}, marks=pytest.mark.slow),
    pytest.param("ur5_polish.toml", {}, marks=pytest.mark.slow),
]


def _with(exp, changes):
    raw = dict(exp.raw)
    for sec, tab in changes.items():
        raw[sec] = {**raw.get(sec, {}), **tab}
    return config.from_dict(raw, source=exp.source)


# quick: the default and the robust mode; the detection and xddot_r variants in the full suite
@pytest.mark.parametrize("name,changes", slow_except(CONTROLLER_CASES, keep={0, 1, 4, 5}))
def test_controller_step_on_its_own_equals_the_run_workspace(name, changes):
    exp = _with(_exp(name), changes)
    cr = _packed(exp)
    ctrl, lay, w, iw = cr.ctrl, cr.lay, cr.w, cr.iw
    ref = build(exp).controller  # a controller on its own workspace and Data
    ref.reset()
    rng = np.random.default_rng(11)
    q, v = cr.parts.q0.copy(), cr.parts.v0.copy()
    fmask = np.zeros(ctrl.m)
    fmask[ctrl.force_idx] = 1.0
    dt = ctrl.dt
    for k in range(0, 3000, 3):
        t = k * dt
        q = q + 2e-4 * rng.standard_normal(q.size)
        v = 0.2 * rng.standard_normal(v.size)
        f = fmask * (np.maximum(0.0, 20 + 10 * rng.standard_normal(ctrl.m)) if t > 0.05
                     else 0.2 * rng.random(ctrl.m))
        tau = ref.step(t, q, v, f)
        lay.view("Q")[:], lay.view("V")[:], lay.view("FMEAS")[:] = q, v, f
        iw[s.K] = k
        pin.computeAllTerms(cr.cmodel, cr.cdata, q, v)
        assert K.sim.ctrl_only(w, iw) == 0
        _close(lay.view("XD"), ref.xd, 1e-12)
        _close(lay.view("XDOTR"), ref.xdot_r, 1e-9)
        _close(lay.view("Z"), ref.Z, 1e-9)
        _close(lay.view("TAUCMD"), tau, 1e-9)
        _equal(cr.lay.ints("PHASE"), ref.phase)
    assert iw[s.DAMPED] == ref.damped_steps


def test_sensor_with_bias_noise_and_filter_closed_form():
    """ForceSensor (the kernel sensor_measure on its own workspace) and the run's kernel:
    s_k = f_k + bias + sigma n_k (n_k the seed's stream), y_0 = s_0,
    y_k = y_{k-1} + alpha (s_k - y_{k-1}), alpha = 1 - exp(-2 pi f_c T_c)."""
    exp = _with(_exp("finger_case1.toml"), {"sensor": {"noise_std": 0.3, "bias": 0.7,
                                                       "cutoff": 200.0, "seed": 5}})
    cr = _packed(exp)
    sensor, lay, w, iw = cr.parts.sensor, cr.lay, cr.w, cr.iw
    alpha = 1.0 - math.exp(-2.0 * math.pi * 200.0 * exp.simulation.control_dt)
    assert sensor.alpha == pytest.approx(alpha, rel=1e-15)
    own = type(sensor)(sensor.cfg, sensor.m, sensor.dt)  # on its own workspace
    cr._rng = np.random.default_rng(exp.sensor.seed)
    stream = np.random.default_rng(exp.sensor.seed)
    y = None
    for k in range(10000):
        if iw[s.NOISE_K] == iw[s.NOISE_N]:
            cr._refill_noise(w, iw)
        f = np.array([max(0.0, 20 * math.sin(k * 1e-3)), 0.0])
        sample = f + 0.7 + stream.standard_normal(2) * 0.3
        y = sample if y is None else y + (sample - y) * alpha
        lay.view("FTRUE")[:] = f
        K.sensor.sensor_measure(w, iw)
        _equal(lay.view("FMEAS"), y)
        _equal(own.measure(f), y)


def test_noise_drawn_in_chunks_is_the_per_step_stream():
    a = np.random.default_rng(3)
    b = np.random.default_rng(3)
    per_step = np.array([a.normal(0.0, 0.5, (2,)) for _ in range(5000)])
    chunk = np.concatenate([b.normal(0.0, 0.5, (1000, 2)) for _ in range(5)])
    np.testing.assert_array_equal(per_step, chunk)


# ------------------------------------------------------------------ cache
def test_cache_salt_follows_every_kernel_source(tmp_path, monkeypatch):
    import shutil

    d = tmp_path / "k"
    shutil.copytree(jit._HERE, d, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(jit, "_HERE", d)
    a = jit.source_salt()
    p = d / "linalg.py"  # a callee of the entry points, in another file
    p.write_text(p.read_text() + "\n# edited\n")
    assert jit.source_salt() != a
    monkeypatch.setenv("FATIMP_CACHE_DIR", str(tmp_path / "c"))
    assert jit.cache_base() == tmp_path / "c"
