"""The plant: the simulated robot and its contact, separate from the controller's model.

The controller computes its law on the nominal :class:`~fatimp_nd.robot.RobotModel`
(the URDF as given); the :class:`Plant` integrates its own model, which the
``[plant]`` table may perturb (link masses, inertias and centres of mass, a separate
URDF, rotor armature: built by :func:`fatimp_nd.build.plant_robot`) and to which it
adds what no rigid-body model has:

- **joint friction** per joint j: tau_f,j = -b_j v_j - c_j tanh(v_j / v_eps) (viscous
  b [N m s/rad], Coulomb c [N m] smoothly regularised over v_eps [rad/s]; the URDF's
  ``<dynamics damping friction>`` adds to b and c unless ``urdf_dynamics = false``);
- **actuator dynamics**: the commanded torque reaches the joints after a transport
  delay of d = round(torque_delay / dt) plant steps and through a first-order lag of
  time constant T_a: tau_a,k = tau_a,k-1 + beta (u_k - tau_a,k-1),
  beta = 1 - exp(-dt / T_a) (exact for an input held over the step); before t = 0 the
  actuators held the first command (the robot was at rest).

One plant step of dt [s] under the applied torque (semi-implicit Euler)::

    u    = delayed, lagged command               (nv,)
    tau  = u - J^T f + tau_f(v)                  f: the contact force (m,) at (q, v)
    (M(q) + A + dt D(v)) a = tau - C v - G       (Pinocchio ABA, A = armature)
    v   += dt a ;  q += dt v

with D = diag(d tau_f / d v) = diag(b + c (1 - tanh^2(v / v_eps)) / v_eps): the friction
is linearised over the step (linearly implicit Euler), so a stiff regularisation
(c / v_eps large against the joint inertia) stays stable at any dt. ABA takes D
through ``model.armature``, the diagonal it adds to M. With no friction and no
actuator dynamics the step is exactly the original one (bit for bit).

The interface, which a MuJoCo plant would implement too: :meth:`Plant.reset`,
:meth:`Plant.contact` (kinematics and contact force at time t), :meth:`Plant.advance`
(one step dt under a torque), and the state ``q``, ``v``. The per-step numerics are the
kernels of :mod:`fatimp_nd.kernels.plant` (contact kinematics, the environment's force,
actuators, friction, the Euler step: their one source) between Pinocchio's
``computeJointJacobians`` and ``aba``; coefficients are computed at build.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .environment import Environment
from .exceptions import ArgumentError
from .own_workspace import IwSlot, OwnWorkspace
from .robot import RobotModel
from .task_space import TaskSpace


@dataclass(frozen=True)
class LinkPerturbation:
    """One URDF link's change in the plant (``[plant.links.<link>]``).

    Attributes:
        mass_scale: factor on the link's mass [-] (> 0).
        inertia_scale: factor on its rotational inertia about its centre of mass [-].
        com_offset: shift of its centre of mass in the link frame [m] (3,).
    """

    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class MujocoConfig:
    """The ``[plant.mujoco]`` table: how the MuJoCo plant models the contact (docs/mujoco.md).

    Attributes:
        impedance: MuJoCo's flat constraint impedance d (``solimp = [d, d, ...]``) in
            [1e-4, 0.9999]; the measured force leaks eps = d A / (d A + (1 - d) A0) of
            the load the robot applies (1e-4: closest to the spring).
        tool_radius: radius r [m] > 0 of the contact sphere at the task frame.
        friction_rate: velocity rate B_t [1/s] > 0 of the friction rows
            (``solreffriction``), used when a surface has friction.
        impratio: MuJoCo's ``opt.impratio`` [-] >= 1 (friction rows' stiffness over the
            normal's); the slip slope is B_t impratio d / ((1 - d) A0) [N s/m].
        integrator: ``"euler"`` (semi-implicit, like the Pinocchio plant),
            ``"implicitfast"`` or ``"rk4"``.
    """

    impedance: float = 1e-4
    tool_radius: float = 1e-3
    friction_rate: float = 1000.0
    impratio: float = 1e5
    integrator: str = "euler"


@dataclass(frozen=True)
class PlantConfig:
    """The ``[plant]`` table: how the simulated robot differs from the controller's model.

    Model (built by :func:`fatimp_nd.build.plant_robot`): ``urdf`` (a separate plant
    URDF, same joints), global ``mass_scale`` and ``inertia_scale`` [-], random
    per-link ``mass_spread`` and ``inertia_spread`` (factor drawn uniformly in
    [1 - s, 1 + s]) and ``com_spread`` [m] (each CoM coordinate shifted uniformly in
    [-s, s]), deterministic for ``seed``; per-link ``links``; ``armature`` [kg m^2]
    per joint (number or nv values). Plant-only terms: ``viscous_friction``
    [N m s/rad], ``coulomb_friction`` [N m] (numbers or nv values),
    ``friction_velocity`` v_eps [rad/s], ``urdf_dynamics`` (add the URDF's
    ``<dynamics damping friction>``), ``torque_delay`` [s], ``actuator_time_constant`` [s].
    ``engine``: ``"pinocchio"`` (this module's :class:`Plant`) or ``"mujoco"``
    (:class:`fatimp_nd.plant_mujoco.MujocoPlant`, with the ``mujoco`` options).
    """

    urdf: Path | None = None
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    mass_spread: float = 0.0
    inertia_spread: float = 0.0
    com_spread: float = 0.0
    seed: int = 0
    links: Mapping[str, LinkPerturbation] = field(default_factory=dict)
    armature: tuple[float, ...] | float = 0.0
    viscous_friction: tuple[float, ...] | float = 0.0
    coulomb_friction: tuple[float, ...] | float = 0.0
    friction_velocity: float = 0.01
    urdf_dynamics: bool = True
    torque_delay: float = 0.0
    actuator_time_constant: float = 0.0
    engine: str = "pinocchio"
    mujoco: MujocoConfig | None = None


class Plant(OwnWorkspace):
    """The simulated robot (Pinocchio ABA) under its contact force, one step at a time.

    Args:
        robot: the plant's model (its own Pinocchio model: friction writes its armature).
        task_space: the controlled frame on ``robot`` (contact kinematics).
        environment: the surfaces.
        dt: plant step [s].
        viscous, coulomb: (nv,) friction coefficients b [N m s/rad], c [N m]; None = 0.
        friction_velocity: v_eps [rad/s] > 0 of the Coulomb regularisation.
        delay_steps: transport delay of the torque [plant steps] >= 0.
        time_constant: actuator lag T_a [s] >= 0 (0 = none).
    """

    _ATTACHED = frozenset({"_ws", "_pin", "q", "v", "tau_applied", "tau_friction", "_ring",
                           "_tau_in", "_tau_tot", "_arm_step", "f"})
    # the delay line's integer state, in the workspace's iw (before any, in _pre's dict)
    _head = IwSlot("ACT_HEAD", int)
    _started = IwSlot("ACT_STARTED", bool)

    def __init__(self, robot: RobotModel, task_space: TaskSpace, environment: Environment,
                 dt: float, viscous: np.ndarray | None = None,
                 coulomb: np.ndarray | None = None, friction_velocity: float = 0.01,
                 delay_steps: int = 0, time_constant: float = 0.0):
        nv = robot.nv
        if not dt > 0.0:
            raise ArgumentError(f"plant step dt must be > 0 s, got {dt}")
        if not friction_velocity > 0.0:
            raise ArgumentError(f"friction_velocity must be > 0 rad/s, got {friction_velocity}")
        if delay_steps < 0 or time_constant < 0.0:
            raise ArgumentError("torque delay and actuator time constant must be >= 0")
        self.robot = robot
        self.model = robot.model
        self.ts = task_space
        self.data = task_space.data  # one Data for the contact kinematics and ABA
        self.env = environment
        self.dt = dt
        self.nq, self.nv = robot.nq, nv
        self.euclidean = robot.euclidean
        self.b = np.zeros(nv) if viscous is None else np.array(viscous, dtype=float)
        self.c = np.zeros(nv) if coulomb is None else np.array(coulomb, dtype=float)
        for name, arr in (("viscous", self.b), ("coulomb", self.c)):
            if arr.shape != (nv,) or (arr < 0.0).any():
                raise ArgumentError(f"{name} friction must be {nv} values >= 0, got {arr}")
        self.v_eps = float(friction_velocity)
        self.inv_eps = 1.0 / self.v_eps
        self.delay = int(delay_steps)
        self.time_constant = float(time_constant)
        self.beta = 1.0 - math.exp(-dt / time_constant) if time_constant > 0.0 else 1.0
        # flags decided once: the per-step code branches on these only
        self.has_friction = bool(self.b.any() or self.c.any())
        self.has_actuator = self.delay > 0 or self.time_constant > 0.0
        self.ideal = not (self.has_friction or self.has_actuator)
        self._arm0 = np.array(self.model.armature, dtype=float)  # (nv,) rotor armature
        # coefficients of the step, once: -b, -c, dt c / v_eps, A + dt (b + c / v_eps)
        self._neg_b, self._neg_c = -self.b, -self.c
        self._dt_ce = dt * self.c * self.inv_eps
        self._arm_top = self._arm0 + dt * (self.b + self.c * self.inv_eps)
        self._arm = self.model.armature  # a view: writing it changes what ABA adds to M
        # the state (q, v, the actuators' delay line and lag) and the step's numbers live
        # in a kernel workspace: a run's once attached, else this plant's own, built at
        # the first use on its own (OwnWorkspace); before any, the state is _pre: q, v,
        # tau_applied, the delay line, the iw slots (what the own workspace is built from)
        self._pre = (np.zeros(self.nq), np.zeros(nv), np.zeros(nv),
                     np.zeros((self.delay + 1, nv)), _initial_iw())
        self._iw = self._pre[4]

    # ------------------------------------------------------------ kernels
    def pack(self, lay) -> None:
        """Declare the actuators (delay line, lag), the joint friction, the present
        applied torque and the environment (:meth:`Environment.pack`) in a workspace
        layout (kernels ``actuate``, ``joint_friction``, ``total_torque``). The state
        q, v, the task frame and the Data addresses are the driver's (:meth:`_standalone`
        declares them for this plant on its own).
        """
        self._pack(lay, self._state())

    def _state(self) -> tuple:
        """The present state (q, v, tau_applied, the delay line, iw): the attached
        workspace's views, else ``_pre``.
        """
        if self._attached():
            return self.q, self.v, self.tau_applied, self._ring, self._iw
        return self._pre

    def _pack(self, lay, state: tuple) -> None:
        nv = self.nv
        _, _, tau_applied, ring, iw = state
        s = _slots()
        self.env.pack(lay)
        lay.block("TAUAPP", tau_applied)
        lay.set("ACT_ON", int(self.has_actuator))
        lay.set("ACT_DELAY", self.delay)
        lay.set("ACT_HEAD", int(iw[s.ACT_HEAD]))
        lay.set("ACT_STARTED", int(iw[s.ACT_STARTED]))
        lay.set("ACT_LAG", int(self.time_constant > 0.0))
        lay.sc("ABETA", self.beta)
        lay.block("ARING", ring)
        lay.set("HASFRIC", int(self.has_friction))
        lay.block("PFNB", self._neg_b)
        lay.block("PFNC", self._neg_c)
        lay.block("PFDTCE", self._dt_ce)
        lay.block("PFARMTOP", self._arm_top)
        lay.block("PFARM0", self._arm0)
        lay.block("PFARM", self._arm0)
        lay.block("PFD", nv)
        lay.block("PFT", nv)
        lay.sc("PINVEPS", self.inv_eps)
        lay.sc("PDT", self.dt)

    def attach(self, ws, model: pin.Model | None = None, data: pin.Data | None = None) -> None:
        """q, v, ``tau_applied``, ``tau_friction``, the environment's and the task
        space's arrays become views of ``ws`` (the plant role of the task space).

        model, data: the Pinocchio model and Data whose members ``ws`` reads (default the
        plant's own), what :meth:`contact` and :meth:`advance` then compute on.
        """
        self._ws = ws
        self._pin = (self.model if model is None else model,
                     self.data if data is None else data)
        self._iw = ws.iw
        self.q = ws.view("Q")  # (nq,) [rad | m]
        self.v = ws.view("V")  # (nv,) [rad/s | m/s]
        self.tau_applied = ws.view("TAUAPP")  # (nv,) [N m] what the actuators apply
        self.tau_friction = ws.view("PFT")  # (nv,) [N m] joint friction of the last step
        self._ring = ws.view("ARING", (self.delay + 1, self.nv))  # (d + 1, nv) commands
        self._tau_in = ws.view("TAU")  # (nv,) the command the step reads
        self._tau_tot = ws.view("TAUTOT")  # (nv,) what ABA gets
        self._arm_step = ws.view("PFARM")  # (nv,) A + dt D(v) of the step
        self.env.attach(ws)
        self.f = self.env.force  # (m,) [N] the contact force of the last contact()
        self.ts.attach(ws, "plant")
        # the frame's rotation the kernels compute (3, 3), F order in RFP[0:9]
        self.ts.rotation = ws.view("RFP")[:9].reshape(3, 3, order="F")

    def detach(self) -> None:
        """Back on the plant's own workspace (the state stays in the last one; the own
        one, built now if it was not yet, has the state it had before the attach).
        """
        self._use_own()

    def _standalone(self):
        """This plant's own workspace: its state (``_pre``), task frame, Data and
        environment, built and attached.
        """
        from .kernels import layout, workspace

        lay = layout.Layout()
        m, nv = self.ts.m, self.nv
        for name, v in (("NQ", self.nq), ("NV", nv), ("M", m),
                        ("EUCLID", int(self.euclidean)), ("FDMODE", 1)):
            lay.set(name, v)
        q, v = self._pre[:2]
        lay.block("Q", q)
        lay.block("V", v)
        for name in ("TAU", "TAUTOT", "ACCEL"):
            lay.block(name, nv)
        self.ts.pack(lay, "plant")
        self._pack(lay, self._pre)
        keep = self.ts.point(lay, "plant", self.data)
        ws = workspace.Workspace(lay, [keep])
        self.attach(ws)
        return ws

    def reset(self, q0: np.ndarray, v0: np.ndarray) -> None:
        """Start state q0 (nq,), v0 (nv,), copied in place; actuators, delay line, armature
        restart.
        """
        q, v, tau_applied, ring, _ = self._state()
        q[:] = q0
        v[:] = v0
        tau_applied[:] = 0.0
        if self._attached():  # (its own workspace starts from 0)
            self.tau_friction[:] = 0.0
        ring[:] = 0.0
        self._head = 0
        self._started = False
        self._arm[:] = self._arm0

    def contact(self, t: float) -> np.ndarray:
        """Contact kinematics at the current (q, v) and the true contact force (m,) [N] at t.

        ``pin.computeJointJacobians`` on the plant's Data, then the kernels: the task
        frame's x, xdot = J v, J (``plant_kinematics``) and the environment's force
        (``env_force``). Returns ``f`` (a view, reused by the next call).
        """
        from .kernels import sim as K

        model, data = self._pin
        pin.computeJointJacobians(model, data, self.q)
        ws = self._ws
        ws.call(K.E_TASK_CONTACT)
        ws.call(K.E_ENV, t=t)
        return self.f

    def advance(self, tau: np.ndarray) -> None:
        """One plant step dt under the commanded joint torque tau (nv,) [N m | N], the
        contact force of the last :meth:`contact`.

        The kernels give u (actuators) and tau_tot = u - J^T f + tau_f(v) with the step's
        armature A + dt D(v) (``total_torque``); ``pin.aba`` on the plant's Data; the
        kernels integrate (``integrate``: v += dt a, q += dt v), ``pin.integrate`` for
        non-Euclidean joints.
        """
        from .kernels import sim as K

        ws = self._ws
        model, data = self._pin
        if tau is not self._tau_in:
            self._tau_in[:] = tau
        ws.call(K.E_ADV_PRE)
        if self.has_friction:  # M + A + dt D (friction linearised over the step)
            model.armature[:] = self._arm_step
        pin.aba(model, data, self.q, self.v, self._tau_tot)
        ws.call(K.E_ADV_POST)
        if not self.euclidean:
            self.q[:] = pin.integrate(model, self.q, self.v * self.dt)

    def friction_torque(self, v: np.ndarray, out: np.ndarray) -> np.ndarray:
        """tau_f = -b v - c tanh(v / v_eps) (nv,) [N m] at the velocity v (nv,) into
        ``out``: the kernel ``joint_friction`` (not for the hot path; the plant's state
        is left as it was).
        """
        from .kernels import sim as K

        keep = self.v.copy(), self.tau_friction.copy(), self._arm_step.copy()
        self.v[:] = v
        self._ws.call(K.E_FRICTION)
        out[:] = self.tau_friction
        self.v[:], self.tau_friction[:], self._arm_step[:] = keep
        return out

    def _actuate(self, tau: np.ndarray) -> np.ndarray:
        """The torque the actuators apply this step (nv,): the kernel ``actuate`` (delay
        line, then the lag) into ``tau_applied``.
        """
        from .kernels import sim as K

        if tau is not self._tau_in:
            self._tau_in[:] = tau
        self._ws.call(K.E_ACTUATE)
        return self.tau_applied

    def energy(self) -> tuple[float, float]:
        """Kinetic and potential energy [J] of the current state (not for the hot path).

        The kinetic energy uses M(q) + A (the rotor armature spins with the joint).
        """
        d = self.model.createData()
        arm = self._arm.copy()
        self._arm[:] = self._arm0
        M = pin.crba(self.model, d, self.q)
        M = np.triu(M) + np.triu(M, 1).T
        self._arm[:] = arm
        return 0.5 * float(self.v @ M @ self.v), float(pin.computePotentialEnergy(
            self.model, d, self.q))


def _initial_iw() -> dict[int, int]:
    """The delay line's integer state at the start, by slot number (``iw`` before any)."""
    s = _slots()
    return {s.ACT_HEAD: 0, s.ACT_STARTED: 0}


def _slots():
    from .kernels import slots

    return slots
