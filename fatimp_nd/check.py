"""Load-time checks: gains that the control rate or the sensor's lag cannot support.

:func:`findings` returns one :class:`Finding` per problem, each a single line that names
the config key to change and suggests a value; ``fatimp run`` prints them as warnings
before it simulates (they are not errors: a study may want exactly such a run).

Every check is a closed-form loop number of a linearised loop, evaluated once with the
controller's nominal model at the start configuration q0 (Lambda^-1 = J M^-1 J^T, the
configured stiffness estimate k_e' for the unknown k_e). The criteria, their derivations
and the measured break points are in docs/derivation.md ("Why the printed robust law
fails", "Load-time checks"); T is ``simulation.control_dt``:

==========================================  ==========================================  =====
check                                       loop number                                 warn
==========================================  ==========================================  =====
inner loop (``model_based``)                rho(T Lambda^-1 K), Z+ = (I - T Lambda^-1 K) Z  1.5
robust boundary layer (fixed delta_z)       rho(T Lambda^-1 (K + K3 / delta_z))         1.5
robust K1 loop (fixed delta_z)              rho(T Lambda^-1 K1 lambda_f)                1.5
inner loop vs actuator lag tau_a            rho(Lambda^-1 G) tau_a                      0.5
contact loop rate (``fat``)                 (k_d + k_f k_e') T / b_d                    2
FAT loop, discrete (``fat``)                omega_n T                                   1
FAT loop under a zero-order hold            rho of the sampled loop, continuous plant   1
(``fat``, ``model_based``, dt < control_dt) (:func:`sampled_fat_loop`)
FAT loop through a non-cancelling inner     P = (lambda_max / G) c0 / c1                1
loop (``robust``, ``xddot_r = "zero"``)
FAT loop vs sensor lag tau (``fat``)        omega_n tau                                 0.5
measured-force feed-forward vs sensor lag   tau / (pi sqrt(m_i / (2 k_e')))             1
velocity step dv of a desired position      max_j |g + J^T K dv|_j / effort_j (q0)      0.8
==========================================  ==========================================  =====

with the FAT loop b_d s^2 + c1 s + c0 (perfect inner loop), c1 = k_d + k_f k_e',
c0 = b_d a2 + k_d a1, a1 = (q_kx + q_kd) k_d Z.Z, a2 = (q_kxd + q_kdd + q_kxx) b_d Z.Z,
omega_n = sqrt(c0 / b_d); G the inner law's small-signal gain (K; robust:
K + K_s / delta); m_i = 1 / (Lambda^-1)_ii the force axis' effective mass; tau the
sensor's lag (filter group delay, transport delay, half a sample period) plus the
actuator's.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .build import Parts, build, task_space
from .config import Experiment
from .control import TaskController
from .sensor import delay_steps, sample_every

#: group delay of the sensor's order-2 low-pass, times w_c (two stages at w_c / this)
_PAIR = math.sqrt(math.sqrt(2.0) - 1.0)


@dataclass(frozen=True)
class Finding:
    """One load-time problem.

    Attributes:
        key: the config key path to change (e.g. ``controller.K``).
        check: which check (e.g. ``inner loop``).
        value: the loop number found [-].
        limit: the number it should stay below [-].
        message: what it means, one line.
        suggestion: a suggested value for ``key``.
    """

    key: str
    check: str
    value: float
    limit: float
    message: str
    suggestion: str
    line: str = ""  # a finding that is not "a number above a limit" says this instead

    def __str__(self) -> str:
        if self.line:
            return f"{self.key}: {self.check}: {self.line}; suggested {self.key} = " \
                f"{self.suggestion}"
        return (f"{self.key}: {self.check}: {self.message} = {self.value:.3g} >= "
                f"{self.limit:g}; suggested {self.key} = {self.suggestion}")


def _fmt(v) -> str:
    """A number or an array of numbers as TOML text, 3 significant digits."""
    a = np.atleast_1d(np.asarray(v, dtype=float))
    if a.size == 1 or np.all(a == a[0]):
        return f"{float(a[0]):.3g}"
    return "[" + ", ".join(f"{x:.3g}" for x in a) + "]"


def lambda_inverse(parts: Parts, exp: Experiment) -> np.ndarray:
    """Lambda(q0)^-1 = J M^-1 J^T (m, m) of the controller's (nominal) model."""
    robot = parts.robot
    ts = task_space(exp, robot)  # its own Data: the controller's is not touched
    q0 = parts.q0
    ts.update_kinematics(q0, np.zeros(robot.nv))
    J = ts.J.copy()
    Minv = pin.computeMinverse(robot.model, robot.model.createData(), q0)
    Minv = np.triu(Minv) + np.triu(Minv, 1).T
    return J @ Minv @ J.T


def _rho(T: float, Linv: np.ndarray, g) -> float:
    """Spectral radius of T Lambda^-1 diag(g) (the per-step loop Z+ = (I - that) Z); g
    (m, m) is a full gain matrix (``controller.K = "auto"``): T Lambda^-1 g.
    """
    g = np.asarray(g, dtype=float)
    if g.ndim == 2:
        return float(np.max(np.abs(np.linalg.eigvals(T * Linv @ g))))
    g = np.broadcast_to(g, (Linv.shape[0],))
    return float(np.max(np.abs(np.linalg.eigvals(T * Linv * g[None, :]))))


def _diag(K: np.ndarray) -> np.ndarray:
    """(m,) the per-axis gains of K (the diagonal of a full matrix): what a config can set."""
    return np.diag(K).copy() if K.ndim == 2 else K


def sensor_delay(exp: Experiment) -> float:
    """The force sensor's pure delay [s]: the transport delay (whole control periods) plus
    half a sample period of its zero-order hold when it samples slower than the controller.
    """
    sc, T = exp.sensor, exp.simulation.control_dt
    every = sample_every(sc.rate, T)
    return delay_steps(sc.delay, T) * T + (0.5 * (every - 1) * T if every > 1 else 0.0)


def actuator_lag(exp: Experiment) -> tuple[float, float]:
    """The plant's torque delay [s] and actuator time constant [s] (0, 0 without ``[plant]``)."""
    pc = exp.plant
    if pc is None:
        return 0.0, 0.0
    return delay_steps(pc.torque_delay, exp.simulation.dt) * exp.simulation.dt, \
        pc.actuator_time_constant


#: the frequency grid [rad/s] of the phase-margin check
_W = np.logspace(0.0, 6.5, 6000)


def lag_response(exp: Experiment, w: np.ndarray = _W) -> np.ndarray:
    """H(j w) (complex, like w) of everything between the true force and the force the
    controller acts on: the sensor's low-pass (order 1: 1 / (1 + s / w_c); order 2:
    1 / (1 + s / w_s)^2, w_s = w_c / sqrt(sqrt 2 - 1)), its pure delay
    (:func:`sensor_delay`) and the actuator's delay and first-order lag.
    """
    sc = exp.sensor
    s = 1j * w
    delay = sensor_delay(exp)
    td, ta = actuator_lag(exp)
    H = np.exp(-s * (delay + td))
    if sc.cutoff > 0.0:
        wc = 2.0 * math.pi * sc.cutoff
        H = H / (1.0 + s / wc) if sc.order == 1 else H / (1.0 + s * _PAIR / wc) ** 2
    if ta > 0.0:
        H = H / (1.0 + s * ta)
    return H


def fat_phase_margin(b: float, kd: float, kf: float, ke: float, c0: float,
                     H: np.ndarray, w: np.ndarray = _W) -> float:
    """Phase margin [deg] of the FAT loop b s^2 + k_d s + H(s) (k_f k_e s + c0) = 0 (the
    contact target with the adaptation as an integrator, the inner loop perfect, the
    measured force lagged by H), the smallest over its gain crossovers; inf if none.
    """
    s = 1j * w
    L = H * (kf * ke * s + c0) / (b * s * s + kd * s)
    mag = np.abs(L)
    cross = np.nonzero(np.diff(np.sign(mag - 1.0)))[0]
    if cross.size == 0:
        return math.inf
    pm = np.degrees(np.angle(-L[cross]))  # 180 + arg L, in (-180, 180]
    return float(np.min(pm))


def _zoh_plant(T: float, m: float, ke: float, substeps: int) -> tuple[np.ndarray, np.ndarray]:
    """(Phi (2, 2), Gamma (2,)) of m xddot = F - ke x over T with F held: the exact zero-order
    hold of the continuous plant (``substeps = 0``) or ``substeps`` semi-implicit Euler steps
    of T / substeps (the simulator's plant; 1: a plant step equal to the control period).
    """
    if substeps <= 0:
        w = math.sqrt(ke / m)
        c, s_ = math.cos(w * T), math.sin(w * T)
        return (np.array([[c, s_ / w], [-w * s_, c]]),
                np.array([(1.0 - c) / ke, s_ / (m * w)]))
    h = T / substeps
    step = np.array([[1.0 - h * h * ke / m, h], [-h * ke / m, 1.0]])  # x+ = x + h v+
    Phi = np.linalg.matrix_power(step, substeps)
    Gam = np.zeros(2)
    for _ in range(substeps):
        Gam = step @ Gam + np.array([h * h / m, h / m])
    return Phi, Gam


def sampled_fat_loop(T: float, m: float, ke: float, K: float, b: float, kd: float,
                     kf: float, ke_est: float, rates: dict, zz: float, wc: float,
                     edot: str = "filtered", feedforward: str = "measured",
                     substeps: int = 0, encoder: tuple[float, float] = (0.0, 0.0)) -> float:
    """Spectral radius of one force axis' linearised sampled loop: the model-based inner law
    (eq. 25-27, exact model) with the FAT contact target (eq. 31) and its estimators (eq. 20)
    on a mass m [kg] against a spring ke [N/m], controller period T [s] with a zero-order hold.

    State (x, xdot, f_filt, theta): the filtered force derivative's state and the estimators'
    integral, g_hat = a1 theta, gdot_hat = a2 theta, theta' = e_f (a1 = -(q_kx + q_kd) k_d Z.Z,
    a2 = -(q_kxd + q_kdd + q_kxx) b_d Z.Z; the slow basis rotation and dke_hat frozen at 0;
    the neutral direction of the two estimates is left out). ``edot``: ``"filtered"``,
    ``"model"``, ``"partial"``, ``"zero"`` (controller.xddot_r); ``feedforward``: F_e.
    ``substeps``: the plant (:func:`_zoh_plant`). ``encoder``: (k_c [N/m], w_c [rad/s]) of
    ``controller.encoder_feedforward``, F += k_c HP2(x) with its two low-pass states (x_1,
    x_2) appended to the state (k_c = 0: off, the 4-state loop). < 1 is stable.
    """
    Phi, Gam = _zoh_plant(T, m, ke, substeps)
    kc, wcx = encoder
    n = 6 if kc > 0.0 else 4
    ax = 1.0 - math.exp(-wcx * T) if kc > 0.0 else 0.0
    a_f = min(wc * T, 1.0)
    a1 = -(rates["kx"] + rates["kd"]) * kd * zz
    a2 = -(rates["kxd"] + rates["kdd"] + rates["kxx"]) * b * zz
    ike = 1.0 / ke_est
    A = np.zeros((n, n))
    for j in range(n):
        x, v, fl, th = np.eye(n)[j][:4]
        e = ke * x
        g, gd = a1 * th, a2 * th
        xr = -(kd * x - (b * gd + kd * g) * ike + kf * e) / b
        if edot == "zero":
            xrr = 0.0
        else:
            edf = {"filtered": wc * (e - fl), "model": v / ike - gd}.get(edot, 0.0)
            od = -(b * a2 + kd * a1) * e * ike  # d/dt of Omega's estimates: Wdot.Z
            xrr = -(kd * v + od + kf * edf) / b
        F = m * xrr + (e if feedforward == "measured" else 0.0) - K * (v - xr)
        if n == 6:
            x1, x2 = np.eye(n)[j][4:]
            F += kc * (x - 2.0 * x1 + x2)
            A[4, j] = x1 + ax * (x - x1)
            A[5, j] = x2 + ax * (x1 - x2)
        A[:2, j] = Phi @ np.array([x, v]) + Gam * F
        A[2, j] = fl + a_f * (e - fl)
        A[3, j] = th + T * e
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def findings(exp: Experiment, parts: Parts | None = None) -> list[Finding]:
    """Every load-time finding for ``exp`` (its parts are built if not given): the gain
    loops (:func:`gain_findings`), the robot's limits and the task frame
    (:func:`robot_findings`), and the planned path (:func:`path_findings`).
    """
    parts = parts if parts is not None else build(exp)
    out = gain_findings(exp, parts)
    try:
        out += robot_findings(exp, parts)
        out += path_findings(exp, parts)
        out += step_findings(exp, parts)
        out += friction_findings(exp, parts)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError):
        pass  # a model these numbers cannot be computed on: the run will say more
    return out


def gain_findings(exp: Experiment, parts: Parts) -> list[Finding]:
    """The gain loops of the module docstring's table."""
    ctrl = parts.controller
    if not isinstance(ctrl, TaskController):
        return []
    try:
        Linv = lambda_inverse(parts, exp)
        ev = np.linalg.eigvalsh(0.5 * (Linv + Linv.T))
    except (np.linalg.LinAlgError, RuntimeError, ValueError):
        return []
    if not ev[0] > 0.0:
        return []  # singular start: no inertia-based checks
    lam_max = 1.0 / ev[0]
    out: list[Finding] = []
    T = exp.simulation.control_dt
    cc = exp.controller
    law = ctrl.law
    K = np.asarray(law.K, dtype=float)
    # ---- the inner loop and its small-signal gain G (m,)
    if law.mode == "model_based":
        G = np.diag(K).copy() if K.ndim == 2 else K.copy()  # (m,) per-axis gain
        r = _rho(T, Linv, K)
        if r >= 1.5:
            out.append(Finding("controller.K", "inner loop", r, 1.5,
                               "Z chatters or diverges: rho(T Lambda^-1 K)", _fmt(_diag(K) / r)))
    elif law.layer_inv_gain is not None:
        G = K + 1.0 / np.asarray(law.layer_inv_gain, dtype=float)
    else:
        g = K + np.asarray(law.K3, dtype=float) / law.delta_z
        r = _rho(T, Linv, g)
        G = g * min(1.0, 2.0 / r)  # beyond the rate the layer acts no stiffer than that
        if r >= 1.5:
            out.append(Finding("controller.delta_z", "robust boundary layer", r, 1.5,
                               "the switching term chatters at the sampling rate: "
                               "rho(T Lambda^-1 (K + K3/delta_z))", '"sampled"'))
        lam_f = float(np.max(ctrl.free.lam))
        r1 = _rho(T, Linv, np.asarray(law.K1, dtype=float) * lam_f)
        if r1 >= 1.5:
            out.append(Finding("controller.delta_z", "robust K1 loop", r1, 1.5,
                               "|xddot_r| contains lambda_f edot, so for |Z| >> delta_z the "
                               "term is the gain K1 lambda_f whatever delta_z: "
                               "rho(T Lambda^-1 K1 lambda_f)", '"sampled"'))
    td, ta = actuator_lag(exp)
    tau_a = td + ta
    if tau_a > 0.0:
        ra = _rho(1.0, Linv, K if K.ndim == 2 and law.mode == "model_based" else G) * tau_a
        if ra >= 0.5:
            out.append(Finding("controller.K", "inner loop vs actuator lag", ra, 0.5,
                               f"crossover x lag (lag {tau_a * 1e3:.3g} ms): "
                               "rho(Lambda^-1 G) tau_a", _fmt(_diag(K) * 0.3 / ra)))
    # ---- the force axes
    delay = sensor_delay(exp) + td  # pure delays between the contact and the F_e it cancels
    H = lag_response(exp)
    lagged = bool(np.any(np.abs(H - 1.0) > 1e-12))
    non_cancelling = law.mode == "robust" or not law.feedforward
    cref = ctrl.cref
    bank = getattr(cref, "bank", None)
    for k, i in enumerate(ctrl.force_idx.tolist()):
        ax = exp.task.axes[i]
        name, con = ax.name, ax.contact
        ke = float(con.ke_estimate)
        if law.force_feedforward == "measured" and delay > 0.0:
            mi = 1.0 / float(Linv[i, i])
            tcrit = math.pi * math.sqrt(mi / (2.0 * ke))
            if delay >= tcrit:
                out.append(Finding("controller.force_feedforward",
                                   f"measured-force feed-forward ({name})", delay / tcrit, 1.0,
                                   f"the delayed F_e destabilises the contact: delay "
                                   f"{delay * 1e3:.3g} ms / (pi sqrt(m / (2 k_e')) = "
                                   f"{tcrit * 1e3:.3g} ms)", '"desired"'))
        if cc.kind != "fat" or bank is None:
            continue  # the contact-target checks are FAT's (the baselines have other loops)
        b, kd, kf = float(con.b_d), float(con.k_d), float(con.k_f)
        c1 = kd + kf * ke
        rc = c1 * T / b
        if rc >= 2.0:
            out.append(Finding(f"axes.{name}.contact.b_d", f"contact loop rate ({name})", rc,
                               2.0, "(k_d + k_f k_e') T / b_d", _fmt(c1 * T)))
        if not bank.enabled:
            continue
        q = dict(zip(("kxd", "kx", "kdd", "kd", "kxx", "k"), bank.rates[k].tolist(),
                     strict=True))
        zz = bank.basis.zz
        c0 = (b * (q["kxd"] + q["kdd"] + q["kxx"]) * b + kd * (q["kx"] + q["kd"]) * kd) * zz
        if c0 <= 0.0:
            continue
        wn = math.sqrt(c0 / b)
        if wn * T >= 1.0:
            out.append(Finding("fat.rates", f"FAT loop ({name})", wn * T, 1.0,
                               f"omega_n T (omega_n = {wn:.4g} rad/s)",
                               f"x {(0.5 / (wn * T)) ** 2:.3g} (every rate)"))
        if law.mode == "model_based" and wn * T < 1.0 and exp.simulation.dt < T * (1 - 1e-9):
            # the axis' scalar gain: K_i for a diagonal K; for a full K (m, m) the one that
            # gives the axis' apparent mass m_i = 1 / (Lambda^-1)_ii the rate (Lambda^-1 K)_ii
            # (K = omega Lambda(q0): omega m_i)
            Ki = (float(K[i]) if K.ndim == 1 else
                  float(Linv[i] @ K[:, i]) / float(Linv[i, i]))
            out += _zoh_finding(exp, name, T, 1.0 / float(Linv[i, i]), Ki, b, kd, kf,
                                ke, q, zz, law)
        if non_cancelling and c1 > 0.0:
            P = lam_max / float(G[i]) * c0 / c1
            if P >= 1.0:
                kf_new = max((2.0 * lam_max / float(G[i]) * c0 - kd) / ke, kf)
                out.append(Finding(f"axes.{name}.contact.k_f",
                                   f"FAT loop through a non-cancelling inner loop ({name})",
                                   P, 1.0, f"the inner loop lags by m/G (G = {float(G[i]):.3g} "
                                   "N s/m): P = (lambda_max / G) c0 / c1", f"{kf_new:.3g}"))
        if lagged:
            pm = fat_phase_margin(b, kd, kf, ke, c0, H)
            if pm < 0.0:
                scale = 1.0
                while scale > 1e-4 and fat_phase_margin(b, kd, kf, ke, scale * c0, H) < 30.0:
                    scale *= 0.7
                comp = (" of the uncompensated loop (controller.delay_compensation is on and "
                        "not credited here: its measured margins are in docs/results.md)"
                        if law.delay_steps > 0 else "")
                out.append(Finding("fat.rates", f"FAT loop vs sensor and actuator lag ({name})",
                                   -pm, 0.0, f"the phase margin of b_d s^2 + k_d s + H(s) (k_f "
                                   f"k_e' s + c0) is negative (omega_n = {wn:.4g} rad/s){comp}: "
                                   "minus the margin [deg]",
                                   f"x {scale:.3g} (every rate; 30 deg margin)"))
    return out


def _zoh_finding(exp: Experiment, name: str, T: float, m: float, K: float, b: float,
                 kd: float, kf: float, ke: float, q: dict, zz: float, law) -> list[Finding]:
    """The FAT force loop sampled with a zero-order hold on a continuous plant
    (:func:`sampled_fat_loop`, exact hold), checked when the plant step is finer than the
    control period (a plant step equal to it is stabilising: semi-implicit Euler moves x by
    T^2/m per unit force within the period, twice the hold's T^2/(2 m), a phase lead no
    hardware has; ``benchmarks/zoh_stability.py`` evaluates such configs for hardware):
    one finding if it is unstable, suggesting the
    derivative-free ``controller.xddot_r = "model"`` when that is stable, else the largest
    k_d (halving) that is.
    """
    edot = exp.controller.xddot_r
    wc = 2.0 * math.pi * exp.controller.force_derivative_cutoff
    ff = law.force_feedforward

    enc = (law.encoder_stiffness, 2.0 * math.pi * law.encoder_cutoff)

    def rho(kd_: float, edot_: str) -> float:
        return sampled_fat_loop(T, m, ke, K, b, kd_, kf, ke, q, zz, wc, edot_, ff, encoder=enc)

    r = rho(kd, edot)
    if not r >= 1.0:
        return []
    if edot == "filtered" and rho(kd, "model") < 1.0:
        key, sug = "controller.xddot_r", '"model"'
    else:
        key, k2 = f"axes.{name}.contact.k_d", kd
        while k2 > 1e-3 * kd and not rho(k2, edot) < 1.0:
            k2 *= 0.5
        sug = _fmt(k2)
    return [Finding(key, f"FAT loop under a zero-order hold ({name})", r, 1.0,
                    f"the sampled force loop on a plant finer than the controller (dt < "
                    f"control_dt; as on hardware; m = {m * 1e3:.3g} g, k_e') diverges: rho",
                    sug)]


# ------------------------------------------------------------- the robot, the path (issue 11)
#: a joint limit this large is a placeholder, not a limit: [rad | m], [rad/s | m/s], [N m | N]
PLACEHOLDER_RANGE, PLACEHOLDER_VELOCITY, PLACEHOLDER_EFFORT = 1e3, 1e3, 1e5
#: the selected axes are ill-conditioned when sigma_min / sigma_max of the scaled task
#: Jacobian falls below this
MIN_SIGMA_RATIO = 0.01
#: a frame closer than this to the last joint's axis [m] sits on it
ON_AXIS = 1e-3
#: samples of the planned path
PATH_SAMPLES = 200


def friction_findings(exp: Experiment, parts: Parts) -> list[Finding]:
    """``controller.friction_compensation`` above the plant's joint friction: the excess
    b_hat - b (or c_hat - c) is negative damping on that joint (docs/robots.md, "Joint
    friction compensation": 5 % too much already saturates the xArm7's wrist). The plant's
    b, c are its own (the Pinocchio and the MuJoCo plant both hold them, zero without a
    ``[plant]`` table).
    """
    fr = parts.controller.law.friction
    if fr is None:
        return []
    b_hat, c_hat, _ = fr
    nv = parts.robot.nv
    b = np.asarray(parts.plant.b, dtype=float)  # (nv,) [N m s/rad]
    c = np.asarray(parts.plant.c, dtype=float)  # (nv,) [N m]
    if b.shape != (nv,) or c.shape != (nv,):  # a plant URDF with other joints
        return []
    excess = np.maximum(b_hat - b, 0.0) + np.maximum(c_hat - c, 0.0)
    if not (excess > 1e-12 * (1.0 + b_hat + c_hat)).any():
        return []
    m = parts.robot.model
    names = [m.names[j.id] for j in list(m.joints)[1:] for _ in range(j.nv)]
    j = int(np.argmax(excess))
    why = ("there is no [plant] table: the ideal plant has no joint friction"
           if exp.plant is None else "the plant's friction is lower")
    return [Finding("controller.friction_compensation", "friction compensation",
                    float(excess[j]), 0.0, "", "\"none\", a scale < 1, or a [plant] table "
                    "with the robot's friction",
                    line=f"joint '{names[j]}' is compensated for b = {b_hat[j]:.3g} N m s/rad, "
                    f"c = {c_hat[j]:.3g} N m, the plant has b = {b[j]:.3g}, c = {c[j]:.3g} "
                    f"({why}); the excess acts as negative damping "
                    f"({int((excess > 0).sum())} of {nv} joints)")]


def robot_findings(exp: Experiment, parts: Parts) -> list[Finding]:
    """Placeholder or empty joint ranges and effort limits; a task frame on the last
    joint's axis.
    """
    from .robot import RobotModel

    robot: RobotModel = parts.robot
    m = robot.model
    out: list[Finding] = []
    for j, info in zip(list(m.joints)[1:], robot.joints(), strict=True):
        if j.nq == 1 and info.lower == info.upper:
            out.append(Finding("robot.lock_joints", "joint range", 0.0, 0.0, "",
                               f"[\"{info.name}\", ...]",
                               line=f"joint '{info.name}' has an empty range [{info.lower:g}, "
                               f"{info.upper:g}] in the URDF: it cannot move (a placeholder?)"))
        elif j.nq == 1 and max(abs(info.lower), abs(info.upper)) >= PLACEHOLDER_RANGE:
            out.append(Finding("robot.urdf", "joint range", 0.0, 0.0, "",
                               "a URDF with the joint's real range",
                               line=f"joint '{info.name}' range [{info.lower:g}, "
                               f"{info.upper:g}] is a placeholder (>= {PLACEHOLDER_RANGE:g})"))
    eff = np.asarray(parts.effort, dtype=float)
    names = [robot.model.names[j.id] for j in list(m.joints)[1:] for _ in range(j.nv)]
    bad = [n for n, e in zip(names, eff, strict=True)
           if not math.isfinite(e) or e >= PLACEHOLDER_EFFORT]
    if bad:
        out.append(Finding("robot.effort_limit", "effort limits", 0.0, 0.0, "",
                           "[one torque limit per joint, N m | N]",
                           line=f"joints {', '.join(bad)} have no usable effort limit "
                           "(0 or a placeholder in the URDF): torques are not clipped there"))
    vel = np.asarray(m.velocityLimit, dtype=float)
    badv = [n for n, v in zip(names, vel, strict=True) if not 0 < v < PLACEHOLDER_VELOCITY]
    if badv:
        out.append(Finding("robot.urdf", "velocity limits", 0.0, 0.0, "",
                           "a URDF with <limit velocity=...>",
                           line=f"joints {', '.join(badv)} have no usable velocity limit (0 or "
                           "a placeholder): their speeds are not checked"))
    # the task frame on the last joint's axis
    ts = task_space(exp, robot)
    q0 = parts.q0
    data = m.createData()
    pin.framesForwardKinematics(m, data, q0)
    fid = robot.frame_id(exp.task.frame)
    jid = m.frames[fid].parentJoint
    jm = m.joints[jid] if jid > 0 else None
    trans = [a for a in exp.task.names if not a.startswith("r")]
    rot = [a for a in exp.task.names if a.startswith("r")]
    # with every rotation axis selected the last joint turns the tool: nothing is lost
    if jm is not None and trans and len(rot) < 3 and jm.shortname().startswith("JointModelR"):
        axis = _joint_axis_world(m, data, jid, q0)
        p = data.oMf[fid].translation - data.oMi[jid].translation
        dist = float(np.linalg.norm(p - axis * float(axis @ p)))
        along = abs(float(axis @ p))
        if dist < ON_AXIS and along < ON_AXIS:  # the joint's own frame, not a tool beyond
            cands = [c for c in robot.ee_candidates() if c != exp.task.frame]
            out.append(Finding("task.frame", "frame on the last joint's axis", dist, ON_AXIS,
                               "", f"\"{cands[0]}\"" if cands else "a tool frame beyond it",
                               line=f"'{exp.task.frame}' sits on the axis of joint "
                               f"'{m.names[jid]}' at its origin ({dist * 1e3:.3g} mm off "
                               f"the axis): that joint only spins it, so {', '.join(trans)} "
                               "get no help from it and the tool tip is elsewhere"))
    del ts
    return out


def _joint_axis_world(model, data, jid: int, q0: np.ndarray) -> np.ndarray:
    """The unit axis (3,) of a one-DOF revolute joint in the world frame."""
    J = pin.computeJointJacobian(model, data, q0, jid)  # (6, nv) in the joint frame
    jm = model.joints[jid]
    w = data.oMi[jid].rotation @ J[3:, jm.idx_v]
    n = float(np.linalg.norm(w))
    return w / n if n > 0 else np.array([0.0, 0.0, 1.0])


def characteristic_length(robot, q0: np.ndarray, frame: str) -> float:
    """A length [m] that makes rotation rows of the task Jacobian comparable to the
    translation rows: the distance from the first joint to the frame at q0 (0.1 m at
    least).
    """
    m = robot.model
    data = m.createData()
    pin.framesForwardKinematics(m, data, q0)
    p = data.oMf[robot.frame_id(frame)].translation - data.oMi[1].translation
    return max(float(np.linalg.norm(p)), 0.1)


#: the planned path's arrays, in the order :func:`planned_path` returns them, and the
#: task Jacobians along it (:func:`path_findings` reads them), stored in the cache too
_PATH_ARRAYS = ("times", "Q", "V", "ratio", "X", "J")
#: planned paths kept in this process (by :func:`path_cache_key`; the oldest dropped)
PATH_MEMO_ENTRIES = 32
_PATH_MEMO: dict[tuple[str, str], tuple[np.ndarray, ...]] = {}
#: files kept in the planned-path cache (the oldest beyond this are removed)
PATH_CACHE_FILES = 256
#: fields of the config's dataclasses the planned path does not read (left out of its
#: cache key, so a change of gains finds the path of the run before): by class name
_PATH_KEY_SKIP = {"AxisConfig": ("free_space", "surface", "fat"),
                  "ContactGains": ("b_d", "k_d", "k_f", "auto", "bandwidth")}


def _canon(x) -> object:
    """A deterministic, complete text form of a config value for the cache key: the
    dataclass fields (but ``_PATH_KEY_SKIP``'s) recursively, arrays by dtype, shape and
    bytes, anything else by its repr (profiles: their parameters, floats exactly).
    """
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        skip = _PATH_KEY_SKIP.get(type(x).__name__, ())
        return (type(x).__name__,) + tuple((f.name, _canon(getattr(x, f.name)))
                                           for f in dataclasses.fields(x) if f.name not in skip)
    if isinstance(x, (tuple, list)):
        return tuple(_canon(v) for v in x)
    if isinstance(x, np.ndarray):
        return ("ndarray", x.dtype.str, x.shape, x.tobytes().hex())
    return repr(x)


@functools.cache
def _source_stamp() -> str:
    """(name, mtime, size) of every source file of the package: a code change is a new key
    (once per process: the code that runs is the code imported).
    """
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        st = f.stat()
        h.update(f"{f.relative_to(root)}:{st.st_mtime_ns}:{st.st_size};".encode())
    return h.hexdigest()


def path_cache_key(exp: Experiment, parts: Parts, n: int = PATH_SAMPLES) -> str:
    """sha256 of everything :func:`planned_path` reads: the nominal Pinocchio model (its
    serialisation: joints, placements, frames, inertias), q0, the task (frame, axes,
    rotations, desired positions and forces, the contact estimates x_e', k_e'; not the
    gains), the contact time, the duration, ``n`` and the package's source files.
    Whatever :func:`_planned_path` comes to read must be part of this key.
    """
    h = hashlib.sha256()
    for part in (_source_stamp(), parts.robot.model.saveToString(),
                 repr(_canon(np.asarray(parts.q0, dtype=float))), repr(_canon(exp.task)),
                 repr(exp.contact.time), repr(exp.simulation.duration), repr(int(n))):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


def path_cache_dir() -> Path:
    """Where planned paths are cached: ``paths/`` in the kernels' cache base
    (``$FATIMP_CACHE_DIR``, ``$NUMBA_CACHE_DIR`` or ``~/.cache/fatimp_nd/numba``).
    """
    from .kernels import jit

    return jit.cache_base() / "paths"


def planned_path(exp: Experiment, parts: Parts, n: int = PATH_SAMPLES):
    """Joint configurations along the planned task path by differential IK from q0.

    The targets: every axis's desired position (resolved to absolute coordinates); on a
    force axis after the contact time, the estimated surface plus the estimated
    penetration, x_e' + f_d / k_e'. Returns times (n,), q (n, nq), joint speeds (n, nv)
    [rad/s | m/s] from J^+ xdot_d, the scaled task Jacobians' sigma_min / sigma_max (n,)
    and the task coordinates reached (n, m).

    Cached on disk (:func:`path_cache_dir`, keyed by :func:`path_cache_key`; the arrays
    stored exactly, so a hit returns what :func:`_planned_path` computes, bit for bit);
    ``FATIMP_PATH_CACHE=0`` turns the cache off, an unwritable directory skips it.
    """
    return _path(exp, parts, n)[:5]


def _path(exp: Experiment, parts: Parts, n: int = PATH_SAMPLES) -> tuple[np.ndarray, ...]:
    """:func:`planned_path`'s arrays and the task Jacobians along it, J (n, m, nv) at each
    sample's q (row k is ``ts.J`` after ``ts.update_kinematics(Q[k], 0)`` on the resolved
    task space whose kinematics were first made at q0). Copies of what this process
    computed or read before for the same :func:`path_cache_key` (at most
    :data:`PATH_MEMO_ENTRIES` paths), else from the disk cache, else computed.
    """
    if os.environ.get("FATIMP_PATH_CACHE", "1") == "0":
        return _planned_path_j(exp, parts, n)
    key = path_cache_key(exp, parts, n)
    d = path_cache_dir()
    memo = (str(d), key)  # the memo fronts one cache directory
    hit = _PATH_MEMO.get(memo)
    if hit is not None:
        return tuple(a.copy() for a in hit)
    out = _path_from_disk(exp, parts, n, d, key)
    for old in list(_PATH_MEMO)[:max(len(_PATH_MEMO) - PATH_MEMO_ENTRIES + 1, 0)]:
        _PATH_MEMO.pop(old, None)  # the oldest out (pop: another thread may have dropped it)
    _PATH_MEMO[memo] = tuple(a.copy() for a in out)
    return out


def _path_from_disk(exp: Experiment, parts: Parts, n: int, d: Path, key: str
                    ) -> tuple[np.ndarray, ...]:
    """:func:`_path` through the disk cache in ``d`` (read, or computed and written)."""
    f = d / f"{key}.npz"
    nq, nv, m = parts.robot.nq, parts.robot.nv, len(exp.task.axes)
    shapes = {"times": (n,), "Q": (n, nq), "V": (n, nv), "ratio": (n,), "X": (n, m),
              "J": (n, m, nv)}
    try:
        with np.load(f, allow_pickle=False) as z:
            out = tuple(np.array(z[k], dtype=np.float64) for k in _PATH_ARRAYS)
        if all(a.shape == shapes[k] for k, a in zip(_PATH_ARRAYS, out, strict=True)):
            return out
    except Exception:  # noqa: BLE001 - absent, unreadable, damaged or older: compute it
        pass
    out = _planned_path_j(exp, parts, n)
    try:
        d.mkdir(parents=True, exist_ok=True)
        tmp = d / f".{key}.{os.getpid()}.tmp.npz"
        np.savez(tmp, **dict(zip(_PATH_ARRAYS, out, strict=True)))
        os.replace(tmp, f)  # atomic: a reader sees the whole file or none
        old = sorted(d.glob("*.npz"), key=lambda p: p.stat().st_mtime)
        for p in old[:max(len(old) - PATH_CACHE_FILES, 0)]:
            p.unlink(missing_ok=True)
    except OSError:
        pass  # a read-only or full cache directory: the path is computed every time
    return out


def _planned_path(exp: Experiment, parts: Parts, n: int = PATH_SAMPLES):
    """:func:`planned_path` computed (no cache)."""
    return _planned_path_j(exp, parts, n)[:5]


def _planned_path_j(exp: Experiment, parts: Parts, n: int = PATH_SAMPLES):
    """:func:`_path` computed (no cache): :func:`planned_path`'s arrays and J (n, m, nv)."""
    from .build import resolve_auto, start_relative

    robot = parts.robot
    m = robot.model
    exp = resolve_auto(start_relative(exp, robot, parts.q0), robot, parts.q0)
    ts = task_space(exp, robot)
    axes = exp.task.axes
    L = characteristic_length(robot, parts.q0, exp.task.frame)
    scale = np.array([L if a.name.startswith("r") else 1.0 for a in axes])
    T = exp.simulation.duration
    times = np.linspace(0.0, T, n)
    tc = exp.contact.time
    q = parts.q0.copy()
    ts.update_kinematics(q, np.zeros(robot.nv))
    x_start = ts.x.copy()

    # the targets (n, m) and their rates (n, m): each profile evaluated at every time in one
    # kernel call (eval_many: row i is eval(times[i]) bit for bit)
    XT = np.empty((n, len(axes)))
    XDT = np.empty((n, len(axes)))
    for i, a in enumerate(axes):
        XT[:, i], XDT[:, i] = x_start[i], 0.0
        if a.desired_position is not None:
            XT[:, i], XDT[:, i] = a.desired_position.eval_many(times)[:, :2].T
        if a.is_force:
            c, fd = a.contact, a.desired_force
            assert c is not None and fd is not None  # a force axis has both (config)
            on = times >= tc
            fv = fd.eval_many(times[on])  # (n_on, 3)
            XT[on, i] = c.xe_estimate + fv[:, 0] / c.ke_estimate
            XDT[on, i] = fv[:, 1] / c.ke_estimate

    Q = np.zeros((n, robot.nq))
    V = np.zeros((n, robot.nv))
    ratio = np.zeros(n)
    X = np.zeros((n, len(axes)))
    zero = np.zeros(robot.nv)
    JS = np.empty((n, len(axes), robot.nv))  # the task Jacobian at each sample's q
    for k in range(n):
        x_t = XT[k]
        # ts holds the kinematics at q (q0, or the previous sample's end): each update is
        # made once per configuration (the same numbers as recomputing them)
        for it in range(5):  # Newton steps onto the target
            if it:
                ts.update_kinematics(q, zero)
            dx = x_t - ts.x
            if float(np.max(np.abs(dx))) < 1e-9:
                break
            q = pin.integrate(m, q, np.linalg.pinv(ts.J, rcond=1e-6) @ dx)
        else:
            ts.update_kinematics(q, zero)
        Q[k], X[k], JS[k] = q, ts.x, ts.J
    # the same LAPACK calls per sample, stacked: (n, m) singular values, (n, nv, m) J^+
    sv = np.linalg.svd(JS * scale[None, :, None], compute_uv=False)
    ok = sv[:, 0] > 0
    ratio[ok] = sv[ok, -1] / sv[ok, 0]
    V[:] = np.matmul(np.linalg.pinv(JS, rcond=1e-6), XDT[:, :, None])[:, :, 0]
    return times, Q, V, ratio, X, JS


def _worst_effort(rexp: Experiment, parts: Parts, ts, times: np.ndarray, Q: np.ndarray,
                  JS: np.ndarray) -> tuple[float, int, float]:
    """The worst sample of the planned path for the effort limits: (max_j |g + J^T f_d|_j /
    effort_j, that joint, that time) at the first sample where it is largest and above
    0; (0, 0, 0) if none. ``rexp``: the resolved experiment, ``ts`` its task space (not yet
    updated), ``times``, ``Q``, ``JS`` from :func:`_path`.
    """
    robot = parts.robot
    m = robot.model
    data = m.createData()
    axes = rexp.task.axes
    tc = rexp.contact.time
    eff = np.asarray(parts.effort, dtype=float)
    # the desired forces (n, m) at the samples: eval_many row k is eval(times[k]) bit for bit
    FD = np.zeros((times.size, len(axes)))
    for i, a in enumerate(axes):
        if a.is_force:
            fd = a.desired_force
            assert fd is not None  # a force axis has one (config)
            on = times >= tc
            FD[on, i] = fd.eval_many(times[on])[:, 0]
    # J at Q[k] is the path's own JS[k] (the same task space, first updated at q0, then at
    # Q[k]: the same numbers); with rotation axes whose reference rotation is taken from
    # the first update, only when that update is at q0 here too (Q[0] = q0)
    own_j = not ts.has_rotation or ts.R_ref is not None or np.array_equal(Q[0], parts.q0)
    TAU = np.empty((times.size, robot.nv))  # (n, nv) gravity + J^T f_d per sample
    for k in range(times.size):
        if own_j:
            J = JS[k]
        else:
            ts.update_kinematics(Q[k], np.zeros(robot.nv))
            J = ts.J
        TAU[k] = pin.computeGeneralizedGravity(m, data, Q[k]) + J.T @ FD[k]
    # the worst sample: per row its first largest ratio; the first row whose ratio is the
    # largest above 0 (a NaN row never wins), as the per-sample loop found it
    R = np.abs(TAU) / eff[None, :]
    jr = np.argmax(R, axis=1)  # (n,)
    rr = R[np.arange(times.size), jr]
    ok = rr > 0.0
    worst_t = (0.0, 0, 0.0)  # (ratio, joint, time)
    if ok.any():
        k = int(np.argmax(np.where(ok, rr, -np.inf)))
        worst_t = (float(rr[k]), int(jr[k]), float(times[k]))
    return worst_t


def path_findings(exp: Experiment, parts: Parts) -> list[Finding]:
    """Along the planned path (:func:`planned_path`): gravity plus the desired force
    through J^T against the effort limits, joint speeds against the URDF velocity
    limits, and ill-conditioned selected axes (the Jacobian with rotation rows scaled
    by :func:`characteristic_length`).
    """
    from .build import resolve_auto, start_relative

    robot = parts.robot
    m = robot.model
    times, Q, V, ratio, _, JS = _path(exp, parts)
    rexp = resolve_auto(start_relative(exp, robot, parts.q0), robot, parts.q0)
    ts = task_space(rexp, robot)
    axes = rexp.task.axes
    eff = np.asarray(parts.effort, dtype=float)
    vlim = np.asarray(m.velocityLimit, dtype=float)
    vlim = np.where(vlim > 0, vlim, np.inf)
    names = [m.names[j.id] for j in list(m.joints)[1:] for _ in range(j.nv)]
    out: list[Finding] = []
    worst_t = _worst_effort(rexp, parts, ts, times, Q, JS)
    if worst_t[0] >= 0.8:
        r, j, t = worst_t
        force = [a.name for a in axes if a.is_force]
        key = f"axes.{force[0]}.desired_force" if force else "robot.q0"
        out.append(Finding(key, "effort along the path", r, 0.8,
                           f"gravity + J^T f_d at joint '{names[j]}' (t = {t:.3g} s) / its "
                           f"effort limit {eff[j]:.4g}", f"x {0.7 / r:.2g}" if force else
                           "a pose nearer the base"))
    vr = np.abs(V) / vlim[None, :]
    k, j = (int(i) for i in np.unravel_index(int(np.argmax(vr)), vr.shape))
    if vr[k, j] >= 0.8:
        pos = [a.name for a in axes if a.desired_position is not None]
        key = f"axes.{pos[0]}.desired_position" if pos else "simulation.duration"
        out.append(Finding(key, "joint speed along the path", float(vr[k, j]), 0.8,
                           f"|qdot| at joint '{names[j]}' (t = {times[k]:.3g} s) / its URDF "
                           f"velocity limit {vlim[j]:.4g}", f"a path {vr[k, j] / 0.7:.2g}x "
                           "slower"))
    k = int(np.argmin(ratio))
    if ratio[k] < MIN_SIGMA_RATIO:
        out.append(Finding("task.axes", "ill-conditioned axes", 0.0, 0.0, "",
                           "fewer axes, or robot.q0 away from the singularity",
                           line=f"sigma_min / sigma_max of the task Jacobian (rotation rows "
                           f"x {characteristic_length(robot, parts.q0, exp.task.frame):.3g} m)"
                           f" = {ratio[k]:.3g} < {MIN_SIGMA_RATIO:g} at t = {times[k]:.3g} s "
                           "of the planned path: near a singularity of the selected axes"))
    return out


def step_findings(exp: Experiment, parts: Parts) -> list[Finding]:
    """Velocity steps in the desired positions (issue 11, gain-related): a jump dv of
    xdot_d (the robot starts at rest, so a nonzero xdot_d(0) is one) makes Z jump by -dv,
    and the model-based inner law answers with F = K dv at once (omega Lambda dv with the
    auto K). Gravity plus J^T K dv at q0 against the effort limits, at the worst step; a
    jump counts when it exceeds what d2 explains over the control period (2 T |d2|).
    """
    ctrl = parts.controller
    if not isinstance(ctrl, TaskController) or ctrl.law.mode != "model_based":
        return []
    robot, q0 = parts.robot, parts.q0
    T = exp.simulation.control_dt
    times = np.arange(0.0, exp.simulation.duration, T)  # (N,)
    axes = exp.task.axes
    dv = np.zeros((times.size, len(axes)))  # (N, m) [m/s | rad/s]
    for i, a in enumerate(axes):
        if a.desired_position is None:
            continue
        v = a.desired_position.eval_many(times)[:, 1:]  # (N, 2): eval row by row, bit for bit
        d1 = np.concatenate([[0.0], v[:, 0]])
        d2 = np.abs(np.concatenate([[0.0], v[:, 1]]))
        jump = np.diff(d1)
        dv[:, i] = np.where(np.abs(jump) > 2.0 * T * np.maximum(d2[:-1], d2[1:]) + 1e-9,
                            jump, 0.0)
    steps = np.flatnonzero(np.abs(dv).sum(axis=1) > 0.0)
    if steps.size == 0:
        return []
    m = len(axes)
    K = np.asarray(ctrl.law.K, dtype=float)
    K = K if K.ndim == 2 else np.diag(np.broadcast_to(K, (m,)))  # (m, m)
    ts = task_space(exp, robot)
    ts.update_kinematics(q0, np.zeros(robot.nv))
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q0)
    eff = np.asarray(parts.effort, dtype=float)
    names = [robot.model.names[j.id] for j in list(robot.model.joints)[1:] for _ in range(j.nv)]
    worst = (0.0, 0, 0)  # (ratio, step, joint)
    for k in steps.tolist():
        r = np.abs(g + ts.J.T @ (K @ dv[k])) / eff
        j = int(np.argmax(r))
        if r[j] > worst[0]:
            worst = (float(r[j]), k, j)
    r, k, j = worst
    if r < 0.8:
        return []
    i = int(np.argmax(np.abs(dv[k])))
    return [Finding(f"axes.{axes[i].name}.desired_position", "velocity step", r, 0.8,
                    f"xdot_d jumps by {dv[k, i]:.3g} at t = {times[k]:.4g} s, answered by "
                    f"F = K dv at once: gravity + J^T K dv at joint '{names[j]}' (q0) / its "
                    f"effort limit {eff[j]:.4g}",
                    "a profile that starts from rest (a sine's ramp, docs/profiles.md)")]


# ------------------------------------------------------------------ fatimp check CONFIG
def report(exp: Experiment, parts: Parts | None = None) -> tuple[list[str], list[Finding]]:
    """The lines ``fatimp check`` prints before the findings (what was loaded, the values
    the ``"auto"`` gains take, the robot's notices) and the findings.
    """
    from .build import auto_gains, resolve_auto, start_relative

    parts = parts if parts is not None else build(exp)
    robot = parts.robot
    lines = [f"{exp.source or exp.name}: robot {robot.source} (nq = {robot.nq}, nv = "
             f"{robot.nv}), frame '{exp.task.frame}', axes {' '.join(exp.task.names)}, "
             f"control period {exp.simulation.control_dt:g} s"]
    lines += [f"  notice: {n}" for n in robot.all_notices()]
    g = auto_gains(exp, robot, parts.q0)
    r = resolve_auto(start_relative(exp, robot, parts.q0), robot, parts.q0)
    cc, rc = exp.controller, r.controller
    lines.append("  effective inertia 1 / (Lambda^-1)_ii at q0: " + ", ".join(
        f"{a} {x:.4g}" for a, x in zip(exp.task.names, g.m_eff, strict=True))
        + " [kg | kg m^2]")
    auto = "auto" if cc.K == "auto" else "given"
    Kv = np.asarray(rc.K, dtype=float)
    if Kv.ndim < 2:
        Kv = np.diag(np.broadcast_to(Kv, (len(exp.task.axes),)))
    rate = float(np.max(np.abs(np.linalg.eigvals(np.linalg.solve(g.Lambda, Kv)))))
    Ktxt = (f"{g.bandwidth:.4g} Lambda(q0), a full matrix with diagonal {_fmt(np.diag(Kv))}"
            if np.ndim(rc.K) == 2 else _fmt(rc.K))
    lines.append(f"  controller.K ({auto}) = {Ktxt} [N s/m | N m s/rad]; inner rate "
                 f"rho(Lambda^-1 K) = {rate:.4g} 1/s")
    fs = r.task.axes[0].free_space
    lines.append(f"  free space (axis {exp.task.names[0]}): m_d = {fs.m_d:g} kg, b_d = "
                 f"{fs.b_d:.4g} N s/m, k_d = {fs.k_d:.4g} N/m"
                 + (" (auto)" if exp.task.axes[0].free_space.b_d == "auto" else ""))
    for a in r.task.axes:
        if a.is_force:
            c = a.contact
            orig = next(x for x in exp.task.axes if x.name == a.name).contact
            assert c is not None and orig is not None  # a force axis has one (config)
            lines.append(f"  axes.{a.name}.contact: b_d = {c.b_d:.4g} N s/m, k_d = {c.k_d:.4g} "
                         f"N/m, k_f = {c.k_f:.4g}" + (f" (auto: {', '.join(orig.auto)})"
                                                     if orig.auto else "")
                         + f"; force-error rate (k_d + k_f k_e') / b_d = "
                         f"{(c.k_d + c.k_f * c.ke_estimate) / c.b_d:.4g} 1/s")
    if exp.force_axes:
        lines.append(f"  contact.blend_time = {r.contact.blend_time:.4g} s"
                     + (" (auto)" if exp.contact.blend_time == "auto" else ""))
    lines.append(f"  controller.singularity.cond_max = {rc.singularity.cond_max:.3g}"
                 + (" (auto)" if cc.singularity.cond_max == "auto" else ""))
    return lines, findings(exp, parts)
