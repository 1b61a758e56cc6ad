"""Closed-form inverses of the tiny matrices the hot path meets (no ``np.linalg`` for m <= 3)."""

from __future__ import annotations

import numpy as np


def inv_small(A: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Write the inverse of the square matrix A (m, m) into ``out`` and return it.

    m = 1, 2, 3 use the adjugate formula; larger m falls back to ``np.linalg.inv``.
    The caller guarantees A is well conditioned (see the damping in ``control``).
    """
    m = A.shape[0]
    if m == 1:
        out[0, 0] = 1.0 / A[0, 0]
    elif m == 2:
        a, b, c, d = A.ravel().tolist()
        r = 1.0 / (a * d - b * c)
        out.flat[:] = (d * r, -b * r, -c * r, a * r)
    elif m == 3:
        a, b, c, d, e, f, g, h, i = A.ravel().tolist()
        co0, co1, co2 = e * i - f * h, f * g - d * i, d * h - e * g
        r = 1.0 / (a * co0 + b * co1 + c * co2)
        out.flat[:] = (co0 * r, (c * h - b * i) * r, (b * f - c * e) * r,
                       co1 * r, (a * i - c * g) * r, (c * d - a * f) * r,
                       co2 * r, (b * g - a * h) * r, (a * e - b * d) * r)
    else:
        out[:] = np.linalg.inv(A)
    return out


def smoothstep5(u: float) -> tuple[float, float]:
    """Quintic blend s(u) = 10u^3 - 15u^4 + 6u^5 on [0, 1] and ds/du (C2 at both ends)."""
    if u <= 0.0:
        return 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0
    u2 = u * u
    return u2 * u * (10.0 - 15.0 * u + 6.0 * u2), 30.0 * u2 * (1.0 - u) * (1.0 - u)
