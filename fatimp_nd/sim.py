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

import numpy as np
import pinocchio as pin

from .config import Experiment, SensorConfig
from .environment import Environment, Surface
from .exceptions import ConfigError, FrameError, SimulationError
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


def build_robot(exp: Experiment) -> RobotModel:
    """Load the experiment's robot (URDF path or example-robot-data name)."""
    r = exp.robot
    try:
        return RobotModel.load(r.urdf, r.name, r.gravity, srdf=r.srdf,
                               lock_joints=r.lock_joints, check_meshes=r.check_meshes,
                               package_dirs=r.package_dirs)
    except FrameError as e:
        if e.name in r.lock_joints:
            raise ConfigError("robot.lock_joints", str(e)) from None
        if r.name is not None and e.name == r.name:
            raise ConfigError("robot.name", str(e)) from None
        raise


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
    q0 = configuration(r.q0, robot, "robot.q0") if r.q0 is not None else robot.neutral()
    if r.q0_ik is not None:  # q0 (or neutral) is the seed
        ik = r.q0_ik
        frame = ik.get("frame", exp.task.frame)
        try:
            robot.frame_id(frame)
        except FrameError as e:
            raise ConfigError("robot.q0_ik.frame", str(e)) from None
        rot = rpy_matrix(ik["rpy"]) if "rpy" in ik else None
        q0, err = robot.solve_ik(frame, ik["position"], rot, q0)
        if err > ik["tolerance"]:
            raise ConfigError("robot.q0_ik", f"no configuration puts '{frame}' at "
                              f"{list(ik['position'])} m" + (f", rpy {list(ik['rpy'])} rad"
                                                             if rot is not None else "")
                              + f" within the joint limits (residual {err:.3g} > tolerance "
                              f"{ik['tolerance']:g}); move the target or give a better seed "
                              "in robot.q0")
    v0 = np.array(r.v0, dtype=float) if r.v0 is not None else np.zeros(robot.nv)
    if q0.size != robot.nq:
        raise ConfigError("robot.q0", f"has {q0.size} values; the robot has nq = {robot.nq}")
    if v0.size != robot.nv:
        raise ConfigError("robot.v0", f"has {v0.size} values; the robot has nv = {robot.nv}")
    m = robot.model
    for j, info in zip(list(m.joints)[1:], robot.joints(), strict=True):
        x = q0[j.idx_q]
        if j.nq == 1 and not info.lower - 1e-9 <= x <= info.upper + 1e-9:
            raise ConfigError("robot.q0", f"joint '{info.name}' = {x:g} is outside its limits "
                              f"[{info.lower:g}, {info.upper:g}]")
    return q0, v0


def configuration(value, robot: RobotModel, path: str) -> np.ndarray:
    """A configuration (nq,) from a list of numbers or an SRDF reference posture name."""
    if isinstance(value, str):
        postures = robot.reference_postures()
        if value not in postures:
            where = robot.srdf_path or "no SRDF (set robot.srdf)"
            raise ConfigError(path, f"unknown reference posture '{value}'; {where} defines: "
                              f"{', '.join(postures) or 'none'}")
        return postures[value].copy()
    q = np.array(value, dtype=float)
    if q.size != robot.nq:
        raise ConfigError(path, f"has {q.size} values; the robot has nq = {robot.nq}")
    return q


def effort_limits(exp: Experiment, robot: RobotModel) -> np.ndarray:
    """Torque limits (nv,) [N m | N]: ``robot.effort_limit`` if given, else the URDF's."""
    e = exp.robot.effort_limit
    if e is None:
        return robot.effort_limits()
    if len(e) != robot.nv:
        raise ConfigError("robot.effort_limit", f"has {len(e)} values; the robot has "
                          f"nv = {robot.nv} joints")
    return np.array(e, dtype=float)


class Simulator:
    """Runs one experiment: plant, environment, sensor and controller.

    Args:
        exp: the experiment.
        controller: a controller with ``step(t, q, v, f_meas) -> tau`` and the
            attributes the log reads; None builds the one ``exp.controller.kind`` names.
        robot: reuse an already loaded robot model.
    """

    def __init__(self, exp: Experiment, controller=None, robot: RobotModel | None = None):
        try:
            self._build(exp, controller, robot)
        except ConfigError as e:  # name the config file in errors found while building
            if e.source is None and exp.source is not None:
                raise ConfigError(e.path, e.message, source=str(exp.source)) from None
            raise

    def _build(self, exp: Experiment, controller, robot: RobotModel | None) -> None:
        self.exp = exp
        self.robot = robot or build_robot(exp)
        if controller is None:
            from .controllers import make_controller

            controller = make_controller(exp, self.robot)
        self.ctrl = controller
        task = exp.task
        self.ts = TaskSpace(self.robot, task.frame, task.names, rpy_matrix(task.rotation_rpy),
                            task.reference_rotation())
        self.env = build_environment(exp)
        self.sensor = ForceSensor(exp.sensor, self.ts.m, exp.simulation.control_dt)
        self.q0, self.v0 = initial_state(exp, self.robot)
        m = self.robot.model
        self.effort = effort_limits(exp, self.robot)
        margin = exp.simulation.joint_limit_margin
        # bounded one-coordinate joints only (continuous joints have no limits)
        rows, lo, hi, names, lims = [], [], [], [], []
        for j, info in zip(list(m.joints)[1:], self.robot.joints(), strict=True):
            if j.nq != 1 or not (np.isfinite(info.lower) and np.isfinite(info.upper)):
                continue
            rows.append(j.idx_q)
            lo.append(info.lower - margin)
            hi.append(info.upper + margin)
            names.append(info.name)
            lims.append((info.lower, info.upper))
        self._lim_rows = np.array(rows, dtype=int)
        self.q_lo, self.q_hi = np.array(lo), np.array(hi)
        self._lim_names, self._lims = names, lims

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
        dv = np.zeros(nv)
        check_every = 10  # state checks every 10 plant steps (a 10 dt detection delay)
        lo, hi = self.q_lo, self.q_hi
        for k in range(n_steps + 1):
            t = k * dt
            ts.update_contact(q, v)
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
            ts.J.T.dot(f, out=jtf)
            np.subtract(tau, jtf, out=tau_tot)
            a = pin.aba(model, pdata, q, v, tau_tot)
            np.multiply(a, dt, out=dv)
            v += dv
            if euclid:
                np.multiply(v, dt, out=dv)
                q += dv
            else:
                q = pin.integrate(model, q, v * dt)
            if k % check_every == 0:
                if not math.isfinite(float(v.dot(v)) + float(q.dot(q))):
                    failure = SimulationError(t + dt, f"state became non-finite "
                                              f"(q = {q}, v = {v})")
                    break
                ql = q[self._lim_rows]
                if (ql < lo).any() or (ql > hi).any():
                    bad = int(np.argmax((ql < lo) | (ql > hi)))
                    jlo, jhi = self._lims[bad]
                    failure = SimulationError(
                        t + dt, f"joint '{self._lim_names[bad]}' at q = {ql[bad]:.4f} left "
                        f"its limits [{jlo:.4f}, {jhi:.4f}] by more than "
                        f"{exp.simulation.joint_limit_margin} (state q = {np.round(q, 4)}, "
                        f"v = {np.round(v, 4)})")
                    break
            if progress is not None and k % step_every == 0 and k:
                progress(step_every)
        del nq, mdim
        counters = {"saturations": sat_count, "saturated_steps": sat_steps}
        for name in ("damped_steps", "max_condition"):
            if hasattr(ctrl, name):
                counters[name] = getattr(ctrl, name)
        log.finish(k_log, failure, **counters)
        return log


def simulate(exp: Experiment, progress=None) -> Trajectory:
    """Build everything from the experiment and run it."""
    return Simulator(exp).run(progress=progress)
