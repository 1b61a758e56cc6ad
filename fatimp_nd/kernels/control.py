"""``TaskController.step`` (:mod:`fatimp_nd.control`) as kernels: the task frame, the
free-space target (eq. 32), phases and the quintic blend (eq. 30), the force-derivative
filter, the contact reference of the configured kind, Z (eq. 27), the inner law
(eq. 25-29: model_based or robust), the damped Lambda and the null-space posture.

The plug-in point is :func:`contact_reference`: an integer kind id (``iw[KIND]``)
switching between the module-level reference kernels (the only form that caches
across processes and costs nothing per call; see docs/performance.md).
"""

import math

from . import slots as s
from .delay import delay_correction
from .fat import KIND_ID as KIND_FAT
from .fat import ref_fat
from .frame import frame_lwa, task_map
from .friction import friction_joint
from .jit import kernel, view
from .linalg import (
    cholesky,
    det_small,
    forward_solve,
    inv_small,
    jacobi_eigh,
    lu_inverse,
    trace,
)
from .profiles import prof_eval
from .ref_cao_dahi import KIND_ID as KIND_CAO_DAHI
from .ref_cao_dahi import ref_cao_dahi
from .ref_duan_avic import KIND_ID as KIND_DUAN_AVIC
from .ref_duan_avic import ref_duan_avic
from .ref_impedance import KIND_ID as KIND_IMPEDANCE
from .ref_impedance import ref_impedance
from .ref_jung import KIND_ID as KIND_JUNG
from .ref_jung import ref_jung
from .ref_lee_buss import KIND_ID as KIND_LEE_BUSS
from .ref_lee_buss import ref_lee_buss
from .ref_seraji_direct import KIND_ID as KIND_SERAJI_DIRECT
from .ref_seraji_direct import ref_seraji_direct
from .ref_seraji_indirect import KIND_ID as KIND_SERAJI_INDIRECT
from .ref_seraji_indirect import ref_seraji_indirect

#: kind name -> id of its branch in :func:`contact_reference`
KIND_IDS = {"fat": KIND_FAT, "impedance": KIND_IMPEDANCE,
            "seraji_indirect": KIND_SERAJI_INDIRECT, "seraji_direct": KIND_SERAJI_DIRECT,
            "jung": KIND_JUNG, "lee_buss": KIND_LEE_BUSS, "duan_avic": KIND_DUAN_AVIC,
            "cao_dahi": KIND_CAO_DAHI}
#: no contact reference (experiments without force axes)
KIND_NONE = -1
#: a contact reference implemented in Python only: the controller's kernels stop for it
KIND_PYTHON = -2
PHASE_FREE, PHASE_BLEND, PHASE_CONTACT = 0, 1, 2


@kernel
def contact_reference(w, iw, t, dt):
    """The configured kind's contact reference: CVR, CAR (nf) and its diagnostics."""
    kind = iw[s.KIND]
    if kind == KIND_FAT:
        ref_fat(w, iw, t, dt)
    elif kind == KIND_IMPEDANCE:
        ref_impedance(w, iw, t, dt)
    elif kind == KIND_SERAJI_INDIRECT:
        ref_seraji_indirect(w, iw, t, dt)
    elif kind == KIND_SERAJI_DIRECT:
        ref_seraji_direct(w, iw, t, dt)
    elif kind == KIND_JUNG:
        ref_jung(w, iw, t, dt)
    elif kind == KIND_LEE_BUSS:
        ref_lee_buss(w, iw, t, dt)
    elif kind == KIND_DUAN_AVIC:
        ref_duan_avic(w, iw, t, dt)
    elif kind == KIND_CAO_DAHI:
        ref_cao_dahi(w, iw, t, dt)


@kernel
def smoothstep5(u):
    """Quintic blend s(u) = 10u^3 - 15u^4 + 6u^5 on [0, 1] and ds/du."""
    if u <= 0.0:
        return 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0
    u2 = u * u
    return u2 * u * (10.0 - 15.0 * u + 6.0 * u2), 30.0 * u2 * (1.0 - u) * (1.0 - u)


@kernel
def lambda_(w, iw, m):
    """LAM = LINV^-1 with ``TaskController._lambda``'s guard: closed form (m <= 3) behind
    det / (tr/m)^m > m^m / cond_max, an LU inverse (m > 3) behind the bound
    cond <= tr(A) tr(A^-1); otherwise eigen-decomposition, damped when cond > cond_max.
    """
    Li = iw[s.O_LINV]
    La = iw[s.O_LAM]
    sc = iw[s.O_SC]
    if m <= 3:
        if m == 1:
            if w[Li] > w[sc + s.S_TINY]:
                w[La] = 1.0 / w[Li]
                return
        else:
            tr = trace(w, Li, m)
            det = det_small(w, Li, m)
            if tr > 0.0 and det > w[sc + s.S_DETR] * math.pow(tr / m, m):
                inv_small(w, Li, m, La)
                return
    else:
        if lu_inverse(w, Li, m, iw[s.O_UL], La, iw[s.O_WTMP]):
            bound = trace(w, Li, m) * trace(w, La, m)
            if 0.0 < bound <= w[sc + s.S_CONDMAX]:
                return
    V = iw[s.O_EIGV]
    E = iw[s.O_EIGW]
    jacobi_eigh(w, Li, m, V, E, iw[s.O_EIGT])
    smax = w[E + m - 1] if w[E + m - 1] > 0.0 else 1.0
    cond = smax / w[E] if w[E] > 0.0 else math.inf
    if cond > w[sc + s.S_MAXCOND]:
        w[sc + s.S_MAXCOND] = cond
    damp = cond > w[sc + s.S_CONDMAX]
    if damp:
        iw[s.DAMPED] += 1
    rho2 = w[sc + s.S_SDAMPING] * smax * smax
    for r in range(m):
        for c in range(m):
            acc = 0.0
            for k in range(m):
                ek = w[E + k]
                inv = ek / (ek * ek + rho2) if damp else 1.0 / ek
                acc += w[V + r * m + k] * inv * w[V + c * m + k]
            w[La + r * m + c] = acc


@kernel
def ctrl_task(w, iw):
    """``TaskSpace.update`` after computeAllTerms: CX, CXDOT, CJ, CJDV, CPOS."""
    m, nv = iw[s.M], iw[s.NV]
    j6, vel, acc, rf = iw[s.O_J6], iw[s.O_VEL6], iw[s.O_ACC6], iw[s.O_RF]
    if not iw[s.FRAMECOPY]:
        frame_lwa(w, iw, nv, s.C_R, s.C_P, s.C_J, s.C_VL, s.C_VA, s.C_AL, s.C_AA,
                  iw[s.O_RIF], iw[s.O_PIF], iw[s.O_SUP_C], j6, vel, acc, rf, True)
    task_map(w, iw, m, nv, j6, vel, acc, rf, iw[s.O_R_REF], iw[s.O_CX], iw[s.O_CXDOT],
             iw[s.O_CJ], iw[s.O_CJDV], iw[s.O_CPOS], True, iw[s.O_V])


@kernel
def ctrl_targets(w, iw, t):
    """Everything of ``TaskController.step`` before the inner law: XD, phases, the
    filtered force derivative, the free-space and contact references, XDOTR, XDDOTR, Z.
    Returns True when the contact reference is a Python one (KIND_PYTHON) that the caller
    must run (inputs ready in CX, FF, FD, ..., TAUC) before :func:`ctrl_blend`.
    """
    m = iw[s.M]
    nf = iw[s.NF]
    sc = iw[s.O_SC]
    dt = w[sc + s.S_DT]
    cx, cxd = iw[s.O_CX], iw[s.O_CXDOT]
    x0 = iw[s.O_X0]
    if iw[s.FIRST]:
        for i in range(m):
            w[x0 + i] = w[cx + i]
    xd, xdd, xddd, e, ed = iw[s.O_XD], iw[s.O_XDD], iw[s.O_XDDD], iw[s.O_E], iw[s.O_EDOT]
    xdp = iw[s.IO_XDPROF]
    for i in range(m):
        j = iw[xdp + i]
        if j < 0:
            w[xd + i], w[xdd + i], w[xddd + i] = w[x0 + i], 0.0, 0.0
        else:
            w[xd + i], w[xdd + i], w[xddd + i] = prof_eval(w, iw, j, t)
        w[e + i] = w[cx + i] - w[xd + i]
        w[ed + i] = w[cxd + i] - w[xdd + i]
    fil = iw[s.IO_FIL]
    fm, ef = iw[s.O_FMEAS], iw[s.O_EF]
    ff, fd, fdd, fddd = iw[s.O_FF], iw[s.O_FD], iw[s.O_FDD], iw[s.O_FDDD]
    fdo, ffl = iw[s.O_FDOT], iw[s.O_FFILT]
    ic, ph = iw[s.IO_IC], iw[s.IO_PHASE]
    tst, sbl, sdbl = iw[s.O_TSTART], iw[s.O_SBL], iw[s.O_SDBL]
    if nf:
        wc = w[sc + s.S_WC]
        a = min(wc * dt, 1.0)
        fdp = iw[s.IO_FDPROF]
        dcomp = iw[s.DCOMP] != 0  # the sensor-delay compensation (kernels.delay)
        if dcomp:
            delay_correction(w, iw)
        dco = iw[s.O_DCORR]
        for k in range(nf):
            fk = w[fm + iw[fil + k]]
            if dcomp:  # f_pred = f_meas + DCORR (the delay correction)
                fk += w[dco + k]
            w[ff + k] = fk
            w[fd + k], w[fdd + k], w[fddd + k] = prof_eval(w, iw, iw[fdp + k], t)
            w[fdo + k] = wc * (fk - w[ffl + k])
            w[ffl + k] += (fk - w[ffl + k]) * a
            w[ef + iw[fil + k]] = fk - w[fd + k]
        blend = w[sc + s.S_BLEND]
        for k in range(nf):  # TaskController._phases
            if not iw[ic + k]:
                if iw[s.DETECT] == 0:
                    hit = t >= w[sc + s.S_TSCHED]
                else:
                    hit = w[ff + k] > w[sc + s.S_THRESH]
                if hit:
                    iw[ic + k] = 1
                    w[tst + k] = t
                    iw[s.ANYC] = 1
            if not iw[ic + k]:
                w[sbl + k] = 0.0
                w[sdbl + k] = 0.0
                p_ = PHASE_FREE
            elif blend > 0.0:
                u = (t - w[tst + k]) / blend
                sv, ds = smoothstep5(u)
                w[sbl + k] = sv
                w[sdbl + k] = ds / blend
                p_ = PHASE_CONTACT if u >= 1.0 else PHASE_BLEND
            else:
                w[sbl + k] = 1.0
                w[sdbl + k] = 0.0
                p_ = PHASE_CONTACT
            iw[ph + k] = p_
    # free-space target (eq. 32), every axis
    lam, gam, kfm, fef = iw[s.O_FLAM], iw[s.O_FGAM], iw[s.O_FKFM], iw[s.O_FEF]
    vr, ar = iw[s.O_VR], iw[s.O_AR]
    for i in range(m):
        fdot_ = w[kfm + i] * w[ef + i] - w[gam + i] * w[fef + i]
        w[vr + i] = w[xdd + i] - w[lam + i] * w[e + i] - w[fef + i]
        w[ar + i] = w[xddd + i] - w[lam + i] * w[ed + i] - fdot_
        w[fef + i] += fdot_ * dt
    # contact reference and the blend (eq. 30)
    if nf and iw[s.ANYC]:
        tc = iw[s.O_TAUC]
        for k in range(nf):
            ts_k = w[tst + k]
            w[tc + k] = t - ts_k if t > ts_k else 0.0
        if iw[s.KIND] == KIND_PYTHON:  # the caller runs the reference, then ctrl_blend
            return True
        contact_reference(w, iw, t, dt)
    ctrl_blend(w, iw)
    return False


@kernel
def ctrl_blend(w, iw):
    """The blend of the free-space and contact references (eq. 30), XDOTR, XDDOTR, Z."""
    m, nf = iw[s.M], iw[s.NF]
    fil = iw[s.IO_FIL]
    sbl, sdbl = iw[s.O_SBL], iw[s.O_SDBL]
    vr, ar, cxd = iw[s.O_VR], iw[s.O_AR], iw[s.O_CXDOT]
    if nf and iw[s.ANYC]:
        cvr, car = iw[s.O_CVR], iw[s.O_CAR]
        for k in range(nf):
            i = iw[fil + k]
            s_, sd_ = w[sbl + k], w[sdbl + k]
            vf, af = w[vr + i], w[ar + i]
            w[vr + i] = (1.0 - s_) * vf + s_ * w[cvr + k]
            w[ar + i] = (1.0 - s_) * af + s_ * w[car + k] + sd_ * (w[cvr + k] - vf)
    xr, xrr, Z = iw[s.O_XDOTR], iw[s.O_XDDOTR], iw[s.O_Z]
    for i in range(m):
        w[xr + i] = w[vr + i]
        w[xrr + i] = w[ar + i]
        w[Z + i] = w[cxd + i] - w[xr + i]


@kernel
def z_integral(w, iw, m, kfull):
    """The integral action of the inner law (``controller.integral``): S = int Z dt per
    axis, F -= K_I (a S), K_I = omega_I K (KI, full when K is), a the axis weights (ZIW).

    S integrates on the position axes and on a force axis before its contact; once a
    force axis' contact phase begins its S stops integrating (the contact reference owns
    the axis) and is either held (``integral_contact = "hold"``, INTEGHOLD = 1: a_i = 1,
    a constant force the contact reference's estimates see as part of the environment) or
    faded out over the contact blend and reset (``"reset"``: a_i = 1 - s, S_i = 0 at
    s = 1). S is clamped to |S_i| <= ZILIM_i (anti-windup, conditional integration). With
    Lambda Zdot = -K Z - K_I S + d the constant d is rejected exactly: Z = 0, K_I S = d
    (docs/derivation.md, "Integral action on Z").
    """
    F, Z = iw[s.O_F], iw[s.O_Z]
    zi, ki, lim, a = iw[s.O_ZINT], iw[s.O_KI], iw[s.O_ZILIM], iw[s.O_ZIW]
    dt = w[iw[s.O_SC] + s.S_DT]
    for i in range(m):
        w[a + i] = 1.0
    fil, sbl, ic = iw[s.IO_FIL], iw[s.O_SBL], iw[s.IO_IC]
    nf = iw[s.NF]
    for k in range(nf):
        if iw[ic + k]:
            w[a + iw[fil + k]] = -1.0  # in contact: no integration
    for i in range(m):
        if w[a + i] > 0.0:
            v = w[zi + i] + dt * w[Z + i]
            if v > w[lim + i]:
                v = w[lim + i]
            elif v < -w[lim + i]:
                v = -w[lim + i]
            w[zi + i] = v
    hold = iw[s.INTEGHOLD]
    for k in range(nf):
        if iw[ic + k]:
            i = iw[fil + k]
            if hold:
                w[a + i] = 1.0
            else:
                w[a + i] = 1.0 - w[sbl + k]
                if w[a + i] <= 0.0:
                    w[a + i] = 0.0
                    w[zi + i] = 0.0
    for i in range(m):
        if kfull:
            acc = 0.0
            for c in range(m):
                acc += w[ki + i * m + c] * w[a + c] * w[zi + c]
        else:
            acc = w[ki + i] * w[a + i] * w[zi + i]
        w[F + i] -= acc


@kernel
def encoder_feedforward(w, iw):
    """``controller.encoder_feedforward``: F_i += s k_c HP2(x_i) on each force axis i, HP2 =
    (s / (s + w_c))^2 (two first-order high-passes, each low-pass state x_j stepped by
    XHPA = 1 - exp(-w_c T) per control period: HP2(x) = x - 2 x_1 + x_2); in free space
    (s = 0) the states follow x, so the term starts at 0 at the contact.
    """
    fil, sbl, cx, st = iw[s.IO_FIL], iw[s.O_SBL], iw[s.O_CX], iw[s.O_XHP]
    F = iw[s.O_F]
    sc = iw[s.O_SC]
    kc, a = w[sc + s.S_XHPK], w[sc + s.S_XHPA]
    for k in range(iw[s.NF]):
        x = w[cx + iw[fil + k]]
        x1, x2 = st + 2 * k, st + 2 * k + 1
        if w[sbl + k] <= 0.0:
            w[x1] = x
            w[x2] = x
        w[F + iw[fil + k]] += w[sbl + k] * kc * (x - 2.0 * w[x1] + w[x2])
        w[x2] += (w[x1] - w[x2]) * a
        w[x1] += (x - w[x1]) * a


@kernel
def inner_law(w, iw):
    """``TaskController._inner``: F (eq. 25-27), Lambda, posture; tau into TAUCMD.

    With the friction compensation (CFRIC, model-based only) h = nle - tau_f,hat(v)
    stands for nle (in F and in the posture torque): tau_f,hat is the controller's
    estimate of the joint friction torque (kernels.friction), so the law also supplies
    -tau_f,hat at the joints.
    """
    m, nv = iw[s.M], iw[s.NV]
    M = view(iw, s.C_M, nv * nv)
    nle = view(iw, s.C_NLE, nv)
    cJ, cJdv, cxd = iw[s.O_CJ], iw[s.O_CJDV], iw[s.O_CXDOT]
    xr, xrr, Z = iw[s.O_XDOTR], iw[s.O_XDDOTR], iw[s.O_Z]
    F, wt, hv = iw[s.O_F], iw[s.O_WTMP], iw[s.O_HV]
    JMi, Li, La = iw[s.O_JMINV], iw[s.O_LINV], iw[s.O_LAM]  # JMINV holds Y = L^-1 J^T
    fm = iw[s.O_FMEAS]
    # M = L L^T: with Y = L^-1 J^T (rows Y_k = L^-1 J_k^T in JMINV), Lambda^-1 = J M^-1 J^T
    # = Y Y^T and J M^-1 u = Y (L^-1 u): forward substitutions only
    L = iw[s.O_LCH]
    z = iw[s.O_NVTMP]
    if iw[s.NEEDLAM]:
        if not cholesky(w, M, 0, nv, L):
            return False
        for k in range(m):
            for c in range(nv):
                w[JMi + k * nv + c] = w[cJ + k * nv + c]
            forward_solve(w, L, nv, JMi + k * nv)
        for r in range(m):
            for c in range(r, m):
                acc = 0.0
                for j in range(nv):
                    acc += w[JMi + r * nv + j] * w[JMi + c * nv + j]
                w[Li + r * m + c] = acc
                w[Li + c * m + r] = acc
        lambda_(w, iw, m)
    cf = iw[s.CFRIC]  # friction compensation: h = nle - tau_f,hat(v) in place of nle
    cft = iw[s.O_CFT]
    if cf:
        ov, nb, nc = iw[s.O_V], iw[s.O_CFNB], iw[s.O_CFNC]
        inv = w[iw[s.O_SC] + s.S_CINVEPS]
        for j in range(nv):
            th, f = friction_joint(w[ov + j], w[nb + j], w[nc + j], inv)
            w[cft + j] = f
    if iw[s.MODE] == 0:
        for j in range(nv):
            if cf:
                w[z + j] = nle[j] - w[cft + j]
            else:
                w[z + j] = nle[j]
        forward_solve(w, L, nv, z)
        for r in range(m):
            acc = 0.0
            for j in range(nv):
                acc += w[JMi + r * nv + j] * w[z + j]
            w[hv + r] = acc
        for r in range(m):
            w[wt + r] = w[xrr + r] - w[cJdv + r] + w[hv + r]
        for r in range(m):
            acc = 0.0
            for c in range(m):
                acc += w[La + r * m + c] * w[wt + c]
            w[F + r] = acc
    else:
        nx = 0.0
        nvr = 0.0
        nar = 0.0
        for i in range(m):
            nx += w[cxd + i] * w[cxd + i]
            nvr += w[xr + i] * w[xr + i]
            nar += w[xrr + i] * w[xrr + i]
        nx, nvr, nar = math.sqrt(nx), math.sqrt(nvr), math.sqrt(nar)
        rb = iw[s.O_ROB]
        dz = w[iw[s.O_SC] + s.S_DZ]
        layer, ig, tiny = iw[s.LAYER], iw[s.O_INVG], w[iw[s.O_SC] + s.S_TINY]
        for i in range(m):
            fi = w[rb + i] * nar  # K_s,i
            fi += w[rb + m + i] * (nx * nvr)
            fi += w[rb + 2 * m + i]
            zi = w[Z + i]
            if layer:  # the sampled boundary layer delta_i = K_s,i / g_i
                den = abs(zi) + fi * w[ig + i]
                den += tiny
            else:
                den = abs(zi) + dz
            fi *= zi / den
            w[F + i] = -fi
    Kz = iw[s.O_KZ]
    ffm = iw[s.FFMODE]  # F_e: 0 measured, 1 desired (s f_d on the force axes), 2 none
    kfull = iw[s.KFULL]  # K: 0 diagonal (m,), 1 a full (m, m) matrix, row-major
    for i in range(m):
        if kfull:
            acc = 0.0
            for c in range(m):
                acc += w[Kz + i * m + c] * w[Z + c]
            w[F + i] -= acc
        else:
            w[F + i] -= w[Kz + i] * w[Z + i]
        if ffm == 0:
            w[F + i] += w[fm + i]
    if ffm == 1:
        fil, sbl, fd = iw[s.IO_FIL], iw[s.O_SBL], iw[s.O_FD]
        for k in range(iw[s.NF]):
            w[F + iw[fil + k]] += w[sbl + k] * w[fd + k]
        if iw[s.XHPON]:  # + s k_c HP2(x): the contact's fast force from the encoders
            encoder_feedforward(w, iw)
    elif ffm == 0 and iw[s.DCOMP]:  # the measured F_e with the delay correction
        fil, dco = iw[s.IO_FIL], iw[s.O_DCORR]
        for k in range(iw[s.NF]):
            w[F + iw[fil + k]] += w[dco + k]
    if iw[s.INTEG]:
        z_integral(w, iw, m, kfull)
    tau = iw[s.O_TAUCMD]
    oq, ov = iw[s.O_Q], iw[s.O_V]
    if iw[s.POST]:
        t0, qp, kp, kd = iw[s.O_TAU0], iw[s.O_QPOST], iw[s.O_KP], iw[s.O_KD]
        if w[qp] != w[qp]:  # NaN: the posture is the configuration at the first step
            for j in range(iw[s.NQ]):
                w[qp + j] = w[oq + j]
        if iw[s.EUCLID]:
            for j in range(nv):
                w[t0 + j] = w[qp + j] - w[oq + j]
        else:  # pin.difference(q, q_post), filled by the driver before the step
            dq = iw[s.O_QDIFF]
            for j in range(nv):
                w[t0 + j] = w[dq + j]
        for j in range(nv):
            w[t0 + j] = w[t0 + j] * w[kp + j] - w[kd + j] * w[ov + j] + nle[j]
            if cf:
                w[t0 + j] -= w[cft + j]
            w[z + j] = w[t0 + j]
        forward_solve(w, L, nv, z)
        for r in range(m):
            acc = 0.0
            for j in range(nv):
                acc += w[JMi + r * nv + j] * w[z + j]
            w[wt + r] = acc
        for r in range(m):
            acc = 0.0
            for c in range(m):
                acc += w[La + r * m + c] * w[wt + c]
            w[F + r] -= acc
        for j in range(nv):
            acc = 0.0
            for r in range(m):
                acc += w[cJ + r * nv + j] * w[F + r]
            w[tau + j] = acc + w[t0 + j]
    else:
        for j in range(nv):
            acc = 0.0
            for r in range(m):
                acc += w[cJ + r * nv + j] * w[F + r]
            w[tau + j] = acc
    return True


@kernel
def ctrl_step(w, iw, t):
    """``TaskController.step(t, q, v, f_meas)`` after computeAllTerms on the controller's
    Data: tau into TAUCMD. Returns False if M is not positive definite.
    """
    ctrl_task(w, iw)
    ctrl_targets(w, iw, t)
    ok = inner_law(w, iw)
    iw[s.FIRST] = 0
    return ok


@kernel
def ctrl_first_half(w, iw, t):
    """:func:`ctrl_step` up to the contact reference. True: a Python reference is due
    (its inputs are ready); run it, then :func:`ctrl_second_half` with blend=True.
    """
    ctrl_task(w, iw)
    return ctrl_targets(w, iw, t)


@kernel
def ctrl_second_half(w, iw, blend):
    """:func:`ctrl_step` after :func:`ctrl_first_half` (blend: a Python reference filled
    CVR, CAR): the blend, the inner law. False if M is not positive definite.
    """
    if blend:
        ctrl_blend(w, iw)
    ok = inner_law(w, iw)
    iw[s.FIRST] = 0
    return ok
