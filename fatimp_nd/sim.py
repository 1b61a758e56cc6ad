"""Simulator: the plant by Pinocchio ABA under the contact force, at a fixed step.

Per plant step of dt [s] (semi-implicit Euler, deterministic for a config):

1. kinematics of the controlled frame at (q, v) on the plant's own Data;
2. the true contact force f (m,) from the :class:`~fatimp_nd.environment.Environment`;
3. every ``control_dt / dt`` steps, the controller gets (t, q, v, f measured by
   the :class:`ForceSensor`) and returns tau, held until its next update;
4. ``qdd = ABA(q, v, sat(tau) - J^T f)``; ``v += dt qdd``; ``q += dt v``.

The run stops early with a :class:`~fatimp_nd.exceptions.SimulationError`
message recorded in the trajectory (and what was logged kept) if the state
goes non-finite or a joint leaves its limits by more than the configured margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .config import Experiment, SensorConfig
from .environment import Environment, Surface
from .exceptions import ConfigError, SimulationError
from .results import Trajectory
from .robot import RobotModel
from .task_space import TaskSpace, rpy_matrix


class ForceSensor:
    """Force sensor: bias [N] + Gaussian noise (std [N]) + first-order low-pass (cutoff [Hz]).

    Deterministic for a given seed. With the defaults it returns the true force.
    """

    def __init__(self, cfg: SensorConfig, m: int, dt: float):
        self.cfg = cfg
        self.rng = np.random.default_rng(cfg.seed)
        self.ideal = cfg.noise_std == 0.0 and cfg.bias == 0.0 and cfg.cutoff == 0.0
        self.alpha = 1.0 if cfg.cutoff == 0.0 else 1.0 - math.exp(-2 * math.pi * cfg.cutoff * dt)
        self.out = np.zeros(m)
        self._first = True

    def reset(self) -> None:
        """Back to the start of a run: reseed the noise, restart the filter."""
        self.rng = np.random.default_rng(self.cfg.seed)
        self.out[:] = 0.0
        self._first = True

    def measure(self, f: np.ndarray) -> np.ndarray:
        """Measured force (m,) [N] from the true force f (m,)."""
        if self.ideal:
            self.out[:] = f
            return self.out
        raw = f + self.cfg.bias
        if self.cfg.noise_std > 0.0:
            raw = raw + self.rng.normal(0.0, self.cfg.noise_std, f.shape)
        if self._first:
            self.out[:] = raw
            self._first = False
        else:
            self.out += self.alpha * (raw - self.out)
        return self.out


@dataclass
class Plant:
    """The simulated robot: model, its own Data and task space for the contact point."""

    robot: RobotModel
    ts: TaskSpace


def build_robot(exp: Experiment) -> RobotModel:
    """Load the experiment's robot (URDF path or example-robot-data name)."""
    r = exp.robot
    if r.urdf is not None:
        return RobotModel.from_urdf(r.urdf, r.gravity)
    return RobotModel.from_name(r.name, r.gravity)


def build_environment(exp: Experiment) -> Environment:
    """One surface per force axis, from the config's ``axes.<a>.environment``."""
    surfaces = tuple(
        Surface(i, a.surface.position, a.surface.stiffness, a.surface.damping)
        for i, a in enumerate(exp.task.axes) if a.is_force
    )
    return Environment(surfaces, len(exp.task.axes))


def initial_state(exp: Experiment, robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """q0 (nq,), v0 (nv,) from the config, checked against the model's sizes."""
    r = exp.robot
    q0 = np.array(r.q0, dtype=float) if r.q0 is not None else robot.neutral()
    v0 = np.array(r.v0, dtype=float) if r.v0 is not None else np.zeros(robot.nv)
    if q0.size != robot.nq:
        raise ConfigError("robot.q0", f"has {q0.size} values; the robot has nq = {robot.nq}")
    if v0.size != robot.nv:
        raise ConfigError("robot.v0", f"has {v0.size} values; the robot has nv = {robot.nv}")
    return q0, v0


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
        self.robot = robot or build_robot(exp)
        if controller is None:
            from .controllers import make_controller

            controller = make_controller(exp, self.robot)
        self.ctrl = controller
        task = exp.task
        self.ts = TaskSpace(self.robot, task.frame, task.names, rpy_matrix(task.rotation_rpy))
        self.env = build_environment(exp)
        self.sensor = ForceSensor(exp.sensor, self.ts.m, exp.simulation.control_dt)
        self.q0, self.v0 = initial_state(exp, self.robot)
        m = self.robot.model
        self.effort = np.where(m.effortLimit > 0, m.effortLimit, np.inf)
        margin = exp.simulation.joint_limit_margin
        self.q_lo = np.where(np.isfinite(m.lowerPositionLimit), m.lowerPositionLimit - margin,
                             -np.inf)
        self.q_hi = np.where(np.isfinite(m.upperPositionLimit), m.upperPositionLimit + margin,
                             np.inf)

    def run(self, progress=None) -> Trajectory:
        """Simulate ``exp.simulation.duration`` seconds; returns the logged trajectory.

        Args:
            progress: optional callable ``progress(n_steps)`` called every 1 % of the run.
        """
        exp, sim = self.exp, self.exp.simulation
        model = self.robot.model
        pdata = self.ts.data
        dt = sim.dt
        n_steps = int(round(sim.duration / dt))
        c_every = int(round(sim.control_dt / dt))
        l_every = int(round(sim.log_dt / dt))
        n_log = n_steps // l_every + 1
        ctrl, env, sensor, ts = self.ctrl, self.env, self.sensor, self.ts
        ctrl.reset()
        sensor.reset()  # a second run of the same Simulator repeats the first exactly
        q, v = self.q0.copy(), self.v0.copy()
        nq, nv, mdim = model.nq, model.nv, ts.m
        log = Trajectory.allocate(exp, self.robot, n_log, ctrl)
        tau = np.zeros(nv)
        tau_cmd = np.zeros(nv)
        tau_tot = np.zeros(nv)
        jtf = np.zeros(nv)
        effort = self.effort
        sat_count = 0
        sat_steps = 0
        euclid = self.robot.euclidean
        failure = None
        k_log = 0
        step_every = max(n_steps // 100, 1)
        for k in range(n_steps + 1):
            t = k * dt
            ts.update_kinematics(q, v)
            f = env.evaluate(t, ts.x, ts.xdot)
            if k % c_every == 0:
                fm = sensor.measure(f)
                tau_cmd[:] = ctrl.step(t, q, v, fm)
                np.clip(tau_cmd, -effort, effort, out=tau)
                nsat = int(np.count_nonzero(tau != tau_cmd))
                if nsat:
                    sat_count += nsat
                    sat_steps += 1
            if k % l_every == 0:
                log.record(k_log, t, q, v, tau, ts, f, sensor.out, env, ctrl)
                k_log += 1
            if k == n_steps:
                break
            np.matmul(ts.J.T, f, out=jtf)
            np.subtract(tau, jtf, out=tau_tot)
            a = pin.aba(model, pdata, q, v, tau_tot)
            v += dt * a
            if euclid:
                q += dt * v
            else:
                q = pin.integrate(model, q, v * dt)
            if not (np.isfinite(v).all() and np.isfinite(q).all()):
                failure = SimulationError(t + dt, f"state became non-finite (q = {q}, v = {v})")
                break
            if euclid and ((q < self.q_lo).any() or (q > self.q_hi).any()):
                bad = int(np.argmax((q < self.q_lo) | (q > self.q_hi)))
                j = self.robot.joints()[bad]
                failure = SimulationError(
                    t + dt, f"joint '{j.name}' at q = {q[bad]:.4f} left its limits "
                    f"[{j.lower:.4f}, {j.upper:.4f}] by more than "
                    f"{exp.simulation.joint_limit_margin} (state q = {np.round(q, 4)})")
                break
            if progress is not None and k % step_every == 0 and k:
                progress(step_every)
        del nq, mdim
        log.finish(k_log, failure, saturations=sat_count, saturated_steps=sat_steps)
        return log


def robot_is_continuous(robot: RobotModel) -> bool:
    """True when the model has continuous joints (nq > nv)."""
    return robot.nq != robot.nv


def simulate(exp: Experiment, progress=None) -> Trajectory:
    """Build everything from the experiment and run it."""
    return Simulator(exp).run(progress=progress)
