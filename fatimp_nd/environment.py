"""The environment's truth: unilateral, moving, time-varying surfaces.

One surface per force-controlled task axis. Its normal is that task axis; the
robot pushes into it in the axis' +direction. With the penetration
d = x - x_e(t) and its rate ddot = xdot - xdot_e(t), the normal force the robot
exerts on it (the paper's eq. 8, made unilateral) is, while d > 0,

    Kelvin-Voigt (``damping`` c_e [N s/m]):
        f_n = max(0, k_e(t) d + c_e ddot)
    Hunt-Crossley (``hunt_crossley`` lambda [N s/m^(n+1)], exponent n > 0):
        f_n = max(0, k_e(t) d + lambda d^n ddot)

and 0 for d <= 0: a surface only pushes. The Kelvin-Voigt force jumps to c_e ddot at
the touch and can pull (is clipped) on a fast release; the Hunt-Crossley damping
vanishes with d, so f_n is continuous at the touch and at release (f_n -> 0 as
d -> 0) and is clipped only when ddot < -k_e d^(1-n) / lambda. With c_e = lambda = 0
both are the pure spring f_n = k_e d.

**Tangential friction** (off by default) acts along the surface's tangent axes: the
position-controlled translational task axes (in the task frame, orthogonal to the
normal). With the tangential velocity v_t (the surface does not slide) and its
speed s = |v_t|, the force the robot exerts on the surface along them is

    f_t = mu f_n tanh(s / v_eps) v_t / s  +  c_t v_t      (while d > 0)

a Coulomb force of magnitude mu f_n tanh(s / v_eps) opposing the robot's sliding
(isotropic, smoothly regularised over the velocity scale v_eps [m/s]; at s = 0 it is
mu f_n v_t / v_eps) plus viscous friction c_t [N s/m]. The simulator applies it to the
robot through J^T like the normal force, and the sensor measures it. Only the
simulator holds an :class:`Environment`; controllers see the measured force alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .exceptions import ArgumentError
from .own_workspace import OwnWorkspace
from .profiles import Profile


@dataclass(frozen=True)
class Surface:
    """A surface along one task axis.

    Attributes:
        axis: index of the task axis (0 .. m-1) that is its normal.
        position: x_e(t) [m], along the axis in the task frame.
        stiffness: k_e(t) [N/m], must stay > 0.
        damping: Kelvin-Voigt c_e [N s/m], >= 0, acting only while penetrating.
        hunt_crossley: Hunt-Crossley lambda [N s/m^(n+1)], >= 0 (0 = off).
        hunt_crossley_exponent: n > 0 of the Hunt-Crossley term lambda d^n ddot.
        friction: Coulomb coefficient mu [-], >= 0.
        friction_velocity: v_eps [m/s] > 0 of the tanh regularisation.
        viscous_friction: c_t [N s/m] >= 0 along the tangent axes.
        tangent_axes: task indices of the tangent axes friction acts along.
    """

    axis: int
    position: Profile
    stiffness: Profile
    damping: float = 0.0
    hunt_crossley: float = 0.0
    hunt_crossley_exponent: float = 1.0
    friction: float = 0.0
    friction_velocity: float = 1e-3
    viscous_friction: float = 0.0
    tangent_axes: tuple[int, ...] = ()

    @property
    def has_friction(self) -> bool:
        """True when a tangential force can act."""
        return bool(self.tangent_axes) and (self.friction > 0.0 or self.viscous_friction > 0.0)


class Environment(OwnWorkspace):
    """All surfaces of a run; computes the true contact force along each task axis.

    The force law is the kernel :func:`fatimp_nd.kernels.plant.env_force` (the one
    source of the law; this class holds its constants): used on its own the
    environment has a workspace of its own, built at the first :meth:`evaluate` or read
    of ``force``, ``xe``, ``ke`` (:class:`~fatimp_nd.own_workspace.OwnWorkspace`); in a
    simulation it is attached to the run's (:meth:`pack`, :meth:`attach`), and
    ``force``, ``xe``, ``ke`` are views of it.
    """

    _ATTACHED = frozenset({"_ws", "force", "xe", "ke", "_x", "_xdot"})

    def __init__(self, surfaces: tuple[Surface, ...], m: int):
        self.surfaces = surfaces
        self.m = m
        # decided once: the plain springs of the paper take the original code path
        self.realistic = any(s.hunt_crossley > 0.0 or s.has_friction for s in surfaces)
        self._tangent = sorted({i for s in surfaces if s.has_friction for i in s.tangent_axes})
        for s in surfaces:
            if s.has_friction and sorted(s.tangent_axes) != self._tangent:
                raise ArgumentError("surfaces with friction must share their tangent axes "
                                    f"(got {sorted(s.tangent_axes)} and {self._tangent})")

    # ------------------------------------------------------------ kernels
    def pack(self, lay) -> None:
        """Declare the surfaces (axes, damping, x_e and k_e profiles, Hunt-Crossley and
        friction constants) and FTRUE, XE, KE (m) in a workspace layout; the kernel reads
        the task position PX and velocity PXDOT (m) of the layout.
        """
        m, surfaces = self.m, self.surfaces
        lay.block("FTRUE", m)
        lay.block("XE", np.full(m, np.nan))
        lay.block("KE", np.full(m, np.nan))
        for name in ("PX", "PXDOT"):
            if lay.size(name) != m:
                lay.block(name, m)
        lay.set("NSURF", len(surfaces))
        lay.iblock("SAXIS", [s.axis for s in surfaces])
        lay.block("SDAMP", [s.damping for s in surfaces])
        lay.iblock("XEPROF", [lay.profile(s.position) for s in surfaces])
        lay.iblock("KEPROF", [lay.profile(s.stiffness) for s in surfaces])
        lay.set("ENV_REAL", int(self.realistic))
        if not self.realistic:
            return
        lay.iblock("TANAX", self._tangent)
        lay.set("NTAN", len(self._tangent))
        lay.block("SHC", [s.hunt_crossley for s in surfaces])
        lay.block("SHCN", [s.hunt_crossley_exponent for s in surfaces])
        lay.block("SMU", [s.friction for s in surfaces])
        lay.block("SFV", [s.friction_velocity for s in surfaces])
        lay.block("SVF", [s.viscous_friction for s in surfaces])
        lay.block("SHASF", [1.0 if s.has_friction else 0.0 for s in surfaces])

    def attach(self, ws) -> None:
        """``force``, ``xe``, ``ke`` (and the kernel's inputs) become views of ``ws``."""
        self._ws = ws
        self.force = ws.view("FTRUE")  # (m,) [N] force exerted by the robot, per task axis
        self.xe = ws.view("XE")  # (m,) [m] surface positions (nan: no surface)
        self.ke = ws.view("KE")  # (m,) [N/m]
        self._x, self._xdot = ws.view("PX"), ws.view("PXDOT")

    def detach(self) -> None:
        """Back on the environment's own workspace (the state stays in the last one; the
        own one is built now if it was not yet).
        """
        self._use_own()

    def _standalone(self):
        """The environment's own workspace, built and attached."""
        from .kernels import layout, workspace

        lay = layout.Layout()
        lay.set("M", self.m)
        self.pack(lay)
        ws = workspace.Workspace(lay)
        self.attach(ws)
        return ws

    def evaluate(self, t: float, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """Fill and return ``force`` (m,) [N] at time t [s], task position x (m,) [m | rad]
        and velocity xdot (m,): the kernel ``env_force``.
        """
        from .kernels.sim import E_ENV

        if x is not self._x:
            self._x[:] = x
        if xdot is not self._xdot:
            self._xdot[:] = xdot
        self._ws.call(E_ENV, t=t)
        return self.force
