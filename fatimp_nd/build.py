"""Experiment -> the parts of a run: robot, environment, sensor, controller, start state.

This is where a config meets a robot: every check that needs the robot model
(frame names, sizes of joint vectors, SRDF postures, the IK start pose, the task
dimension against the joints) raises :class:`~fatimp_nd.exceptions.ConfigError`
from here, naming the key path; the parts themselves (task space, controller,
references) are then built from plain values and never see the config.

Also here: the robust law's bounds K1..K3 of eq. (28)-(29) sized from Pinocchio's
model (:func:`auto_bounds`, :func:`robust_gains`), and the plant: the controller
keeps the nominal model while the simulator integrates the ``[plant]`` table's
perturbed copy (:func:`plant_robot`, :func:`make_plant`).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

import fatimp_nd.controllers as controllers

from .admittance import AdmittanceController
from .config import AxisConfig, ControllerConfig, Experiment, FrictionCompensation
from .control import InnerLaw, PhaseSwitch, Posture, TaskController
from .controllers.reference import ContactReference
from .environment import Environment, Surface
from .exceptions import ArgumentError, ConfigError, FrameError, RobotError
from .free_space import FreeSpaceTarget
from .plant import LinkPerturbation, Plant, PlantConfig
from .plant_mujoco import MujocoPlant
from .robot import RobotModel
from .safe import show_path
from .sensor import ForceSensor, delay_steps
from .servo import AdmittanceConfig, JointServo, check_free_space, velocity_limits
from .task_space import TaskSpace, rpy_matrix
from .urdf_check import check_model, checked_urdf

if TYPE_CHECKING:  # pragma: no cover
    from .profiles import Profile


@dataclass
class Parts:
    """Everything a simulation of one experiment is made of.

    Attributes:
        robot: the controller's (nominal) robot model.
        controller: the task-space controller with its contact reference.
        task_space: the plant's view of the controlled frame (contact kinematics).
        environment: the surfaces (the truth, for the simulator only).
        sensor: the force sensor.
        q0, v0: start state (nq,), (nv,) [rad | m], [rad/s | m/s].
        effort: torque limits (nv,) [N m | N].
        plant: the simulated robot; without ``[plant]`` it shares ``robot``'s model.
    """

    robot: RobotModel
    controller: TaskController
    task_space: TaskSpace
    environment: Environment
    sensor: ForceSensor
    q0: np.ndarray
    v0: np.ndarray
    effort: np.ndarray
    plant: Plant | MujocoPlant


def build(exp: Experiment, robot: RobotModel | None = None, controller: Any = None) -> Parts:
    """All parts of ``exp``; config errors found here name the config file.

    Args:
        exp: the experiment.
        robot: an already loaded robot model to reuse (else loaded from ``exp.robot``).
        controller: a controller to use instead of the one ``exp.controller`` describes
            (anything with ``step(t, q, v, f_meas) -> tau`` and the logged attributes).
    """
    try:
        robot = robot or build_robot(exp)
        q0, v0 = initial_state(exp, robot)
        exp = resolve_auto(start_relative(exp, robot, q0), robot, q0)
        if controller is not None:
            ctrl = controller
        elif exp.controller.mode == "admittance":
            ctrl = make_admittance(exp, robot)
        else:
            ctrl = make_controller(exp, robot)
        probot = plant_robot(exp, robot)
        ts = task_space(exp, probot)
        env = build_environment(exp)
        sensor = ForceSensor(exp.sensor, ts.m, exp.simulation.control_dt)
        plant = make_plant(exp, probot, ts, env)
        return Parts(robot, ctrl, ts, env, sensor, q0, v0, effort_limits(exp, robot), plant)
    except ConfigError as e:
        if e.source is None and exp.source is not None:
            raise ConfigError(e.path, e.message, source=str(exp.source)) from None
        raise


def build_robot(exp: Experiment) -> RobotModel:
    """Load the experiment's robot (URDF path or example-robot-data name)."""
    r = exp.robot
    try:
        robot = RobotModel.load(r.urdf, r.name, r.gravity, srdf=r.srdf,
                                lock_joints=r.lock_joints, check_meshes=r.check_meshes,
                                package_dirs=r.package_dirs)
    except FrameError as e:
        if e.name in r.lock_joints:
            raise ConfigError("robot.lock_joints", str(e)) from None
        if r.name is not None and e.name == r.name:
            raise ConfigError("robot.name", str(e)) from None
        raise
    if r.armature is not None:  # reflected rotor inertia: crba, aba and the Cholesky honour it
        if len(r.armature) != robot.nv:
            raise ConfigError("robot.armature", f"has {len(r.armature)} values; the robot has "
                              f"nv = {robot.nv} joints")
        robot.model.armature = np.array(r.armature, dtype=float)
    mimic = robot.free_mimics()
    if mimic:  # Pinocchio's ABA has no mimic joints: refuse rather than drift silently
        raise ConfigError("robot.lock_joints", f"{robot.source}: {mimic[0]}"
                          + (f" (and {len(mimic) - 1} more mimic joints)" if len(mimic) > 1
                             else ""))
    return robot


def start_coordinates(exp: Experiment, robot: RobotModel, q0: np.ndarray) -> np.ndarray:
    """The task coordinates x (m,) [m | rad] of ``task.frame`` at q0 (rotation axes: 0
    unless ``task.reference_rpy`` is given).
    """
    ts = task_space(exp, robot)  # a Data of its own
    ts.update_kinematics(q0, np.zeros(robot.nv))
    return ts.x.copy()


def start_relative(exp: Experiment, robot: RobotModel, q0: np.ndarray | None = None
                   ) -> Experiment:
    """``exp`` with ``task.relative_to_start`` resolved: every axis's ``desired_position``,
    ``environment.position`` and ``contact.xe_estimate`` shifted by the frame's start
    coordinate x0_i (:func:`start_coordinates` at q0). Unchanged without the key.
    """
    task = exp.task
    if not task.relative_to_start:
        return exp
    from dataclasses import replace

    from .profiles import Constant, Sum

    if q0 is None:
        q0 = start_configuration(exp, robot)
    x0 = start_coordinates(exp, robot, q0)
    axes = []
    for i, a in enumerate(task.axes):
        off = float(x0[i])

        def shift(p: Profile, off: float = off) -> Profile:
            return Sum([Constant(off), p])

        contact = (replace(a.contact, xe_estimate=a.contact.xe_estimate + off)
                   if a.contact is not None else None)
        surface = (replace(a.surface, position=shift(a.surface.position))
                   if a.surface is not None else None)
        xd = shift(a.desired_position) if a.desired_position is not None else None
        axes.append(replace(a, desired_position=xd, contact=contact, surface=surface))
    return exp.with_changes(task=replace(task, axes=tuple(axes), relative_to_start=False))


def build_environment(exp: Experiment) -> Environment:
    """One surface per force axis, from the config's ``axes.<a>.environment``.

    Tangential friction acts along the position-controlled translational axes (in the
    task frame they are orthogonal to every force axis, the surfaces' normals).
    """
    axes = exp.task.axes
    tangent = tuple(j for j, a in enumerate(axes) if not a.is_force and a.name in ("x", "y", "z"))
    surfaces = []
    for i, a in enumerate(axes):
        if not a.is_force:
            continue
        sc = a.surface
        assert sc is not None  # a force axis has its environment
        surfaces.append(Surface(i, sc.position, sc.stiffness, sc.damping, sc.hunt_crossley,
                                sc.hunt_crossley_exponent, sc.friction, sc.friction_velocity,
                                sc.viscous_friction, tangent))
    return Environment(tuple(surfaces), len(axes))


def _joint_vector(value: float | Sequence[float], nv: int, path: str) -> np.ndarray:
    """(nv,) from one number or nv numbers (config values are already >= 0)."""
    if np.isscalar(value):
        return np.full(nv, float(value))  # type: ignore[arg-type]  # a config number
    v = np.asarray(value, dtype=float)
    if v.size != nv:
        raise ConfigError(path, f"has {v.size} values; the robot has nv = {nv} joints")
    return v


def perturbed_urdf(root: ET.Element, source: Path, pc: PlantConfig,
                   links_path: str = "plant.links") -> str:
    """The URDF text of ``root`` (parsed from ``source``) with the ``[plant]`` table's
    inertial changes (``root`` is modified).

    Per URDF link with an ``<inertial>``, in document order, five numbers u ~ U[-1, 1]
    are drawn from ``numpy.random.default_rng(pc.seed)`` (always five per link, so one
    spread does not change another's draws): mass x mass_scale x link mass_scale x
    (1 + mass_spread u0); the rotational inertia about the CoM (every ``<inertia>``
    entry) x inertia_scale x link inertia_scale x (1 + inertia_spread u1); the CoM
    (``<origin xyz>``, link frame) + link com_offset + com_spread (u2, u3, u4) [m].
    """
    links = root.findall("link")
    names = [ln.get("name", "") for ln in links]
    for name in pc.links:
        if name not in names:
            raise ConfigError(f"{links_path}.{name}", f"no link '{name}' in {source}; links: "
                              f"{', '.join(names)}")
    rng = np.random.default_rng(pc.seed)
    for link, name in zip(links, names, strict=True):
        u = rng.uniform(-1.0, 1.0, 5)
        inertial = link.find("inertial")
        if inertial is None:
            continue
        lp = pc.links.get(name, LinkPerturbation())
        ms = pc.mass_scale * lp.mass_scale * (1.0 + pc.mass_spread * float(u[0]))
        js = pc.inertia_scale * lp.inertia_scale * (1.0 + pc.inertia_spread * float(u[1]))
        mass = inertial.find("mass")
        if mass is not None:
            mass.set("value", repr(float(mass.get("value", "0")) * ms))
        inertia = inertial.find("inertia")
        if inertia is not None:
            for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                if k in inertia.attrib:
                    inertia.set(k, repr(float(inertia.attrib[k]) * js))
        dc = np.asarray(lp.com_offset, dtype=float) + pc.com_spread * u[2:5]
        if dc.any():
            origin = inertial.find("origin")
            if origin is None:
                origin = ET.SubElement(inertial, "origin")
            xyz = [float(x) for x in origin.get("xyz", "0 0 0").split()]
            origin.set("xyz", " ".join(repr(a + float(b)) for a, b in zip(xyz, dc, strict=True)))
    return ET.tostring(root, encoding="unicode")


def plant_robot(exp: Experiment, robot: RobotModel) -> RobotModel:
    """The model the simulator integrates: ``robot`` itself without ``[plant]``, else a
    perturbed copy (:func:`perturbed_urdf`) of ``plant.urdf`` or of the robot's URDF,
    with ``robot.lock_joints`` applied and ``plant.armature`` set.

    A separate plant URDF must have the nominal model's joints, in the same order, and
    the task frame; anything else is a :class:`ConfigError` at ``plant.urdf``.
    """
    pc = exp.plant
    if pc is None:
        return robot
    source = pc.urdf if pc.urdf is not None else robot.urdf_path
    if source is None:
        raise ConfigError("plant", f"{robot.source}: the plant is built from a URDF and this "
                          "robot model has none")
    key = "plant.urdf" if pc.urdf is not None else "plant"
    where = show_path(Path(source))
    try:
        root, _ = checked_urdf(source)  # before Pinocchio's parser sees it
    except RobotError as e:
        raise ConfigError(key, str(e)) from None
    text = perturbed_urdf(root, Path(source), pc)
    try:
        model = pin.buildModelFromXML(text)
    except (RuntimeError, ValueError) as e:
        raise ConfigError("plant.urdf", f"{where}: Pinocchio cannot build a model "
                          f"({str(e).strip().splitlines()[0] if str(e).strip() else e})"
                          ) from None
    written = sum(float(m.get("value", "0")) for m in ET.fromstring(text).iter("mass"))
    if not math.isclose(sum(i.mass for i in model.inertias), written, rel_tol=1e-9,
                        abs_tol=1e-12):  # urdfdom drops an inertial it cannot read, silently
        raise ConfigError("plant", f"{where}: the perturbed model's mass "
                          f"{sum(i.mass for i in model.inertias):g} kg is not the "
                          f"{written:g} kg written; an <inertial> did not parse")
    try:
        check_model(model, where)
    except RobotError as e:
        raise ConfigError(key, f"the perturbed plant: {e}") from None
    model.gravity = robot.model.gravity
    try:
        prob = RobotModel(model, f"plant:{source}", urdf_path=Path(source),
                          package_dirs=robot.package_dirs, srdf_path=robot.srdf_path)
        if exp.robot.lock_joints:
            prob = prob.locked_joints(tuple(exp.robot.lock_joints))
    except (FrameError, RobotError) as e:
        raise ConfigError("plant.urdf", str(e)) from None
    nom = [robot.model.names[i] for i in range(1, robot.model.njoints)]
    got = [prob.model.names[i] for i in range(1, prob.model.njoints)]
    if got != nom or prob.nq != robot.nq or prob.nv != robot.nv:
        raise ConfigError("plant.urdf", f"{where}: the plant's joints {got} (nq = {prob.nq}) "
                          f"differ from the controller's model's {nom} (nq = {robot.nq}); a "
                          "plant URDF needs the same joints in the same order")
    if not prob.model.existFrame(exp.task.frame):
        raise ConfigError("plant.urdf", f"{where}: no frame '{exp.task.frame}' (task.frame)")
    # the plant's rotor inertia: the nominal one (robot.armature) plus plant.armature
    prob.model.armature = (np.asarray(robot.model.armature, dtype=float)
                           + _joint_vector(pc.armature, prob.nv, "plant.armature"))
    return prob


def make_plant(exp: Experiment, robot: RobotModel, ts: TaskSpace, env: Environment
               ) -> Plant | MujocoPlant:
    """The plant of ``exp`` on ``robot`` (from :func:`plant_robot`), with its friction and
    actuator settings; the ideal plant without ``[plant]``; MuJoCo's with
    ``plant.engine = "mujoco"`` (:class:`fatimp_nd.plant_mujoco.MujocoPlant`).
    """
    dt = exp.simulation.dt
    pc = exp.plant
    if pc is None:
        return Plant(robot, ts, env, dt)
    b, c = joint_friction(robot, pc.viscous_friction, pc.coulomb_friction, pc.urdf_dynamics,
                          "plant")
    if pc.engine == "mujoco":
        return _mujoco_plant(exp, robot, ts, env, b, c)
    return Plant(robot, ts, env, dt, viscous=b, coulomb=c,
                 friction_velocity=pc.friction_velocity,
                 delay_steps=delay_steps(pc.torque_delay, dt),
                 time_constant=pc.actuator_time_constant)


def _mujoco_plant(exp: Experiment, robot: RobotModel, ts: TaskSpace, env: Environment,
                  b: np.ndarray, c: np.ndarray) -> MujocoPlant:
    """The MuJoCo plant (``plant.engine = "mujoco"``) from the same perturbed URDF text
    :func:`plant_robot` built ``robot`` from.
    """
    pc = exp.plant
    assert pc is not None and pc.mujoco is not None  # make_plant: engine = "mujoco" (config)
    for a in exp.task.axes:
        sc = a.surface if a.is_force else None
        for key in ("hunt_crossley", "viscous_friction"):
            if sc is not None and getattr(sc, key) > 0.0:
                raise ConfigError(f"axes.{a.name}.environment.{key}", "is not modelled by "
                                  "the MuJoCo plant (plant.engine = \"mujoco\"); set it to 0 "
                                  "or use the Pinocchio plant")
    urdf = pc.urdf if pc.urdf is not None else robot.urdf_path
    assert urdf is not None  # plant_robot built ``robot`` from a URDF
    source = Path(urdf)
    text = perturbed_urdf(checked_urdf(source)[0], source, pc)  # as plant_robot
    try:
        return MujocoPlant(robot, ts, env, exp.simulation.dt, text, pc.mujoco,
                           tuple(exp.robot.lock_joints), viscous=b, coulomb=c,
                           delay_steps=delay_steps(pc.torque_delay, exp.simulation.dt),
                           time_constant=pc.actuator_time_constant)
    except ImportError as e:
        raise ConfigError("plant.engine", str(e)) from None
    except RobotError as e:
        raise ConfigError("plant.engine", f"{show_path(source)}: {e}") from None


def initial_state(exp: Experiment, robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """q0 (nq,), v0 (nv,) from the config, checked against the model's sizes."""
    r = exp.robot
    q0 = configuration(r.q0, robot, "robot.q0") if r.q0 is not None else robot.neutral()
    if r.q0_ik is not None:  # q0 (or neutral) is the first seed
        q0 = solve_q0(exp, robot, q0)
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


def start_configuration(exp: Experiment, robot: RobotModel) -> np.ndarray:
    """q0 (nq,) as :func:`initial_state` makes it, for a controller built on its own
    (:func:`make_controller` without :func:`build`): not checked against the joint
    limits but clipped to them.
    """
    r = exp.robot
    q0 = configuration(r.q0, robot, "robot.q0") if r.q0 is not None else robot.neutral()
    if r.q0_ik is not None:
        q0 = solve_q0(exp, robot, q0)
    return robot.clamp(q0) if q0.size == robot.nq else robot.clamp(robot.neutral())


def solve_q0(exp: Experiment, robot: RobotModel, q_first: np.ndarray) -> np.ndarray:
    """q0 (nq,) from ``robot.q0_ik``: damped least squares from several seeds.

    Seeds in order: ``q_first`` (``robot.q0`` or neutral), the SRDF reference postures,
    neutral, then ``robot.q0_ik.seeds`` configurations uniform within the joint limits
    (``numpy.random.default_rng(0)``: the same for every run). The first seed whose
    residual is within ``tolerance`` wins; if none, a :class:`ConfigError` names the
    best residual and any joint whose URDF range is empty (lower = upper).
    """
    ik = exp.robot.q0_ik
    if ik is None:
        raise ArgumentError("solve_q0: the experiment has no robot.q0_ik")
    frame = ik.get("frame", exp.task.frame)
    try:
        robot.frame_id(frame)
    except FrameError as e:
        raise ConfigError("robot.q0_ik.frame", str(e)) from None
    rot = rpy_matrix(ik["rpy"]) if "rpy" in ik else None
    names = ik.get("axes")
    rows = None if names is None else tuple(("x", "y", "z", "rx", "ry", "rz").index(a)
                                            for a in names)
    tol = ik["tolerance"]
    seeds = [q_first, *robot.reference_postures().values(), robot.neutral()]
    rng = np.random.default_rng(0)
    best = math.inf
    for k in range(len(seeds) + ik.get("seeds", 20)):
        seed = seeds[k] if k < len(seeds) else robot.random_configuration(rng)
        q, err = robot.solve_ik(frame, ik["position"], rot, seed, axes=rows)
        if err < best:
            best = err
        if err <= tol:
            return q
    stuck = robot.zero_range_joints()
    what = (f" (joints with an empty range [lower = upper] in the URDF, which cannot move: "
            f"{', '.join(stuck)})" if stuck else "")
    target = f"{list(ik['position'])} m" + (f", rpy {list(ik['rpy'])} rad"
                                           if rot is not None else "")
    sel = f" on axes {', '.join(names)}" if names is not None else ""
    raise ConfigError("robot.q0_ik", f"no configuration puts '{frame}' at {target}{sel} "
                      f"within the joint limits{what} (best residual {best:.3g} > tolerance "
                      f"{tol:g} from {len(seeds) + ik.get('seeds', 20)} seeds); move the "
                      "target, select fewer axes (robot.q0_ik.axes) or give a better seed in "
                      "robot.q0")


def configuration(value: str | Sequence[float], robot: RobotModel, path: str) -> np.ndarray:
    """A configuration (nq,) from a list of numbers or an SRDF reference posture name.

    A robot with continuous joints (nq > nv) takes either nq numbers, each continuous
    joint as (cos, sin), or nv numbers, each continuous joint as a plain angle [rad].
    """
    if isinstance(value, str):
        postures = robot.reference_postures()
        if value not in postures:
            where = robot.srdf_path or "no SRDF (set robot.srdf)"
            raise ConfigError(path, f"unknown reference posture '{value}'; {where} defines: "
                              f"{', '.join(postures) or 'none'}")
        return postures[value].copy()
    q = np.array(value, dtype=float)
    if q.size == robot.nv and robot.nq != robot.nv:
        return robot.from_angles(q)
    if q.size != robot.nq:
        more = (f" (or nv = {robot.nv}, continuous joints as plain angles)"
                if robot.nq != robot.nv else "")
        raise ConfigError(path, f"has {q.size} values; the robot has nq = {robot.nq}{more}")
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


def auto_bounds(robot: RobotModel, ts: TaskSpace, n_samples: int = 400,
                seed: int = 0, min_sigma: float = 0.05, q_center: np.ndarray | None = None,
                radius: float = math.inf, lower: bool = False,
                axes: dict[str, Any] | None = None) -> tuple[float, ...]:
    """Bounds of eq. (29) over the run's workspace: max |Lambda|, |C_x|/|xdot|, |p|
    (and, with ``lower``, a fourth value: the smallest eigenvalue of Lambda [kg]).

    Samples q uniformly in the box q_center +- radius [rad or m] intersected with the
    URDF joint limits (continuous joints in [-pi, pi]; no center: the whole box), skips
    configurations whose task Jacobian has a smallest singular value below
    ``min_sigma`` times its largest (near singular), and returns spectral-norm maxima:
    [kg], [kg/m], [N]. |C_x| is sampled as |C_x(q, xdot) xdot| at unit task velocity.
    ``axes``, a dict, receives the per-axis versions (``controller.auto_bounds =
    "per_axis"``; the same samples and random stream, so the norms do not change):
    ``"K1"`` max row norm of Lambda, ``"K2"`` max |(C_x xdot)_i| at |xdot| = 1, ``"K3"``
    max |p_i| (m,) each (|(Lambda a)_i| <= |Lambda_i,:| |a|: each dominates its axis'
    part of eq. 29 with the law's vector norms |xddot_r|, |xdot| |xdot_r|), and
    ``"linv"``, the sampled Lambda^-1 (m, m) for :func:`axis_floor`.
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
    kL = math.inf
    rM, rC, rG = np.zeros(ts.m), np.zeros(ts.m), np.zeros(ts.m)  # (m,) per-axis maxima
    linvs: list[np.ndarray] = []
    for _ in range(n_samples):
        q = lo + (hi - lo) * rng.random(model.nq)
        ts.update_kinematics(q, np.zeros(model.nv))
        J = ts.J.copy()
        sv = np.linalg.svd(J, compute_uv=False)
        if sv[-1] < min_sigma * sv[0]:
            continue
        Minv = pin.computeMinverse(model, data, q)
        Linv = J @ Minv @ J.T  # (m, m) Lambda^-1
        Lam = np.linalg.inv(Linv)
        Jsharp_T = Lam @ J @ Minv  # (m, nv) dynamically consistent J^{#T}
        g = pin.computeGeneralizedGravity(model, data, q)
        kM = max(kM, float(np.linalg.norm(Lam, 2)))
        if axes is not None:
            linvs.append(Linv)
            np.maximum(rM, np.linalg.norm(Lam, axis=1), out=rM)
            np.maximum(rG, np.abs(Jsharp_T @ g), out=rG)
        if lower:
            kL = min(kL, float(np.linalg.eigvalsh(0.5 * (Lam + Lam.T))[0]))
        kG = max(kG, float(np.linalg.norm(Jsharp_T @ g)))
        # C_x xdot = Jsharp^T (C v) - Lam Jdot v, quadratic in v: sample unit task velocities
        for _k in range(3):
            xd = rng.standard_normal(ts.m)
            xd /= np.linalg.norm(xd)
            v = np.linalg.pinv(J) @ xd
            ts.update_kinematics(q, v)
            cv = pin.nonLinearEffects(model, data, q, v) - g
            mu = Jsharp_T @ cv - Lam @ ts.Jdv
            kC = max(kC, float(np.linalg.norm(mu)))  # |C_x(q, xdot) xdot| with |xdot| = 1
            if axes is not None:
                np.maximum(rC, np.abs(mu), out=rC)
    if axes is not None:
        axes.update(K1=rM, K2=rC, K3=rG, linv=linvs)
    return (kM, kC, kG, kL) if lower else (kM, kC, kG)


def axis_floor(linvs: list[np.ndarray], margin: float) -> np.ndarray:
    """Per-axis lambda_low (m,) [kg | kg m^2] of the sampled boundary layer from the
    sampled Lambda^-1 (m, m) (``controller.auto_bounds = "per_axis"``, docs/derivation.md).

    Inside the layer the robust law is F = -G Z with G = diag(loop_gain l_i / T); one
    control period maps Z to (I - T Lambda^-1 G) Z, whose eigenvalues stay in
    [1 - loop_gain, 1) when lambda_max(L^1/2 Lambda^-1 L^1/2) <= 1, L = diag(l). The
    scalar rule l_i = lambda_min(Lambda) meets it; per axis, l0_i = min over the samples
    of the apparent inertia 1 / (Lambda^-1)_ii, scaled by s = 1 / max over the samples of
    lambda_max(L0^1/2 Lambda^-1 L0^1/2) (between 1 / m and 1: the axes' coupling), and
    divided by ``margin`` (auto_margin) for the configurations between the samples.
    """
    diag = np.array([np.diag(li) for li in linvs])  # (n, m)
    l0 = 1.0 / diag.max(axis=0)  # (m,) smallest apparent inertia per axis
    r = np.sqrt(l0)
    c = max(float(np.linalg.eigvalsh(li * np.outer(r, r))[-1]) for li in linvs)
    out: np.ndarray = l0 / (c * margin)
    return out


def task_space(exp: Experiment, robot: RobotModel) -> TaskSpace:
    """The task space of ``exp.task`` on ``robot`` (a Data of its own)."""
    task = exp.task
    try:
        robot.frame_id(task.frame)
    except FrameError as e:
        raise ConfigError("task.frame", str(e)) from None
    m = len(task.axes)
    if m > robot.nv:
        raise ConfigError("task.axes", f"{m} task axes but the robot has only {robot.nv} "
                          "joints (degrees of freedom); select at most that many axes")
    return TaskSpace(robot, task.frame, task.names, rpy_matrix(task.rotation_rpy),
                     task.reference_rotation())


def _per_axis(v: Any, m: int) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    return np.full(m, float(a)) if a.ndim == 0 else a


def _desired_force(a: AxisConfig) -> Profile:
    """A force axis' f_d(t) [N]."""
    assert a.desired_force is not None  # a force axis has one (config)
    return a.desired_force


def posture(exp: Experiment, robot: RobotModel) -> Posture:
    """The null-space posture of ``controller.posture``, checked against the robot."""
    pc = exp.controller.posture
    nv = robot.nv
    kp, kd = _per_axis(pc.kp, nv), _per_axis(pc.kd, nv)
    for nm, g in (("kp", kp), ("kd", kd)):
        if g.size != nv:
            raise ConfigError(f"controller.posture.{nm}", f"has {g.size} values; the "
                              f"robot has nv = {nv} joints")
    q = None
    if isinstance(pc.q, str):
        postures = robot.reference_postures()
        if pc.q not in postures:
            raise ConfigError("controller.posture.q", f"unknown reference posture '{pc.q}'; "
                              f"defined: {', '.join(postures) or 'none (no SRDF)'}")
        q = postures[pc.q]
    elif pc.q is not None:
        q = configuration(pc.q, robot, "controller.posture.q")
    return Posture(kp, kd, q)


def robust_gains(exp: Experiment, robot: RobotModel, ts: TaskSpace
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """K1 [kg], K2 [kg/m], K3 [N] (m,) of eq. (28)-(29), given or ``"auto"``, and the
    lower bound lambda_low (m,) [kg | kg m^2] of the sampled layer (``nan`` unless
    ``delta_z = "sampled"``).

    ``"auto"``: ``controller.auto_margin`` times the bounds :func:`auto_bounds` samples
    in the box ``robot.q0 +- controller.auto_radius``; lambda_low = ``controller.lambda_min``
    (one number or one per axis), ``"auto"``: the sampled minimum eigenvalue of Lambda /
    ``auto_margin`` on every axis. With ``controller.auto_bounds = "per_axis"`` the
    ``"auto"`` values are per axis instead (:func:`auto_bounds`' ``axes``, and
    :func:`axis_floor` for lambda_low).
    """
    cc = exp.controller
    m = ts.m
    given = (cc.K1, cc.K2, cc.K3)
    sampled = cc.delta_z == "sampled"
    bounds: tuple[float, ...] = ()  # auto_bounds' values, sampled if one is "auto"
    per_axis: dict[str, Any] | None = {} if cc.auto_bounds == "per_axis" else None
    if any(v == "auto" for v in given) or (sampled and cc.lambda_min == "auto"):
        r = exp.robot
        q0 = configuration(r.q0, robot, "robot.q0") if r.q0 is not None else robot.neutral()
        # a task space of its own: sampling must not fix the controller's reference
        # orientation (rotation axes take it from their first update)
        bounds = auto_bounds(robot, task_space(exp, robot), q_center=q0,
                             radius=cc.auto_radius, lower=True, axes=per_axis)
    out = [(np.full(m, cc.auto_margin * bounds[i]) if per_axis is None
            else cc.auto_margin * per_axis[f"K{i + 1}"]) if v == "auto" else _per_axis(v, m)
           for i, v in enumerate(given)]
    lam_low = np.full(m, math.nan)
    if sampled:
        lm = cc.lambda_min  # [kg] (or one per axis) or "auto"
        if lm != "auto":
            lam_low = _per_axis(lm, m)
        elif per_axis is None:
            lam_low = np.full(m, bounds[3] / cc.auto_margin)
        elif per_axis["linv"]:
            lam_low = axis_floor(per_axis["linv"], cc.auto_margin)
        if not (lam_low > 0.0).all() or not np.isfinite(lam_low).all():
            raise ConfigError("controller.lambda_min", "no configuration sampled in the box "
                              "robot.q0 +- controller.auto_radius is far enough from a "
                              "singularity to bound Lambda from below; give lambda_min [kg]")
    return out[0], out[1], out[2], lam_low


@dataclass(frozen=True)
class AutoGains:
    """What the ``"auto"`` gains are sized from, and their values (docs/robots.md).

    Attributes:
        q0: the start configuration (nq,).
        Lambda: the task-space inertia (m, m) at q0 [kg | kg m | kg m^2].
        m_eff: per axis 1 / (Lambda^-1)_ii [kg | kg m^2]: the apparent inertia along
            axis i with the other axes free.
        coupling: the largest eigenvalue of D^1/2 Lambda^-1 D^1/2, D = diag(m_eff) (1 for
            decoupled axes, at most m).
        bandwidth: omega [1/s]: the inner-law rate, Lambda Zdot = -K Z (every mode with
            K, the fastest with K_diag).
        K: (m, m) omega Lambda(q0) [N s/m | N s | N m s/rad]: every mode of Lambda^-1 K
            at omega (the model-based law's ``"auto"``).
        K_diag: (m,) K_i = omega m_eff_i / coupling: the largest mode of Lambda^-1 K at
            omega (the robust law's ``"auto"``: its boundary layer works per axis).
        free_b_d, free_k_d: the free-space target (per unit m_d) critically damped at
            omega / 2: b_d = m_d omega, k_d = m_d omega^2 / 4.
        cond_max: 1e6 x cond(diag Lambda^-1(q0)): the singularity guard's threshold with
            the axes' units scaled out.
        blend: per force axis, 2 pi sqrt(Lambda_ii / k_e'), f_d / (k_e' v_a) and
            1.875 Lambda_ii dv / max f_d [s] (docs/robots.md).
    """

    q0: np.ndarray
    Lambda: np.ndarray
    m_eff: np.ndarray
    coupling: float
    bandwidth: float
    K: np.ndarray
    K_diag: np.ndarray
    free_b_d: float
    free_k_d: float
    cond_max: float
    blend: dict[str, tuple[float, float, float]]


def auto_gains(exp: Experiment, robot: RobotModel, q0: np.ndarray | None = None) -> AutoGains:
    """Size the ``"auto"`` gains of ``exp`` on ``robot`` at q0 (docs/robots.md)."""
    from .config import INNER_FRACTION, INNER_MAX

    if q0 is None:
        q0 = start_configuration(exp, robot)
    ts = task_space(exp, robot)
    ts.update_kinematics(q0, np.zeros(robot.nv))
    J = ts.J.copy()  # (m, nv)
    Minv = pin.computeMinverse(robot.model, robot.model.createData(), q0)
    Minv = np.triu(Minv) + np.triu(Minv, 1).T
    Linv = J @ Minv @ J.T  # (m, m)
    d = np.diag(Linv).copy()
    if not (d > 0).all():
        bad = [exp.task.names[i] for i in np.flatnonzero(~(d > 0))]
        raise ConfigError("task.axes", f"axes {', '.join(bad)} of '{exp.task.frame}' cannot "
                          "move at the start configuration (a zero Jacobian row); select "
                          "other axes or another start pose")
    m_eff = 1.0 / d
    s = np.sqrt(m_eff)
    coupling = float(np.linalg.eigvalsh(s[:, None] * Linv * s[None, :])[-1])
    bw = exp.controller.bandwidth
    omega = min(INNER_FRACTION / exp.simulation.control_dt, INNER_MAX) if bw == "auto" else bw
    K_diag = omega * m_eff / coupling
    try:
        Lam = np.linalg.inv(Linv)
    except np.linalg.LinAlgError:
        Lam = np.full_like(Linv, np.inf)
    # the full matrix K = omega Lambda(q0) puts every mode of Lambda^-1 K at omega (a
    # diagonal K leaves the slowest at a few % of omega on a coupled arm); symmetric
    # positive definite, so the eq. (27) closed loop Lambda Zdot = -K Z stays dissipative
    K = 0.5 * omega * (Lam + Lam.T)  # (m, m)
    if not (np.isfinite(K).all() and np.linalg.eigvalsh(K)[0] > 0.0):
        # a singular start pose (e.g. a stretched finger): inv(Lambda^-1) is not finite or
        # not positive definite in floating point; the diagonal rule and, for the blend,
        # the axes' own effective masses 1 / (Lambda^-1)_ii (positive: d > 0 above)
        K = np.diag(K_diag)
        Lam = np.diag(m_eff)
    blend = {}
    c = exp.contact
    for i, a in enumerate(exp.task.axes):
        if not a.is_force:
            continue
        con, fdes = a.contact, _desired_force(a)
        assert con is not None  # a force axis has its contact gains (config)
        ke = con.ke_estimate
        m_held = float(Lam[i, i])  # the inertia along axis i with the other axes held
        t_mode = 2.0 * math.pi * math.sqrt(m_held / ke)
        va = abs(a.desired_position.eval(c.time)[1]) if a.desired_position is not None else 0.0
        fd = abs(fdes.value(c.time + t_mode))
        t_build = fd / (ke * va) if va > 0 else 0.0
        # the blend's largest acceleration, 1.875 dv / T (smoothstep5), times Lambda_ii must
        # not exceed the largest desired force: dv the jump from the approach speed to the
        # contact reference's first velocity, k_d |x_e' - x_d(t_c)| / b_d (eq. 1, e_f = 0)
        xd_c = a.desired_position.value(c.time) if a.desired_position is not None else 0.0
        dv = va + con.k_d * abs(con.xe_estimate - xd_c) / con.b_d
        # the profile at 200 times in one kernel call (eval_many row i is eval(t_i) bit for
        # bit), the largest |value| by Python's max as before
        f_ref = max(abs(float(f)) for f in
                    fdes.eval_many(np.linspace(c.time, exp.simulation.duration, 200))[:, 0])
        t_push = 1.875 * m_held * dv / f_ref if f_ref > 0 else 0.0
        blend[a.name] = (t_mode, t_build, t_push)
    return AutoGains(q0, Lam, m_eff, coupling, omega, K, K_diag, omega, omega * omega / 4.0,
                     1e6 * float(d.max() / d.min()), blend)


def resolve_auto(exp: Experiment, robot: RobotModel, q0: np.ndarray | None = None
                 ) -> Experiment:
    """``exp`` with every robot-dependent ``"auto"`` value replaced by its number.

    ``controller.K``, ``controller.singularity.cond_max``, free-space ``b_d`` / ``k_d``
    and ``contact.blend_time`` (:func:`auto_gains`); numbers given stay as they are.
    Unchanged (the same object) when nothing is ``"auto"``.
    """
    from dataclasses import replace

    cc, c = exp.controller, exp.contact
    fs_auto = [a.free_space.b_d == "auto" for a in exp.task.axes]
    blend_auto = c.blend_time == "auto" and bool(exp.force_axes)
    if not (cc.K == "auto" or cc.singularity.cond_max == "auto" or any(fs_auto)
            or c.blend_time == "auto"):
        return exp
    g = auto_gains(exp, robot, q0)
    if cc.K == "auto":
        K = (g.K if cc.mode != "robust" else g.K_diag).tolist()
    else:
        K = cc.K
    sing = cc.singularity
    if sing.cond_max == "auto":
        sing = replace(sing, cond_max=g.cond_max)
    axes = tuple(replace(a, free_space=replace(a.free_space, b_d=a.free_space.m_d * g.free_b_d,
                                               k_d=a.free_space.m_d * g.free_k_d))
                 if auto else a for a, auto in zip(exp.task.axes, fs_auto, strict=True))
    blend = c.blend_time
    if blend_auto:
        blend = max(max(v) for v in g.blend.values())
        blend = math.ceil(blend / exp.simulation.control_dt) * exp.simulation.control_dt
    elif blend == "auto":
        blend = 0.0  # no force axis: never used
    return exp.with_changes(controller=replace(cc, K=K, singularity=sing),
                            task=replace(exp.task, axes=axes),
                            contact=replace(c, blend_time=blend))


def inner_law(cc: ControllerConfig, m: int,
              robust: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None,
              control_dt: float = math.nan) -> InnerLaw:
    """The inner law of ``[controller]`` for m task axes (robust: its K1..K3, lambda_low).

    With ``delta_z = "sampled"`` the boundary layer delta_i = K_s,i / g_i with
    g_i = loop_gain lambda_low / control_dt - K_i [N s/m], which must be > 0.
    """
    K = _per_axis(cc.K, m)  # (m,) diagonal, or (m, m) full ("auto", model-based)
    K1 = K2 = K3 = inv_g = None
    sampled = cc.delta_z == "sampled"
    # [m/s] the fixed boundary layer; nan: the sampled one (only the robust law has either)
    delta_z = math.nan if sampled else float(cc.delta_z)
    if robust is not None:
        K1, K2, K3, lam_low = robust
        if sampled:
            g = cc.loop_gain * lam_low / control_dt - K  # (m,) [N s/m]
            if (g <= 0.0).any():
                budget = cc.loop_gain * lam_low / control_dt  # (m,)
                if np.all(lam_low == lam_low[0]):
                    b, ll, eg = f"{budget[0]:.4g}", f"{lam_low[0]:.4g}", f"{0.2 * budget[0]:.3g}"
                else:
                    b = "[" + ", ".join(f"{x:.4g}" for x in budget) + "]"
                    ll = "[" + ", ".join(f"{x:.4g}" for x in lam_low) + "]"
                    eg = "[" + ", ".join(f"{0.2 * x:.3g}" for x in budget) + "]"
                raise ConfigError("controller.K", f"K = {K.tolist()} N s/m leaves no room for "
                                  "the robust term of the sampled boundary layer: K must be "
                                  f"below loop_gain lambda_low / control_dt = {b} N s/m "
                                  f"(lambda_low = {ll} kg, control_dt = "
                                  f"{control_dt:g} s); e.g. K = {eg}"
                                  + ("" if cc.auto_bounds == "per_axis" else
                                     "; controller.auto_bounds = \"per_axis\" gives each "
                                     "axis its own lambda_low"))
            inv_g = 1.0 / g
    return InnerLaw(cc.mode, K, K1, K2, K3, delta_z,
                    cc.xddot_r != "zero", cc.force_derivative_cutoff,
                    cc.singularity.cond_max, cc.singularity.damping, inv_g,
                    cc.force_feedforward, cc.integral,
                    _per_axis(cc.integral_limit, m),  # (m,) [N | N m]
                    cc.integral_contact,
                    int(round(cc.delay_compensation / control_dt))
                    if cc.delay_compensation > 0.0 else 0, cc.delay_model, cc.delay_cutoff,
                    cc.delay_curvature, cc.encoder_stiffness, cc.encoder_cutoff)


def make_reference(exp: Experiment) -> ContactReference | None:
    """The contact reference ``controller.kind`` names (None without force axes)."""
    c = exp.controller
    return controllers.make_reference(c.kind, c.resolved, exp.reference_setup)


def make_controller(exp: Experiment, robot: RobotModel,
                    reference: ContactReference | None = None,
                    cls: type[TaskController] = TaskController) -> TaskController:
    """The task-space controller of ``exp`` on ``robot``.

    Args:
        reference: a contact reference to use instead of the one ``controller.kind``
            names (e.g. a baseline with hand-set parameters).
        cls: the controller class (a subclass, in tests).
    """
    exp = resolve_auto(start_relative(exp, robot), robot)
    ts = task_space(exp, robot)
    task, cc = exp.task, exp.controller
    ax = task.axes
    fs = [a.free_space for a in ax]
    free = FreeSpaceTarget([g.m_d for g in fs], [g.b_d for g in fs], [g.k_d for g in fs],
                           [g.k_f for g in fs])
    force = [i for i, a in enumerate(ax) if a.is_force]
    if reference is None:
        reference = make_reference(exp)
    if cc.xddot_r in ("model", "partial") and reference is not None:  # derivative-free
        if not hasattr(reference, "edot_source"):  # edot_f from the FAT target's model
            raise ConfigError("controller.xddot_r", f"\"{cc.xddot_r}\" takes edot_f from the "
                              "FAT environment model; controller.kind = "
                              f"\"{cc.kind}\" has none (use \"filtered\" or \"zero\")")
        reference.edot_source = cc.xddot_r
    c = exp.contact
    robust = robust_gains(exp, robot, ts) if cc.mode == "robust" else None
    law = inner_law(cc, ts.m, robust, exp.simulation.control_dt)
    if cc.friction_compensation is not None:
        law = replace(law, friction=friction_compensation(cc.friction_compensation, robot))
    return cls(robot, ts, free, [a.desired_position for a in ax], force,
               [_desired_force(ax[i]) for i in force], reference,
               PhaseSwitch(c.detection, c.time, c.threshold, c.blend_time),
               law, posture(exp, robot), exp.simulation.control_dt)


def joint_friction(robot: RobotModel, viscous: float | Sequence[float],
                   coulomb: float | Sequence[float], urdf: bool, path: str,
                   keys: tuple[str, str] = ("viscous_friction", "coulomb_friction")
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(b, c): the joint friction the plant simulates (``[plant]``) or the controller
    compensates (``controller.friction_compensation``): the given viscous b [N m s/rad]
    and Coulomb c [N m] (one value or nv), plus the URDF's ``<dynamics damping friction>``
    of ``robot`` when ``urdf``; (nv,) each. ``path.keys[i]`` names a bad value's key.
    """
    nv = robot.nv
    b = _joint_vector(viscous, nv, f"{path}.{keys[0]}")
    c = _joint_vector(coulomb, nv, f"{path}.{keys[1]}")
    if urdf:
        b = b + np.asarray(robot.model.damping, dtype=float)
        c = c + np.asarray(robot.model.friction, dtype=float)
    return b, c


def friction_compensation(fc: FrictionCompensation, robot: RobotModel
                          ) -> tuple[np.ndarray, np.ndarray, float]:
    """(b, c, v_eps) of ``controller.friction_compensation`` on the controller's robot:
    b = scale (URDF damping + viscous) (nv,) [N m s/rad], c = scale (URDF friction +
    coulomb) (nv,) [N m], as the plant adds the URDF's (``plant.urdf_dynamics``).
    """
    p = "controller.friction_compensation"
    b, c = joint_friction(robot, fc.viscous, fc.coulomb, fc.urdf, p, ("viscous", "coulomb"))
    if not (b.any() or c.any()):
        raise ConfigError(p, "has nothing to compensate: the controller's URDF has no "
                          "<dynamics damping friction> on its joints"
                          + ("" if fc.urdf else " (urdf = false)")
                          + " and no viscous or coulomb value is given")
    return fc.scale * b, fc.scale * c, fc.velocity


def make_admittance(exp: Experiment, robot: RobotModel) -> AdmittanceController:
    """The admittance interface of ``exp`` (``controller.mode = "admittance"``): the
    task-space controller evaluated at the command rate on the commanded state, and the
    robot's joint servo at ``simulation.control_dt`` (:mod:`fatimp_nd.admittance`).
    """
    cfg = exp.admittance if exp.admittance is not None else AdmittanceConfig()
    check_free_space(exp.task.axes, cfg)  # the "auto" targets, now resolved
    sim = exp.simulation
    outer_exp = replace(exp, simulation=replace(sim, control_dt=cfg.period),
                        controller=replace(exp.controller, mode="model_based"))
    outer = make_controller(outer_exp, robot)
    q0, _ = initial_state(exp, robot)
    servo = JointServo(robot, q0, cfg, sim.control_dt)
    return AdmittanceController(outer, task_space(exp, robot), servo, cfg, sim.control_dt,
                                velocity_limits(cfg, robot))
