"""Target impedances turned into reference velocities and accelerations (eq. 24, 30-33).

Free space, every axis (eq. 24, 32, 33): with e = x - x_d,

    Z_f = edot + lambda e + e~,    e~' + gamma e~ = k_f e_f / M_d,
    lambda + gamma = B_d / M_d,    lambda gamma = K_d / M_d,

so Zdot_f + gamma Z_f = 0 is exactly the target M_d e'' + B_d e' + K_d e = -k_f e_f.
``xdot_r = xdot - Z_f = xdot_d - lambda e - e~`` and
``xddot_r = xddot_d - lambda edot - e~'``. lambda is the larger root.

Contact, force axes (eq. 1, 6, 31) with x_e' constant:

    Omega   = (-b_d fdot_d - k_d f_d - b_d gdot_hat - k_d g_hat - k_f dke_hat e_f) / k_e'
    xdot_r  = -(k_d (x - x_e') + Omega + k_f e_f) / b_d          (so Z_c = xdot - xdot_r)
    xddot_r = -(k_d xdot + Omega' + k_f edot_f) / b_d

where edot_f comes from a filtered derivative of the measured force (the only
derivative of a measurement; ``xddot_r = "zero"`` drops the feed-forward).
The FAT estimates and their derivatives come from :class:`~fatimp_nd.fat.FatBank`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from .fat import FatBank, FourierBasis


class FreeSpaceTarget:
    """Eq. (24)/(32) for all m task axes at once.

    Args:
        m_d, b_d, k_d, k_f: (m,) target inertia [kg], damping [N s/m], stiffness [N/m],
            force-error factor [-]; b_d^2 >= 4 m_d k_d (validated at load).
    """

    def __init__(self, m_d: np.ndarray, b_d: np.ndarray, k_d: np.ndarray, k_f: np.ndarray):
        self.m_d = np.asarray(m_d, float)
        a = np.asarray(b_d, float) / self.m_d  # lambda + gamma
        b = np.asarray(k_d, float) / self.m_d  # lambda * gamma
        disc = np.sqrt(np.maximum(a * a - 4.0 * b, 0.0))
        self.lam = 0.5 * (a + disc)  # (m,) [1/s]
        self.gam = 0.5 * (a - disc)  # (m,) [1/s]
        self.kf_over_md = np.asarray(k_f, float) / self.m_d
        self.m = m = self.m_d.size
        self._lam = self.lam.tolist()
        self._gam = self.gam.tolist()
        self._kfm = self.kf_over_md.tolist()
        self._ef = [0.0] * m  # e~ per axis [m/s]
        self._vr = [0.0] * m
        self._ar = [0.0] * m

    def reset(self) -> None:
        """Zero the force-error filter."""
        self._ef = [0.0] * self.m

    def step_lists(self, e, edot, xd_d, xd_dd, e_f, dt: float) -> tuple[list, list]:
        """Eq. (32) references as lists (xdot_r, xddot_r); inputs are float sequences.

        Advances the force-error filter by dt [s]. The lists are reused between calls.
        """
        lam, gam, kfm, ef, vr, ar = self._lam, self._gam, self._kfm, self._ef, self._vr, self._ar
        for i in range(self.m):
            fdot = kfm[i] * e_f[i] - gam[i] * ef[i]
            vr[i] = xd_d[i] - lam[i] * e[i] - ef[i]
            ar[i] = xd_dd[i] - lam[i] * edot[i] - fdot
            ef[i] += fdot * dt
        return vr, ar


class ContactReference(ABC):
    """A force-axis reference generator used in the contact phase.

    Controllers differ here (FAT, the baselines); the inner law is shared.
    Every array is (n,), n = number of force axes; SI units.
    """

    #: names of the per-axis diagnostics logged each step (arrays in ``diag``)
    diagnostics: tuple[str, ...] = ()

    def __init__(self, n: int):
        self.n = n
        self.xdot_r = np.zeros(n)  # [m/s]
        self.xddot_r = np.zeros(n)  # [m/s^2]
        self.diag: dict[str, np.ndarray] = {k: np.zeros(n) for k in self.diagnostics}

    def reset(self) -> None:
        """Back to the initial state (before any contact)."""

    @abstractmethod
    def step(self, t: float, tau: np.ndarray, x: np.ndarray, xdot: np.ndarray, f: np.ndarray,
             fdot: np.ndarray, fd: np.ndarray, fd_d: np.ndarray, fd_dd: np.ndarray,
             in_contact: np.ndarray, feedforward: bool, dt: float) -> None:
        """Fill xdot_r and xddot_r for this control step and advance internal states by dt.

        Args:
            t: time [s].
            tau: time since each axis' contact began [s] (0 before contact).
            x, xdot: task position [m] and velocity [m/s] along the force axes.
            f, fdot: measured force [N] and its filtered derivative [N/s].
            fd, fd_d, fd_dd: desired force and its derivatives [N], [N/s], [N/s^2].
            in_contact: axes whose contact phase has begun.
            feedforward: compute xddot_r (else leave it 0).
            dt: control period [s].
        """


class FatContactTarget(ContactReference):
    """The paper's FAT-based adaptive target impedance, eq. (1)/(31) with eq. (20).

    Args:
        b_d, k_d, k_f: (n,) contact target gains [N s/m], [N/m], [-].
        xe_est, ke_est: (n,) initial estimates x_e' [m], k_e' [N/m].
        bank: the FAT estimators for the n axes.
        freeze_out_of_contact: stop adapting while the measured force is ~0.
        threshold: force [N] below which an axis counts as out of contact.
    """

    diagnostics = ("g_hat", "gdot_hat", "dke_hat", "omega")

    def __init__(self, b_d, k_d, k_f, xe_est, ke_est, bank: FatBank,
                 freeze_out_of_contact: bool = False, threshold: float = 1e-9):
        super().__init__(len(b_d))
        self.b = np.asarray(b_d, float)
        self.k = np.asarray(k_d, float)
        self.kf = np.asarray(k_f, float)
        self.xe = np.asarray(xe_est, float)
        self.inv_ke = 1.0 / np.asarray(ke_est, float)
        self.bank = bank
        self.freeze = freeze_out_of_contact
        self.threshold = threshold
        n = self.n
        self._b, self._k, self._kf = self.b.tolist(), self.k.tolist(), self.kf.tolist()
        self._xe, self._ike = self.xe.tolist(), self.inv_ke.tolist()
        self._e_f = [0.0] * n
        self._omega = [0.0] * n
        self._vr = [0.0] * n
        self._ar = [0.0] * n
        self._act = [False] * n

    @property
    def e_f(self) -> np.ndarray:
        """Force error f - f_d (n,) [N] of the last step."""
        return np.array(self._e_f)

    @property
    def omega(self) -> np.ndarray:
        """Omega (n,) [N] of the last step (eq. 4, summed)."""
        return np.array(self._omega)

    def reset(self) -> None:
        """Zero the weights (W(0) = 0, as in the paper)."""
        self.bank.reset()

    def step(self, t, tau, x, xdot, f, fdot, fd, fd_d, fd_dd, in_contact, feedforward, dt):
        """Eq. (31) reference and eq. (20) update; see :class:`ContactReference`."""
        vr, ar = self.step_lists(t, tau.tolist(), x.tolist(), xdot.tolist(), f.tolist(),
                                 fdot.tolist(), fd.tolist(), fd_d.tolist(), fd_dd.tolist(),
                                 in_contact.tolist(), feedforward, dt)
        self.xdot_r[:] = vr
        self.xddot_r[:] = ar

    def step_lists(self, t, tau, x, xdot, f, fdot, fd, fd_d, fd_dd, ic, feedforward, dt):
        """:meth:`step` on float lists; returns the lists (xdot_r, xddot_r), reused.

        The controller calls this form (it holds the per-axis values as floats); the
        arrays ``xdot_r``, ``xddot_r`` are then not updated, ``diag`` is.
        """
        bank, n = self.bank, self.n
        b, k, kf, xe, ike = self._b, self._k, self._kf, self._xe, self._ike
        e_f, om, vr, ar, act = self._e_f, self._omega, self._vr, self._ar, self._act
        for i in range(n):
            e_f[i] = f[i] - fd[i]
            act[i] = ic[i] and (f[i] > self.threshold if self.freeze else True)
        # one basis time for all axes (they share the basis): the first axis' clock
        bank.estimate(float(tau[0]))
        bank.rates_of_change(e_f, act)
        g, gd, dk = bank.g, bank.gd, bank.dk
        if feedforward:
            bank.derivatives()
            g_dot, gd_dot, dk_dot = bank.g_dot, bank.gd_dot, bank.dk_dot
        for i in range(n):
            ef = e_f[i]
            # Omega (eq. 4/7)
            o = -(b[i] * fd_d[i] + k[i] * fd[i] + b[i] * gd[i] + k[i] * g[i]
                  + kf[i] * dk[i] * ef) * ike[i]
            om[i] = o
            # eq. (31): xdot_r = -(k (x - xe') + Omega + kf e_f) / b
            vr[i] = -(k[i] * (x[i] - xe[i]) + o + kf[i] * ef) / b[i]
            if feedforward:
                edf = fdot[i] - fd_d[i]
                od = -(b[i] * fd_dd[i] + k[i] * fd_d[i] + b[i] * gd_dot[i] + k[i] * g_dot[i]
                       + kf[i] * (dk_dot[i] * ef + dk[i] * edf)) * ike[i]
                ar[i] = -(k[i] * xdot[i] + od + kf[i] * edf) / b[i]
            else:
                ar[i] = 0.0
        bank.integrate(dt)
        d = self.diag
        d["g_hat"][:] = g
        d["gdot_hat"][:] = gd
        d["dke_hat"][:] = dk
        d["omega"][:] = om
        return vr, ar


def make_fat_target(axes, threshold: float) -> FatContactTarget:
    """Build the FAT contact target for the force axes (``AxisConfig`` list)."""
    n = len(axes)
    fat0 = axes[0].fat
    for a in axes[1:]:
        if (a.fat.terms, a.fat.period, a.fat.time_origin) != (fat0.terms, fat0.period,
                                                               fat0.time_origin):
            from .exceptions import ConfigError

            raise ConfigError(f"axes.{a.name}.fat", "all force axes share one Fourier basis: "
                              "terms, period and time_origin must match those of "
                              f"axes.{axes[0].name}.fat")
    c = [a.contact for a in axes]
    b_d = np.array([g.b_d for g in c])
    k_d = np.array([g.k_d for g in c])
    k_f = np.array([g.k_f for g in c])
    bank = FatBank(
        n, FourierBasis(fat0.terms, fat0.period), np.array([a.fat.rates for a in axes]),
        b_d, k_d, k_f, enabled=all(a.fat.enabled for a in axes), leakage=fat0.leakage,
        max_norm=fat0.max_weight_norm,
    )
    return FatContactTarget(
        b_d, k_d, k_f, np.array([g.xe_estimate for g in c]),
        np.array([g.ke_estimate for g in c]), bank,
        freeze_out_of_contact=fat0.freeze_out_of_contact, threshold=threshold,
    )
