"""The shared task-space law: phases, blend, Z (eq. 27), the inner law (eq. 25-29).

One :class:`TaskController` serves every controller kind: the kinds differ only
in the contact-phase reference on force axes (a
:class:`~fatimp_nd.controllers.reference.ContactReference`), while free-space
targets, phase switching, the inner law and ``tau = J^T F`` are shared. It is
built from already-built parts (:mod:`fatimp_nd.build` makes them from a config)
and knows nothing of the config or of any particular kind.

Inner law, per task axis, with Z = xdot - xdot_r (eq. 27):

- ``model_based``: F = Lambda (xddot_r - Jdot v + J M^-1 nle) + F_e - K Z, i.e.
  Lambda xddot_r + mu + p + F_e - K Z with mu + p = Lambda (J M^-1 nle - Jdot v)
  computed exactly by Pinocchio; then Lambda Zdot = -K Z.
- ``robust`` (the paper's eq. 25-26): F = F_s - K Z + F_e with
  F_s,i = -K_s,i Z_i / (|Z_i| + delta_i), K_s,i = K1_i |xddot_r| + K2_i |xdot| |xdot_r| + K3_i;
  K1..K3 are given (:func:`fatimp_nd.build.robust_gains` sizes them, eq. 28-29).
  delta_i = delta_z (fixed, the paper's) or the sampled-data boundary layer
  delta_i = K_s,i / g_i, g_i = loop_gain lambda_low / T - K_i: the small-signal gain of
  the whole law, K_i + K_s,i / delta_i, is then loop_gain lambda_low / T whatever K_s
  (lambda_low a lower bound of Lambda's eigenvalues), so the per-step loop
  Z+ = (I - T Lambda^-1 G) Z stays stable; K_s only sets where the term saturates.

F_e is the measured force (the paper's), the desired force s f_d on the force axes
(s the contact blend, 0 in free space; tolerates a sensor delay) or nothing.

The controller sees only t, q, v and the measured force (m,) along the task axes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .controllers.reference import ContactReference
from .exceptions import ArgumentError
from .free_space import FreeSpaceTarget
from .own_workspace import OwnWorkspace
from .profiles import Profile
from .robot import RobotModel
from .task_space import TaskSpace

if TYPE_CHECKING:  # pragma: no cover
    from .kernels.layout import Layout
    from .kernels.workspace import Workspace

PHASE_FREE, PHASE_BLEND, PHASE_CONTACT = 0, 1, 2


@dataclass(frozen=True)
class PhaseSwitch:
    """When force axes switch from the free-space to the contact reference.

    Attributes:
        detection: ``"scheduled"`` (at ``time`` [s]) or ``"threshold"`` (when the
            measured force exceeds ``threshold`` [N]).
        time: scheduled contact time [s].
        threshold: contact force threshold [N].
        blend_time: duration [s] of the C2 blend of the references (0: a hard switch).
    """

    detection: str = "scheduled"
    time: float = 0.0833
    threshold: float = 0.5
    blend_time: float = 0.005


#: InnerLaw.force_feedforward values, in the order of kernels.control.inner_law's FFMODE
FORCE_FEEDFORWARD = ("measured", "desired", "none")


@dataclass(frozen=True, eq=False)
class InnerLaw:
    """The inner law's settings (eq. 25-29), arrays per task axis (m,).

    Attributes:
        mode: ``"model_based"`` or ``"robust"``.
        K: gain on Z [N s/m | N m s/rad] (m,).
        K1, K2, K3: robust bounds [kg], [kg/m], [N] (m,) (robust mode only).
        delta_z: boundary layer [m/s] (robust mode, fixed layer).
        feedforward: compute xddot_r (False: xddot_r = 0 on the contact side).
        force_derivative_cutoff: cutoff [Hz] of the dirty derivative of the force.
        cond_max, damping: the damped-Lambda guard (cond(Lambda^-1) above cond_max
            is damped with rho^2 = damping s_max^2).
        layer_inv_gain: (m,) 1 / g_i [m/(N s)] of the sampled boundary layer
            delta_i = K_s,i / g_i (robust mode); None: the fixed ``delta_z``.
        force_feedforward: F_e: ``"measured"`` (the sensor's), ``"desired"`` (s f_d on
            the force axes) or ``"none"``.
        integral: omega_I [1/s] of the integral action on Z, F -= omega_I K int Z dt
            (0: off); on the position axes, and on a force axis until its contact
            reference takes over (then held or reset: ``integral_contact``).
        integral_limit: (m,) the clamp of each axis' integral force |K_I,ii S_i| [N | N m]
            (anti-windup); None: no clamp.
        integral_contact: a force axis' integral once its contact begins: ``"hold"``
            (frozen, still applied) or ``"reset"`` (faded out by 1 - s, then 0).
        delay_steps: tau_c of the sensor-delay compensation in control periods (0: off;
            :mod:`fatimp_nd.kernels.delay`, FAT reference only): the force axes use the
            predicted force f_pred in place of the measured one.
        delay_model: ``"extrapolate"``: f_pred = f_meas + k_e' (x(t) - x(t - tau_c)) +
            tau_c udot, u = f_meas - k_e' x(t - tau_c) (the surface seen at t - tau_c);
            ``"fat"``: f_pred = f_meas + k_e' (x(t) - x(t - tau_c)) - W_g . (Z(t) -
            Z(t - tau_c)) (g_hat's model change over the window); ``"stiffness"``: without
            the W_g term.
        delay_cutoff: ``"extrapolate"``: the cutoff [Hz] of udot's dirty derivative.
        delay_curvature: ``"extrapolate"``: the cutoff [Hz] of the curvature term
            (tau_c (1/w_u - T/2) + tau_c^2/2) u'' (0: off; docs/derivation.md).
        encoder_stiffness: k_c [N/m] of the encoder feed-forward (``force_feedforward =
            "desired"`` only): F_e = s (f_d + k_c HP2(x)) on the force axes, HP2 =
            (s / (s + w_c))^2 (0: off; kernels.control.encoder_feedforward).
        encoder_cutoff: its w_c / (2 pi) [Hz].
        friction: the joint-friction compensation (model-based law): (b, c, v_eps), b
            (nv,) [N m s/rad], c (nv,) [N m], v_eps [rad/s]; the law uses nle + b v +
            c tanh(v / v_eps) in place of nle. None: off.
    """

    mode: str
    K: np.ndarray
    K1: np.ndarray | None = None
    K2: np.ndarray | None = None
    K3: np.ndarray | None = None
    delta_z: float = 1e-3
    feedforward: bool = True
    force_derivative_cutoff: float = 300.0
    cond_max: float = 1e6
    damping: float = 1e-4
    layer_inv_gain: np.ndarray | None = None
    force_feedforward: str = "measured"
    integral: float = 0.0
    integral_limit: np.ndarray | None = None
    integral_contact: str = "hold"
    delay_steps: int = 0
    delay_model: str = "extrapolate"
    delay_cutoff: float = 100.0
    delay_curvature: float = 0.0
    encoder_stiffness: float = 0.0
    encoder_cutoff: float = 0.0
    friction: tuple[np.ndarray, np.ndarray, float] | None = None


@dataclass(frozen=True, eq=False)
class Posture:
    """Null-space posture tau_0 = kp (q_p - q) - kd v + nle (used when nv > m).

    Attributes:
        kp, kd: (nv,) gains [N m/rad], [N m s/rad].
        q: (nq,) posture, or None for the configuration at the first step.
    """

    kp: np.ndarray
    kd: np.ndarray
    q: np.ndarray | None = None


class TaskController(OwnWorkspace):
    """FAT adaptive impedance control (or a baseline) in task space.

    Args:
        robot: the robot model the controller uses.
        task_space: the controlled frame's selected axes (its own Data).
        free_space: the free-space targets of all m axes (eq. 24/32).
        desired_positions: (m,) x_d(t) [m | rad] per axis; None holds the start value.
        force_axes: task indices (n,) of the force-controlled axes.
        desired_forces: (n,) f_d(t) [N] per force axis.
        reference: the contact reference of the force axes (None without force axes).
        switch: the contact phase switch.
        law: the inner law.
        posture: the null-space posture (None: no posture torque).
        control_dt: controller period [s].

    The law's state and work arrays live in a kernel workspace: a run's once attached
    (:meth:`attach`), else the controller's own, built from its settings at the first
    :meth:`step` or read of one of its arrays (``xd``, ``Z``, ``tau``, ``in_contact``, ...;
    :class:`~fatimp_nd.own_workspace.OwnWorkspace`), again after each :meth:`reset`.
    """

    _ATTACHED = frozenset({"_ws", "xd", "xdot_r", "xddot_r", "Z", "F", "tau", "Lam", "Linv",
                           "fd", "t_start", "tau_c", "phase", "_q", "_v", "_fm",
                           "z_integral"})

    def __init__(self, robot: RobotModel, task_space: TaskSpace, free_space: FreeSpaceTarget,
                 desired_positions: Sequence[Profile | None], force_axes: Sequence[int],
                 desired_forces: Sequence[Profile], reference: ContactReference | None,
                 switch: PhaseSwitch, law: InnerLaw, posture: Posture | None,
                 control_dt: float):
        self.robot = robot
        self.ts = task_space
        m, nv = task_space.m, robot.nv
        self.m, self.nv = m, nv
        self.dt = control_dt
        self.xd_prof = list(desired_positions)
        self.force_idx = np.array(force_axes, dtype=int)
        self.n_f = int(self.force_idx.size)
        self.fd_prof = list(desired_forces)
        self.free = free_space
        self.detection = switch.detection
        self.t_contact_sched = switch.time
        self.threshold = switch.threshold
        self.blend = switch.blend_time
        self.cref = reference
        self.law = law
        self.mode = law.mode
        self.K = law.K
        self.delta_z = law.delta_z
        self.feedforward = law.feedforward
        self.wc = 2.0 * math.pi * law.force_derivative_cutoff
        if self.mode == "robust":
            self.K1, self.K2, self.K3 = law.K1, law.K2, law.K3
        self.sampled_layer = law.layer_inv_gain is not None
        self._inv_g = law.layer_inv_gain  # (m,) 1 / g_i [m/(N s)] (sampled layer) or None
        self.force_ff = law.force_feedforward
        # Lambda, singularity guard and null-space posture (nv > m)
        self._need_lambda = self.mode == "model_based" or nv > m
        self.cond_max = law.cond_max
        self.sing_damping = law.damping
        self._det_ratio = m**m / law.cond_max
        self._tiny = 1e-300
        self.kp_post = posture.kp if posture is not None else np.zeros(nv)
        self.kd_post = posture.kd if posture is not None else np.zeros(nv)
        self.posture_on = nv > m and bool(self.kp_post.any() or self.kd_post.any())
        self._q_post_cfg = posture.q if posture is not None else None
        self.reset()

    def reset(self) -> None:
        """Back to the state before the run (filters, weights, phases).

        The law's state and work arrays live in a kernel workspace
        (:mod:`fatimp_nd.kernels`): the controller leaves the one it is attached to (its
        own or a run's), and its own is built again from this object's settings at the
        next :meth:`step` or read of one of its arrays (so a changed setting, e.g.
        ``posture_on``, takes effect), unless a run attaches its workspace first.
        """
        self.free.reset()
        if self.cref is not None:
            self.cref.reset()
        self._q_post = None if self._q_post_cfg is None else self._q_post_cfg.copy()
        self._drop()

    # ------------------------------------------------------------------ kernels
    def pack(self, lay: Layout) -> None:
        """Declare the controller's blocks, its initial state and its contact reference
        in a workspace layout (:mod:`fatimp_nd.kernels`); the state packed is the reset
        one. The controller's pin.Data is ``ts.data`` (:meth:`point`).
        """
        m, nv, nf, nq = self.m, self.nv, self.n_f, self.robot.nq
        for name, v in (("NQ", nq), ("NV", nv), ("M", m), ("NF", nf), ("FIRST", 1),
                        ("ANYC", 0), ("MODE", 0 if self.mode == "model_based" else 1),
                        ("POST", int(self.posture_on)), ("NEEDLAM", int(self._need_lambda)),
                        ("FFWD", int(self.feedforward)),
                        ("DETECT", 0 if self.detection == "scheduled" else 1),
                        ("EUCLID", int(self.robot.euclidean)), ("NT", 1), ("H", 0)):
            lay.set(name, v)
        self.ts.pack(lay, "ctrl")
        for name in ("Q", "QPOST"):
            if lay.size(name) != nq:
                lay.block(name, nq)
        for name in ("V", "TAUCMD", "QDIFF", "TAU0", "NVTMP"):
            if lay.size(name) != nv:
                lay.block(name, nv)
        lay.block("FMEAS", m)
        for name in ("X0", "XD", "XDD", "XDDD", "E", "EDOT", "EF", "VR", "AR", "XDOTR", "XDDOTR",
                     "Z", "F", "HV", "EIGW"):
            lay.block(name, m)
        free = self.free
        lay.block("FLAM", free.lam)
        lay.block("FGAM", free.gam)
        lay.block("FKFM", free.kf_over_md)
        lay.block("FEF", np.array(free._ef, float))
        K = np.asarray(self.K, dtype=float)
        lay.block("KZ", K.ravel())  # (m,) diagonal or (m*m,) row-major full matrix
        lay.set("KFULL", int(K.ndim == 2))
        lay.iblock("FIL", self.force_idx)
        for name in ("FF", "FD", "FDD", "FDDD", "FDOT", "FFILT", "SBL", "SDBL", "TAUC", "CVR",
                     "CAR"):
            lay.block(name, nf)
        lay.block("TSTART", np.full(nf, math.inf))
        lay.iblock("IC", np.zeros(nf, dtype=np.int64))
        lay.iblock("PHASE", np.zeros(nf, dtype=np.int64))
        lay.block("LCH", nv * nv)
        lay.block("JMINV", m * nv)
        for name in ("LINV", "LAM", "UL", "EIGV", "EIGT"):
            lay.block(name, m * m)
        lay.block("WTMP", max(m, nv))
        lay.block("KP", self.kp_post)
        lay.block("KD", self.kd_post)
        lay.block("QPOST", self._q_post if self._q_post is not None else np.full(nq, np.nan))
        if self.mode == "robust":
            lay.block("ROB", np.concatenate([self.K1, self.K2, self.K3]))
        lay.set("LAYER", int(self.sampled_layer))  # delta_i = K_s,i / g_i
        lay.block("INVG", self._inv_g if self.sampled_layer else m)
        lay.set("FFMODE", FORCE_FEEDFORWARD.index(self.force_ff))
        ek = self.law.encoder_stiffness
        lay.set("XHPON", int(ek > 0.0 and nf > 0))
        if ek > 0.0 and nf > 0:  # the encoder feed-forward (kernels.control.encoder_feedforward)
            lay.block("XHP", 2 * nf)  # (nf, 2) [m] the two low-pass states of x
            lay.sc("XHPK", ek)  # [N/m]
            lay.sc("XHPA", 1.0 - math.exp(-2.0 * math.pi * self.law.encoder_cutoff * self.dt))
        if self.law.integral > 0.0:  # the integral action on Z (kernels z_integral)
            KI = self.law.integral * K  # (m,) or (m, m) [N/m | N m/rad]
            kii = np.diag(KI) if KI.ndim == 2 else KI  # (m,)
            flim = (np.full(m, math.inf) if self.law.integral_limit is None
                    else np.broadcast_to(np.asarray(self.law.integral_limit, float), (m,)))
            lay.set("INTEG", 1)
            lay.set("INTEGHOLD", int(self.law.integral_contact == "hold"))
            lay.block("KI", KI.ravel())
            lay.block("ZINT", m)
            lay.block("ZIW", m)
            lay.block("ZILIM", np.where(kii > 0.0, flim / np.where(kii > 0.0, kii, 1.0),
                                        0.0))  # (m,) [m | rad]
        else:
            lay.set("INTEG", 0)
        fr = self.law.friction
        lay.set("CFRIC", int(fr is not None))
        if fr is not None:  # the friction compensation (kernels.control.inner_law)
            if self.mode != "model_based":
                raise ArgumentError("the friction compensation needs the model-based law")
            b, c, veps = fr
            lay.block("CFNB", -np.asarray(b, dtype=float))  # (nv,) -b [N m s/rad]
            lay.block("CFNC", -np.asarray(c, dtype=float))  # (nv,) -c [N m]
            lay.block("CFT", nv)  # (nv,) [N m]
            lay.sc("CINVEPS", 1.0 / veps)  # [s/rad]
        kdc = self.law.delay_steps
        lay.set("DCOMP", int(kdc > 0))
        if kdc > 0:  # the sensor-delay compensation (kernels.delay)
            from .controllers.fat import FatContactTarget
            from .kernels.fat import KIND_ID as FAT_ID

            dref = self.cref
            if (nf == 0 or not isinstance(dref, FatContactTarget)
                    or dref.kernel_id() != FAT_ID):
                raise ArgumentError("the delay compensation needs force axes and the FAT "
                                    "contact reference (controller.kind = \"fat\")")
            lay.set("DC_K", kdc)
            lay.set("DC_HEAD", 0)
            lay.set("DC_MODE", ("fat", "stiffness", "extrapolate").index(self.law.delay_model))
            lay.sc("DCWC", 2.0 * math.pi * self.law.delay_cutoff)  # [rad/s]
            lay.sc("DCWC2", 2.0 * math.pi * self.law.delay_curvature)  # [rad/s], 0: off
            lay.block("DCUF", 3 * nf)  # (3 nf,): low-pass states of u [N], udot, u''
            lay.block("DCRING", nf * (kdc + 1))  # (nf, kdc + 1) [N]
            lay.block("DCORR", nf)  # (nf,) [N]
            lay.iblock("DCON", np.zeros(nf, dtype=np.int64))
            basis = dref.bank.basis  # Z(t - tau_c): Z(t) rotated back per harmonic
            ang = basis.w * kdc * self.dt * np.arange(1, basis.h + 1)  # (h,) [rad]
            lay.block("DCROT", np.concatenate([np.cos(ang), np.sin(ang)]))  # (2 h,)
        for name, v in (("DT", self.dt), ("WC", self.wc), ("THRESH", self.threshold),
                        ("TSCHED", self.t_contact_sched), ("BLEND", self.blend),
                        ("DETR", self._det_ratio), ("TINY", self._tiny),
                        ("CONDMAX", self.cond_max), ("SDAMPING", self.sing_damping),
                        ("MAXCOND", 1.0), ("DZ", self.delta_z)):
            lay.sc(name, v)
        lay.iblock("XDPROF", [-1 if p is None else lay.profile(p) for p in self.xd_prof])
        lay.iblock("FDPROF", [lay.profile(p) for p in self.fd_prof])
        if nf:
            from .kernels.control import KIND_PYTHON

            cref = self._reference()
            if cref.kernel_id() is None:  # a Python reference: the kernels wait for it
                lay.set("KIND", KIND_PYTHON)
                lay.set("DIAGW", len(cref.diagnostics))
                lay.block("REFS", len(cref.diagnostics) * nf)
            else:
                cref.pack(lay)
        else:
            from .kernels.control import KIND_NONE

            lay.set("KIND", KIND_NONE)
            lay.set("DIAGW", 0)

    def point(self, lay: Layout) -> dict[str, np.ndarray]:
        """The addresses of the controller's pin.Data members (``ts.data``)."""
        return self.ts.point(lay, "ctrl")

    def attach(self, ws: Workspace) -> None:
        """Make the controller's public arrays (and its task space's, its reference's)
        views of a built workspace: the kernels update them in place.
        """
        m, nf = self.m, self.n_f
        self._ws = ws
        self.xd = ws.view("XD")
        self.xdot_r = ws.view("XDOTR")
        self.xddot_r = ws.view("XDDOTR")
        self.Z = ws.view("Z")
        self.F = ws.view("F")
        self.tau = ws.view("TAUCMD")
        self.Lam = ws.view("LAM", (m, m))
        self.Linv = ws.view("LINV", (m, m))
        self.fd = ws.view("FD")
        self.t_start = ws.view("TSTART")
        self.tau_c = ws.view("TAUC")
        self.phase = ws.ints("PHASE")
        self._q, self._v, self._fm = ws.view("Q"), ws.view("V"), ws.view("FMEAS")
        self.ts.attach(ws, "ctrl")
        self.z_integral = ws.view("ZINT") if self.law.integral > 0.0 else None  # (m,) int Z dt
        if nf and self._reference().kernel_id() is not None:
            self._reference().attach(ws)

    def _standalone(self) -> Workspace:
        """This controller's own workspace (its Data, its reference), built from its
        settings and attached (at the first use on its own: OwnWorkspace).
        """
        from .kernels import layout, workspace

        lay = layout.Layout()
        self.pack(lay)
        keep = self.point(lay)
        self.attach(workspace.Workspace(lay, [keep]))
        return self._ws

    @property
    def in_contact(self) -> np.ndarray:
        """(n,) bool: the force axes whose contact phase has begun."""
        ic: np.ndarray = self._ws.ints("IC") != 0
        return ic

    @property
    def damped_steps(self) -> int:
        """Control steps whose Lambda was damped (cond > cond_max)."""
        return int(self._ws.iw[_slots().DAMPED])

    @property
    def max_condition(self) -> float:
        """Largest cond(Lambda^-1) met where it was computed (1 before)."""
        return self._ws.sc("MAXCOND")

    # ------------------------------------------------------------------ step
    def step(self, t: float, q: np.ndarray, v: np.ndarray, f_meas: np.ndarray) -> np.ndarray:
        """Joint torques (nv,) [N m] from time t [s], state (q, v) and the measured force.

        Args:
            f_meas: (m,) measured force the robot exerts along each task axis [N].

        One ``pin.computeAllTerms`` on the controller's Data, then the law's kernels
        (:func:`fatimp_nd.kernels.control.ctrl_step`): phases, references, Z, the inner
        law, Lambda, posture. Returns ``tau`` (a view, reused by the next call).
        """
        from .kernels import sim as K

        ws = self._ws
        model, data = self.robot.model, self.ts.data
        pin.computeAllTerms(model, data, q, v)
        self._q[:] = q
        self._v[:] = v
        self._fm[:] = f_meas
        if self.posture_on and not self.robot.euclidean:
            qp = ws.view("QPOST")
            dq = ws.view("QDIFF")
            dq[:] = 0.0 if np.isnan(qp[0]) else pin.difference(model, q, qp)
        st = ws.call(K.E_CTRL_A, t=t)
        if st == K.NEED_REF:  # a contact reference in Python: the kernels wait for it
            self._python_reference(t)
            st = ws.call(K.E_CTRL_BB)
        else:
            st = ws.call(K.E_CTRL_B)
        if st != K.GO:  # M not positive definite
            self.tau[:] = math.nan
        return self.tau

    def _inner(self, data: pin.Data, f_meas: np.ndarray) -> np.ndarray:
        """The inner law alone (eq. 25-29, Lambda, posture) on the present state: Z,
        xdot_r, xddot_r and the task quantities as they are in the workspace (after a
        :meth:`step`, or set through the views), ``data`` the controller's Data after
        ``ts.update`` (its M, nle are read). For tests and benchmarks of the law.
        """
        from .kernels import sim as K

        if data is not self.ts.data:
            raise ValueError("_inner reads the controller's own Data (ts.data)")
        self._fm[:] = f_meas
        if self._ws.call(K.E_INNER) != K.GO:
            self.tau[:] = math.nan
        return self.tau

    @property
    def s_blend(self) -> np.ndarray:
        """(n,) the contact blend s of eq. 30 per force axis at the last step (view)."""
        return self._ws.view("SBL")

    def _python_reference(self, t: float) -> None:
        """A reference without a kernel: its ``step`` on the inputs the kernels prepared,
        its xdot_r, xddot_r back into the workspace (CVR, CAR) and its diagnostics.
        """
        ws, fil = self._ws, self.force_idx
        cx, cxd = ws.view("CX"), ws.view("CXDOT")
        cref = self.cref
        assert cref is not None  # NEED_REF: pack declared a Python reference (_reference)
        cref.step(t, ws.view("TAUC"), cx[fil], cxd[fil], ws.view("FF"), ws.view("FDOT"),
                  ws.view("FD"), ws.view("FDD"), ws.view("FDDD"), self.in_contact,
                  self.feedforward, self.dt)
        ws.view("CVR")[:] = cref.xdot_r
        ws.view("CAR")[:] = cref.xddot_r
        d = ws.view("REFS")
        n = self.n_f
        for i, name in enumerate(cref.diagnostics):
            d[i * n:(i + 1) * n] = cref.diag[name]

    def _reference(self) -> ContactReference:
        """The contact reference, which force axes need (``reference`` given)."""
        if self.cref is None:
            raise ArgumentError(f"{self.n_f} force axes need a contact reference; got None")
        return self.cref


def _slots() -> ModuleType:
    from .kernels import slots

    return slots
