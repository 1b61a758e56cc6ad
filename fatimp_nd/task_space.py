"""Task space: selected axes of one frame, expressed in a fixed task frame.

Axes are any subset of ``x y z rx ry rz``. Translation coordinates are the
frame origin in the task frame [m]. Rotation coordinates are the SO(3) log of
the orientation relative to a reference orientation, expressed in the task
frame [rad] (zero at the reference), so an orientation error is a log-map
error, never an Euler-angle difference.

All quantities come from one ``pin.computeAllTerms`` call: M, nle, g, the joint
Jacobians and, because that call runs the kinematics with zero joint
acceleration, the frame's classical acceleration, which is exactly Jdot v.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .exceptions import ConfigError
from .robot import RobotModel

AXES = ("x", "y", "z", "rx", "ry", "rz")
_LWA = pin.LOCAL_WORLD_ALIGNED


def rpy_matrix(rpy: tuple[float, float, float] | np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) from roll, pitch, yaw [rad] (R = Rz(y) Ry(p) Rx(r))."""
    return pin.rpy.rpyToMatrix(np.asarray(rpy, dtype=float))


class TaskSpace:
    """The controlled frame's selected axes and their dynamics quantities.

    Args:
        robot: the robot model.
        frame: name of the controlled frame (e.g. ``tip``).
        axes: selected axes, a subset of :data:`AXES`, in any order.
        rotation: task frame orientation in the world, (3, 3); identity = world.
        reference_rotation: orientation (3, 3) at which rotation coordinates are 0;
            None uses the frame's orientation at the first update.
    """

    def __init__(
        self,
        robot: RobotModel,
        frame: str,
        axes: tuple[str, ...],
        rotation: np.ndarray | None = None,
        reference_rotation: np.ndarray | None = None,
    ):
        for a in axes:
            if a not in AXES:
                raise ConfigError("task.axes", f"unknown axis '{a}'; allowed: {', '.join(AXES)}")
        if len(set(axes)) != len(axes):
            raise ConfigError("task.axes", f"axes repeat: {list(axes)}")
        if not axes:
            raise ConfigError("task.axes", "at least one axis is needed")
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self.frame = frame
        self.fid = robot.frame_id(frame)
        self.axes = tuple(axes)
        self.m = len(axes)
        self.nv = robot.nv
        self.R = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
        self.R_ref = None if reference_rotation is None else np.asarray(reference_rotation)
        idx = [AXES.index(a) for a in axes]
        self.idx = np.array(idx)  # (m,) rows of the 6-D vector
        self.has_rotation = any(i >= 3 for i in idx)
        self.lin_rows = np.array([k for k, i in enumerate(idx) if i < 3], dtype=int)
        self.rot_rows = np.array([k for k, i in enumerate(idx) if i >= 3], dtype=int)
        # S maps a world-aligned 6-D vector to the task coordinates: (m, 6)
        big = np.zeros((6, 6))
        big[:3, :3] = self.R.T
        big[3:, 3:] = self.R.T
        self.S = np.ascontiguousarray(big[self.idx])
        # outputs, preallocated
        self.x = np.zeros(self.m)  # (m,) [m | rad]
        self.xdot = np.zeros(self.m)  # (m,)
        self.J = np.zeros((self.m, self.nv))  # (m, nv)
        self.Jdv = np.zeros(self.m)  # (m,) Jdot v
        self.position = np.zeros(3)  # frame origin in the world [m]
        self.rotation = np.eye(3)  # frame orientation in the world (rotation axes only)
        self._zero_nv = np.zeros(self.nv)
        lin_idx = self.idx[self.lin_rows] if self.lin_rows.size else np.zeros(0, dtype=int)
        self._Rsel_lin = np.ascontiguousarray(self.R.T[lin_idx])  # (k, 3)
        self._all_lin = not self.has_rotation
        self._Rsel = self._Rsel_lin if self._all_lin else None

    # ----------------------------------------------------------------- update
    def update(self, q: np.ndarray, v: np.ndarray) -> pin.Data:
        """Run Pinocchio once at (q, v) and fill x, xdot, J, Jdv. Returns the Data.

        After this call ``data.M`` (nv, nv), ``data.nle`` (nv,) and ``data.g`` (nv,)
        hold M(q), C(q, v) v + G(q) and G(q).
        """
        model, data = self.model, self.data
        pin.computeAllTerms(model, data, q, v)
        pin.updateFramePlacement(model, data, self.fid)
        self._fill(data)
        return data

    def update_kinematics(self, q: np.ndarray, v: np.ndarray) -> pin.Data:
        """Kinematics only (x, xdot, J, Jdv), without M and nle: cheaper."""
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q, v, self._zero_nv)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacement(model, data, self.fid)
        self._fill(data)
        return data

    def update_contact(self, q: np.ndarray, v: np.ndarray) -> pin.Data:
        """The least the simulator's contact model needs: x, xdot = J v and J.

        ``Jdv`` is not updated. Rotation coordinates are updated.
        """
        model, data, fid = self.model, self.data, self.fid
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacement(model, data, fid)
        self.S.dot(pin.getFrameJacobian(model, data, fid, _LWA), out=self.J)
        self.J.dot(v, out=self.xdot)
        self._coords(data.oMf[fid])
        return data

    def _fill(self, data: pin.Data) -> None:
        model, fid = self.model, self.fid
        S = self.S
        S.dot(pin.getFrameJacobian(model, data, fid, _LWA), out=self.J)  # (m, nv)
        S.dot(pin.getFrameVelocity(model, data, fid, _LWA).vector, out=self.xdot)
        S.dot(pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector, out=self.Jdv)
        self._coords(data.oMf[fid])

    def _coords(self, oMf: pin.SE3) -> None:
        pos = self.position
        pos[:] = oMf.translation
        if self._all_lin:
            self._Rsel.dot(pos, out=self.x)
            return
        if self.lin_rows.size:
            self.x[self.lin_rows] = self._Rsel_lin @ pos
        if self.has_rotation:
            self.rotation[:] = oMf.rotation
            if self.R_ref is None:
                self.R_ref = self.rotation.copy()
            err = pin.log3(self.rotation @ self.R_ref.T)  # world frame, (3,)
            self.x[self.rot_rows] = (self.R.T @ err)[self.idx[self.rot_rows] - 3]

    # ----------------------------------------------------------------- helpers
    def task_to_world_force(self, f: np.ndarray) -> np.ndarray:
        """Map a task-space force/torque (m,) to a world-aligned wrench (6,)."""
        return self.S.T @ f

    def coordinates(self, q: np.ndarray) -> np.ndarray:
        """Task coordinates (m,) at q (allocates; not for the hot path)."""
        self.update_kinematics(q, np.zeros(self.nv))
        return self.x.copy()
