"""``fat``: the paper's FAT adaptive impedance, the contact side in one file.

Azlan & Yamaura's contact-phase target (eq. 1/6/31) with the unknown time
functions of eq. (14) approximated by a Function Approximation Technique: each is
``W . Z(t)`` with a constant weight row W and the Fourier basis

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

The contact target (eq. 1, 6, 31) with x_e' constant:

    Omega   = (-b_d fdot_d - k_d f_d - b_d gdot_hat - k_d g_hat - k_f dke_hat e_f) / k_e'
    xdot_r  = -(k_d (x - x_e') + Omega + k_f e_f) / b_d          (so Z_c = xdot - xdot_r)
    xddot_r = -(k_d xdot + Omega' + k_f edot_f) / b_d

where edot_f comes from the controller's filtered derivative of the measured force
(the only derivative of a measurement; ``edot_source = "filtered"``), or, derivative-free,
from the environment model of eq. (12)-(13) with the FAT estimate,
k_e' xdot = fdot + gdot, so edot_f = k_e' xdot - gdot_hat - fdot_d (``"model"``), or is
set to 0 (``"partial"``); ``xddot_r = "zero"`` drops the feed-forward.

Here: :class:`FourierBasis`, :class:`FatBank` (all force axes' weights in one array
of shape (n_axes, 6, n_terms), updated with a handful of preallocated numpy
operations), :class:`FatContactTarget`, the ``[fat]`` settings
(:class:`FatSettings`, :data:`SETTINGS_SPECS`) and the plug-in interface
(``KIND``, ``SPECS``, :func:`options`, :func:`make_reference`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import ArgumentError, ConfigError
from ..validate import (
    as_bool,
    as_int,
    as_nonneg,
    as_period,
    as_positive,
    as_table,
    check_keys,
    join,
)
from .reference import ContactReference, OptionSpec, ReferenceSetup, choice, parse_options

if TYPE_CHECKING:  # pragma: no cover
    from ..kernels.layout import Layout
    from ..kernels.workspace import Workspace

KIND = "fat"
#: Row names in ``W`` and in the config's ``[fat.rates]`` table.
RATE_NAMES = ("kxd", "kx", "kdd", "kd", "kxx", "k")


def _kernels() -> tuple[ModuleType, ModuleType, ModuleType, ModuleType]:
    from ..kernels import layout, sim, slots, workspace

    return layout, sim, slots, workspace


class _Attached:
    """A part whose state lives in a kernel workspace, attached in its ``__init__``."""

    _ws: Workspace | None

    @property
    def _work(self) -> Workspace:
        """The attached workspace (``_ws``; None only inside ``__init__``, before attach)."""
        if self._ws is None:
            raise RuntimeError(f"internal error: {type(self).__name__} has no workspace yet")
        return self._ws


class FourierBasis(_Attached):
    """Z(t) and Zdot(t) of the first ``n_terms`` Fourier terms with period T [s].

    The harmonics come from one cos/sin pair and the angle-addition recurrence; when t
    advances by the same step as last time they are rotated by that step instead, and
    recomputed exactly every 256 rotations (``kernels.fat.basis_update``). Z, Zdot
    and the rotation state live in a kernel workspace (the bank's, the controller's).

    Args:
        n_terms: odd number >= 1 (1 constant + 2 per harmonic).
        period: T [s] > 0.
    """

    def __init__(self, n_terms: int = 11, period: float = 1.4):
        if n_terms < 1 or n_terms % 2 == 0:
            raise ArgumentError(f"n_terms must be odd and >= 1, got {n_terms}")
        if not period > 0:
            raise ArgumentError(f"period must be > 0, got {period}")
        self.n = n_terms
        self.period = period
        self.w = 2.0 * math.pi / period
        self.h = (n_terms - 1) // 2
        #: Z . Z, the same at every t: 1 + h (cos^2 + sin^2 = 1 per harmonic)
        self.zz = 1.0 + self.h
        self._state = (math.nan, math.nan, 0, np.zeros((n_terms, 2)), np.zeros(self.h),
                       np.zeros(self.h))  # t, dt_rot, nrot, ZZd, cos, sin (until attached)
        self._ws = None
        layout, _, _, workspace = _kernels()
        lay = layout.Layout()
        self.pack(lay)
        self.attach(workspace.Workspace(lay))
        self.update(0.0)

    # ------------------------------------------------------------ kernels
    def pack(self, lay: Layout) -> None:
        """The basis' blocks (ZZD, ROTC, ROTS) and scalars, in their current state."""
        t, dtr, nrot, zzd, c, s = self._state if self._ws is None else (
            self._t, self._dt_rot, self._nrot, self.ZZd, self._rotc, self._rots)
        lay.set("NT", self.n)
        lay.set("H", self.h)
        lay.set("NROT", nrot)
        lay.sc("WB", self.w)
        lay.sc("ZZ", self.zz)
        lay.sc("TPREV", t)
        lay.sc("DTROT", dtr)
        lay.block("ZZD", zzd)
        lay.block("ROTC", c)
        lay.block("ROTS", s)

    def attach(self, ws: Workspace) -> None:
        """Z, Zd, ZZd as views of the workspace (the kernels update them in place)."""
        self._ws = ws
        self.ZZd = ws.view("ZZD", (self.n, 2))  # columns Z, Zdot
        self.Z = self.ZZd[:, 0]  # (n,) view
        self.Zd = self.ZZd[:, 1]  # (n,) [1/s] view
        self._rotc, self._rots = ws.view("ROTC"), ws.view("ROTS")

    @property
    def _t(self) -> float:
        return self._work.sc("TPREV")

    @property
    def _dt_rot(self) -> float:
        return self._work.sc("DTROT")

    @property
    def _nrot(self) -> int:
        return int(self._work.iw[_kernels()[2].NROT])

    def update(self, t: float) -> None:
        """Fill ``Z`` and ``Zd`` at time t [s] (``kernels.fat.basis_update``)."""
        self._work.call(_kernels()[1].E_BASIS, t=t)

    def reset(self) -> None:
        """Forget the incremental-rotation state (a new run starts from exact values)."""
        ws = self._work
        sl = _kernels()[2]
        ws.w[ws.lay.off["SC"] + sl.S_TPREV] = math.nan
        ws.w[ws.lay.off["SC"] + sl.S_DTROT] = math.nan
        ws.iw[sl.NROT] = 0
        self.update(0.0)

    def _exact(self, t: float) -> None:
        """Z and Zd at t from cos/sin (``kernels.fat.basis_exact``)."""
        self._work.call(_kernels()[1].E_BASIS_EXACT, t=t)


class FatBank(_Attached):
    """FAT estimators for ``n_axes`` force axes, updated together (eq. 20).

    The weights (n_axes, 6, n_terms), their rates and the estimates live in a kernel
    workspace (``kernels.fat``): the bank's own, or the controller's once attached.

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
        self._coef0 = rates * sign * gain  # (n_axes, 6)
        self.W = np.zeros((n_axes, 6, n))  # (n_axes, 6, n), until attached
        self._ws = None
        layout, _, _, workspace = _kernels()
        lay = layout.Layout()
        self.pack(lay)
        lay.block("FF", n_axes)
        lay.block("FD", n_axes)
        lay.iblock("IC", np.ones(n_axes, dtype=np.int64))
        self.attach(workspace.Workspace(lay))

    # ------------------------------------------------------------ kernels
    def pack(self, lay: Layout) -> None:
        """The bank's blocks and flags (the basis' too), in their current state."""
        na, n = self.n_axes, self.basis.n
        self.basis.pack(lay)
        lay.set("NF", na)
        lay.set("ENABLED", int(self.enabled))
        lay.set("FREEZE", 0)
        lay.set("MAXN_ON", int(self.max_norm < math.inf))
        lay.sc("LEAK", self.leakage)
        lay.sc("MAXNORM", self.max_norm if self.max_norm < math.inf else 0.0)
        lay.block("COEF0", self._coef0)
        lay.block("W", self.W)
        ws = self._ws
        lay.block("WDOT", ws.view("WDOT") if ws else 6 * na * n)
        for name, size in (("WZ", 12 * na), ("COEF", 6 * na)):
            lay.block(name, ws.view(name) if ws else size)
        for name in ("G", "GD", "DK", "GDOT", "GDDOT", "DKDOT"):
            lay.block(name, ws.view(name) if ws else na)

    def attach(self, ws: Workspace) -> None:
        """Weights, rates and estimates as views of the workspace (and the basis')."""
        na, n = self.n_axes, self.basis.n
        self._ws = ws
        self.basis.attach(ws)
        self.W = ws.view("W", (na, 6, n))
        self.Wdot = ws.view("WDOT", (na, 6, n))
        self._wz = ws.view("WZ", (6 * na, 2))
        self._g, self._gd, self._dk = ws.view("G"), ws.view("GD"), ws.view("DK")
        self._gdot, self._gddot = ws.view("GDOT"), ws.view("GDDOT")
        self._dkdot = ws.view("DKDOT")

    # estimates (n_axes,) as lists and arrays (copies: for logging and tests)
    g = property(lambda self: self._g.tolist(), doc="g_hat per axis [N]")
    gd = property(lambda self: self._gd.tolist(), doc="gdot_hat per axis [N/s]")
    dk = property(lambda self: self._dk.tolist(), doc="dke_hat per axis [N/m]")
    g_hat = property(lambda self: self._g.copy(), doc="g_hat (n_axes,) [N]")
    gdot_hat = property(lambda self: self._gd.copy(), doc="gdot_hat (n_axes,) [N/s]")
    dke_hat = property(lambda self: self._dk.copy(), doc="dke_hat (n_axes,) [N/m]")
    g_hat_dot = property(lambda self: self._gdot.copy(), doc="d/dt g_hat [N/s]")
    gdot_hat_dot = property(lambda self: self._gddot.copy(), doc="d/dt gdot_hat [N/s^2]")
    dke_hat_dot = property(lambda self: self._dkdot.copy(), doc="d/dt dke_hat [N/(m s)]")
    est = property(lambda self: self._wz[:, 0].reshape(self.n_axes, 6).copy(),
                   doc="W . Z per row (n_axes, 6)")

    def reset(self) -> None:
        """Zero every weight (the paper starts from W = 0) and restart the basis."""
        self.basis.reset()
        for a in (self.W, self.Wdot, self._wz, self._g, self._gd, self._dk, self._gdot,
                  self._gddot, self._dkdot):
            a[...] = 0.0
        self._work.view("COEF")[:] = 0.0

    def estimate(self, tau: float) -> None:
        """Evaluate g_hat, gdot_hat, dke_hat at basis time tau [s] (fills the basis too)."""
        self._work.call(_kernels()[1].E_BANK_EST, t=tau)

    def derivatives(self) -> None:
        """Time derivatives of the estimates, d/dt (W.Z) = Wdot.Z + W.Zdot.

        Uses Wdot.Z = coef (Z.Z) with Z.Z = 1 + h constant (minus sigma W.Z with
        leakage). Call after :meth:`rates_of_change` so that Wdot is the current one.
        """
        self._work.call(_kernels()[1].E_BANK_DERIV)

    def rates_of_change(self, e_f: np.ndarray | Sequence[float],
                        active: np.ndarray | Sequence[bool] | None = None) -> None:
        """Set ``Wdot`` from the force error e_f (n_axes,) [N] by eq. (20).

        Args:
            e_f: force error f_e - f_d per axis [N] (array or list).
            active: (n_axes,) bool; axes marked False do not adapt (Wdot = 0).
        """
        ws = self._work
        ws.view("FF")[:] = e_f
        ws.view("FD")[:] = 0.0  # the kernel forms e_f = FF - FD
        ws.ints("IC")[:] = True if active is None else np.asarray(active, dtype=bool)
        ws.call(_kernels()[1].E_BANK_RATES)

    def integrate(self, dt: float) -> None:
        """Explicit Euler step of the weights over dt [s], with optional projection."""
        self._work.call(_kernels()[1].E_BANK_INT, dt=dt)


class FatContactTarget(ContactReference):
    """The paper's FAT-based adaptive target impedance, eq. (1)/(31) with eq. (20).

    The law is ``kernels.fat.ref_fat``.

    Args:
        b_d, k_d, k_f: (n,) contact target gains [N s/m], [N/m], [-].
        xe_est, ke_est: (n,) initial estimates x_e' [m], k_e' [N/m].
        bank: the FAT estimators for the n axes.
        freeze_out_of_contact: stop adapting while the measured force is ~0.
        threshold: force [N] below which an axis counts as out of contact.
        time_origin: the basis time: ``"contact"`` (time since the first axis' contact
            began) or ``"start"`` (the simulation time t).
        edot_source: where xddot_r's edot_f comes from: ``"filtered"`` (the measured
            force's filtered derivative), ``"model"`` (k_e' xdot - gdot_hat - fdot_d,
            eq. 12-13: no force derivative) or ``"partial"`` (0); settable later.
    """

    diagnostics = ("g_hat", "gdot_hat", "dke_hat", "omega")
    KERNEL_ID = 0
    EDOT_SOURCES = ("filtered", "model", "partial")

    def __init__(self, b_d: np.ndarray | Sequence[float], k_d: np.ndarray | Sequence[float],
                 k_f: np.ndarray | Sequence[float], xe_est: np.ndarray | Sequence[float],
                 ke_est: np.ndarray | Sequence[float], bank: FatBank,
                 freeze_out_of_contact: bool = False, threshold: float = 1e-9,
                 time_origin: str = "contact", edot_source: str = "filtered"):
        super().__init__(len(b_d))
        if time_origin not in ("contact", "start"):
            raise ArgumentError(f"time_origin must be 'contact' or 'start', got {time_origin!r}")
        self.edot_source = edot_source
        self.b = np.asarray(b_d, float)
        self.k = np.asarray(k_d, float)
        self.kf = np.asarray(k_f, float)
        self.xe = np.asarray(xe_est, float)
        self.inv_ke = 1.0 / np.asarray(ke_est, float)
        self.bank = bank
        self.freeze = freeze_out_of_contact
        self.threshold = threshold
        self.from_start = time_origin == "start"

    @property
    def edot_source(self) -> str:
        """``"filtered"``, ``"model"`` or ``"partial"`` (see the class docstring)."""
        return self.EDOT_SOURCES[self._edot_mode]

    @edot_source.setter
    def edot_source(self, value: str) -> None:
        if value not in self.EDOT_SOURCES:
            raise ArgumentError(f"edot_source must be one of {self.EDOT_SOURCES}, got {value!r}")
        self._edot_mode = self.EDOT_SOURCES.index(value)
        ws: Workspace | None = getattr(self, "_ws", None)  # set by ContactReference
        if ws is not None:  # packed already: the kernel's flag too
            ws.iw[_kernels()[2].EDOT] = self._edot_mode

    @property
    def e_f(self) -> np.ndarray:
        """Force error f - f_d (n,) [N] of the last step."""
        ws: Workspace = self._ws if self._ws is not None else self._own_workspace()
        ef: np.ndarray = ws.view("FF") - ws.view("FD")
        return ef

    @property
    def omega(self) -> np.ndarray:
        """Omega (n,) [N] of the last step (eq. 4, summed)."""
        return self.diag["omega"].copy()

    def reset(self) -> None:
        """Zero the weights (W(0) = 0, as in the paper)."""
        self.bank.reset()

    def pack_kind(self, lay: Layout) -> None:
        """The bank and basis, the gains and estimates (kernels.fat)."""
        self.bank.pack(lay)
        lay.block("FB", self.b)
        lay.block("FK", self.k)
        lay.block("FKF", self.kf)
        lay.block("FXE", self.xe)
        lay.block("FIKE", self.inv_ke)
        lay.block("OMEGA", self.diag["omega"])
        lay.set("FREEZE", int(self.freeze))
        lay.set("FROMSTART", int(self.from_start))
        lay.set("EDOT", self._edot_mode)
        lay.sc("FTHRESH", self.threshold)

    def attach_kind(self, ws: Workspace) -> None:
        """Views of the kind's state in the workspace."""
        self.bank.attach(ws)

    def step_lists(self, t: float, tau: list[float], x: list[float], xdot: list[float],
                   f: list[float], fdot: list[float], fd: list[float], fd_d: list[float],
                   fd_dd: list[float], ic: list[bool], feedforward: bool,
                   dt: float) -> tuple[list[float], list[float]]:
        """:meth:`step` on float lists; returns the lists (xdot_r, xddot_r)."""
        return super().step_lists(t, tau, x, xdot, f, fdot, fd, fd_d, fd_dd, ic, feedforward,
                                  dt)


# ---------------------------------------------------------------- [fat] settings
@dataclass(frozen=True)
class FatSettings:
    """FAT estimator settings of one force axis (the ``[fat]`` table, SI units).

    Attributes:
        enabled: False freezes every weight at 0 (plain impedance with the estimates).
        terms: Fourier terms (odd: 1 constant + 2 per harmonic); the paper: 11.
        period: basis period T [s]; the paper: 1.4 s.
        time_origin: basis time from ``"contact"`` or from the ``"start"`` of the run.
        rates: adaptation rates q = Q^-1 in :data:`RATE_NAMES` order [varies].
        freeze_out_of_contact: no adaptation while the measured force is below
            ``contact.threshold``.
        leakage: sigma-modification rate [1/s] (0 = the paper's law).
        max_weight_norm: projection bound on each weight row's norm (inf = the paper's).
    """

    enabled: bool = True
    terms: int = 11
    period: float = 1.4  # [s]
    time_origin: str = "contact"
    rates: tuple[float, ...] = (10.0, 1.0, 10.0, 0.1, 1.0, 0.1)  # RATE_NAMES order
    freeze_out_of_contact: bool = False
    leakage: float = 0.0  # [1/s]
    max_weight_norm: float = math.inf


def _odd_terms(v: Any, path: str) -> int:
    n = as_int(v, path, min=1, max=201)
    if n % 2 == 0:
        raise ConfigError(path, f"got {n}; expected an odd number (1 constant + 2 per harmonic)")
    return n


def _rates_table(v: Any, path: str) -> dict[str, float]:
    t = as_table(v, path)
    check_keys(t, RATE_NAMES, path)
    return {k: as_nonneg(x, join(path, k)) for k, x in t.items()}


def _weight_bound(v: Any, path: str) -> float:
    return v if v == math.inf else as_positive(v, path)


#: the keys of a ``[fat]`` (or ``[axes.<a>.fat]``) table
SETTINGS_SPECS = (
    OptionSpec("enabled", "adapt the weights (false: plain impedance with the estimates)",
               True, lambda v, p: as_bool(v, p)),
    OptionSpec("terms", "Fourier terms, odd (1 constant + 2 per harmonic)", 11, _odd_terms),
    OptionSpec("period", "basis period T [s]", 1.4, lambda v, p: as_period(v, p)),
    OptionSpec("time_origin", "basis time from \"contact\" or from the \"start\" of the run",
               "contact", choice("contact", "start")),
    OptionSpec("rates", "adaptation rates q = Q^-1, a table with keys "
               + ", ".join(RATE_NAMES), None, _rates_table),
    OptionSpec("freeze_out_of_contact", "no adaptation while the force is below "
               "contact.threshold", False, lambda v, p: as_bool(v, p)),
    OptionSpec("leakage", "sigma-modification rate [1/s] (0 = the paper's law)", 0.0,
               lambda v, p: as_nonneg(v, p)),
    OptionSpec("max_weight_norm", "projection bound per weight row (inf = the paper's law)",
               math.inf, _weight_bound),
)


def parse_settings(table: Any, path: str, default: FatSettings | None = None) -> FatSettings:
    """A ``[fat]`` table at ``path`` on top of ``default`` (the global ``[fat]``)."""
    t = as_table(table, path)
    got = parse_options(path, SETTINGS_SPECS, t)
    d = default or FatSettings()
    rates = list(d.rates)
    for k, v in got.pop("rates", {}).items():
        rates[RATE_NAMES.index(k)] = v
    values = {s.name: got.get(s.name, getattr(d, s.name)) for s in SETTINGS_SPECS
              if s.name != "rates"}
    return FatSettings(rates=tuple(rates), **values)


# ---------------------------------------------------------------- plug-in interface
#: ``[controller.fat]`` takes no keys: FAT's settings are the ``[fat]`` tables
SPECS: tuple[OptionSpec, ...] = ()


@dataclass(frozen=True, eq=False)
class Options:
    """FAT's resolved settings: one :class:`FatSettings` per force axis."""

    settings: tuple[FatSettings, ...]


def options(table: Mapping[str, Any], setup: ReferenceSetup) -> Options:
    """Check ``[controller.fat]`` (empty) and that the force axes share one basis."""
    parse_options("controller.fat", SPECS, table)
    s = tuple(a.fat or FatSettings() for a in setup.axes)
    for a, si in zip(setup.axes[1:], s[1:], strict=True):
        if (si.terms, si.period, si.time_origin) != (s[0].terms, s[0].period,
                                                     s[0].time_origin):
            raise ConfigError(f"axes.{a.name}.fat", "all force axes share one Fourier basis: "
                              "terms, period and time_origin must match those of "
                              f"axes.{setup.axes[0].name}.fat")
    return Options(s)


def make_reference(opts: Options, setup: ReferenceSetup) -> FatContactTarget:
    """The FAT contact target for the setup's force axes."""
    s0 = opts.settings[0]
    b_d, k_d, k_f = setup.array("b_d"), setup.array("k_d"), setup.array("k_f")
    bank = FatBank(
        setup.n, FourierBasis(s0.terms, s0.period), np.array([s.rates for s in opts.settings]),
        b_d, k_d, k_f, enabled=all(s.enabled for s in opts.settings), leakage=s0.leakage,
        max_norm=s0.max_weight_norm,
    )
    return FatContactTarget(
        b_d, k_d, k_f, setup.array("xe_estimate"), setup.array("ke_estimate"), bank,
        freeze_out_of_contact=s0.freeze_out_of_contact, threshold=setup.threshold,
        time_origin=s0.time_origin,
    )
