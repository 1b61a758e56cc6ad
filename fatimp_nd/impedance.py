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

import math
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
        m = self.m_d.size
        self.ef_filt = np.zeros(m)  # e~ (m,) [m/s]
        self.ef_filt_dot = np.zeros(m)
        self.xdot_r = np.zeros(m)
        self.xddot_r = np.zeros(m)
        self._t = np.zeros(m)

    def reset(self) -> None:
        """Zero the force-error filter."""
        self.ef_filt[:] = 0.0
        self.ef_filt_dot[:] = 0.0

    def step(self, e: np.ndarray, edot: np.ndarray, xd_d: np.ndarray, xd_dd: np.ndarray,
             e_f: np.ndarray, dt: float) -> None:
        """Fill xdot_r, xddot_r (m,) and advance the filter by dt [s]."""
        t = self._t
        fd = self.ef_filt_dot
        np.multiply(self.kf_over_md, e_f, out=fd)
        np.multiply(self.gam, self.ef_filt, out=t)
        fd -= t
        # xdot_r = xd_d - lam e - e~
        np.multiply(self.lam, e, out=t)
        np.subtract(xd_d, t, out=self.xdot_r)
        self.xdot_r -= self.ef_filt
        # xddot_r = xd_dd - lam edot - e~'
        np.multiply(self.lam, edot, out=t)
        np.subtract(xd_dd, t, out=self.xddot_r)
        self.xddot_r -= fd
        np.multiply(fd, dt, out=t)
        self.ef_filt += t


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
        self.inv_b = 1.0 / self.b
        self.bank = bank
        self.freeze = freeze_out_of_contact
        self.threshold = threshold
        n = self.n
        self.e_f = np.zeros(n)
        self.omega = np.zeros(n)
        self._active = np.zeros(n, dtype=bool)
        self._t1 = np.zeros(n)
        self._t2 = np.zeros(n)
        self._tau_shared = math.nan

    def reset(self) -> None:
        """Zero the weights (W(0) = 0, as in the paper)."""
        self.bank.reset()

    def step(self, t, tau, x, xdot, f, fdot, fd, fd_d, fd_dd, in_contact, feedforward, dt):
        """Eq. (31) reference and eq. (20) update; see :class:`ContactReference`."""
        b, k, kf, bank = self.b, self.k, self.kf, self.bank
        e_f, t1, t2 = self.e_f, self._t1, self._t2
        np.subtract(f, fd, out=e_f)
        # one basis time for all axes (they share the basis); per-axis clocks differ only
        # if contacts start at different instants, then the first axis' clock is used
        bank.estimate(float(tau[0]))
        act = self._active
        if self.freeze:
            np.greater(f, self.threshold, out=act)
            act &= in_contact
        else:
            act[:] = in_contact
        bank.rates_of_change(e_f, act)
        # Omega (eq. 4/7): t1 = b fd_d + k fd + b gdot_hat + k g_hat + kf dke e_f
        np.multiply(b, fd_d, out=t1)
        np.multiply(k, fd, out=t2)
        t1 += t2
        np.multiply(b, bank.gdot_hat, out=t2)
        t1 += t2
        np.multiply(k, bank.g_hat, out=t2)
        t1 += t2
        np.multiply(kf, bank.dke_hat, out=t2)
        t2 *= e_f
        t1 += t2
        np.multiply(t1, self.inv_ke, out=self.omega)
        np.negative(self.omega, out=self.omega)
        # xdot_r = -(k (x - xe') + Omega + kf e_f) / b
        np.subtract(x, self.xe, out=t1)
        t1 *= k
        t1 += self.omega
        np.multiply(kf, e_f, out=t2)
        t1 += t2
        np.multiply(t1, self.inv_b, out=self.xdot_r)
        np.negative(self.xdot_r, out=self.xdot_r)
        if feedforward:
            bank.derivatives()
            edf = fdot - fd_d  # (n,) small allocation only on this branch
            # Omega' = -(b fd_dd + k fd_d + b gdot_hat' + k g_hat' + kf (dke' e_f + dke edf))/ke'
            np.multiply(b, fd_dd, out=t1)
            np.multiply(k, fd_d, out=t2)
            t1 += t2
            np.multiply(b, bank.gdot_hat_dot, out=t2)
            t1 += t2
            np.multiply(k, bank.g_hat_dot, out=t2)
            t1 += t2
            t2[:] = bank.dke_hat_dot * e_f + bank.dke_hat * edf
            t2 *= kf
            t1 += t2
            t1 *= self.inv_ke  # = -Omega'
            # xddot_r = -(k xdot + Omega' + kf edf) / b = -(k xdot - t1 + kf edf) / b
            np.multiply(k, xdot, out=t2)
            t2 -= t1
            t2 += kf * edf
            np.multiply(t2, self.inv_b, out=self.xddot_r)
            np.negative(self.xddot_r, out=self.xddot_r)
        else:
            self.xddot_r[:] = 0.0
        bank.integrate(dt)
        d = self.diag
        d["g_hat"][:] = bank.g_hat
        d["gdot_hat"][:] = bank.gdot_hat
        d["dke_hat"][:] = bank.dke_hat
        d["omega"][:] = self.omega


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
