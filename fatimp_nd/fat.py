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

    The harmonics come from one ``math.cos``/``math.sin`` pair and the angle-addition
    recurrence, in plain floats (cheaper than numpy calls at this size).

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
        self.h = (n_terms - 1) // 2
        #: Z . Z, the same at every t: 1 + h (cos^2 + sin^2 = 1 per harmonic)
        self.zz = 1.0 + self.h
        self.ZZd = np.zeros((n_terms, 2))  # columns Z, Zdot
        self.Z = self.ZZd[:, 0]  # (n,) view
        self.Zd = self.ZZd[:, 1]  # (n,) [1/s] view
        self._buf = [0.0] * (2 * n_terms)
        self._R = np.zeros((n_terms, n_terms))  # block rotation by w k dt_rot
        self._tmp = np.zeros((n_terms, 2))
        self._dt_rot = math.nan
        self._nrot = 0
        self._t = math.nan
        self.update(0.0)

    def update(self, t: float) -> None:
        """Fill ``Z`` and ``Zd`` at time t [s].

        When t advances by the same step as last time (the control loop), Z and Zdot
        are rotated by that step with one precomputed block-rotation product; every
        256 such steps, or on any other t, they are recomputed from cos/sin exactly.
        """
        dtt = t - self._t
        if self._nrot < 256 and abs(dtt - self._dt_rot) <= 1e-9 * self._dt_rot:
            self._R.dot(self.ZZd, out=self._tmp)
            self.ZZd[:] = self._tmp
            self._nrot += 1
        else:
            self._exact(t)
            if dtt > 0.0 and not abs(dtt - self._dt_rot) <= 1e-9 * self._dt_rot:
                self._set_rotation(dtt)
            self._nrot = 0
        self._t = t

    def reset(self) -> None:
        """Forget the incremental-rotation state (a new run starts from exact values)."""
        self._dt_rot = math.nan
        self._nrot = 0
        self._t = math.nan
        self.update(0.0)

    def _set_rotation(self, dt: float) -> None:
        R = self._R
        R[:] = 0.0
        R[0, 0] = 1.0
        for k in range(1, self.h + 1):
            c, s = math.cos(k * self.w * dt), math.sin(k * self.w * dt)
            i = 2 * k - 1
            R[i, i], R[i, i + 1], R[i + 1, i], R[i + 1, i + 1] = c, -s, s, c
        self._dt_rot = dt

    def _exact(self, t: float) -> None:
        w = self.w
        c1 = math.cos(w * t)
        s1 = math.sin(w * t)
        buf = self._buf
        buf[0] = 1.0
        buf[1] = 0.0
        c, s = c1, s1
        for k in range(1, self.h + 1):
            kw = k * w
            i = 4 * k - 2  # row 2k-1 (cos), row 2k (sin); buffer is row-major (n, 2)
            buf[i] = c
            buf[i + 1] = -kw * s
            buf[i + 2] = s
            buf[i + 3] = kw * c
            c, s = c * c1 - s * s1, s * c1 + c * s1
        self.ZZd.flat[:] = buf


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
        gain = np.stack([np.asarray(b_d, float), np.asarray(k_d, float),
                         np.asarray(b_d, float), np.asarray(k_d, float),
                         np.asarray(b_d, float), np.asarray(k_f, float)], axis=1)
        self._coef0 = (rates * sign * gain).tolist()  # (n_axes, 6) nested lists
        self.W = np.zeros((n_axes, 6, n))  # (n_axes, 6, n)
        self.Wdot = np.zeros((n_axes, 6, n))
        self._W2 = self.W.reshape(n_axes * 6, n)  # views, for one BLAS call each
        self._Wdot2 = self.Wdot.reshape(n_axes * 6, n)
        self._tmp2 = np.zeros((n_axes * 6, n))
        self._wz = np.zeros((n_axes * 6, 2))  # [W.Z, W.Zdot] per row
        self._coef = np.zeros((n_axes * 6, 1))  # Wdot = coef Z^T, coef per row
        self._coef_l = [0.0] * (6 * n_axes)
        self._wz_l = [0.0] * (12 * n_axes)
        # estimates as Python floats, per axis (the hot path reads these):
        # g [N], gd = gdot_hat [N/s], dk = dke_hat [N/m] and their time derivatives
        self.g = [0.0] * n_axes
        self.gd = [0.0] * n_axes
        self.dk = [0.0] * n_axes
        self.g_dot = [0.0] * n_axes
        self.gd_dot = [0.0] * n_axes
        self.dk_dot = [0.0] * n_axes

    # arrays of the estimates, for logging and tests (allocate: not for the hot path)
    g_hat = property(lambda self: np.array(self.g), doc="g_hat (n_axes,) [N]")
    gdot_hat = property(lambda self: np.array(self.gd), doc="gdot_hat (n_axes,) [N/s]")
    dke_hat = property(lambda self: np.array(self.dk), doc="dke_hat (n_axes,) [N/m]")
    g_hat_dot = property(lambda self: np.array(self.g_dot), doc="d/dt g_hat [N/s]")
    gdot_hat_dot = property(lambda self: np.array(self.gd_dot), doc="d/dt gdot_hat [N/s^2]")
    dke_hat_dot = property(lambda self: np.array(self.dk_dot), doc="d/dt dke_hat [N/(m s)]")
    est = property(lambda self: self._wz[:, 0].reshape(self.n_axes, 6).copy(),
                   doc="W . Z per row (n_axes, 6)")

    def reset(self) -> None:
        """Zero every weight (the paper starts from W = 0) and restart the basis."""
        self.basis.reset()
        self.W[:] = 0.0
        self.Wdot[:] = 0.0
        self._coef[:] = 0.0
        self._coef_l = [0.0] * (6 * self.n_axes)
        self._wz[:] = 0.0
        self._wz_l = [0.0] * (12 * self.n_axes)
        z = [0.0] * self.n_axes
        self.g, self.gd, self.dk = z[:], z[:], z[:]
        self.g_dot, self.gd_dot, self.dk_dot = z[:], z[:], z[:]

    def estimate(self, tau: float) -> None:
        """Evaluate g_hat, gdot_hat, dke_hat at basis time tau [s] (fills the basis too)."""
        self.basis.update(tau)
        self._W2.dot(self.basis.ZZd, out=self._wz)  # (6 n_axes, 2): W.Z and W.Zdot
        self._wz_l = wz = self._wz.ravel().tolist()
        for a in range(self.n_axes):
            o = 12 * a  # row r of axis a: W.Z at o + 2r, W.Zdot at o + 2r + 1
            self.g[a] = wz[o + 2] - wz[o + 6]
            self.gd[a] = wz[o] - wz[o + 4] - wz[o + 8]
            self.dk[a] = wz[o + 10]

    def derivatives(self) -> None:
        """Time derivatives of the estimates, d/dt (W.Z) = Wdot.Z + W.Zdot.

        Uses Wdot.Z = coef (Z.Z) with Z.Z = 1 + h constant (minus sigma W.Z with
        leakage). Call after :meth:`rates_of_change` so that Wdot is the current one.
        """
        wz, c, zz, sig = self._wz_l, self._coef_l, self.basis.zz, self.leakage
        for a in range(self.n_axes):
            o, r = 12 * a, 6 * a
            d = [c[r + i] * zz - sig * wz[o + 2 * i] + wz[o + 2 * i + 1] for i in range(6)]
            self.g_dot[a] = d[1] - d[3]
            self.gd_dot[a] = d[0] - d[2] - d[4]
            self.dk_dot[a] = d[5]

    def rates_of_change(self, e_f, active=None) -> None:
        """Set ``Wdot`` from the force error e_f (n_axes,) [N] by eq. (20).

        Args:
            e_f: force error f_e - f_d per axis [N] (array or list).
            active: (n_axes,) bool; axes marked False do not adapt (Wdot = 0).
        """
        if not self.enabled:
            return
        c = self._coef_l
        for a in range(self.n_axes):
            c0 = self._coef0[a]
            e = float(e_f[a]) if active is None or active[a] else 0.0
            r = 6 * a
            c[r] = c0[0] * e
            c[r + 1] = c0[1] * e
            c[r + 2] = c0[2] * e
            c[r + 3] = c0[3] * e
            c[r + 4] = c0[4] * e
            c[r + 5] = c0[5] * e * e  # the W_k law is quadratic in e_f
        self._coef[:, 0] = c
        np.multiply(self._coef, self.basis.Z, out=self._Wdot2)
        if self.leakage > 0.0:
            np.multiply(self._W2, self.leakage, out=self._tmp2)
            self._Wdot2 -= self._tmp2

    def integrate(self, dt: float) -> None:
        """Explicit Euler step of the weights over dt [s], with optional projection."""
        if not self.enabled:
            return
        np.multiply(self._Wdot2, dt, out=self._tmp2)
        self._W2 += self._tmp2
        if self.max_norm < math.inf:
            norms = np.linalg.norm(self.W, axis=2)  # (n_axes, 6)
            over = norms > self.max_norm
            if over.any():
                self.W[over] *= (self.max_norm / norms[over])[:, None]
