"""fatimp_nd: FAT adaptive force-tracking impedance control on Pinocchio.

Implements Azlan & Yamaura, "Adaptive Impedance Control for Unknown
Time-Varying Environment Position and Stiffness", for any URDF robot.
"""

__version__ = "0.1.0"

from .exceptions import FatimpError  # noqa: E402

__all__ = ["FatimpError", "__version__"]
