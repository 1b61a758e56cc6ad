"""Robot models on Pinocchio: a URDF by path, or an example-robot-data robot by name.

M(q), C(q, v) and G(q) all come from Pinocchio; this module only loads, checks
and describes the model. Units: joint positions [rad] or [m], velocities
[rad/s] or [m/s], torques [N m] or [N], gravity [m/s^2].
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .exceptions import FrameError, RobotError

#: Pinocchio joint kinds the framework simulates (one DOF each, nq == nv).
SUPPORTED_JOINTS = (
    "JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
    "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned",
    "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned",
)


@dataclass(frozen=True)
class JointInfo:
    """One actuated joint: name, kind and limits (SI: rad or m, rad/s or m/s, N m or N)."""

    name: str
    kind: str
    lower: float
    upper: float
    velocity: float
    effort: float


class RobotModel:
    """A Pinocchio model plus what the framework needs to know about it.

    Args:
        model: the Pinocchio model (gravity already set).
        source: where it came from (a URDF path or ``erd:<name>``), for messages.
        urdf_path: the URDF file, if there is one (meshes, replay).
        package_dirs: directories that ``package://`` URIs resolve against.
    """

    def __init__(
        self,
        model: pin.Model,
        source: str,
        urdf_path: Path | None = None,
        package_dirs: tuple[str, ...] = (),
    ):
        self.model = model
        self.source = source
        self.urdf_path = urdf_path
        self.package_dirs = package_dirs
        self.nq = model.nq
        self.nv = model.nv
        self._check_joints()

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        gravity: tuple[float, float, float] = (0.0, 0.0, -9.81),
        package_dirs: tuple[str, ...] = (),
    ) -> RobotModel:
        """Load a URDF file; gravity [m/s^2] in the world frame."""
        path = Path(path)
        if not path.is_file():
            raise RobotError(f"{path}: URDF file not found")
        try:
            ET.parse(path)
        except ET.ParseError as e:
            raise RobotError(f"{path}: not valid XML ({e})") from e
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as e:
            msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise RobotError(f"{path}: Pinocchio cannot build a model ({msg})") from e
        model.gravity.linear = np.asarray(gravity, dtype=float)
        dirs = tuple(package_dirs) or (str(path.parent), str(path.parent.parent))
        return cls(model, str(path), urdf_path=path, package_dirs=dirs)

    @classmethod
    def from_name(
        cls, name: str, gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    ) -> RobotModel:
        """Load an example-robot-data robot (``panda``, ``ur5``, ...) by name."""
        try:
            from example_robot_data.robots_loader import ROBOTS, getModelPath
        except ImportError as e:  # pragma: no cover - depends on the install
            raise RobotError(
                "example-robot-data is not importable; install 'example-robot-data-loaders'"
            ) from e
        if name not in ROBOTS:
            raise FrameError(name, sorted(ROBOTS), what="example-robot-data robot")
        loader = ROBOTS[name]
        base = Path(getModelPath(loader.path))
        urdf = base / loader.path / loader.urdf_subpath / loader.urdf_filename
        # package://example-robot-data/robots/... resolves against share/
        robot = cls.from_urdf(urdf, gravity, package_dirs=(str(base), str(base.parent),
                                                           str(base.parent.parent)))
        robot.source = f"example-robot-data:{name}"
        return robot

    # ------------------------------------------------------------------ checks
    def _check_joints(self) -> None:
        for j in list(self.model.joints)[1:]:
            kind = j.shortname()
            if kind not in SUPPORTED_JOINTS:
                name = self.model.names[j.id]
                raise RobotError(
                    f"{self.source}: joint '{name}' is of type {kind}, which fatimp_nd does not "
                    "simulate; supported: revolute, continuous and prismatic joints"
                )
        if self.nq != self.nv:  # continuous joints have nq = 2
            self._euclidean = False
        else:
            self._euclidean = True

    @property
    def euclidean(self) -> bool:
        """True when q can be integrated as q + v dt (nq == nv)."""
        return self._euclidean

    def frame_id(self, name: str) -> int:
        """Frame index by name; :class:`FrameError` listing the frames if absent."""
        if not self.model.existFrame(name):
            raise FrameError(name, self.frame_names())
        return self.model.getFrameId(name)

    def frame_names(self) -> list[str]:
        """Every frame name, in model order (the universe first)."""
        return [f.name for f in self.model.frames]

    def joints(self) -> list[JointInfo]:
        """Actuated joints with their limits from the URDF."""
        out = []
        m = self.model
        for j in list(m.joints)[1:]:
            iq, iv = j.idx_q, j.idx_v
            out.append(
                JointInfo(
                    name=m.names[j.id],
                    kind=j.shortname(),
                    lower=float(m.lowerPositionLimit[iq]),
                    upper=float(m.upperPositionLimit[iq]),
                    velocity=float(m.velocityLimit[iv]),
                    effort=float(m.effortLimit[iv]),
                )
            )
        return out

    def neutral(self) -> np.ndarray:
        """The neutral configuration, shape (nq,)."""
        return pin.neutral(self.model)

    # ------------------------------------------------------------------ dynamics
    def dynamics(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return M(q) (nv, nv), C(q, v) (nv, nv) and G(q) (nv,) from Pinocchio.

        Not for the hot path: it allocates a Data object's worth of results.
        """
        data = self.model.createData()
        M = pin.crba(self.model, data, q).copy()
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(self.model, data, q, v).copy()
        G = pin.computeGeneralizedGravity(self.model, data, q).copy()
        return M, C, G

    def total_mass(self) -> float:
        """Sum of link masses [kg]."""
        return float(sum(inert.mass for inert in self.model.inertias))
