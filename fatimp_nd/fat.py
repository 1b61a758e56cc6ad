"""Function Approximation Technique: Fourier basis and the FAT estimator bank.

Each unknown time function of the paper's eq. (14) is ``W . Z(t)`` with a
constant weight row W and the Fourier basis

    Z(t) = [1, cos(w t), sin(w t), ..., cos(h w t), sin(h w t)],  w = 2 pi / T

(``n_terms = 2 h + 1``; the paper uses 11 terms and T = 1.4 s). The basis is
periodic, so a run longer than T repeats it: the estimators then fit the
unknowns as T-periodic functions, which is what the paper's choice implies.

Six weight rows per force axis (see ``docs/derivation.md``; paper name in []):

    row 0  W_kxd  [Omega_1]  d_ke (xdot - xdot_e')     law  -q b_d Z e_f
    row 1  W_kx   [Omega_2]  d_ke (x - x_e')           law  -q k_d Z e_f
    row 2  W_kdd  [Omega_3]  k_e d_xe'                 law  +q b_d Z e_f
    row 3  W_kd   [Omega_4]  k_e d_xe                  law  +q k_d Z e_f
    row 4  W_kxx  [Omega_7]  kdot_e (x - x_e)          law  +q b_d Z e_f
    row 5  W_k    [Omega_6]  d_ke                      law  -q k_f Z e_f^2

so ``g_hat = W_kx.Z - W_kd.Z``, ``gdot_hat = W_kxd.Z - W_kdd.Z - W_kxx.Z`` and
``dke_hat = W_k.Z`` (eq. 20; Lyapunov function V of eq. 17 with the k_f fix).

All force axes are held in one array ``W`` of shape (n_axes, 6, n_terms), and
one step updates all of them with a handful of preallocated numpy operations.
"""

from __future__ import annotations

import math

import numpy as np

#: Row names in ``W`` and in the config's ``[fat.rates]`` table.
RATE_NAMES = ("kxd", "kx", "kdd", "kd", "kxx", "k")


class FourierBasis:
    """Z(t) and Zdot(t) of the first ``n_terms`` Fourier terms with period T [s].

    Args:
        n_terms: odd number >= 1 (1 constant + 2 per harmonic).
        period: T [s] > 0.
    """

    def __init__(self, n_terms: int = 11, period: float = 1.4):
        if n_terms < 1 or n_terms % 2 == 0:
            raise ValueError(f"n_terms must be odd and >= 1, got {n_terms}")
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period}")
        self.n = n_terms
        self.period = period
        self.w = 2.0 * math.pi / period
        h = (n_terms - 1) // 2
        self.kw = self.w * np.arange(1, h + 1, dtype=float)  # (h,) [rad/s]
        self.Z = np.zeros(n_terms)  # (n,)
        self.Zd = np.zeros(n_terms)  # (n,) [1/s]
        self.Z[0] = 1.0
        self._ang = np.zeros(h)
        self._c = np.zeros(h)
        self._s = np.zeros(h)

    def update(self, t: float) -> None:
        """Fill ``Z`` and ``Zd`` at time t [s]."""
        ang, c, s = self._ang, self._c, self._s
        np.multiply(self.kw, t, out=ang)
        np.cos(ang, out=c)
        np.sin(ang, out=s)
        Z, Zd = self.Z, self.Zd
        Z[1::2] = c
        Z[2::2] = s
        np.multiply(self.kw, s, out=ang)
        np.negative(ang, out=Zd[1::2])
        np.multiply(self.kw, c, out=Zd[2::2])


class FatBank:
    """FAT estimators for ``n_axes`` force axes, updated together (eq. 20).

    Args:
        n_axes: number of force-controlled axes.
        basis: the Fourier basis shared by all estimators.
        rates: (n_axes, 6) adaptation rates q = Q^-1 in :data:`RATE_NAMES` order.
        b_d, k_d, k_f: (n_axes,) contact target gains [N s/m], [N/m], [-].
        enabled: False freezes every weight at zero (plain impedance).
        leakage: sigma-modification rate sigma [1/s] >= 0 (0 = the paper's law).
        max_norm: weight-row norm bound for projection (inf = the paper's law).
    """

    def __init__(
        self,
        n_axes: int,
        basis: FourierBasis,
        rates: np.ndarray,
        b_d: np.ndarray,
        k_d: np.ndarray,
        k_f: np.ndarray,
        enabled: bool = True,
        leakage: float = 0.0,
        max_norm: float = math.inf,
    ):
        self.n_axes = n_axes
        self.basis = basis
        n = basis.n
        rates = np.asarray(rates, dtype=float).reshape(n_axes, 6)
        self.rates = rates
        self.enabled = enabled
        self.leakage = float(leakage)
        self.max_norm = float(max_norm)
        # sign and gain of each row's law:  Wdot = rate * sign * gain * Z * e_f (k: e_f^2)
        sign = np.array([-1.0, -1.0, 1.0, 1.0, 1.0, -1.0])
        gain = np.stack([b_d, k_d, b_d, k_d, b_d, k_f], axis=1)  # (n_axes, 6)
        self._coef0 = rates * sign * gain  # (n_axes, 6)
        self.W = np.zeros((n_axes, 6, n))  # (n_axes, 6, n)
        self.Wdot = np.zeros((n_axes, 6, n))
        self.est = np.zeros((n_axes, 6))  # W . Z per row
        self.est_dot = np.zeros((n_axes, 6))  # d/dt (W . Z) = Wdot.Z + W.Zdot
        self._coef = np.zeros((n_axes, 6))
        self._tmp = np.zeros((n_axes, 6))
        self._wtmp = np.zeros((n_axes, 6, n))
        self.g_hat = np.zeros(n_axes)  # [N]
        self.gdot_hat = np.zeros(n_axes)  # [N/s]
        self.dke_hat = np.zeros(n_axes)  # [N/m]
        self.g_hat_dot = np.zeros(n_axes)  # d/dt g_hat [N/s]
        self.gdot_hat_dot = np.zeros(n_axes)  # d/dt gdot_hat [N/s^2]
        self.dke_hat_dot = np.zeros(n_axes)  # d/dt dke_hat [N/(m s)]

    def reset(self) -> None:
        """Zero every weight (the paper starts from W = 0)."""
        self.W[:] = 0.0
        self.Wdot[:] = 0.0
        self.est[:] = 0.0
        self.est_dot[:] = 0.0
        for a in (self.g_hat, self.gdot_hat, self.dke_hat, self.g_hat_dot,
                  self.gdot_hat_dot, self.dke_hat_dot):
            a[:] = 0.0

    def estimate(self, tau: float) -> None:
        """Evaluate g_hat, gdot_hat, dke_hat at basis time tau [s] (fills the basis too)."""
        self.basis.update(tau)
        e = self.est
        np.matmul(self.W, self.basis.Z, out=e)
        np.subtract(e[:, 1], e[:, 3], out=self.g_hat)
        np.subtract(e[:, 0], e[:, 2], out=self.gdot_hat)
        self.gdot_hat -= e[:, 4]
        self.dke_hat[:] = e[:, 5]

    def derivatives(self) -> None:
        """Time derivatives of the estimates, d/dt (W.Z) = Wdot.Z + W.Zdot.

        Call after :meth:`rates_of_change` so that Wdot is the current one.
        """
        ed = self.est_dot
        np.matmul(self.Wdot, self.basis.Z, out=ed)
        np.matmul(self.W, self.basis.Zd, out=self._tmp)
        ed += self._tmp
        np.subtract(ed[:, 1], ed[:, 3], out=self.g_hat_dot)
        np.subtract(ed[:, 0], ed[:, 2], out=self.gdot_hat_dot)
        self.gdot_hat_dot -= ed[:, 4]
        self.dke_hat_dot[:] = ed[:, 5]

    def rates_of_change(self, e_f: np.ndarray, active: np.ndarray | None = None) -> None:
        """Set ``Wdot`` from the force error e_f (n_axes,) [N] by eq. (20).

        Args:
            e_f: force error f_e - f_d per axis [N].
            active: (n_axes,) bool; axes marked False do not adapt (Wdot = 0).
        """
        if not self.enabled:
            return
        c = self._coef
        np.multiply(self._coef0, e_f[:, None], out=c)
        c[:, 5] *= e_f  # the W_k law is quadratic in e_f
        if active is not None:
            c *= active[:, None]
        np.multiply(c[:, :, None], self.basis.Z, out=self.Wdot)
        if self.leakage > 0.0:
            self.Wdot -= self.leakage * self.W

    def integrate(self, dt: float) -> None:
        """Explicit Euler step of the weights over dt [s], with optional projection."""
        if not self.enabled:
            return
        np.multiply(self.Wdot, dt, out=self._wtmp)
        self.W += self._wtmp
        if self.max_norm < math.inf:
            norms = np.linalg.norm(self.W, axis=2)  # (n_axes, 6)
            over = norms > self.max_norm
            if over.any():
                self.W[over] *= (self.max_norm / norms[over])[:, None]
