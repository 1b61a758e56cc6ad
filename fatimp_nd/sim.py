"""Simulator: the plant under the contact force, the sensor and the controller, at a fixed step.

Per plant step of dt [s] (deterministic for a config):

1. the :class:`~fatimp_nd.plant.Plant` computes the kinematics of the controlled frame
   at (q, v) on its own model and the true contact force f (m,) from the
   :class:`~fatimp_nd.environment.Environment` (:meth:`~fatimp_nd.plant.Plant.contact`);
2. every ``control_dt / dt`` steps, the controller gets (t, q, v, f measured by
   the :class:`~fatimp_nd.sensor.ForceSensor`) and returns tau, clipped to the effort
   limits and held until its next update;
3. the plant advances one step under sat(tau) (:meth:`~fatimp_nd.plant.Plant.advance`:
   ``qdd = ABA(q, v, sat(tau) - J^T f)``; ``v += dt qdd``; ``q += dt v``, plus the
   ``[plant]`` table's friction and actuator dynamics), or with
   ``qdd = M^-1 (sat(tau) - J^T f - nle)`` from the Cholesky of the M that the
   controller's ``computeAllTerms`` made at this (q, v) where controller and plant share
   the model and the controller runs every step (``simulation.forward_dynamics``).

The controller computes with the nominal model; the plant integrates its own (the
same one without a ``[plant]`` table), or MuJoCo does (``[plant] engine = "mujoco"``,
:mod:`fatimp_nd.plant_mujoco`: such a plant also has ``observe(t)``, called before each
logged sample to fill the task-space kinematics and the surfaces for the log).

Where the experiment compiles (every shipped config but the MuJoCo plant's),
:meth:`Simulator.run` is :class:`~fatimp_nd.compiled.CompiledRun`'s loop: one kernel
workspace for every part, Pinocchio's calls in between. Its forward dynamics
(``simulation.forward_dynamics``, default ``"auto"``): where controller and plant share
the model and control runs every plant step (:func:`~fatimp_nd.compiled.cholesky_problem`
finds nothing against it) one ``computeAllTerms`` per step on one Data serves the
controller, the contact kinematics and a = M^-1 (tau - J^T f - nle) by the Cholesky of
that M (kernels ``forward_dynamics``, ``cholesky``); else the plant's own
``computeJointJacobians`` (or the controller's joint Jacobians) and ``aba`` on its own
Data. The two agree to rounding, not bit for bit (tests/test_forward_dynamics.py). The
hybrid loop :meth:`Simulator._run` calls the parts' methods in the order of the aba loop
(each on the same kernels; a plug-in controller's ``step`` or MuJoCo in Python): the
same run as the aba loop, bit for bit, where both can run it.

The run stops early with a :class:`~fatimp_nd.exceptions.SimulationError`
message recorded in the trajectory (and what was logged kept) if the state
goes non-finite or a joint leaves its limits by more than the configured margin.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .build import build
from .compiled import (
    CompiledRun,
    NotCompilable,
    cholesky_problem,
    joint_limit_rows,
    state_failure,
    velocity_limits,
)
from .config import Experiment
from .control import TaskController
from .exceptions import ConfigError, SimulationError
from .plant import Plant
from .results import Trajectory
from .robot import RobotModel
from .sensor import ForceSensor

__all__ = ["Simulator", "joint_limit_rows", "simulate", "velocity_limits"]


class Simulator:
    """Runs one experiment: plant, environment, sensor and controller.

    Args:
        exp: the experiment.
        controller: a controller with ``step(t, q, v, f_meas) -> tau`` and the
            attributes the log reads; None builds the one ``exp.controller.kind`` names.
        robot: reuse an already loaded robot model.
    """

    def __init__(self, exp: Experiment, controller=None, robot: RobotModel | None = None):
        self.exp = exp
        self.parts = parts = build(exp, robot=robot, controller=controller)
        self.robot = parts.robot  # the controller's model
        self.plant = parts.plant  # the simulated robot
        self.ctrl = parts.controller
        self.ts = parts.task_space
        self.env = parts.environment
        self.sensor = parts.sensor
        self.q0, self.v0 = parts.q0, parts.v0
        self.effort = parts.effort
        prob = self.plant.robot
        rows, self.q_lo, self.q_hi, names, lims = joint_limit_rows(
            prob, exp.simulation.joint_limit_margin)
        self._lim_rows = rows
        self.v_limit = velocity_limits(prob)
        self._lim_names, self._lims = names, lims
        self.compiled: CompiledRun | None = None  # the driver of the last run (None: hybrid)

    def compiled_run(self) -> CompiledRun | None:
        """The compiled driver (:class:`~fatimp_nd.compiled.CompiledRun`) for a run of
        this simulator, or None where the hybrid loop of :meth:`_run` must run: a plant
        other than Pinocchio's (``plant.engine = "mujoco"``), a controller whose class
        (or instance) replaces ``TaskController.step``, a sensor that is not a
        ``ForceSensor``, a plant, environment or task space replaced after construction,
        or a part without a kernel (a contact reference plug-in).

        Its forward dynamics: the Cholesky of the controller's M on one Data where
        ``simulation.forward_dynamics`` is ``"cholesky"`` or ``"auto"`` and
        :func:`~fatimp_nd.compiled.cholesky_problem` finds nothing against it; else
        ``pin.aba`` on the plant's Data. ``"cholesky"`` where that finds a problem is a
        :class:`~fatimp_nd.exceptions.ConfigError` naming it.
        """
        ctrl = self.ctrl
        if not isinstance(self.plant, Plant) or not isinstance(ctrl, TaskController):
            return None
        if type(ctrl).step is not TaskController.step or "step" in vars(ctrl):
            return None
        parts = self.parts
        if (self.plant, self.env, self.ts) != (parts.plant, parts.environment,
                                               parts.task_space):
            return None  # a part replaced after construction: its methods, in the loop
        if not isinstance(self.sensor, ForceSensor):
            return None  # e.g. a wrapper around the sensor
        mine: tuple[tuple[str, Any], ...] = (
            ("controller", ctrl), ("sensor", self.sensor), ("q0", self.q0),
            ("v0", self.v0), ("effort", self.effort))
        changes = {k: val for k, val in mine if val is not getattr(parts, k)}
        if changes:  # replaced after construction: the driver runs those
            parts = dataclasses.replace(parts, **changes)
        fd = self.exp.simulation.forward_dynamics
        why = None if fd == "aba" else cholesky_problem(self.exp, parts)
        if fd == "cholesky" and why is not None:
            raise ConfigError("simulation.forward_dynamics", f"got \"cholesky\", but {why}; "
                              "use \"auto\" or \"aba\"")
        forward = "aba" if fd == "aba" or why is not None else "cholesky"
        try:
            # Cholesky: one Data, one computeAllTerms per step (agrees with aba to
            # rounding, docs/performance.md); aba: pin.aba on the plant's own Data, like
            # the plant's own step (the hybrid loop's trajectory bit for bit)
            cr = CompiledRun(self.exp, parts=parts, forward=forward)
        except NotCompilable:
            return None
        assert forward == "aba" or cr.shared  # cholesky_problem: the models are equal
        return cr

    def run(self, progress=None) -> Trajectory:
        """Simulate ``exp.simulation.duration`` seconds; returns the logged trajectory.

        A numerical failure inside a step (a math domain or overflow error, numpy's
        LinAlgError, a ValueError from a computation) stops the run like the other
        early stops: a :class:`SimulationError` in the trajectory, what was logged kept.

        Args:
            progress: optional callable ``progress(n_steps)`` called every 1 % of the run.

        The run is :class:`~fatimp_nd.compiled.CompiledRun`'s loop wherever
        :meth:`compiled_run` gives one (every shipped config but the MuJoCo plant's);
        else the hybrid loop :meth:`_run`.
        """
        self.compiled = cr = self.compiled_run()
        if cr is not None:
            return cr.run(progress=progress)
        if self.exp.simulation.forward_dynamics == "cholesky":
            raise ConfigError("simulation.forward_dynamics", "got \"cholesky\", but this "
                              "run takes the hybrid loop (a controller whose step is "
                              "replaced, a part without a kernel or a part replaced after "
                              "construction), whose plant integrates with pin.aba; use "
                              "\"auto\" or \"aba\"")
        self._log: Trajectory | None = None
        try:
            return self._run(progress)
        except (ArithmeticError, np.linalg.LinAlgError, ValueError) as e:
            log = self._log
            if log is None:  # before the first step: not a mid-run failure
                raise
            n = getattr(log, "n_logged", 0)
            t = float(log.arrays["t"][n - 1]) if n else 0.0
            failure = SimulationError(t, f"numerical failure in the step after the last "
                                      f"logged sample ({type(e).__name__}: {e})")
            log.finish(n, failure, **{k: getattr(self.ctrl, k) for k in
                                      ("damped_steps", "max_condition")
                                      if hasattr(self.ctrl, k)})
            return log

    def _guard(self):
        """The hybrid loop's workspace for the torque clip with its counters and the state
        checks (kernels ``clip_torque``, ``check_state``; what ``CompiledRun`` runs inside
        its step).
        """
        from .kernels import layout, workspace

        lay = layout.Layout()
        nq, nv = self.plant.nq, self.plant.nv
        for name, val in (("NQ", nq), ("NV", nv), ("NLIM", self._lim_rows.size), ("K", 0),
                          ("VCHECK", int(np.isfinite(self.v_limit).any()))):
            lay.set(name, val)
        lay.block("Q", nq)
        for name in ("V", "TAUCMD", "TAU"):
            lay.block(name, nv)
        lay.block("EFFORT", self.effort)
        lay.block("VLIM", self.v_limit)
        lay.iblock("LIMROWS", self._lim_rows)
        lay.block("QLO", self.q_lo)
        lay.block("QHI", self.q_hi)
        return workspace.Workspace(lay)

    def _run(self, progress=None) -> Trajectory:
        """The hybrid loop of :meth:`run`: the parts' methods (each on the kernels; the
        controller's ``step`` and a MuJoCo plant in Python) called in the order of
        ``CompiledRun``'s step.
        """
        from .kernels import sim as K
        from .kernels import slots as s

        exp, sim = self.exp, self.exp.simulation
        dt = sim.dt
        n_steps = int(round(sim.duration / dt))
        c_every = int(round(sim.control_dt / dt))
        l_every = int(round(sim.log_dt / dt))
        n_log = n_steps // l_every + 1
        ctrl, env, sensor, ts, plant = self.ctrl, self.env, self.sensor, self.ts, self.plant
        for part in (sensor, plant):  # off a compiled run's workspace, onto their own
            if hasattr(part, "detach"):
                part.detach()
        ctrl.reset()
        sensor.reset()  # a second run of the same Simulator repeats the first exactly
        plant.reset(self.q0, self.v0)
        self._log = log = Trajectory.allocate(exp, self.robot, n_log, ctrl)
        guard = self._guard()
        giw, gsc = guard.iw, guard.lay.off["SC"]
        gq, gv, tau_cmd, tau = (guard.view(n) for n in ("Q", "V", "TAUCMD", "TAU"))
        E_CLIP, E_CHECKS = K.E_CLIP, K.E_CHECKS
        failure = None
        k_log = 0
        step_every = max(n_steps // 100, 1)
        check_every = 10  # state checks every 10 plant steps (a 10 dt detection delay)
        contact, advance = plant.contact, plant.advance
        observe = getattr(plant, "observe", None)  # a plant whose contact() skips the log's
        q, v = plant.q, plant.v  # (nq,), (nv,) the plant updates them in place
        for k in range(n_steps + 1):
            t = k * dt
            f = contact(t)
            if k % c_every == 0:
                fm = sensor.measure(f)
                tau_cmd[:] = ctrl.step(t, q, v, fm)
                gv[:] = v
                guard.call(E_CLIP)  # tau = clip(tau_cmd); saturation, velocity counters
            if k % l_every == 0:
                if observe is not None:
                    observe(t)
                log.record(k_log, t, q, v, tau, ts, f, sensor.out, env, ctrl)
                k_log += 1
            if k == n_steps:
                break
            advance(tau)
            if k % check_every == 0:
                gq[:] = q
                gv[:] = v
                giw[s.K] = k
                st = guard.call(E_CHECKS)
                if st:
                    failure = state_failure(st, t + dt, q, v, self._lim_rows,
                                            int(giw[s.STATUS_ARG]), self._lim_names,
                                            self._lims, sim.joint_limit_margin)
                    break
            if progress is not None and k % step_every == 0 and k:
                progress(step_every)
        counters: dict[str, Any] = {"saturations": int(giw[s.SAT_COUNT]),
                    "saturated_steps": int(giw[s.SAT_STEPS]),
                    "velocity_violations": int(giw[s.VEL_COUNT]),
                    "velocity_violation_steps": int(giw[s.VEL_STEPS]),
                    "max_velocity_ratio": float(guard.w[gsc + s.S_VELMAX])}
        for name in ("damped_steps", "max_condition"):
            if hasattr(ctrl, name):
                counters[name] = getattr(ctrl, name)
        log.finish(k_log, failure, **counters)
        return log


def simulate(exp: Experiment, progress=None) -> Trajectory:
    """Build everything from the experiment and run it."""
    return Simulator(exp).run(progress=progress)
