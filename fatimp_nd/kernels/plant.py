"""The plant of :mod:`fatimp_nd.sim`: contact kinematics, the environment's force
(:class:`fatimp_nd.environment.Environment`: Kelvin-Voigt or Hunt-Crossley normal
force, tangential friction), torque clipping, the actuators (transport delay, first-order
lag), joint friction, forward dynamics and the semi-implicit Euler step with its checks.

One step under the clipped command (:class:`fatimp_nd.plant.Plant`)::

    u   = delayed, lagged command                   (TAUAPP)
    tau = u - J^T f + tau_f(v)                      (TAUTOT), tau_f = -b v - c tanh(v / v_eps)
    (M + dt D(v)) a = tau - nle,  D = b + c (1 - tanh^2(v / v_eps)) / v_eps
                                    (M from computeAllTerms holds the armature A)
    v  += dt a ;  q += dt v

M and nle come from the plant Data after computeAllTerms at (q_k, v_k) (M includes the
model's rotor armature); the Cholesky of M + dt D gives a (FDMODE 0), or the driver
calls ``pin.aba`` with TAUTOT and the armature A + dt D, and a is read from ``data.ddq``
(FDMODE 1).
"""

import math

from . import slots as s
from .frame import frame_lwa, task_map
from .friction import friction_joint
from .jit import kernel, view
from .linalg import chol_solve, cholesky, cholesky_diag
from .profiles import prof_eval

#: status codes of the step kernels
GO, DONE, NONFINITE, JOINT_LIMIT, INTEGRATE = 0, 1, 2, 3, 5


@kernel(inline="always")  # a shared piece, not a call per step
def plant_frame(w, iw):
    """The task frame's LWA Jacobian J6P and placement RFP from the plant Data's views
    (P_R, P_P: the parent joint's placement; P_J: the joint Jacobians).
    """
    j6 = iw[s.O_J6P]
    frame_lwa(w, iw, iw[s.NV], s.P_R, s.P_P, s.P_J, s.P_R, s.P_R, s.P_R, s.P_R,
              iw[s.O_RIFP], iw[s.O_PIFP], iw[s.O_SUP_P], j6, j6, j6, iw[s.O_RFP], False)


@kernel
def plant_kinematics(w, iw):
    """``TaskSpace.update_contact`` on the plant's Data: PX, PXDOT (= J v), PJ, PPOS."""
    m, nv = iw[s.M], iw[s.NV]
    j6, rf = iw[s.O_J6P], iw[s.O_RFP]
    if not iw[s.FRAMECOPY]:
        plant_frame(w, iw)
    task_map(w, iw, m, nv, j6, j6, j6, rf, iw[s.O_R_REF] + 9, iw[s.O_PX], iw[s.O_PXDOT],
             iw[s.O_PJ], iw[s.O_PJ], iw[s.O_PPOS], False, iw[s.O_V])


@kernel
def plant_contact(w, iw, t):
    """``TaskSpace.update_contact`` + ``Environment.evaluate`` at time t [s]: PX, PXDOT,
    PJ, PPOS, then FTRUE, XE, KE (m) from the surfaces.
    """
    plant_kinematics(w, iw)
    env_force(w, iw, t)


@kernel
def env_force(w, iw, t):
    """``Environment.evaluate`` at time t [s] from the task position PX and velocity
    PXDOT: FTRUE, XE, KE (m).
    """
    if iw[s.ENV_REAL]:
        contact_realistic(w, iw, t)
        return
    for k in range(iw[s.NSURF]):
        surface_normal(w, iw, k, t, False)


@kernel(inline="always")  # a shared piece, not a call per step
def surface_normal(w, iw, k, t, hunt):
    """Surface k at time t [s]: x_e(t), k_e(t) into XE, KE of its axis i, the normal force
    f_n = max(k_e d + c ddot (+ lambda d^n ddot with ``hunt``), 0) [N] into FTRUE (0 off
    the surface), d = x - x_e the penetration, ddot = xdot - xe_dot. Returns (i, f_n,
    d > 0).
    """
    i = iw[iw[s.IO_SAXIS] + k]
    xe, xe_d, _ = prof_eval(w, iw, iw[iw[s.IO_XEPROF] + k], t)
    ke, _, _ = prof_eval(w, iw, iw[iw[s.IO_KEPROF] + k], t)
    w[iw[s.O_XE] + i] = xe
    w[iw[s.O_KE] + i] = ke
    ft = iw[s.O_FTRUE]
    pen = w[iw[s.O_PX] + i] - xe
    if pen <= 0.0:
        w[ft + i] = 0.0
        return i, 0.0, False
    rate = w[iw[s.O_PXDOT] + i] - xe_d
    val = ke * pen + w[iw[s.O_SDAMP] + k] * rate
    if hunt:
        hc = w[iw[s.O_SHC] + k]
        if hc > 0.0:
            val += hc * math.pow(pen, w[iw[s.O_SHCN] + k]) * rate
    fn = val if val > 0.0 else 0.0
    w[ft + i] = fn
    return i, fn, True


@kernel
def contact_realistic(w, iw, t):
    """``Environment._evaluate_realistic``: Hunt-Crossley damping lambda d^n ddot and the
    tangential friction mu f_n tanh(s / v_eps) v_t / s + c_t v_t on the tangent axes.
    """
    pxd, ft = iw[s.O_PXDOT], iw[s.O_FTRUE]
    mu, fv, vf, hasf = iw[s.O_SMU], iw[s.O_SFV], iw[s.O_SVF], iw[s.O_SHASF]
    tan = iw[s.IO_TANAX]
    nt = iw[s.NTAN]
    for j in range(nt):
        w[ft + iw[tan + j]] = 0.0
    for k in range(iw[s.NSURF]):
        _, fn, touching = surface_normal(w, iw, k, t, True)
        if not touching:
            continue
        if w[hasf + k] != 0.0:
            s2 = 0.0
            for j in range(nt):
                x = w[pxd + iw[tan + j]]
                s2 += x * x
            sp = math.sqrt(s2)
            eps = w[fv + k]
            g = math.tanh(sp / eps) / sp if sp > 0.0 else 1.0 / eps
            c = w[mu + k] * fn * g + w[vf + k]
            for j in range(nt):
                jj = iw[tan + j]
                w[ft + jj] += c * w[pxd + jj]


@kernel
def actuate(w, iw):
    """``Plant._actuate``: TAUAPP from the clipped command TAU (delay line, then the lag)."""
    nv = iw[s.NV]
    tau, ta = iw[s.O_TAU], iw[s.O_TAUAPP]
    if not iw[s.ACT_ON]:  # u = tau (Plant: no actuator dynamics)
        for j in range(nv):
            w[ta + j] = w[tau + j]
        return
    d = iw[s.ACT_DELAY]
    ring = iw[s.O_ARING]
    if not iw[s.ACT_STARTED]:  # before t = 0 the first command was applied all along
        for r in range(d + 1):
            for j in range(nv):
                w[ring + r * nv + j] = w[tau + j]
        for j in range(nv):
            w[ta + j] = w[tau + j]
        iw[s.ACT_STARTED] = 1
    if d:
        h = (iw[s.ACT_HEAD] + 1) % (d + 1)
        iw[s.ACT_HEAD] = h
        for j in range(nv):
            w[ring + h * nv + j] = w[tau + j]
        u = ring + ((h + 1) % (d + 1)) * nv
    else:
        u = tau
    beta = w[iw[s.O_SC] + s.S_ABETA]
    if iw[s.ACT_LAG]:
        for j in range(nv):
            w[ta + j] += (w[u + j] - w[ta + j]) * beta
    else:
        for j in range(nv):
            w[ta + j] = w[u + j]


@kernel
def joint_friction(w, iw):
    """``Plant.friction_torque`` and the step's armature (``Plant._advance_full``):
    PFT = (-c) tanh(v / v_eps) + (-b) v; PFARM = A + dt D = (A + dt (b + c / v_eps))
    - (dt c / v_eps) tanh^2(v / v_eps), what ABA adds to M; PFD = PFARM - A, what the
    Cholesky path adds to the M of computeAllTerms (which holds A already).
    """
    nv = iw[s.NV]
    ov, nb, nc, tf = iw[s.O_V], iw[s.O_PFNB], iw[s.O_PFNC], iw[s.O_PFT]
    dce, top, a0 = iw[s.O_PFDTCE], iw[s.O_PFARMTOP], iw[s.O_PFARM0]
    arm, D = iw[s.O_PFARM], iw[s.O_PFD]
    inv = w[iw[s.O_SC] + s.S_PINVEPS]
    for j in range(nv):
        th, f = friction_joint(w[ov + j], w[nb + j], w[nc + j], inv)
        w[tf + j] = f
        w[arm + j] = w[top + j] - th * th * w[dce + j]
        w[D + j] = w[arm + j] - w[a0 + j]


@kernel
def clip_torque(w, iw):
    """Tau = clip(TAUCMD, -effort, effort) into TAU; counts saturated joints and steps,
    and joints above their velocity limit (VCHECK), as the Python simulator does.
    """
    nv = iw[s.NV]
    tc, eff, tau = iw[s.O_TAUCMD], iw[s.O_EFFORT], iw[s.O_TAU]
    nsat = 0
    for j in range(nv):
        x = w[tc + j]
        lim = w[eff + j]
        y = -lim if x < -lim else (lim if x > lim else x)
        w[tau + j] = y
        if y != x:
            nsat += 1
    if nsat:
        iw[s.SAT_COUNT] += nsat
        iw[s.SAT_STEPS] += 1
    if iw[s.VCHECK]:
        # joints above their URDF velocity limit at this control step (VLIM: inf = none)
        ov, vl = iw[s.O_V], iw[s.O_VLIM]
        nviol = 0
        r = 0.0
        for j in range(nv):
            x = abs(w[ov + j]) / w[vl + j]
            if x > r:
                r = x
            if x > 1.0:
                nviol += 1
        if nviol:
            iw[s.VEL_COUNT] += nviol
            iw[s.VEL_STEPS] += 1
        sc = iw[s.O_SC]
        if r > w[sc + s.S_VELMAX]:
            w[sc + s.S_VELMAX] = r


@kernel
def total_torque(w, iw):
    """TAUTOT = u - J^T f (+ the joint friction): the applied command, the plant's J and
    the true force.
    """
    m, nv = iw[s.M], iw[s.NV]
    actuate(w, iw)
    pJ, ft, tau, tt = iw[s.O_PJ], iw[s.O_FTRUE], iw[s.O_TAUAPP], iw[s.O_TAUTOT]
    for j in range(nv):
        a = 0.0
        for r in range(m):
            a += w[pJ + r * nv + j] * w[ft + r]
        w[tt + j] = w[tau + j] - a
    if iw[s.HASFRIC]:
        joint_friction(w, iw)
        tf = iw[s.O_PFT]
        for j in range(nv):
            w[tt + j] += w[tf + j]


@kernel
def forward_dynamics(w, iw, reuse):
    """ACCEL = M^-1 (TAUTOT - nle) by Cholesky of the plant's M; False if M is not SPD.

    reuse: the controller factorised this very M at this step (one Data, a control
    step, no friction term): its factor LCH serves.
    """
    nv = iw[s.NV]
    M = view(iw, s.P_M, nv * nv)
    nle = view(iw, s.P_NLE, nv)
    acc, tt = iw[s.O_ACCEL], iw[s.O_TAUTOT]
    for j in range(nv):
        w[acc + j] = w[tt + j] - nle[j]
    if reuse:
        chol_solve(w, iw[s.O_LCH], nv, acc)
        return True
    L = iw[s.O_LCHP]
    if iw[s.HASFRIC]:  # M + dt D: the friction linearised over the step
        if not cholesky_diag(w, M, nv, L, iw[s.O_PFD], 1.0):
            return False
    elif not cholesky(w, M, 0, nv, L):
        return False
    chol_solve(w, L, nv, acc)
    return True


@kernel
def check_state(w, iw):
    """Every 10th step (k = iw[K]): non-finite state or a joint beyond its limits."""
    if iw[s.K] % 10 != 0:
        return GO
    nq, nv = iw[s.NQ], iw[s.NV]
    oq, ov = iw[s.O_Q], iw[s.O_V]
    ss = 0.0
    for j in range(nv):
        ss += w[ov + j] * w[ov + j]
    sq = 0.0
    for j in range(nq):
        sq += w[oq + j] * w[oq + j]
    if not math.isfinite(ss + sq):
        return NONFINITE
    lr, lo, hi = iw[s.IO_LIMROWS], iw[s.O_QLO], iw[s.O_QHI]
    for i in range(iw[s.NLIM]):
        x = w[oq + iw[lr + i]]
        if x < w[lo + i] or x > w[hi + i]:
            iw[s.STATUS_ARG] = i
            return JOINT_LIMIT
    return GO


@kernel
def integrate(w, iw, accel):
    """V += dt a; q += dt v (Euclidean joints); a at w[accel:]."""
    nq, nv = iw[s.NQ], iw[s.NV]
    dt = w[iw[s.O_SC] + s.S_PDT]
    oq, ov = iw[s.O_Q], iw[s.O_V]
    for j in range(nv):
        w[ov + j] += w[accel + j] * dt
    if iw[s.EUCLID]:
        for j in range(nq):
            w[oq + j] += w[ov + j] * dt
