"""The compiled path: an experiment's built parts packed into one workspace, one kernel
call per simulated step.

:class:`CompiledRun` takes the :class:`~fatimp_nd.build.Parts` of an experiment (the
same objects :class:`~fatimp_nd.sim.Simulator` uses), reads every constant and every
initial state from them (so the derived numbers, lambda/gamma, the FAT coefficients,
alpha, the det ratio, K1-K3, are the ones today's code computed), lays them out in the
workspace of :mod:`fatimp_nd.kernels` and runs the loop::

    for k in range(n_steps + 1):
        pin.computeAllTerms(model, data, q, v)    # q, v: views into w
        if sim_step(w, iw): break                 # contact, sensor, controller, log, step

With ``shared=True`` the controller and the plant use one pin.Data: one
``computeAllTerms`` per step serves the controller, the plant's contact kinematics
and the forward dynamics (a = M^-1 (tau - J^T f - nle) from the Cholesky of that M).
``shared=False`` gives the plant its own Data (and, with ``plant_model``, its own
model); ``forward="aba"`` takes the forward dynamics from ``pin.aba`` on the plant's
Data instead of the Cholesky. A plant whose Pinocchio model is equal to the
controller's (``pin.Model ==``: every member, e.g. a ``[plant]`` table with friction or
actuator dynamics only) shares the controller's Data like the controller's own model.

The kernels are compiled by numba when it is present (``FATIMP_JIT=0`` runs them as
Python; ``lists=True`` then runs them on Python lists, ~3x faster than on arrays).
The result is a :class:`~fatimp_nd.results.Trajectory` with today's layout.

:meth:`fatimp_nd.sim.Simulator.run` (``fatimp run``, ``compare``, sweeps) is this loop:
with one Data and the Cholesky where :func:`cholesky_problem` finds nothing against it
(``simulation.forward_dynamics = "auto"`` or ``"cholesky"``: controller and plant on
one model, control every plant step), else with ``forward="aba"``
(``computeJointJacobians`` + ``aba`` on the plant's own Data, the Python plant's calls
in its order, so its trajectories are that plant's bit for bit). The two agree to
rounding (tests/test_forward_dynamics.py).
"""

from __future__ import annotations

import gc
import sys
import time
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np
import pinocchio as pin

from .build import Parts, build
from .config import Experiment
from .config import cholesky_problem as _config_cholesky_problem
from .exceptions import SimulationError
from .kernels import jit as _jit
from .kernels import layout as _layout
from .kernels import sim as _sim
from .kernels import slots as s
from .kernels import workspace as _workspace
from .kernels.plant import DONE, GO, INTEGRATE, JOINT_LIMIT
from .plant import Plant
from .results import Trajectory
from .robot import RobotModel
from .task_space import data_views as _data_views

_LWA = pin.LOCAL_WORLD_ALIGNED
#: the kernel package's modules the driver uses (``jit.python_kernels()`` has the same)
_KERNELS = SimpleNamespace(jit=_jit, layout=_layout, sim=_sim, workspace=_workspace)
#: rows of sensor noise drawn at a time (the same stream as one draw per step)
NOISE_CHUNK = 4096
_RESTART = -1  # the loop's answer when the first-step view check fails


class NotCompilable(NotImplementedError):
    """The experiment uses something the kernels do not cover (named in the message)."""


# ----------------------------------------------------------------- limits
def joint_limit_rows(robot, margin: float):
    """(rows, lower - margin, upper + margin, names, limits) of the bounded 1-coordinate
    joints: the joint-limit check of ``Simulator`` and ``CompiledRun`` (continuous
    joints have no limits). Limits in rad or m.
    """
    m = robot.model
    rows, lo, hi, names, lims = [], [], [], [], []
    for j, info in zip(list(m.joints)[1:], robot.joints(), strict=True):
        if j.nq != 1 or not (np.isfinite(info.lower) and np.isfinite(info.upper)):
            continue
        rows.append(j.idx_q)
        lo.append(info.lower - margin)
        hi.append(info.upper + margin)
        names.append(info.name)
        lims.append((info.lower, info.upper))
    return np.array(rows, dtype=int), np.array(lo), np.array(hi), names, lims


def velocity_limits(robot: RobotModel) -> np.ndarray:
    """URDF velocity limits (nv,) [rad/s | m/s]; inf where none (0) is given."""
    vl = np.asarray(robot.model.velocityLimit, dtype=float)
    return np.where(vl > 0, vl, np.inf)


def state_failure(status: int, t: float, q, v, rows, bad: int, names, lims,
                  margin: float) -> SimulationError:
    """The early stop the state checks (kernel ``check_state``) reported at t [s]:
    JOINT_LIMIT (limit row ``bad`` of ``rows``, named by ``names``, ``lims``) or a
    non-finite state.
    """
    if status == JOINT_LIMIT:
        ql = q[rows]
        jlo, jhi = lims[bad]
        return SimulationError(
            t, f"joint '{names[bad]}' at q = {ql[bad]:.4f} left its limits "
            f"[{jlo:.4f}, {jhi:.4f}] by more than {margin} (state q = {np.round(q, 4)}, "
            f"v = {np.round(v, 4)})")
    return SimulationError(t, f"state became non-finite (q = {q}, v = {v})")


# ----------------------------------------------------------------- the run
def _support(model: pin.Model, jid: int) -> np.ndarray:
    sup = np.zeros(model.nv)
    for j in model.supports[jid]:
        if j == 0:
            continue
        jm = model.joints[j]
        sup[jm.idx_v:jm.idx_v + jm.nv] = 1.0
    return sup


def same_kinematics(a: pin.Model, b: pin.Model) -> bool:
    """True if a and b have the same kinematic tree, exactly: joints (type, axis, indices),
    parents, joint placements and the number of frames. On such models
    ``computeAllTerms`` and ``computeJointJacobians`` at one q give the same joint
    placements and joint Jacobians, bit for bit (the same forward pass); the inertias may
    differ (a ``[plant]`` table's perturbed masses).
    """
    if a is b:
        return True
    if (a.nq, a.nv, a.njoints, len(a.frames)) != (b.nq, b.nv, b.njoints, len(b.frames)):
        return False
    return all(a.parents[i] == b.parents[i] and a.joints[i] == b.joints[i]
               and a.jointPlacements[i] == b.jointPlacements[i] for i in range(1, a.njoints))


def cholesky_problem(exp: Experiment, parts: Parts) -> str | None:
    """Why the run of ``exp`` on ``parts`` cannot take the plant's forward dynamics from
    the controller's ``computeAllTerms`` (one Data, a = M^-1 (tau - J^T f - nle) by the
    Cholesky of that M; ``simulation.forward_dynamics``), or None where it can: what the
    config says (:func:`fatimp_nd.config.cholesky_problem`), then Pinocchio's plant on a
    model exactly equal to the controller's (``pin.Model ==``: joints, frames, inertias,
    armature, gravity, limits, every member), so that M and nle of the controller's Data
    are the plant's.
    """
    why = _config_cholesky_problem(exp.simulation, exp.plant, exp.controller)
    if why is not None:
        return why
    plant = parts.plant
    if not isinstance(plant, Plant):
        return f"the plant {type(plant).__name__} is not Pinocchio's"
    cm, pm = parts.controller.robot.model, plant.robot.model
    if not (pm is cm or pm == cm):
        return "the plant's Pinocchio model is not the controller's"
    return None


@dataclass
class Timing:
    """Seconds spent: packing, loading/compiling the kernels, the step loop."""

    pack: float = 0.0
    kernels: float = 0.0
    loop: float = 0.0


class CompiledRun:
    """One experiment on the kernels.

    Args:
        exp: the experiment.
        parts: its built parts (default ``build(exp)``); they are reset, read, not changed.
        shared: controller and plant share one pin.Data (one computeAllTerms per step).
        plant_model: a pin.Model for the plant other than the controller's (same nq, nv,
            the task frame's name); implies separate Data.
        forward: ``"cholesky"`` (M^-1 from the Cholesky of the plant Data's M) or
            ``"aba"`` (pin.aba on the plant's own Data).
        python: run the kernels as plain Python even when numba compiles them (the
            same source; for tests and the equivalence check).
        lists: Python mode only: run the kernels on Python lists (faster than arrays).
        check_views: compare the kernels' frame quantities with Pinocchio's getFrame*
            at the first step; on a mismatch copy them from Pinocchio every step.
        notice: where one-line notices go (compile, view fallback); default stderr.
    """

    def __init__(self, exp: Experiment, parts: Parts | None = None, shared: bool = True,
                 plant_model: pin.Model | None = None, forward: str = "cholesky",
                 python: bool = False, lists: bool = True, check_views: bool = True,
                 notice=None):
        t0 = time.perf_counter()
        if forward not in ("cholesky", "aba"):
            raise ValueError(f"forward must be 'cholesky' or 'aba', got {forward!r}")
        self.exp = exp
        engine = getattr(getattr(exp, "plant", None), "engine", "pinocchio")
        if engine != "pinocchio":
            raise NotCompilable(f"plant.engine = {engine!r}: the kernels integrate "
                                "Pinocchio's dynamics only")
        self.parts = parts = parts if parts is not None else build(exp)
        self.notice = notice if notice is not None else (
            lambda msg: print(msg, file=sys.stderr, flush=True))
        self.forward = forward
        K = self.K = _jit.python_kernels() if python else _KERNELS
        self.jit = K.jit
        self.lists = lists and not K.jit.JIT
        self.check_views = check_views
        ctrl, robot, sensor = parts.controller, parts.robot, parts.sensor
        self.ctrl, self.robot = ctrl, robot
        ctrl.reset()
        sensor.reset()
        self.cmodel = ctrl.robot.model
        # the plant: Parts.plant where the build makes one (its own model when [plant]
        # perturbs it), else the controller's robot; plant_model overrides both
        self.plant: Any = getattr(parts, "plant", None)
        if self.plant is not None and not isinstance(self.plant, Plant):
            raise NotCompilable(f"the plant {type(self.plant).__name__} (plant.engine): the "
                                "kernels integrate Pinocchio's dynamics only")
        if self.plant is not None:
            self.plant.reset(parts.q0, parts.v0)
            self.probot = self.plant.robot
        else:
            self.probot = robot
        self.pmodel = plant_model if plant_model is not None else self.probot.model
        # a plant model equal to the controller's in every member is the controller's: M,
        # nle, J of the controller's Data are the plant's (a given plant_model stays apart)
        own = not (self.pmodel is self.cmodel
                   or (plant_model is None and self.pmodel == self.cmodel))
        self.shared = shared and not own and forward == "cholesky"
        if (self.pmodel.nq, self.pmodel.nv) != (self.cmodel.nq, self.cmodel.nv):
            raise ValueError("the plant's model must have the controller model's nq and nv")
        self.cdata = ctrl.ts.data
        if self.shared:
            self.pdata = self.cdata
        elif plant_model is None and self.plant is not None:
            self.pdata = self.plant.data
        else:
            self.pdata = self.pmodel.createData()
        self.euclid = robot.euclidean
        self._pack()
        self.timing = Timing(pack=time.perf_counter() - t0)

    # ------------------------------------------------------------ packing
    def _pack(self) -> None:
        exp, parts, ctrl = self.exp, self.parts, self.ctrl
        robot, env, sensor = parts.robot, parts.environment, parts.sensor
        sim = exp.simulation
        cts, pts = ctrl.ts, parts.task_space
        nv, m, nf = robot.nv, ctrl.m, ctrl.n_f
        dt = sim.dt
        self.dt = dt
        self.n_steps = n_steps = int(round(sim.duration / dt))
        self.c_every = c_every = int(round(sim.control_dt / dt))
        l_every = int(round(sim.log_dt / dt))
        n_log = n_steps // l_every + 1
        lay = self.lay = self.K.layout.Layout()
        # the controller, its task space (the controller's role) and its contact
        # reference: the classes' own packers (the state they pack is the reset one)
        cref = ctrl.cref
        if nf and (cref is None or cref.kernel_id() is None):
            raise NotCompilable(f"no kernel for the contact reference {type(cref).__name__}")
        ctrl.pack(lay)
        # sizes, counters, flags of the run
        for name, v in (("CEVERY", c_every), ("LEVERY", l_every), ("NSTEPS", n_steps),
                        ("K", 0), ("KLOG", 0), ("EUCLID", int(self.euclid)),
                        ("FDMODE", 0 if self.forward == "cholesky" else 1), ("LOGON", 1),
                        ("SHAREDM", int(self.shared))):
            lay.set(name, v)
        if cts._all_lin != pts._all_lin or not np.array_equal(cts.S, pts.S):
            raise NotCompilable("the plant's task space differs from the controller's")
        # state and limits
        lay.block("Q", parts.q0)
        lay.block("V", parts.v0)
        lay.block("TAU", nv)
        lay.block("TAUTOT", nv)
        lay.block("ACCEL", nv)
        lay.block("EFFORT", parts.effort)
        # URDF velocity limits (nv,) [rad/s | m/s] of the plant; inf where none (0) is given
        vlim = velocity_limits(self.probot)
        lay.block("VLIM", vlim)
        lay.set("VCHECK", int(np.isfinite(vlim).any()))
        rows, lo, hi, names, lims = joint_limit_rows(self.probot, sim.joint_limit_margin)
        self._lim_names, self._lims = names, lims
        lay.iblock("LIMROWS", rows)
        lay.block("QLO", lo)
        lay.block("QHI", hi)
        lay.set("NLIM", rows.size)
        # the task frame on the plant's model (the contact kinematics)
        fid = cts.fid
        fname = self.cmodel.frames[fid].name
        self.cfid, self.cjid = fid, self.cmodel.frames[fid].parentJoint
        # by name and type: several frames may share a name (z1's gripperStator is a
        # BODY and a FIXED_JOINT frame), RobotModel.frame_id chose one of them by type
        self.pfid = self.pmodel.getFrameId(fname, self.cmodel.frames[fid].type)
        if self.pfid >= len(self.pmodel.frames):
            raise ValueError(f"plant_model has no frame {fname!r}")
        self.pjid = self.pmodel.frames[self.pfid].parentJoint
        pl = self.pmodel.frames[self.pfid].placement
        lay.block("RIFP", np.asarray(pl.rotation).ravel(order="F"))
        lay.block("PIFP", pl.translation)
        lay.block("SUP_P", _support(self.pmodel, self.pjid))
        rref = lay.declared("R_REF").copy()
        rref[9:] = np.nan if pts.R_ref is None else np.asarray(pts.R_ref).ravel(order="F")
        lay.block("R_REF", rref)
        for name, n in (("PX", m), ("PXDOT", m), ("PJ", m * nv), ("PPOS", 3)):
            lay.block(name, n)
        lay.block("LCHP", nv * nv)
        # the sensor, the plant with its environment: their own packers (the state they
        # pack is the reset one)
        sensor.pack(lay)
        if self.plant is not None:
            self.plant.pack(lay)
        else:
            env.pack(lay)
            lay.block("TAUAPP", nv)
        lay.sc("PDT", dt)
        # the log, laid out by Trajectory.allocate; external addresses
        self.traj = Trajectory.allocate(exp, robot, n_log, ctrl)
        self.log = self.traj._buf
        lay.set("LOGW", self.log.shape[1])
        lay.set("NLOG", n_log)
        lay.ptr("LOG", self.log)
        self._noise = None
        if sensor.cfg.noise_std > 0.0:
            self._noise = np.zeros((NOISE_CHUNK, m))
            lay.ptr("NOISE", self._noise)
            lay.set("NOISE_N", NOISE_CHUNK)
            lay.set("NOISE_K", NOISE_CHUNK)  # empty: the loop draws the first chunk
        self._views = {"C": _data_views(self.cdata, self.cjid),
                       "P": _data_views(self.pdata, self.pjid)}
        self._point_at_views()
        # pin.aba on the plant's Data, every step a control step, the plant's kinematic
        # tree the controller's: the contact kinematics read the joint placement and the
        # joint Jacobians that the controller's computeAllTerms made at this very q (the
        # numbers computeJointJacobians would make on the plant's Data, bit for bit); the
        # pointers are switched for the loop only (run()), the plant's own outside it
        self.kin_from_ctrl = (self.forward == "aba" and not self.shared
                              and self.c_every == 1 and not self.lists
                              and self.pjid == self.cjid
                              and same_kinematics(self.cmodel, self.pmodel))
        try:
            w, iw = lay.build()
        except NotImplementedError as e:  # a profile type without a program
            raise NotCompilable(str(e)) from None
        self.w, self.iw = w, iw
        # the parts' public arrays become views of this workspace: after (and during) the
        # run they show its state, as after a run of the hybrid loop
        self.ws = self.K.workspace.Workspace(lay)
        ctrl.attach(self.ws)
        sensor.attach(self.ws)
        if self.plant is not None:
            self.plant.attach(self.ws, self.pmodel, self.pdata)
        else:
            env.attach(self.ws)
        self.q = lay.view("Q")
        self.v = lay.view("V")
        self.tautot = lay.view("TAUTOT")
        self._w0, self._iw0 = w.copy(), iw.copy()
        self._rng = sensor.rng

    def _point_at_views(self) -> None:
        lay = self.lay
        for tag, names in (("C", ("M", "NLE", "J", "R", "P", "VL", "VA", "AL", "AA")),
                           ("P", ("M", "NLE", "J", "R", "P", "DDQ"))):
            for n in names:
                lay.ptr(f"{tag}_{n}", self._views[tag][n])

    # ------------------------------------------------------------ the loop
    def reset(self) -> None:
        """Back to the packed initial state (a second run repeats the first exactly)."""
        self.w[:] = self._w0
        self.iw[:] = self._iw0
        self.log[:] = 0.0
        self.parts.sensor.reset()
        self._rng = self.parts.sensor.rng

    def _refill_noise(self, w, iw) -> None:
        """Move the unused noise rows to the front and draw the rest (same stream)."""
        k, n = int(iw[s.NOISE_K]), int(iw[s.NOISE_N])
        buf = self._noise
        assert buf is not None  # only called with sensor noise on
        rest = n - k
        buf[:rest] = buf[k:n]
        buf[rest:] = self._rng.standard_normal((n - rest, buf.shape[1]))
        iw[s.NOISE_K] = 0
        if self.lists:
            self.jit.register(self.iw[s.P_NOISE], buf.ravel().tolist())

    def _frame_check(self, w=None) -> bool:
        """After the first step: are the kernels' frame blocks (from the Data views) what
        Pinocchio's getFrame* give at the Data's state, and do the views still alias?
        """
        w = self.w if w is None else w
        for tag, d, jid in (("C", self.cdata, self.cjid), ("P", self.pdata, self.pjid)):
            fresh = _data_views(d, jid)
            for k, a in self._views[tag].items():
                if fresh[k].__array_interface__["data"][0] != a.__array_interface__["data"][0]:
                    return False
        lay, nv = self.lay, self.cmodel.nv
        model, data, fid = self.cmodel, self.cdata, self.cfid
        pin.updateFramePlacement(model, data, fid)
        oMf = data.oMf[fid]
        refs = {"J6": pin.getFrameJacobian(model, data, fid, _LWA).reshape(6, nv).ravel(),
                "VEL6": pin.getFrameVelocity(model, data, fid, _LWA).vector,
                "ACC6": pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector,
                "RF": np.concatenate([np.asarray(oMf.rotation).ravel(order="F"),
                                      oMf.translation])}
        # the plant's frame from the Data its kinematics were read from (kin_from_ctrl:
        # the controller's, the same kinematic tree)
        pm, pf = self.pmodel, self.pfid
        pd = self.cdata if (self.kin_from_ctrl and self.iw[s.ptr_slot("P_J")]
                            == self.jit.address(self._views["C"]["J"])) else self.pdata
        pin.updateFramePlacement(pm, pd, pf)
        refs["J6P"] = pin.getFrameJacobian(pm, pd, pf, _LWA).reshape(6, nv).ravel()
        refs["RFP"] = np.concatenate([np.asarray(pd.oMf[pf].rotation).ravel(order="F"),
                                      pd.oMf[pf].translation])
        for name, ref in refs.items():
            o = lay.off[name]
            mine = np.asarray(w[o:o + ref.size], dtype=float)
            scale = max(1.0, float(np.max(np.abs(ref))))
            if not np.allclose(mine, ref, rtol=0.0, atol=1e-12 * scale):
                return False
        return True

    def _register_lists(self) -> list:
        """Python mode on lists: every external buffer as a list; returns the refreshers."""
        pairs = []
        for tag in ("C", "P"):
            for a in self._views[tag].values():
                lst = a.ravel(order="K").tolist()
                self.jit.register(a.__array_interface__["data"][0], lst)
                pairs.append((a, lst))
        return pairs

    def run(self, progress=None, bypass_dispatch: bool = True) -> Trajectory:
        """Simulate the experiment; returns the trajectory (Simulator.run's).

        The zero-copy assumption is checked after the first step (the frame blocks
        against Pinocchio's getFrame*); if it fails, a one-line notice, and the run
        restarts in copy mode.

        Args:
            progress: optional ``progress(n_steps)`` called every 1 % of the run.
            bypass_dispatch: call the compiled entry point directly (skips numba's
                per-call type matching, ~0.1 us; safe: w and iw are ours and typed).
        """
        t0 = time.perf_counter()
        if self.jit.JIT:
            self.jit.ensure_compiled(self.K.sim.ENTRY_POINTS, notice=self.notice)
        self.timing.kernels = time.perf_counter() - t0
        t1 = time.perf_counter()
        check = self.check_views and not self.iw[s.FRAMECOPY]
        # the loop makes no reference cycles: the cyclic collector, which would walk the
        # whole heap (numba's included) now and then, is paused for it
        gc_was = gc.isenabled()
        gc.disable()
        try:
            if self.kin_from_ctrl:
                self._plant_kinematics_from_ctrl(True)
            st = self._loop(progress, bypass_dispatch, check)
            if st == _RESTART:
                self.reset()
                self._enable_copy_mode()
                st = self._loop(progress, bypass_dispatch, False)
        finally:
            if self.kin_from_ctrl:
                self._plant_kinematics_from_ctrl(False)
            if gc_was:
                gc.enable()
        self.timing.loop = time.perf_counter() - t1
        return self._finish(st)

    def _plant_kinematics_from_ctrl(self, on: bool) -> None:
        """Point the plant's joint-placement and joint-Jacobian slots (P_R, P_P, P_J) at
        the controller Data's (on; :attr:`kin_from_ctrl`) or back at the plant's own.
        """
        views = self._views["C" if on else "P"]
        for n in ("R", "P", "J"):
            self.iw[s.ptr_slot(f"P_{n}")] = self.jit.address(views[n])

    def _enable_copy_mode(self) -> None:
        self.notice("fatimp: pin.Data's memory is not what the kernels expect here (views "
                    "or frame quantities differ from Pinocchio's getFrame*); copying them "
                    "every step instead (slower, same results)")
        self.iw[s.FRAMECOPY] = 1
        self._iw0[s.FRAMECOPY] = 1
        # own buffers for what the kernels read by address, refreshed every step
        self._copies = {}
        for tag, data, names in (("C", self.cdata, ("M", "NLE")),
                                 ("P", self.pdata, ("M", "NLE", "DDQ"))):
            for name in names:
                src = {"M": "M", "NLE": "nle", "DDQ": "ddq"}[name]
                buf = np.array(getattr(data, src), dtype=float, order="F")
                self._copies[(tag, name)] = (data, src, buf)
                slot = s.ptr_slot(f"{tag}_{name}")
                self.iw[slot] = self._iw0[slot] = self.jit.address(buf)
                self._views[tag][name] = buf

    def _copy_data(self, names=("M", "NLE")) -> None:
        """Copy mode: refresh the own copies of M, nle (or ddq) from the Data."""
        for (_tag, name), (data, src, buf) in self._copies.items():
            if name in names:
                buf[...] = getattr(data, src)

    def _copy_frames(self) -> None:
        """Copy mode: fill the frame blocks from Pinocchio's getFrame* (after computeAllTerms)."""
        self._copy_data()
        lay, nv = self.lay, self.cmodel.nv
        for model, data, fid, j6, rf, vel in (
                (self.cmodel, self.cdata, self.cfid, "J6", "RF", True),
                (self.pmodel, self.pdata, self.pfid, "J6P", "RFP", False)):
            pin.updateFramePlacement(model, data, fid)
            lay.view(j6)[:] = pin.getFrameJacobian(model, data, fid, _LWA).reshape(6, nv).ravel()
            o = data.oMf[fid]
            r = lay.view(rf)
            r[:9] = np.asarray(o.rotation).ravel(order="F")
            r[9:] = o.translation
            if vel:
                lay.view("VEL6")[:] = pin.getFrameVelocity(model, data, fid, _LWA).vector
                lay.view("ACC6")[:] = pin.getFrameClassicalAcceleration(model, data, fid,
                                                                        _LWA).vector

    def _loop(self, progress, bypass: bool, check: bool) -> int:
        w, iw, q, v = self.w, self.iw, self.q, self.v
        n = self.n_steps
        chunk = max(n // 100, 1)
        ce = self.c_every
        cat = pin.computeAllTerms
        cm, cd, pm, pd = self.cmodel, self.cdata, self.pmodel, self.pdata
        entry = self.K.sim.entry
        if self.jit.JIT and bypass:
            entry = entry.overloads[self.jit._entry_signature().args].entry_point
        copy = bool(iw[s.FRAMECOPY])
        noise = self._noise is not None
        simple = (self.euclid and not copy and not self.lists and self.forward == "cholesky")
        simple_aba = self.euclid and not copy and not self.lists and self.forward == "aba"
        lists = None
        if self.lists:
            refresh = self._register_lists()
            wl, iwl = w.tolist(), iw.tolist()
            logl = [0.0] * self.log.size
            self.jit.register(iw[s.P_LOG], logl)
            lists = (wl, iwl, refresh)
        st = GO
        k = 0
        while k <= n:
            k1 = 1 if (check and k == 0) else min(k + chunk, n + 1)
            if noise:
                ik = iwl if self.lists else iw
                if int(ik[s.NOISE_N]) - int(ik[s.NOISE_K]) < (k1 - k) // ce + 2:
                    iw[s.NOISE_K] = ik[s.NOISE_K]
                    self._refill_noise(w, iw)
                    ik[s.NOISE_K] = 0
            if simple:
                iw[s.ENTRY] = self.K.sim.E_STEP
                if self.shared:
                    for _ in range(k, k1):
                        cat(pm, pd, q, v)
                        st = entry(w, iw)
                        if st:
                            break
                else:
                    for kk in range(k, k1):
                        cat(pm, pd, q, v)
                        if kk % ce == 0:
                            cat(cm, cd, q, v)
                        st = entry(w, iw)
                        if st:
                            break
            elif simple_aba:
                st = self._aba_steps(k, k1, entry)
            else:
                st = self._general_steps(k, k1, entry, copy, lists)
            if st:
                break
            if check and k == 0:
                if not self._frame_check(lists[0] if lists else w):
                    return _RESTART
            if progress is not None:
                progress(min(k1, n) - min(k, n))  # n steps in all, as Simulator's
            k = k1
        if self.lists:
            w[:] = wl
            iw[:] = iwl
            self.log[:] = np.asarray(logl).reshape(self.log.shape)
        return int(st)

    def _aba_steps(self, k0, k1, entry) -> int:
        """Steps k0 .. k1 - 1 with ``pin.aba`` on the plant's Data (Euclidean joints, no
        copy mode): the Pinocchio calls of the Python plant, in its order.
        """
        w, iw, q, v, tt = self.w, self.iw, self.q, self.v, self.tautot
        cjj, cat, aba = pin.computeJointJacobians, pin.computeAllTerms, pin.aba
        cm, cd, pm, pd = self.cmodel, self.cdata, self.pmodel, self.pdata
        ce = self.c_every
        fric = bool(iw[s.HASFRIC])
        # E_PRE_T and E_POST_T alternate by themselves: the kernel sets the next one
        iw[s.ENTRY] = self.K.sim.E_PRE_T
        st = GO
        if self.kin_from_ctrl and not fric:  # every step a control step
            for _ in range(k0, k1):
                cat(cm, cd, q, v)
                st = entry(w, iw)  # E_PRE_T
                if st:
                    break
                aba(pm, pd, q, v, tt)
                st = entry(w, iw)  # E_POST_T
                if st:
                    break
            return st
        own = not self.kin_from_ctrl
        if fric:  # ABA adds the armature A + dt D(v) to M (Plant.advance)
            arm, arm_step = pm.armature, self.lay.view("PFARM")
        for k in range(k0, k1):
            if own:
                cjj(pm, pd, q)
            if k % ce == 0:
                cat(cm, cd, q, v)
            st = entry(w, iw)  # E_PRE_T
            if st:
                break
            if fric:
                arm[:] = arm_step
            aba(pm, pd, q, v, tt)
            st = entry(w, iw)  # E_POST_T
            if st:
                break
        if fric:
            arm[:] = self.plant._arm0
        return st

    def _general_steps(self, k0, k1, entry, copy, lists) -> int:
        """The loop with every option: list mode, aba, copy mode, non-Euclidean joints."""
        E = self.K.sim
        q, v = self.q, self.v
        n_q, n_v = self.cmodel.nq, self.cmodel.nv
        cat = pin.computeAllTerms
        cm, cd, pm, pd = self.cmodel, self.cdata, self.pmodel, self.pdata
        ce = self.c_every
        aba = self.forward == "aba"
        if lists is not None:
            w, iw, refresh = lists
            oq, ov = int(self.iw[s.O_Q]), int(self.iw[s.O_V])
        else:
            w, iw, refresh = self.w, self.iw, None
        oqd, oqp = int(self.iw[s.O_QDIFF]), int(self.iw[s.O_QPOST])
        fric = aba and bool(self.iw[s.HASFRIC])
        if fric:
            arm = pm.armature  # a view: what ABA adds to M's diagonal
            arm0 = self.plant._arm0
        st = GO
        for k in range(k0, k1):
            if refresh is not None:
                q[:] = w[oq:oq + n_q]
                v[:] = w[ov:ov + n_v]
            control = k % ce == 0
            if aba:
                pin.computeJointJacobians(pm, pd, q)
                if control:
                    cat(cm, cd, q, v)
            else:
                cat(pm, pd, q, v)
                if control and not self.shared:
                    cat(cm, cd, q, v)
            if copy:
                self._copy_frames()
                if refresh is not None:
                    for name in ("J6", "VEL6", "ACC6", "RF", "J6P", "RFP"):
                        o = self.lay.off[name]
                        n = self.lay.size(name)
                        w[o:o + n] = self.w[o:o + n].tolist()
            if control and not self.euclid and self.ctrl.posture_on:
                qp = np.asarray(w[oqp:oqp + n_q])
                dq = np.zeros(n_v) if np.isnan(qp[0]) else pin.difference(cm, q, qp)
                w[oqd:oqd + n_v] = dq.tolist() if refresh is not None else dq
            if refresh is not None:
                for a, lst in refresh:
                    lst[:] = a.ravel(order="K").tolist()
            if aba:
                iw[s.ENTRY] = E.E_PRE
                st = entry(w, iw)
                if st:
                    break
                tt = self.tautot
                if refresh is not None:
                    o = int(self.iw[s.O_TAUTOT])
                    tt[:] = w[o:o + n_v]
                if fric:  # ABA adds the armature A + dt D to M (Plant._advance_full)
                    o = int(self.iw[s.O_PFARM])
                    arm[:] = w[o:o + n_v]
                pin.aba(pm, pd, q, v, tt)
                if copy:
                    self._copy_data(("DDQ",))
                if refresh is not None:
                    for a, lst in refresh:
                        lst[:] = a.ravel(order="K").tolist()
                iw[s.ENTRY] = E.E_POST
                st = entry(w, iw)
            else:
                iw[s.ENTRY] = E.E_STEP
                st = entry(w, iw)
            if st == INTEGRATE:
                if refresh is not None:
                    v[:] = w[ov:ov + n_v]
                qn = pin.integrate(cm, q, v * self.dt)
                if refresh is not None:
                    w[oq:oq + n_q] = qn.tolist()
                else:
                    q[:] = qn
                iw[s.ENTRY] = E.E_CHECKS
                st = entry(w, iw)
            if st:
                break
        if fric:
            arm[:] = arm0
        return st

    def _finish(self, st: int) -> Trajectory:
        iw, w = self.iw, self.w
        failure = None
        k = int(iw[s.K])
        t = k * self.dt
        q, v = self.q, self.v
        if st not in (DONE, GO):
            failure = state_failure(st, t + self.dt, q, v, self.lay.ints("LIMROWS"),
                                    int(iw[s.STATUS_ARG]), self._lim_names, self._lims,
                                    self.exp.simulation.joint_limit_margin)
        tr = Trajectory.allocate(self.exp, self.robot, self.log.shape[0], self.ctrl)
        tr._buf[:] = self.log
        counters: dict[str, Any] = {"saturations": int(iw[s.SAT_COUNT]),
                    "saturated_steps": int(iw[s.SAT_STEPS]),
                    "damped_steps": int(iw[s.DAMPED]),
                    "max_condition": float(w[self.lay.off["SC"] + s.S_MAXCOND]),
                    "velocity_violations": int(iw[s.VEL_COUNT]),
                    "velocity_violation_steps": int(iw[s.VEL_STEPS]),
                    "max_velocity_ratio": float(w[self.lay.off["SC"] + s.S_VELMAX])}
        tr.finish(int(iw[s.KLOG]), failure, **counters)
        return tr


def run(exp: Experiment, **kw) -> Trajectory:
    """Build, pack and run ``exp`` on the kernels (keyword arguments: :class:`CompiledRun`)."""
    return CompiledRun(exp, **kw).run()
