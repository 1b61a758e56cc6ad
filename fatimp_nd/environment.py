"""The environment's truth: unilateral, moving, time-varying surfaces.

One surface per force-controlled task axis. Its normal is that task axis; the
robot pushes into it in the axis' +direction. The force the robot exerts on
it (the paper's eq. 8, made unilateral) is

    f_e = k_e(t) (x - x_e(t)) + c_e (xdot - xdot_e(t))   while x > x_e(t), else 0

clipped at zero (a surface only pushes), with x_e [m] and k_e [N/m] given by
time profiles and an optional damping c_e [N s/m]. Only the simulator holds
an :class:`Environment`; controllers see the measured force alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .profiles import Profile


@dataclass(frozen=True)
class Surface:
    """A surface along one task axis.

    Attributes:
        axis: index of the task axis (0 .. m-1) that is its normal.
        position: x_e(t) [m], along the axis in the task frame.
        stiffness: k_e(t) [N/m], must stay > 0.
        damping: c_e [N s/m], >= 0, acting only while penetrating.
    """

    axis: int
    position: Profile
    stiffness: Profile
    damping: float = 0.0


class Environment:
    """All surfaces of a run; computes the true contact force along each task axis."""

    def __init__(self, surfaces: tuple[Surface, ...], m: int):
        self.surfaces = surfaces
        self.m = m
        self.force = np.zeros(m)  # (m,) [N] force exerted by the robot, per task axis
        self.xe = np.full(m, np.nan)  # (m,) [m] surface positions (nan: no surface)
        self.ke = np.full(m, np.nan)  # (m,) [N/m]

    def evaluate(self, t: float, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """Fill and return ``force`` (m,) [N] at time t [s], task position x and velocity xdot."""
        f = self.force
        for s in self.surfaces:
            i = s.axis
            xe, xe_d, _ = s.position.eval(t)
            ke = s.stiffness.value(t)
            self.xe[i] = xe
            self.ke[i] = ke
            pen = x[i] - xe
            if pen > 0.0:
                val = ke * pen + s.damping * (xdot[i] - xe_d)
                f[i] = val if val > 0.0 else 0.0
            else:
                f[i] = 0.0
        return f
