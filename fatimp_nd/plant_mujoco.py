"""An independent plant: the robot and its contact in MuJoCo (``[plant] engine = "mujoco"``).

The controller is unchanged: it computes on Pinocchio's nominal model and sees only t,
q, v and the measured force. This plant has the interface of
:class:`fatimp_nd.plant.Plant` (``reset``, ``contact``, ``advance``, ``q``, ``v``,
``nv``, ``robot``) plus :meth:`MujocoPlant.observe`, which the simulator calls before
logging a sample (the task-space kinematics and the surfaces' x_e, k_e for the log;
MuJoCo itself needs neither per step). The derivation and the measurements are in
docs/mujoco.md; in short:

**Model** (built once, :func:`build_model`). The plant's URDF text (with the
``[plant]`` table's inertial changes) is edited before MuJoCo reads it: joints of
``robot.lock_joints`` become ``fixed`` (they are locked at 0, Pinocchio's neutral, like
:meth:`~fatimp_nd.robot.RobotModel.locked_joints`), every ``<visual>`` and every
collision ``<mesh>`` is dropped (no robot geometry takes part in contact: only the
tool sphere below does, and inertias come from ``<inertial>``, so meshes carry no
physics here; MuJoCo cannot read ``package://`` URIs or ``.dae`` anyway). Compiler:
``inertiafromgeom = false`` (a link without ``<inertial>`` is massless, as in
Pinocchio), no mass or inertia bounds, ``fusestatic`` (fixed links merge into their
moving parent, exactly). Joints unlimited (the simulator checks the URDF limits as for
the Pinocchio plant), armature, damping b and dry friction (``frictionloss`` = c,
MuJoCo's own model of it, not the tanh) from the ``[plant]`` table. At build, M(q0)
from MuJoCo must equal Pinocchio's CRBA within 1e-9 relative.

**Surface** per force axis with normal n (world, the task axis): a mocap body carrying
a plane (its +z = -n, the solid beyond x_e) at n (x_e(t) + c_e xdot_e / k_e + r), and
an explicit pair with a sphere of radius r at the task frame (margin 0: the contact
exists exactly when the penetration pen = x - x_e > 0). With a flat impedance d
(``solimp = [d, d, 0.001, 0.5, 2]``) and, set every step from k_e(t), the direct

    solref = (-k_e (1 - d) A0,  -c_e (1 - d) A0)       A0 = MuJoCo's approximate
                                                       inverse inertia of the row

MuJoCo's constraint force is f = (1 - eps) (k_e pen + c_e pen_dot) + eps F_push,
eps = d A / (d A + (1 - d) A0), A = J M^-1 J^T the exact one and F_push the load the
robot applies: exactly the spring at equilibrium, and within eps of it otherwise.
Friction (mu > 0): condim 3, elliptic cone, ``solreffriction = (0, -B_t d)`` and a
large ``impratio``: a linear ramp -c v_t clipped at mu f_n (Coulomb) instead of the
tanh.

**Step**: :meth:`contact` writes the surfaces, runs ``mj_forward`` with the torque of
the last step (a preview of this step's force, which MuJoCo solves together with the
torque) and returns the contact sensor's force in the task frame with the project's
sign (the force the robot exerts on the surface, >= 0 when pushing); :meth:`advance`
sets the torque (after the ``[plant]`` table's actuator delay and lag), re-solves from
the velocity stage and integrates with MuJoCo's integrator.

This plant runs on the simulator's Python path only (``compilable = False``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from .environment import Environment
from .exceptions import ArgumentError, RobotError
from .plant import MujocoConfig, Plant
from .robot import RobotModel
from .task_space import TaskSpace

#: what a missing ``mujoco`` package costs (one line, with the fix)
MISSING = ("plant.engine = \"mujoco\" needs the mujoco package: "
           "pip install 'fatimp_nd[mujoco]'")

#: relative tolerance of the build check M_MuJoCo(q0) = M_Pinocchio(q0)
MASS_MATRIX_RTOL = 1e-9


def import_mujoco():
    """The ``mujoco`` module; ImportError with :data:`MISSING` when it is not installed."""
    try:
        import mujoco
    except ImportError as e:
        raise ImportError(MISSING) from e
    return mujoco


def mujoco_urdf(text: str, lock_joints: tuple[str, ...] = ()) -> str:
    """The URDF text as MuJoCo should read it (see the module doc).

    Args:
        text: URDF XML.
        lock_joints: joints to make ``fixed`` at 0 (Pinocchio's neutral).
    """
    root = ET.fromstring(text)
    todo = set(lock_joints)
    for j in root.iter("joint"):
        name = j.get("name")
        if name in todo:
            todo.discard(name)
            if j.get("type") not in ("revolute", "continuous", "prismatic"):
                raise RobotError(f"cannot lock joint '{name}' of type {j.get('type')}")
            j.set("type", "fixed")  # at q = 0 the joint's motion is the identity
            for tag in ("axis", "limit", "dynamics", "mimic", "calibration",
                        "safety_controller"):
                for e in j.findall(tag):
                    j.remove(e)
    if todo:
        raise RobotError(f"joints to lock not in the URDF: {', '.join(sorted(todo))}")
    for link in root.iter("link"):
        for v in link.findall("visual"):
            link.remove(v)
        for c in link.findall("collision"):
            if c.find("geometry/mesh") is not None:
                link.remove(c)
    return ET.tostring(root, encoding="unicode")


def _frame_body(model: pin.Model, fid: int) -> tuple[str, pin.SE3]:
    """(URDF link = MuJoCo body carrying frame fid's parent joint, placement in it)."""
    f = model.frames[fid]
    frame = f.name
    jid = f.parentJoint
    for g in model.frames:
        if (g.type == pin.FrameType.BODY and g.parentJoint == jid
                and g.placement.isIdentity(1e-12) and g.name != "universe"):
            return g.name, f.placement
    raise RobotError(f"no link carries joint '{model.names[jid]}' (frame '{frame}')")


def _plane_quat(mujoco, n: np.ndarray) -> np.ndarray:
    """Quaternion (4,) of a frame whose z axis is -n (a plane facing the robot)."""
    z = -n
    a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    R = np.column_stack((x, np.cross(z, x), z))
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R.flatten())
    return quat


def build_model(text: str, robot: RobotModel, frame: str, normals: list[np.ndarray],
                friction: list[float], dt: float, opts: MujocoConfig,
                lock_joints: tuple[str, ...] = (), armature: np.ndarray | None = None,
                damping: np.ndarray | None = None, frictionloss: np.ndarray | None = None):
    """The compiled MjModel of the robot, the tool sphere and one mocap plane per normal.

    Args:
        text: the plant's URDF text.
        robot: the plant's Pinocchio model (the frame placement, joint names).
        frame: the task frame (tool sphere centre).
        normals: unit normals n (3,) in the world, one per surface.
        friction: mu per surface (condim 3 where > 0).
        dt: time step [s].
        opts: the ``[plant.mujoco]`` options.
        lock_joints: joints fixed at 0.
        armature, damping, frictionloss: (nv,) per joint, Pinocchio's order (None = 0).

    Returns:
        (MjModel, joint names in Pinocchio order).
    """
    mujoco = import_mujoco()
    try:
        spec = mujoco.MjSpec.from_string(mujoco_urdf(text, lock_joints))
        c = spec.compiler
        c.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
        c.balanceinertia = False
        c.boundmass = 0.0
        c.boundinertia = 0.0
        c.fusestatic = True
        c.discardvisual = True  # robot geoms get contype 0 below: "visual" to MuJoCo
        o = spec.option
        o.timestep = dt
        o.gravity = np.asarray(robot.model.gravity.linear, dtype=float)
        o.integrator = {"euler": mujoco.mjtIntegrator.mjINT_EULER,
                        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
                        "rk4": mujoco.mjtIntegrator.mjINT_RK4}[opts.integrator]
        o.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        o.impratio = opts.impratio
        o.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)  # a blow-up stays one
        names = [robot.model.names[i] for i in range(1, robot.model.njoints)]
        zero = np.zeros(robot.nv)
        per = {"armature": zero if armature is None else armature,
               "damping": zero if damping is None else damping,
               "frictionloss": zero if frictionloss is None else frictionloss}
        for j in spec.joints:
            j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            if j.name not in names:
                raise RobotError(f"MuJoCo has joint '{j.name}', Pinocchio's model has not")
            k = robot.model.joints[robot.model.getJointId(j.name)].idx_v
            j.armature = float(per["armature"][k])
            dmp = np.zeros_like(np.asarray(j.damping, dtype=float))
            dmp[0] = per["damping"][k]
            j.damping = dmp
            j.frictionloss = float(per["frictionloss"][k])
        for g in spec.geoms:
            g.contype = 0
            g.conaffinity = 0
        bname, place = _frame_body(robot.model, robot.frame_id(frame))  # by name and type
        body = spec.body(bname)
        if body is None:
            raise RobotError(f"MuJoCo has no body '{bname}' (it carries frame '{frame}')")
        r = opts.tool_radius
        body.add_geom(name="fatimp_tool", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r, 0, 0],
                      pos=place.translation, contype=0, conaffinity=0, mass=0.0)
        C = mujoco.mjtConDataField
        bits = sum(1 << int(x) for x in (C.mjCONDATA_FOUND, C.mjCONDATA_FORCE,
                                         C.mjCONDATA_NORMAL, C.mjCONDATA_TANGENT))
        d = opts.impedance
        for i, (n, mu) in enumerate(zip(normals, friction, strict=True)):
            sb = spec.worldbody.add_body(name=f"fatimp_surface{i}", mocap=True,
                                         quat=_plane_quat(mujoco, n))
            sb.add_geom(name=f"fatimp_plane{i}", type=mujoco.mjtGeom.mjGEOM_PLANE,
                        size=[1.0, 1.0, 0.01], contype=0, conaffinity=0)
            spec.add_pair(name=f"fatimp_pair{i}", geomname1="fatimp_tool",
                          geomname2=f"fatimp_plane{i}", condim=3 if mu > 0.0 else 1,
                          friction=[mu, mu, 0.0, 0.0, 0.0], solref=[-1.0, 0.0],
                          solreffriction=[0.0, -opts.friction_rate * d],
                          solimp=[d, d, 0.001, 0.5, 2.0], margin=0.0, gap=0.0)
            # the force the tool (geom 1) exerts on the plane, in a frame whose normal
            # points tool -> plane: force[0] >= 0 is the push
            spec.add_sensor(name=f"fatimp_contact{i}", type=mujoco.mjtSensor.mjSENS_CONTACT,
                            objtype=mujoco.mjtObj.mjOBJ_GEOM, objname="fatimp_tool",
                            reftype=mujoco.mjtObj.mjOBJ_GEOM, refname=f"fatimp_plane{i}",
                            intprm=[bits, 0, 1])
        model = spec.compile()
    except ValueError as e:  # MuJoCo's compiler errors (a bad inertia, ...)
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise RobotError(f"MuJoCo cannot compile the plant: {msg}") from None
    return model, names


class MujocoPlant:
    """The simulated robot and its surfaces in MuJoCo, one step at a time.

    Args:
        robot: the plant's Pinocchio model (joint order, limits checked by the simulator,
            the task-space kinematics logged).
        task_space: the controlled frame on ``robot`` (for the log and the task axes).
        environment: the surfaces (x_e(t), k_e(t), c_e, mu).
        dt: plant step [s].
        text: the plant's URDF text (after the ``[plant]`` table's inertial changes).
        opts: the ``[plant.mujoco]`` options.
        lock_joints: joints fixed at 0 (``robot.lock_joints``).
        viscous, coulomb: (nv,) joint damping b [N m s/rad] (implicit in MuJoCo's
            integrator, as in the Pinocchio plant) and dry friction c [N m] (MuJoCo's
            ``frictionloss``); None = 0.
        delay_steps, time_constant: actuator delay [plant steps] and lag [s], applied
            by the same code as the Pinocchio plant's.
    """

    engine = "mujoco"
    compilable = False  # a compiled simulator must take its Python path for this plant

    def __init__(self, robot: RobotModel, task_space: TaskSpace, environment: Environment,
                 dt: float, text: str, opts: MujocoConfig, lock_joints: tuple[str, ...] = (),
                 viscous: np.ndarray | None = None, coulomb: np.ndarray | None = None,
                 delay_steps: int = 0, time_constant: float = 0.0):
        mj = self._mj = import_mujoco()
        if not dt > 0.0:
            raise ArgumentError(f"plant step dt must be > 0 s, got {dt}")
        self.robot = robot
        self.ts = ts = task_space
        self.env = environment
        self.dt = dt
        self.nq, self.nv = robot.nq, robot.nv
        self.opts = opts
        surfaces = environment.surfaces
        normals, tangents = [], []
        for s in surfaces:
            if ts.idx[s.axis] >= 3:
                raise ArgumentError("a surface along a rotation axis")
            if s.hunt_crossley > 0.0 or s.viscous_friction > 0.0:
                raise ArgumentError("the MuJoCo plant has no Hunt-Crossley damping and no "
                                    "viscous contact friction")
            normals.append(ts.R[:, ts.idx[s.axis]].copy())
            rows = [k for k in s.tangent_axes if ts.idx[k] < 3] if s.friction > 0.0 else []
            tangents.append((np.array(rows, dtype=int),
                             np.ascontiguousarray(ts.R[:, ts.idx[rows]].T) if rows
                             else np.zeros((0, 3))))
        arm = np.asarray(robot.model.armature, dtype=float)
        # (nv,) the joint friction b [N m s/rad], c [N m] (as the Pinocchio plant's b, c)
        self.b = np.zeros(self.nv) if viscous is None else np.array(viscous, dtype=float)
        self.c = np.zeros(self.nv) if coulomb is None else np.array(coulomb, dtype=float)
        self.model, names = build_model(
            text, robot, ts.frame, normals, [s.friction for s in surfaces], dt, opts,
            lock_joints, armature=arm, damping=viscous, frictionloss=coulomb)
        m = self.model
        self.data = mj.MjData(m)
        # joint maps: Pinocchio joint k <-> MuJoCo qpos/qvel addresses
        self._jq, self._jv, self._pq, self._pv, self._two = [], [], [], [], []
        for k, name in enumerate(names, start=1):
            jid = mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise RobotError(f"joint '{name}' is missing in the MuJoCo model")
            pj = robot.model.joints[k]
            self._jq.append(int(m.jnt_qposadr[jid]))
            self._jv.append(int(m.jnt_dofadr[jid]))
            self._pq.append(pj.idx_q)
            self._pv.append(pj.idx_v)
            self._two.append(pj.nq == 2)  # continuous: (cos, sin) in Pinocchio, angle here
        if m.nq != len(names) or m.nv != robot.nv:
            raise RobotError(f"MuJoCo's model has nq = {m.nq}, nv = {m.nv}; Pinocchio's "
                             f"nv = {robot.nv} ({len(names)} joints)")
        self._mv = np.empty(self.nv, dtype=int)  # qvel index of Pinocchio's v[i]
        self._mv[self._pv] = self._jv
        self._ident = self.nq == self.nv and bool((self._mv == np.arange(self.nv)).all()) \
            and self._jq == self._pq
        # surfaces: mocap ids, pair rows, sensor addresses, the solref scale (1 - d) A0
        d = opts.impedance
        self._surf = []
        for i, s in enumerate(surfaces):  # (no surface: the tool, in no pair, is discarded)
            if i == 0:
                tool = mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, "fatimp_tool")
                self._tool_body = int(m.geom_bodyid[tool])
            plane = mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, f"fatimp_plane{i}")
            body = int(m.geom_bodyid[plane])
            a0 = float(m.body_invweight0[self._tool_body, 0] + m.body_invweight0[body, 0])
            sid = mj.mj_name2id(m, mj.mjtObj.mjOBJ_SENSOR, f"fatimp_contact{i}")
            pair = mj.mj_name2id(m, mj.mjtObj.mjOBJ_PAIR, f"fatimp_pair{i}")
            self._surf.append((s, int(m.body_mocapid[body]), pair, int(m.sensor_adr[sid]),
                               normals[i], (1.0 - d) * a0, tangents[i]))
        self.A0 = [e[5] / (1.0 - d) for e in self._surf]  # [1/kg] per surface
        self.q = np.zeros(self.nq)  # (nq,) Pinocchio's order and coordinates
        self.v = np.zeros(self.nv)  # (nv,)
        self.f = np.zeros(ts.m)  # (m,) [N] the force of the last contact(), task frame
        self._fw = np.zeros(3)
        self._skip = mj.mjtStage.mjSTAGE_VEL
        self._rk4 = opts.integrator == "rk4"
        self._implicit = opts.integrator == "implicitfast"
        # actuator delay and lag: the Pinocchio plant's code, on its own arrays
        self._act = Plant(robot, ts, environment, dt, delay_steps=delay_steps,
                          time_constant=time_constant) if (delay_steps or time_constant) \
            else None
        self.tau_applied = np.zeros(self.nv) if self._act is None else self._act.tau_applied
        self._check_mass_matrix()

    # ------------------------------------------------------------------ state
    def _to_mujoco(self, q: np.ndarray, v: np.ndarray) -> None:
        d = self.data
        for jq, jv, pq, pv, two in zip(self._jq, self._jv, self._pq, self._pv, self._two,
                                       strict=True):
            d.qpos[jq] = math.atan2(q[pq + 1], q[pq]) if two else q[pq]
            d.qvel[jv] = v[pv]

    def _from_mujoco(self) -> None:
        d, q, v = self.data, self.q, self.v
        if self._ident:
            q[:] = d.qpos
            v[:] = d.qvel
            return
        for jq, jv, pq, pv, two in zip(self._jq, self._jv, self._pq, self._pv, self._two,
                                       strict=True):
            if two:
                q[pq], q[pq + 1] = math.cos(d.qpos[jq]), math.sin(d.qpos[jq])
            else:
                q[pq] = d.qpos[jq]
            v[pv] = d.qvel[jv]

    def _check_mass_matrix(self) -> None:
        """M(q) from MuJoCo equals Pinocchio's CRBA at the neutral configuration."""
        mj, m, d = self._mj, self.model, self.data
        q = self.robot.neutral()
        self._to_mujoco(q, np.zeros(self.nv))
        mj.mj_forward(m, d)
        Mm = np.zeros((m.nv, m.nv))
        mj.mj_fullM(m, d, Mm)
        Mm = Mm[np.ix_(self._mv, self._mv)]
        pdata = self.robot.model.createData()
        Mp = pin.crba(self.robot.model, pdata, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        err = float(np.abs(Mm - Mp).max())
        if err > MASS_MATRIX_RTOL * max(float(np.abs(Mp).max()), 1e-12):
            raise RobotError(f"MuJoCo's mass matrix differs from Pinocchio's by {err:.3g} "
                             f"(|M| {np.abs(Mp).max():.3g}): the URDF did not convert exactly")
        mj.mj_resetData(m, d)

    def reset(self, q0: np.ndarray, v0: np.ndarray) -> None:
        """Start state q0 (nq,), v0 (nv,) (Pinocchio's order), zero torque, surfaces at t = 0."""
        self._mj.mj_resetData(self.model, self.data)
        self._to_mujoco(np.asarray(q0, dtype=float), np.asarray(v0, dtype=float))
        self._from_mujoco()
        self.data.qfrc_applied[:] = 0.0
        self.f[:] = 0.0
        self.tau_applied[:] = 0.0
        if self._act is not None:
            self._act.reset(q0, v0)

    # ------------------------------------------------------------------ step
    def contact(self, t: float) -> np.ndarray:
        """Surfaces at x_e(t), k_e(t); MuJoCo's forward pass at (q, v) under the last torque;
        the contact force (m,) [N] the robot exerts, task frame (+ = pushing).
        """
        m, d, f = self.model, self.data, self.f
        sref, mp, sd = m.pair_solref, d.mocap_pos, d.sensordata
        r = self.opts.tool_radius
        for s, mocap, pair, _adr, n, scale, _tan in self._surf:
            xe, xe_d, _ = s.position.eval(t)
            ke = s.stiffness.value(t)
            # MuJoCo sees a mocap body as fixed within a step: the shift c_e xdot_e / k_e
            # makes k pen + c pen_dot = k_e (x - x_e) + c_e (xdot - xdot_e) exactly
            off = xe + r + (s.damping * xe_d / ke if s.damping else 0.0)
            mp[mocap, 0] = n[0] * off
            mp[mocap, 1] = n[1] * off
            mp[mocap, 2] = n[2] * off
            sref[pair, 0] = -ke * scale
            sref[pair, 1] = -s.damping * scale
        d.time = t
        self._mj.mj_forward(m, d)
        for s, _mocap, _pair, adr, _n, _scale, (rows, Rt) in self._surf:
            fn = sd[adr + 1]  # [found, force (3), normal (3), tangent (3)]
            f[s.axis] = fn
            if rows.size:
                nrm, tg = sd[adr + 4:adr + 7], sd[adr + 7:adr + 10]
                fw = self._fw
                fw[:] = fn * nrm + sd[adr + 2] * tg + sd[adr + 3] * np.cross(nrm, tg)
                f[rows] = Rt @ fw
        return f

    def advance(self, tau: np.ndarray) -> None:
        """One step dt under the commanded joint torque tau (nv,) [N m | N]."""
        mj, m, d = self._mj, self.model, self.data
        u = self._act._actuate(tau) if self._act is not None else tau
        if self._ident:
            d.qfrc_applied[:] = u
        else:
            d.qfrc_applied[self._mv] = u
        mj.mj_forwardSkip(m, d, self._skip, 1)  # the solve again, with this torque
        if self._rk4:
            mj.mj_RungeKutta(m, d, 4)
        elif self._implicit:
            mj.mj_implicit(m, d)
        else:
            mj.mj_Euler(m, d)
        self._from_mujoco()

    def observe(self, t: float) -> None:
        """The task-space kinematics at (q, v) and the surfaces' x_e, k_e (and the spring
        force at the same state, ``env.force``) for the log; not needed per step.
        """
        ts = self.ts
        ts.update_contact(self.q, self.v)
        self.env.evaluate(t, ts.x, ts.xdot)

    # ------------------------------------------------------------------ diagnostics
    def leak(self) -> list[float]:
        """The leak eps = d A / (d A + (1 - d) A0) per surface at the current state (allocates)."""
        ts = self.ts
        ts.update_kinematics(self.q, self.v)
        data = self.robot.model.createData()
        Minv = pin.computeMinverse(self.robot.model, data, self.q)
        Minv = np.triu(Minv) + np.triu(Minv, 1).T
        d = self.opts.impedance
        out = []
        for (s, *_r), a0 in zip(self._surf, self.A0, strict=True):
            row = ts.J[s.axis]
            a = float(row @ Minv @ row)
            out.append(d * a / (d * a + (1.0 - d) * a0))
        return out
