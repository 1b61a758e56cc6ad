"""The task-space controller: phases, references and the inner law (eq. 25-29).

One :class:`TaskController` serves every controller kind: the kinds differ only
in the contact-phase reference on force axes (a
:class:`~fatimp_nd.impedance.ContactReference`), while free-space targets,
phase switching, the inner law and ``tau = J^T F`` are shared.

Inner law, per task axis, with Z = xdot - xdot_r (eq. 27):

- ``model_based``: F = Lambda (xddot_r - Jdot v + J M^-1 nle) + F_e - K Z, i.e.
  Lambda xddot_r + mu + p + F_e - K Z with mu + p = Lambda (J M^-1 nle - Jdot v)
  computed exactly by Pinocchio; then Lambda Zdot = -K Z.
- ``robust`` (the paper's eq. 25-26): F = F_s - K Z + F_e with
  F_s,i = -(K1_i |xddot_r| + K2_i |xdot| |xdot_r| + K3_i) Z_i / (|Z_i| + delta_z),
  and K1..K3 either given or ``auto``: bounds of |Lambda|, |C_x|/|xdot| and
  |p| sampled over the joint box by Pinocchio (eq. 28-29), times a margin.

The controller sees only t, q, v and the measured force (m,) along the task axes.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .config import Experiment
from .exceptions import ConfigError
from .impedance import ContactReference, FreeSpaceTarget, make_fat_target
from .linalg import inv_small, smoothstep5
from .robot import RobotModel
from .task_space import TaskSpace, rpy_matrix

PHASE_FREE, PHASE_BLEND, PHASE_CONTACT = 0, 1, 2


def _vec(v, m: int) -> np.ndarray:
    return np.full(m, float(v)) if np.isscalar(v) else np.asarray(v, dtype=float)


class TaskController:
    """FAT adaptive impedance control (or a baseline) in task space.

    Args:
        exp: the experiment (task, gains, contact switching).
        robot: the robot model the controller uses (its own Data).
        contact_reference: the force-axis reference; None builds the FAT one.
    """

    def __init__(self, exp: Experiment, robot: RobotModel,
                 contact_reference: ContactReference | None = None):
        self.exp = exp
        task = exp.task
        self.robot = robot
        try:
            robot.frame_id(task.frame)
        except Exception as e:
            raise ConfigError("task.frame", str(e)) from None
        self.ts = TaskSpace(robot, task.frame, task.names, rpy_matrix(task.rotation_rpy),
                            task.reference_rotation())
        m, nv = self.ts.m, robot.nv
        if m > nv:
            raise ConfigError("task.axes", f"{m} task axes but the robot has only {nv} joints "
                              "(degrees of freedom); select at most that many axes")
        self.m, self.nv = m, nv
        self.dt = exp.simulation.control_dt
        ax = task.axes
        self.xd_prof = [a.desired_position for a in ax]
        self.force_idx = np.array([i for i, a in enumerate(ax) if a.is_force], dtype=int)
        self.n_f = int(self.force_idx.size)
        self.fd_prof = [ax[i].desired_force for i in self.force_idx]
        fs = [a.free_space for a in ax]
        self.free = FreeSpaceTarget([g.m_d for g in fs], [g.b_d for g in fs],
                                    [g.k_d for g in fs], [g.k_f for g in fs])
        c = exp.contact
        self.detection = c.detection
        self.t_contact_sched = c.time
        self.threshold = c.threshold
        self.blend = c.blend_time
        if contact_reference is None and self.n_f:
            contact_reference = make_fat_target([ax[i] for i in self.force_idx], c.threshold)
        self.cref = contact_reference
        fat0 = ax[self.force_idx[0]].fat if self.n_f else None
        self.time_origin = fat0.time_origin if fat0 else "contact"
        cc = exp.controller
        self.mode = cc.mode
        self.K = _vec(cc.K, m)
        self.delta_z = cc.delta_z
        self.feedforward = cc.xddot_r == "filtered"
        self.wc = 2.0 * math.pi * cc.force_derivative_cutoff
        if self.mode == "robust":
            self.K1, self.K2, self.K3 = self._robust_gains(cc)
        # state and work arrays (preallocated; the step allocates nothing big)
        self.xd = np.zeros(m)
        self.xd_d = np.zeros(m)
        self.xd_dd = np.zeros(m)
        self.xdot_r = np.zeros(m)
        self.xddot_r = np.zeros(m)
        self.Z = np.zeros(m)
        self.F = np.zeros(m)
        self.tau = np.zeros(nv)
        self.Minv = np.zeros((nv, nv))
        self.JMinv = np.zeros((m, nv))
        self.Linv = np.zeros((m, m))
        self.Lam = np.zeros((m, m))
        self.h = np.zeros(m)
        self._w = np.zeros(m)
        n = self.n_f
        self.fd = np.zeros(n)
        self.fd_d = np.zeros(n)
        self.fd_dd = np.zeros(n)
        self.fdot = np.zeros(n)
        self.in_contact = np.zeros(n, dtype=bool)
        self.t_start = np.full(n, math.inf)
        self.tau_c = np.zeros(n)
        self.phase = np.zeros(n, dtype=int)
        self._xf = np.zeros(n)
        self._vf = np.zeros(n)
        self._ff = np.zeros(n)
        self._fil = self.force_idx.tolist()
        self._float_cref = hasattr(self.cref, "step_lists")
        self._xd, self._xd_d, self._xd_dd = [0.0] * m, [0.0] * m, [0.0] * m
        self._e, self._edot, self._ef = [0.0] * m, [0.0] * m, [0.0] * m
        self._ffl, self._fdl, self._fd_dl, self._fd_ddl = ([0.0] * n for _ in range(4))
        self._ffiltl, self._fdotl = [0.0] * n, [0.0] * n
        self.saturations = 0
        # Lambda, singularity guard and null-space posture (nv > m)
        self._need_lambda = self.mode == "model_based" or nv > m
        sc = cc.singularity
        self.cond_max = sc.cond_max
        self.sing_damping = sc.damping
        self._det_ratio = m**m / sc.cond_max
        self._tiny = 1e-300
        self._UL = np.zeros((m, m))
        self.damped_steps = 0
        self.max_condition = 1.0
        pc = cc.posture
        self.kp_post = _vec(pc.kp, nv)
        self.kd_post = _vec(pc.kd, nv)
        for nm, g in (("kp", self.kp_post), ("kd", self.kd_post)):
            if g.size != nv:
                raise ConfigError(f"controller.posture.{nm}", f"has {g.size} values; the "
                                  f"robot has nv = {nv} joints")
        self.posture_on = nv > m and bool(self.kp_post.any() or self.kd_post.any())
        self._q_post_cfg = self._posture_target(pc.q)
        self._q_post = None
        self.tau0 = np.zeros(nv)
        self._nvtmp = np.zeros(nv)
        self._q = np.zeros(robot.nq)
        self._v = np.zeros(nv)
        self.reset()

    # ------------------------------------------------------------------ setup
    def _posture_target(self, q) -> np.ndarray | None:
        """The configured posture (nq,), or None for the configuration at the first step."""
        if q is None:
            return None
        if isinstance(q, str):
            postures = self.robot.reference_postures()
            if q not in postures:
                raise ConfigError("controller.posture.q", f"unknown reference posture '{q}'; "
                                  f"defined: {', '.join(postures) or 'none (no SRDF)'}")
            return postures[q]
        qa = np.asarray(q, dtype=float)
        if qa.size != self.robot.nq:
            raise ConfigError("controller.posture.q", f"has {qa.size} values; the robot has "
                              f"nq = {self.robot.nq}")
        return qa

    def _robust_gains(self, cc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        need = [k for k, v in (("K1", cc.K1), ("K2", cc.K2), ("K3", cc.K3)) if v == "auto"]
        q0 = (np.asarray(self.exp.robot.q0, float) if self.exp.robot.q0 is not None
              else self.robot.neutral())
        bounds = auto_bounds(self.robot, self.ts, q_center=q0, radius=cc.auto_radius) \
            if need else None
        out = []
        for i, (name, v) in enumerate((("K1", cc.K1), ("K2", cc.K2), ("K3", cc.K3))):
            if v == "auto":
                out.append(np.full(self.m, cc.auto_margin * bounds[i]))
            else:
                out.append(_vec(v, self.m))
            del name
        return out[0], out[1], out[2]

    def reset(self) -> None:
        """Back to the state before the run (filters, weights, phases)."""
        self.free.reset()
        if self.cref is not None:
            self.cref.reset()
        self.in_contact[:] = False
        self.t_start[:] = math.inf
        self.phase[:] = PHASE_FREE
        self.fdot[:] = 0.0
        n = self.n_f
        self._ic = [False] * n
        self._t_start = [math.inf] * n
        self._s, self._sd = [0.0] * n, [0.0] * n
        self._phase_l = [PHASE_FREE] * n
        self._ffiltl = [0.0] * n
        self._ef = [0.0] * self.m
        self._any_contact = False
        self.saturations = 0
        self._first = True
        self.damped_steps = 0
        self.max_condition = 1.0
        self._q_post = None if self._q_post_cfg is None else self._q_post_cfg.copy()

    # ------------------------------------------------------------------ step
    def step(self, t: float, q: np.ndarray, v: np.ndarray, f_meas: np.ndarray) -> np.ndarray:
        """Joint torques (nv,) [N m] from time t [s], state (q, v) and the measured force.

        Args:
            f_meas: (m,) measured force the robot exerts along each task axis [N].

        Per-axis arithmetic is done on Python floats (numpy calls cost ~0.3 us each at
        this size); the arrays the log and the inner law read are filled once.
        """
        ts, dt = self.ts, self.dt
        data = ts.update(q, v)
        self._q[:] = q
        self._v[:] = v
        x, xdot = ts.x.tolist(), ts.xdot.tolist()
        if self._first:
            self._x0 = x[:]
            self._first = False
        # desired positions (free-space targets) -------------------------------------
        xd, xd_d, xd_dd, e, edot = self._xd, self._xd_d, self._xd_dd, self._e, self._edot
        for i, p in enumerate(self.xd_prof):
            if p is None:
                xd[i], xd_d[i], xd_dd[i] = self._x0[i], 0.0, 0.0
            else:
                xd[i], xd_d[i], xd_dd[i] = p.eval(t)
            e[i] = x[i] - xd[i]
            edot[i] = xdot[i] - xd_d[i]
        self.xd[:] = xd
        # force axes: desired force, filtered force derivative, phase -----------------
        fil = self._fil
        e_f = self._ef
        n_f = self.n_f
        if n_f:
            fm = f_meas.tolist()
            ff, fd, fd_d, fd_dd = self._ffl, self._fdl, self._fd_dl, self._fd_ddl
            ffilt, fdot = self._ffiltl, self._fdotl
            wc = self.wc
            a = min(wc * dt, 1.0)
            for k, p in enumerate(self.fd_prof):
                fk = fm[fil[k]]
                ff[k] = fk
                fd[k], fd_d[k], fd_dd[k] = p.eval(t)
                # dirty derivative: fdot = wc (f - f_filt), f_filt' = fdot
                fdot[k] = wc * (fk - ffilt[k])
                ffilt[k] += (fk - ffilt[k]) * a
                e_f[fil[k]] = fk - fd[k]
            self.fd[:] = fd
            self._phases(t, ff)
        vr, ar = self.free.step_lists(e, edot, xd_d, xd_dd, e_f, dt)
        if n_f and self._any_contact:
            cr = self.cref
            tau_c = self.tau_c
            for k in range(n_f):
                ts_k = self._t_start[k]
                tau_c[k] = (t - ts_k if t > ts_k else 0.0) if self.time_origin == "contact" \
                    else t
            xf = [x[i] for i in fil]
            vf = [xdot[i] for i in fil]
            if self._float_cref:  # the reference takes floats: no array round trip
                cvr, car = cr.step_lists(t, tau_c.tolist(), xf, vf, ff, fdot, fd, fd_d, fd_dd,
                                         self._ic, self.feedforward, dt)
            else:
                self._xf[:] = xf
                self._vf[:] = vf
                self._ff[:] = ff
                self.fdot[:] = fdot
                self.fd_d[:] = fd_d
                self.fd_dd[:] = fd_dd
                cr.step(t, tau_c, self._xf, self._vf, self._ff, self.fdot, self.fd, self.fd_d,
                        self.fd_dd, self.in_contact, self.feedforward, dt)
                cvr, car = cr.xdot_r.tolist(), cr.xddot_r.tolist()
            sl, sdl = self._s, self._sd
            for k, i in enumerate(fil):
                s_, sd_ = sl[k], sdl[k]
                vf, af = vr[i], ar[i]
                vr[i] = (1.0 - s_) * vf + s_ * cvr[k]
                ar[i] = (1.0 - s_) * af + s_ * car[k] + sd_ * (cvr[k] - vf)
        self.xdot_r[:] = vr
        self.xddot_r[:] = ar
        np.subtract(ts.xdot, self.xdot_r, out=self.Z)
        return self._inner(data, f_meas)

    def _phases(self, t: float, f: list) -> None:
        ic = self._ic
        ts_ = self._t_start
        for k in range(self.n_f):
            if not ic[k]:
                hit = (t >= self.t_contact_sched) if self.detection == "scheduled" \
                    else (f[k] > self.threshold)
                if hit:
                    ic[k] = True
                    ts_[k] = t
                    self.in_contact[k] = True
                    self.t_start[k] = t
                    self._any_contact = True
            if not ic[k]:
                self._s[k] = self._sd[k] = 0.0
                ph = PHASE_FREE
            elif self.blend > 0.0:
                u = (t - ts_[k]) / self.blend
                s, ds = smoothstep5(u)
                self._s[k], self._sd[k] = s, ds / self.blend
                ph = PHASE_CONTACT if u >= 1.0 else PHASE_BLEND
            else:
                self._s[k], self._sd[k] = 1.0, 0.0
                ph = PHASE_CONTACT
            if self._phase_l[k] != ph:
                self._phase_l[k] = ph
                self.phase[k] = ph

    def _inner(self, data: pin.Data, f_meas: np.ndarray) -> np.ndarray:
        ts, F, w = self.ts, self.F, self._w
        J = ts.J
        if self._need_lambda:
            pin.cholesky.decompose(self.robot.model, data)  # uses data.M from computeAllTerms
            Minv = pin.cholesky.computeMinv(self.robot.model, data)  # (nv, nv)
            J.dot(Minv, out=self.JMinv)
            self.JMinv.dot(J.T, out=self.Linv)
            self._lambda()
        if self.mode == "model_based":
            self.JMinv.dot(data.nle, out=self.h)
            np.subtract(self.xddot_r, ts.Jdv, out=w)
            w += self.h
            self.Lam.dot(w, out=F)
        else:
            nx = math.sqrt(float(ts.xdot @ ts.xdot))
            nvr = math.sqrt(float(self.xdot_r @ self.xdot_r))
            nar = math.sqrt(float(self.xddot_r @ self.xddot_r))
            np.multiply(self.K1, nar, out=F)
            F += self.K2 * (nx * nvr)
            F += self.K3
            np.abs(self.Z, out=w)
            w += self.delta_z
            np.divide(self.Z, w, out=w)
            F *= w
            np.negative(F, out=F)
        np.multiply(self.K, self.Z, out=w)
        F -= w
        F += f_meas
        if self.posture_on:
            # tau = J^T F + N^T tau_0,  N^T = I - J^T Lambda J M^-1  (dynamically consistent)
            t0 = self.tau0
            if self._q_post is None:
                self._q_post = self._q.copy()
            if self.robot.euclidean:
                np.subtract(self._q_post, self._q, out=t0)
            else:
                t0[:] = pin.difference(self.robot.model, self._q, self._q_post)
            t0 *= self.kp_post
            np.multiply(self.kd_post, self._v, out=self._nvtmp)
            t0 -= self._nvtmp
            t0 += data.nle
            self.JMinv.dot(t0, out=w)
            self.Lam.dot(w, out=self.h)
            F -= self.h
            J.T.dot(F, out=self.tau)
            self.tau += t0
        else:
            J.T.dot(F, out=self.tau)
        return self.tau

    def _lambda(self) -> None:
        """Lam = (J M^-1 J^T)^-1, damped when cond > cond_max (counted, never NaN)."""
        Linv, Lam, m = self.Linv, self.Lam, self.m
        if m <= 3:
            # det / (tr/m)^m <= m^m / cond: a cheap test that never misses cond > cond_max
            if m == 1:
                a = Linv[0, 0]
                if a > self._tiny:
                    Lam[0, 0] = 1.0 / a
                    return
            else:
                tr = float(np.trace(Linv))
                det = _det_small(Linv)
                if tr > 0.0 and det > self._det_ratio * (tr / m) ** m:
                    inv_small(Linv, Lam)
                    return
        else:
            # SPD: |A|_2 <= tr A and |A^-1|_2 <= tr A^-1, so cond_2 <= tr(A) tr(A^-1): a
            # guaranteed bound from two traces; eigen-decompose only when it exceeds cond_max
            try:
                Lam[:] = np.linalg.inv(Linv)
                bound = float(np.trace(Linv)) * float(np.trace(Lam))
                if 0.0 < bound <= self.cond_max:
                    return
            except np.linalg.LinAlgError:
                pass
        s, U = np.linalg.eigh(Linv)  # ascending eigenvalues (m,), vectors (m, m)
        smax = s[-1] if s[-1] > 0.0 else 1.0
        cond = smax / s[0] if s[0] > 0.0 else math.inf
        if cond > self.max_condition:
            self.max_condition = cond
        if cond > self.cond_max:
            self.damped_steps += 1
            rho2 = self.sing_damping * smax * smax
            inv_s = s / (s * s + rho2)
        else:
            inv_s = 1.0 / s
        np.multiply(U, inv_s, out=self._UL)
        np.matmul(self._UL, U.T, out=Lam)

def _det_small(A: np.ndarray) -> float:
    """Determinant of a 2x2 or 3x3 matrix (closed form)."""
    if A.shape[0] == 2:
        return float(A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0])
    return float(A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
                 - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
                 + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]))


def auto_bounds(robot: RobotModel, ts: TaskSpace, n_samples: int = 400,
                seed: int = 0, min_sigma: float = 0.05, q_center: np.ndarray | None = None,
                radius: float = math.inf) -> tuple[float, float, float]:
    """Bounds of eq. (29) over the run's workspace: max |Lambda|, |C_x|/|xdot|, |p|.

    Samples q uniformly in the box q_center +- radius [rad or m] intersected with the
    URDF joint limits (continuous joints in [-pi, pi]; no center: the whole box), skips
    configurations whose task Jacobian has a smallest singular value below
    ``min_sigma`` times its largest (near singular), and returns spectral-norm maxima:
    [kg], [kg/m], [N]. |C_x| is sampled as |C_x(q, xdot) xdot| at unit task velocity.
    """
    model = robot.model
    data = model.createData()
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -np.pi)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, np.pi)
    if q_center is not None and math.isfinite(radius) and model.nq == model.nv:
        lo = np.maximum(lo, q_center - radius)
        hi = np.minimum(hi, q_center + radius)
    kM = kC = kG = 0.0
    for _ in range(n_samples):
        q = lo + (hi - lo) * rng.random(model.nq)
        ts.update_kinematics(q, np.zeros(model.nv))
        J = ts.J.copy()
        sv = np.linalg.svd(J, compute_uv=False)
        if sv[-1] < min_sigma * sv[0]:
            continue
        Minv = pin.computeMinverse(model, data, q)
        Lam = np.linalg.inv(J @ Minv @ J.T)
        Jsharp_T = Lam @ J @ Minv  # (m, nv) dynamically consistent J^{#T}
        g = pin.computeGeneralizedGravity(model, data, q)
        kM = max(kM, np.linalg.norm(Lam, 2))
        kG = max(kG, np.linalg.norm(Jsharp_T @ g))
        # C_x xdot = Jsharp^T (C v) - Lam Jdot v, quadratic in v: sample unit task velocities
        for _k in range(3):
            xd = rng.standard_normal(ts.m)
            xd /= np.linalg.norm(xd)
            v = np.linalg.pinv(J) @ xd
            ts.update_kinematics(q, v)
            cv = pin.nonLinearEffects(model, data, q, v) - g
            mu = Jsharp_T @ cv - Lam @ ts.Jdv
            kC = max(kC, np.linalg.norm(mu))  # |C_x(q, xdot) xdot| with |xdot| = 1
    return kM, kC, kG
