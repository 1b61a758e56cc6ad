"""``Simulator.run``'s loop body as entry-point kernels, one call per plant step.

Before each call the driver runs Pinocchio: ``computeAllTerms`` on the plant's Data
(shared with the controller when they use one model) and, with a controller model of
its own, ``computeAllTerms`` on the controller's Data at control steps. Then
:func:`sim_step`: contact kinematics and force, at control steps the sensor, the
controller and the torque clip, at log steps one row of the log, the forward
dynamics by Cholesky and the semi-implicit Euler step with the state checks.

With ``pin.aba`` for the forward dynamics (FDMODE 1) the step is split:
:func:`sim_pre` (everything up to TAUTOT = tau - J^T f), the driver's ``pin.aba``,
then :func:`sim_post`. Non-Euclidean joints: the step returns INTEGRATE after the
velocity update; the driver integrates q with ``pin.integrate`` and calls
:func:`sim_checks`.

Return codes: GO (0, go on), DONE (1, last step logged), NONFINITE (2), JOINT_LIMIT
(3, iw[STATUS_ARG] = the limit row), INTEGRATE (5).
"""

from . import slots as s
from .base import b1_diagnostics, b1_target
from .control import (
    contact_reference,
    ctrl_first_half,
    ctrl_second_half,
    ctrl_step,
    ctrl_task,
    inner_law,
)
from .fat import (
    bank_derivatives,
    bank_estimate,
    bank_integrate,
    bank_rates,
    basis_exact,
    basis_update,
)
from .frame import frame_lwa
from .jit import end_decoration, kernel, view
from .plant import (
    DONE,
    GO,
    INTEGRATE,
    NONFINITE,
    actuate,
    check_state,
    clip_torque,
    env_force,
    forward_dynamics,
    integrate,
    joint_friction,
    plant_contact,
    plant_frame,
    plant_kinematics,
    total_torque,
)
from .sensor import sensor_measure


@kernel
def log_row(w, iw, t):
    """One row of the log (the column layout of ``Trajectory.allocate``)."""
    nq, nv, m, nf = iw[s.NQ], iw[s.NV], iw[s.M], iw[s.NF]
    W = iw[s.LOGW]
    log = view(iw, s.P_LOG, iw[s.NLOG] * W)
    o = iw[s.KLOG] * W
    log[o] = t
    o += 1
    for blk, n in ((s.O_Q, nq), (s.O_V, nv), (s.O_TAU, nv), (s.O_PX, m), (s.O_PXDOT, m),
                   (s.O_PPOS, 3), (s.O_FTRUE, m), (s.O_FMEAS, m), (s.O_XD, m),
                   (s.O_XDOTR, m), (s.O_Z, m), (s.O_FD, nf), (s.O_XE, m), (s.O_KE, m)):
        b = iw[blk]
        for i in range(n):
            log[o + i] = w[b + i]
        o += n
    ph = iw[s.IO_PHASE]
    for i in range(nf):
        log[o + i] = float(iw[ph + i])
    o += nf
    d = iw[s.O_REFS]
    for i in range(iw[s.DIAGW] * nf):
        log[o + i] = w[d + i]
    iw[s.KLOG] += 1


@kernel
def sim_pre(w, iw):
    """Step k = iw[K] up to TAUTOT: contact, sensor + controller (control steps), log."""
    k = iw[s.K]
    t = k * w[iw[s.O_SC] + s.S_PDT]
    plant_contact(w, iw, t)
    if k % iw[s.CEVERY] == 0:
        sensor_measure(w, iw)
        if not ctrl_step(w, iw, t):
            return NONFINITE
        clip_torque(w, iw)
    if iw[s.LOGON] and k % iw[s.LEVERY] == 0:
        log_row(w, iw, t)
    if k == iw[s.NSTEPS]:
        return DONE
    total_torque(w, iw)
    return GO


@kernel
def sim_checks(w, iw):
    """State checks after the step's integration; advances k."""
    st = check_state(w, iw)
    if st != GO:
        return st
    iw[s.K] += 1
    return GO


@kernel(inline="always")  # a shared piece, not a call per step
def step_end(w, iw):
    """After the velocity update: INTEGRATE for non-Euclidean joints (the driver
    integrates q), else the state checks.
    """
    if not iw[s.EUCLID]:
        return INTEGRATE
    return sim_checks(w, iw)


@kernel
def sim_step(w, iw):
    """One plant step with the forward dynamics from the plant Data's M (FDMODE 0)."""
    st = sim_pre(w, iw)
    if st != GO:
        return st
    reuse = (iw[s.SHAREDM] != 0 and iw[s.NEEDLAM] != 0 and iw[s.HASFRIC] == 0
             and iw[s.K] % iw[s.CEVERY] == 0)
    if not forward_dynamics(w, iw, reuse):
        return NONFINITE
    integrate(w, iw, iw[s.O_ACCEL])
    return step_end(w, iw)


@kernel(inline="always")  # a shared piece, not a call per step
def integrate_ddq(w, iw):
    """ACCEL = the plant Data's ddq (after ``pin.aba``); v += dt a, q += dt v."""
    nv = iw[s.NV]
    ddq = view(iw, s.P_DDQ, nv)
    a = iw[s.O_ACCEL]
    for j in range(nv):
        w[a + j] = ddq[j]
    integrate(w, iw, a)


@kernel
def sim_post(w, iw):
    """After ``pin.aba`` (FDMODE 1): integrate from data.ddq, checks."""
    integrate_ddq(w, iw)
    return step_end(w, iw)


@kernel
def ctrl_only(w, iw):
    """The controller alone at t = k * dt (after computeAllTerms on its Data): TAUCMD.

    Returns GO, or NONFINITE if M is not positive definite.
    """
    t = iw[s.K] * w[iw[s.O_SC] + s.S_DT]
    return GO if ctrl_step(w, iw, t) else NONFINITE




@kernel
def frame_only(w, iw):
    """The controller's (J6, VEL6, ACC6, RF) and the plant's (J6P, RFP) frame blocks from
    the Data views: the first-step check of the zero-copy assumption.
    """
    nv = iw[s.NV]
    if iw[s.FRAMECOPY] == 0:
        frame_lwa(w, iw, nv, s.C_R, s.C_P, s.C_J, s.C_VL, s.C_VA, s.C_AL, s.C_AA,
                  iw[s.O_RIF], iw[s.O_PIF], iw[s.O_SUP_C], iw[s.O_J6], iw[s.O_VEL6],
                  iw[s.O_ACC6], iw[s.O_RF], True)
        plant_frame(w, iw)
    return GO


#: what :func:`entry` runs, by iw[ENTRY]: the simulator's step and its parts, and the
#: per-object entries the classes call when used on their own (t, dt from SC's TNOW, DTARG)
(E_STEP, E_PRE, E_POST, E_CHECKS, E_CTRL, E_FRAME, E_CTRL_T, E_REF, E_B1, E_BASIS,
 E_BANK_EST, E_BANK_RATES, E_BANK_DERIV, E_BANK_INT, E_SENSOR, E_ENV, E_TASK, E_TASK_CONTACT,
 E_ADV_PRE, E_ADV_POST, E_CTRL_A, E_CTRL_B, E_CTRL_BB, E_BASIS_EXACT, E_CLIP, E_LOG,
 E_INNER, E_ACTUATE, E_FRICTION, E_PRE_T, E_POST_T) = range(31)
#: E_CTRL_A's answer when a Python contact reference is due
NEED_REF = 6


@kernel
def entry(w, iw):
    """The one compiled entry point: the kernel iw[ENTRY] names (one cache entry, one
    load per process; the branch costs nothing measurable).
    """
    e = iw[s.ENTRY]
    if e == E_PRE_T:  # E_PRE, then E_POST_T is next (the aba loop sets no entry per call)
        st = sim_pre(w, iw)
        if st == GO:
            iw[s.ENTRY] = E_POST_T
        return st
    if e == E_POST_T:  # E_POST, then E_PRE_T is next
        iw[s.ENTRY] = E_PRE_T
        return sim_post(w, iw)
    if e == E_STEP:
        return sim_step(w, iw)
    if e == E_PRE:
        return sim_pre(w, iw)
    if e == E_POST:
        return sim_post(w, iw)
    if e == E_CHECKS:
        return sim_checks(w, iw)
    if e == E_CTRL:
        return ctrl_only(w, iw)
    if e == E_FRAME:
        return frame_only(w, iw)
    sc = iw[s.O_SC]
    t = w[sc + s.S_TNOW]
    if e == E_CTRL_T:
        return GO if ctrl_step(w, iw, t) else NONFINITE
    if e == E_CTRL_A:
        return NEED_REF if ctrl_first_half(w, iw, t) else GO
    if e == E_CTRL_B or e == E_CTRL_BB:
        return GO if ctrl_second_half(w, iw, e == E_CTRL_BB) else NONFINITE
    if e == E_INNER:
        return GO if inner_law(w, iw) else NONFINITE
    if e == E_REF:
        contact_reference(w, iw, t, w[sc + s.S_DTARG])
    elif e == E_B1:
        P = iw[s.O_REFP]
        b1_target(w, iw, w[sc + s.S_DTARG], P, iw[s.NF])
        b1_diagnostics(w, iw, P, iw[s.NF])
    elif e == E_BASIS:
        basis_update(w, iw, t)
    elif e == E_BASIS_EXACT:
        basis_exact(w, iw, t)
    elif e == E_CLIP:
        clip_torque(w, iw)
    elif e == E_LOG:
        log_row(w, iw, t)
    elif e == E_BANK_EST:
        bank_estimate(w, iw, t)
    elif e == E_BANK_RATES:
        bank_rates(w, iw)
    elif e == E_BANK_DERIV:
        bank_derivatives(w, iw)
    elif e == E_BANK_INT:
        bank_integrate(w, iw, w[sc + s.S_DTARG])
    elif e == E_SENSOR:
        sensor_measure(w, iw)
    elif e == E_ENV:
        env_force(w, iw, t)
    elif e == E_TASK:
        ctrl_task(w, iw)
    elif e == E_TASK_CONTACT:
        plant_kinematics(w, iw)
    elif e == E_ADV_PRE:
        total_torque(w, iw)
    elif e == E_ACTUATE:
        actuate(w, iw)
    elif e == E_FRICTION:
        joint_friction(w, iw)
    elif e == E_ADV_POST:
        integrate_ddq(w, iw)
    return GO


#: the kernels called from Python (jit.ensure_compiled loads or compiles them)
ENTRY_POINTS = (entry,)

# every kernel module is imported (sim imports them all): restore numba's cache directory
end_decoration()
