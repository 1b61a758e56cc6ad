"""Experiment configuration: TOML read with ``tomllib`` into frozen, validated dataclasses.

Every key is documented in ``docs/configuration.md``. An unknown key, a wrong
type or an out-of-range value raises :class:`~fatimp_nd.exceptions.ConfigError`
naming its full key path, the value and what is allowed; loading never
half-succeeds. Units are SI throughout: s, m, rad, N, N/m, N s/m, kg.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import fatimp_nd.controllers as controllers

from .controllers.fat import FatSettings, parse_settings
from .controllers.reference import ForceAxisSetup, ReferenceSetup
from .exceptions import ConfigError
from .plant import LinkPerturbation, MujocoConfig, PlantConfig
from .profiles import Constant, Profile, profile_from_config
from .safe import NAME_CHARS, escape, file_name_problem, show, show_path, special_file_problem
from .sensor import PRESETS, SensorConfig
from .servo import AdmittanceConfig, check_free_space, parse_admittance
from .sweepspec import from_table as _sweep_table
from .task_space import AXES
from .validate import (
    as_bool,
    as_float,
    as_float_list,
    as_int,
    as_nonneg,
    as_positive,
    as_str,
    as_table,
    check_keys,
    join,
)

TOP_KEYS = (
    "name", "description", "simulation", "robot", "task", "axes", "contact", "fat",
    "controller", "sensor", "metrics", "plant", "sweep", "admittance",
)
CONTROL_MODES = ("force", "position")


@dataclass(frozen=True)
class SimulationConfig:
    """Time grid. duration [s]; dt plant step [s]; control_dt controller period [s]
    (an integer multiple of dt, zero-order hold); log_dt logging period [s].
    """

    duration: float = 1.0
    dt: float = 1e-4
    control_dt: float = 1e-4
    log_dt: float = 1e-4
    joint_limit_margin: float = 0.2  # [rad | m] beyond the URDF limits before the run stops
    max_steps: int = 20_000_000  # the most plant steps (duration / dt) a run may take
    #: the plant's forward dynamics: "aba" (pin.aba on the plant's Data), "cholesky"
    #: (a = M^-1 (tau - J^T f - nle) from the Cholesky of the controller's M, where
    #: :func:`cholesky_problem` finds nothing against it), "auto" (cholesky where it
    #: applies, else aba)
    forward_dynamics: str = "auto"

    @property
    def n_steps(self) -> int:
        """Plant steps of the run: duration / dt."""
        return int(round(self.duration / self.dt))


@dataclass(frozen=True)
class RobotConfig:
    """Which robot: a URDF path or an example-robot-data name, its gravity and start state."""

    urdf: Path | None = None
    name: str | None = None
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    q0: tuple[float, ...] | str | None = None  # [rad | m], or an SRDF group_state name
    v0: tuple[float, ...] | None = None
    srdf: Path | None = None  # reference postures (example-robot-data robots have one)
    lock_joints: tuple[str, ...] = ()  # joints fixed at their neutral value (reduced model)
    check_meshes: bool = True  # a missing mesh file is an error at load
    effort_limit: tuple[float, ...] | None = None  # [N m | N] per joint; None: the URDF's
    q0_ik: Mapping[str, Any] | None = None  # solve q0: frame position [m] (+ rpy [rad])
    package_dirs: tuple[Path, ...] = ()  # extra directories for package:// URIs (first)
    #: [kg m^2 | kg] reflected rotor inertia n^2 J_rotor per joint (Pinocchio's
    #: model.armature), known to the controller and the plant; None: the URDF's (0)
    armature: tuple[float, ...] | None = None


#: ``"auto"`` gains (docs/robots.md, "Automatic gains"): the inner law's Z modes decay at
#: INNER_FRACTION / control_dt [1/s], at most INNER_MAX (200 1/s at 10 kHz, 100 at 1 kHz)
INNER_FRACTION = 0.1
INNER_MAX = 200.0
#: the contact target's force-error rate (k_d + k_f k_e') / b_d = CONTACT_FRACTION / period
CONTACT_FRACTION = 0.2
#: the contact target's damping b_d [N s/m] when "auto" at the rate CONTACT_REF_RATE [1/s]
#: (10 kHz): b_d = CONTACT_B_D CONTACT_REF_RATE / omega_c, so k_d and k_f k_e' do not
#: depend on the rate (a slower loop is a more damped one); k_f k_e' : k_d (the paper's ~25)
CONTACT_B_D = 100.0
CONTACT_REF_RATE = 2000.0
CONTACT_SPLIT = 25.0


@dataclass(frozen=True)
class FreeSpaceGains:
    """Free-space target impedance, eq. (24): M_d [kg], B_d [N s/m], K_d [N/m], K_f [-].

    b_d and k_d may be ``"auto"`` (resolved in build.py: critically damped at the inner
    bandwidth, or from the one given).
    """

    m_d: float = 1.0
    b_d: Any = "auto"
    k_d: Any = "auto"
    k_f: float = 1.0


@dataclass(frozen=True)
class ContactGains:
    """Contact target, eq. (1): b_d [N s/m], k_d [N/m], k_f [-]; initial estimates
    x_e' [m] and k_e' [N/m] (eq. 3, 5). Given as numbers or ``"auto"`` (resolved at
    load: :func:`auto_contact`); ``auto`` names the keys that were.
    """

    b_d: float
    k_d: float
    k_f: float
    xe_estimate: float
    ke_estimate: float
    auto: tuple[str, ...] = ()
    bandwidth: Any = "auto"  # [1/s] omega_c for the "auto" gains


@dataclass(frozen=True)
class SurfaceConfig:
    """The true surface along a force axis (simulator only): x_e(t) [m], k_e(t) [N/m],
    Kelvin-Voigt or Hunt-Crossley damping, tangential friction (environment.py).
    """

    position: Profile
    stiffness: Profile
    damping: float = 0.0  # Kelvin-Voigt c_e [N s/m]
    hunt_crossley: float = 0.0  # lambda [N s/m^(n+1)]
    hunt_crossley_exponent: float = 1.0  # n [-]
    friction: float = 0.0  # Coulomb mu [-]
    friction_velocity: float = 1e-3  # v_eps [m/s]
    viscous_friction: float = 0.0  # c_t [N s/m]


#: FAT estimator settings of a force axis (``[fat]``); defined with the FAT kind
FatConfig = FatSettings


@dataclass(frozen=True)
class AxisConfig:
    """One task axis: its control mode, targets and (force axes) environment."""

    name: str
    control: str
    desired_position: Profile | None  # [m | rad]; None: hold the start value
    free_space: FreeSpaceGains
    desired_force: Profile | None = None  # [N]
    contact: ContactGains | None = None
    surface: SurfaceConfig | None = None
    fat: FatConfig | None = None

    @property
    def is_force(self) -> bool:
        """True for a force-controlled axis."""
        return self.control == "force"


@dataclass(frozen=True)
class TaskConfig:
    """The controlled frame and its axes, in a task frame rotated by ``rotation_rpy`` [rad]."""

    frame: str
    axes: tuple[AxisConfig, ...]
    rotation_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # world orientation [rad] at which rotation coordinates are 0; None: the start one
    reference_rpy: tuple[float, float, float] | None = None
    # desired positions, surface positions and x_e' estimates are offsets from the
    # frame's start coordinates (build.start_relative makes them absolute)
    relative_to_start: bool = False

    def reference_rotation(self):
        """The reference orientation (3, 3) of the rotation axes, or None (start orientation)."""
        if self.reference_rpy is None:
            return None
        from .task_space import rpy_matrix

        return rpy_matrix(self.reference_rpy)

    @property
    def names(self) -> tuple[str, ...]:
        """Axis names in order."""
        return tuple(a.name for a in self.axes)


@dataclass(frozen=True)
class ContactConfig:
    """When the force axes switch from the free-space to the contact target.

    detection: "scheduled" (at ``time`` [s], the paper's way) or "threshold"
    (when the measured force exceeds ``threshold`` [N]); blend_time [s]: the
    references are blended over this time with a C2 ramp (bumpless transfer).
    """

    detection: str = "scheduled"
    time: float = 0.0833
    threshold: float = 0.5
    blend_time: Any = "auto"  # [s] or "auto" (build.py: from the effective mass and k_e')


@dataclass(frozen=True)
class ControllerConfig:
    """The inner task-space law (eq. 25-29) and which reference generator runs on force axes."""

    kind: str = "fat"
    mode: str = "model_based"  # or "robust", or "admittance" (a position-controlled robot)
    K: Any = "auto"  # [N s/m | N m s/rad] per axis, one value, or "auto" (from Lambda at q0)
    bandwidth: Any = "auto"  # [1/s] inner-law rate for K = "auto"
    K1: Any = "auto"  # [kg]
    K2: Any = "auto"  # [kg/m]
    K3: Any = "auto"  # [N]
    #: [m/s] the boundary layer, or "sampled": delta_i = K_s,i / (loop_gain lambda_low / T - K_i)
    delta_z: float | str = 1e-3
    loop_gain: float = 1.0  # [-] "sampled" layer: (K + K_s / delta) T / lambda_low
    #: [kg | kg m^2] "sampled" layer's lambda_low: a number (every axis), one per axis,
    #: or "auto" (sampled: see auto_bounds)
    lambda_min: Any = "auto"
    #: what "auto" K1..K3 and lambda_min are: "norm" (one spectral-norm bound and Lambda's
    #: smallest eigenvalue for every axis) or "per_axis" (row bounds, build.axis_floor)
    auto_bounds: str = "norm"
    auto_margin: float = 1.5
    auto_radius: float = 1.0  # [rad | m] half-width of the joint box sampled for "auto"
    #: "filtered" | "model" (edot_f = k_e' xdot - gdot_hat - fdot_d, FAT) | "partial"
    #: (edot_f = 0, FAT) | "zero" (no xddot_r on the contact side)
    xddot_r: str = "filtered"
    force_derivative_cutoff: float = 300.0  # [Hz]
    force_feedforward: str = "measured"  # F_e of eq. 25-26: "measured" | "desired" | "none"
    integral: float = 0.0  # [1/s] omega_I of the Z integral, F -= omega_I K int Z dt; 0: off
    integral_limit: Any = 50.0  # [N | N m] clamp of each axis' integral force, or per axis
    integral_contact: str = "hold"  # a force axis' integral in contact: "hold" | "reset"
    #: [s] tau_c of the sensor-delay compensation (kernels.delay), 0: off; a whole number
    #: of control periods
    delay_compensation: float = 0.0
    delay_model: str = "extrapolate"  # its force model: "extrapolate" | "fat" | "stiffness"
    delay_cutoff: float = 100.0  # [Hz] "extrapolate": cutoff of the surface signal's derivative
    delay_curvature: float = 0.0  # [Hz] "extrapolate": cutoff of the curvature term (0: off)
    #: the inner law's joint-friction compensation (model-based law): None (off, the
    #: default) or a FrictionCompensation
    friction_compensation: FrictionCompensation | None = None
    #: [N/m] k_c of the encoder feed-forward F_e = s (f_d + k_c HP2(x)) (0: off), and its
    #: high-passes' cutoff [Hz] (controller.encoder_feedforward)
    encoder_stiffness: float = 0.0
    encoder_cutoff: float = 0.0
    options: Mapping[str, Any] = field(default_factory=dict)  # the [controller.<kind>] table
    resolved: Any = None  # that table validated, defaults filled (the kind's Options)
    posture: PostureConfig = field(default_factory=lambda: PostureConfig())
    singularity: SingularityConfig = field(default_factory=lambda: SingularityConfig())


@dataclass(frozen=True)
class FrictionCompensation:
    """``controller.friction_compensation``: the controller's estimate of the joint
    friction, tau_f,hat = -scale (b v + c tanh(v / velocity)), compensated by the
    model-based inner law (kernels.control.inner_law; the plant's law, kernels.friction).

    urdf: take b and c from the controller's URDF ``<dynamics damping friction>``;
    viscous [N m s/rad | N s/m], coulomb [N m | N]: added to them (one value or nv);
    velocity [rad/s | m/s]: v_eps of the tanh (the plant's default too; a smaller one is
    a steeper explicit law: measured worse on the xArm7 and Tiago wipes); scale [-]: the
    fraction compensated.
    """

    urdf: bool = True
    viscous: tuple[float, ...] | float = 0.0
    coulomb: tuple[float, ...] | float = 0.0
    velocity: float = 0.01
    scale: float = 1.0


@dataclass(frozen=True)
class PostureConfig:
    """Null-space posture torque tau_0 = kp (q_p - q) - kd v + nle, projected by N^T.

    kp [N m/rad] and kd [N m s/rad]: one value or one per joint (nv); q: the posture
    (nq values) or None for the start configuration q0. Used only when nv > m.
    """

    kp: tuple[float, ...] | float = 10.0
    kd: tuple[float, ...] | float = 2.0
    q: tuple[float, ...] | str | None = None


@dataclass(frozen=True)
class SingularityConfig:
    """Damped inverse of Lambda^-1 = J M^-1 J^T near singularities.

    When cond(Lambda^-1) > cond_max, Lambda = U diag(s / (s^2 + rho^2)) U^T with
    rho^2 = damping * s_max^2 (relative damping [-]); every such step is counted.
    """

    cond_max: Any = "auto"  # number, or "auto": 1e6 x cond(diag Lambda^-1 at q0)
    damping: float = 1e-4


@dataclass(frozen=True)
class MetricsConfig:
    """Metric windows: errors are reported over [window_start, window_end] [s]."""

    window_start: float = 0.5
    window_end: float = math.inf


@dataclass(frozen=True)
class Experiment:
    """A whole run, as loaded from one TOML file."""

    name: str
    description: str
    source: Path | None
    simulation: SimulationConfig
    robot: RobotConfig
    task: TaskConfig
    contact: ContactConfig
    controller: ControllerConfig
    sensor: SensorConfig
    metrics: MetricsConfig
    raw: Mapping[str, Any] = field(default_factory=dict, repr=False)
    plant: PlantConfig | None = None  # None: the plant is the controller's model, ideal
    admittance: AdmittanceConfig | None = None  # set exactly when controller.mode = "admittance"

    @property
    def force_axes(self) -> tuple[AxisConfig, ...]:
        """The force-controlled axes, in task order."""
        return tuple(a for a in self.task.axes if a.is_force)

    @property
    def reference_setup(self) -> ReferenceSetup:
        """What the contact reference of every controller kind is built from."""
        return reference_setup(self.task, self.simulation, self.contact, self.admittance)

    def with_changes(self, **sections: Any) -> Experiment:
        """A copy with whole sections replaced (``dataclasses.replace``).

        The controller kind's options are resolved again for the new sections (their
        defaults may depend on the control period, the force axes or the duration).
        """
        exp = replace(self, **sections)
        c = exp.controller
        resolved = controllers.resolve_options(c.kind, c.options, exp.reference_setup)
        return replace(exp, controller=replace(c, resolved=resolved))


# ---------------------------------------------------------------------------- loading
#: the largest config file read [bytes]; the shipped ones are a few kB
MAX_CONFIG_BYTES = 4 * 2**20
#: arrays and inline tables nested deeper than this are refused before tomllib parses them
MAX_NESTING = 32
#: simulation.max_steps when not given: plant steps a run may take (duration / dt)
DEFAULT_MAX_STEPS = 20_000_000


def load(path: str | Path) -> Experiment:
    """Read and validate a TOML experiment file.

    The file must be a regular file of at most :data:`MAX_CONFIG_BYTES`, UTF-8 text
    (a decode error names the byte offset, line and column) with arrays and tables
    nested at most :data:`MAX_NESTING` deep; anything else is a :class:`ConfigError`.
    """
    path = Path(path)
    raw = read_toml(path)
    try:
        return from_dict(raw, source=path)
    except ConfigError as e:
        if e.source is None:
            raise ConfigError(e.path, e.message, source=str(path)) from None
        raise
    except ArithmeticError as e:  # a check computed with values beyond the float range
        raise ConfigError("", f"a value is beyond the float range ({type(e).__name__}: "
                          f"{e}); use values of a physically sensible size",
                          source=str(path)) from None


def read_toml(path: Path) -> dict[str, Any]:
    """The parsed TOML document of a config file, with every input check of :func:`load`."""
    from .safe import InputFileError, decode_utf8, read_input

    try:
        data = read_input(path, MAX_CONFIG_BYTES, "config file")
    except InputFileError as e:
        if e.problem.startswith("file not found"):
            here = path.parent if path.parent.is_dir() else Path(".")
            found = sorted(p.name for p in here.glob("*.toml"))[:20]
            listing = f"; .toml files in {here}: {', '.join(found)}" if found else ""
            raise ConfigError("", f"config file not found{listing}", source=str(path)) from None
        raise ConfigError("", e.problem, source=str(path)) from None
    try:
        text = decode_utf8(data, "the config file")
    except UnicodeError as e:
        raise ConfigError("", str(e), source=str(path)) from None
    return parse_toml(text, str(path))


def parse_toml(text: str, source: str | None = None) -> dict[str, Any]:
    """``tomllib.loads(text)`` within the nesting limit; every failure a ConfigError."""
    depth = toml_nesting(text)
    if depth > MAX_NESTING:
        raise ConfigError("", f"arrays or tables nested {depth} deep; at most {MAX_NESTING} "
                          "levels are allowed", source=source)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError("", f"not valid TOML ({e})", source=source) from None
    except (ValueError, RecursionError, MemoryError) as e:  # e.g. a 5000-digit integer
        raise ConfigError("", f"not a usable TOML document ({type(e).__name__}: {e})",
                          source=source) from None
    depth = _depth(raw)
    if depth > MAX_NESTING:
        raise ConfigError("", f"tables nested {depth} deep (dotted keys); at most "
                          f"{MAX_NESTING} levels are allowed", source=source)
    return raw


def toml_nesting(text: str) -> int:
    """The deepest nesting of ``[`` and ``{`` in TOML text (strings and comments skipped).

    A scan, not a parser: on malformed text it may over- or under-count, which only
    changes which of the two errors (too deep, or invalid TOML) is reported.
    """
    depth = deepest = 0
    i, n = 0, len(text)
    find = text.find
    while i < n:
        c = text[i]
        if c in "[{":
            depth += 1
            if depth > deepest:
                deepest = depth
                if deepest > MAX_NESTING:
                    return deepest
        elif c in "]}":
            depth = max(depth - 1, 0)
        elif c == "#":
            j = find("\n", i)
            i = n if j < 0 else j
            continue
        elif c == "'" or c == '"':
            q3 = c * 3
            if text.startswith(q3, i):
                j = find(q3, i + 3) if c == "'" else _basic_end(text, i + 3, q3)
                if j < 0:
                    return deepest
                i = j + 3
                while i < n and text[i] == c:  # up to two quotes may end the content
                    i += 1
                continue
            j = find(c, i + 1) if c == "'" else _basic_end(text, i + 1, c)
            if j < 0:
                return deepest
            i = j + 1
            continue
        i += 1
    return deepest


def _basic_end(text: str, i: int, quote: str) -> int:
    """Index of the ``quote`` closing a basic string whose content starts at i (-1: none)."""
    while True:
        j = text.find(quote, i)
        if j < 0:
            return -1
        k = j
        while k > i and text[k - 1] == "\\":
            k -= 1
        if (j - k) % 2 == 0:  # an even number of backslashes: the quote is not escaped
            return j
        i = j + 1


def _depth(obj: Any) -> int:
    """Nesting depth of parsed TOML (tables and arrays), without recursion."""
    deepest = 0
    stack = [(obj, 1)]
    while stack:
        o, d = stack.pop()
        items: Any
        if isinstance(o, dict):
            items = o.values()
        elif isinstance(o, list):
            items = o
        else:
            continue
        deepest = max(deepest, d)
        if deepest > MAX_NESTING:
            return deepest
        stack.extend((x, d + 1) for x in items if isinstance(x, dict | list))
    return deepest


def from_dict(raw: Mapping[str, Any], source: Path | None = None,
              base_dir: Path | None = None) -> Experiment:
    """Validate a parsed TOML document.

    Relative paths (``robot.urdf``, ``robot.srdf``, ``robot.package_dirs``) resolve
    against ``base_dir`` if given, else the directory of ``source`` (the file the
    document came from), else the current directory.
    """
    check_keys(raw, TOP_KEYS, "", required=("robot", "task", "axes"))
    base = (Path(base_dir) if base_dir is not None else
            source.parent if source is not None else Path("."))
    name = as_str(raw.get("name", source.stem if source else "experiment"), "name")
    problem = file_name_problem(name)
    if problem is not None:
        how = "" if "name" in raw or source is None else \
            f" (taken from the file name {show(source.name)}; set name = \"...\")"
        raise ConfigError("name", f"got {show(name)}{how}: it names the run directory "
                          f"runs/<name> and {problem}; use letters, digits, '_', '-', '+' "
                          f"and '.', at most {NAME_CHARS} characters")
    description = as_str(raw.get("description", ""), "description")
    if len(description) > 10_000:
        raise ConfigError("description", f"got {len(description)} characters; at most "
                          "10000 are allowed")
    sim = _simulation(raw.get("simulation", {}))
    robot = _robot(raw["robot"], base)
    fat_default = parse_settings(raw.get("fat", {}), "fat")
    task = _task(raw["task"], raw["axes"], fat_default)
    contact = _contact(raw.get("contact", {}))
    controller = _controller(raw.get("controller", {}), len(task.axes))
    admittance = _admittance(raw, controller, task, sim)
    # the contact reference runs at the controller's period, or the admittance command's
    task = auto_contact(task, admittance.period if admittance is not None else sim.control_dt)
    # the kind's own [controller.<kind>] options, e.g. Jung's sigma bound, resolved once
    resolved = controllers.resolve_options(controller.kind, controller.options,
                                           reference_setup(task, sim, contact, admittance))
    controller = replace(controller, resolved=resolved)
    _check_delay_compensation(controller, sim.control_dt)
    sensor = _sensor(raw.get("sensor", {}), sim.control_dt)
    metrics = _metrics(raw.get("metrics", {}), sim)
    plant = _plant(raw["plant"], base, sim.dt) if "plant" in raw else None
    if sim.forward_dynamics == "cholesky":
        why = cholesky_problem(sim, plant, controller)
        if why is not None:
            raise ConfigError("simulation.forward_dynamics",
                              f"got \"cholesky\", but {why}; use \"auto\" (Cholesky where "
                              "it applies, else pin.aba) or \"aba\"")
    if "sweep" in raw:  # checked here, used by ``fatimp sweep`` only (docs/sweeps.md)
        _sweep_table(raw["sweep"], "sweep")
    return Experiment(
        name=name, description=description, source=source, simulation=sim, robot=robot,
        task=task, contact=contact, controller=controller, sensor=sensor, metrics=metrics,
        raw=raw, plant=plant, admittance=admittance,
    )


def auto_contact(task: TaskConfig, control_dt: float) -> TaskConfig:
    """Fill the contact targets' ``"auto"`` b_d, k_d, k_f (docs/robots.md).

    With omega_c = ``contact.bandwidth`` or CONTACT_FRACTION / control_dt [1/s] the
    force-error rate of eq. (16) with the estimate k_e', (k_d + k_f k_e') / b_d:
    b_d = CONTACT_B_D CONTACT_REF_RATE / omega_c [N s/m] (if auto), k_f k_e' =
    omega_c b_d S / (S + 1) and k_d = omega_c b_d / (S + 1) with S = CONTACT_SPLIT (the
    paper's k_f k_e' / k_d). control_dt is the period the contact reference runs at (the
    admittance interface's command period).
    """
    axes = []
    for a in task.axes:
        c = a.contact
        if c is None or not c.auto:
            axes.append(a)
            continue
        wc = CONTACT_FRACTION / control_dt if c.bandwidth == "auto" else c.bandwidth
        b_d = CONTACT_B_D * (CONTACT_REF_RATE / wc) if "b_d" in c.auto else c.b_d
        k_d = wc * b_d / (CONTACT_SPLIT + 1.0) if "k_d" in c.auto else c.k_d
        k_f = (wc * b_d * CONTACT_SPLIT / (CONTACT_SPLIT + 1.0) / c.ke_estimate
               if "k_f" in c.auto else c.k_f)
        axes.append(replace(a, contact=replace(c, b_d=b_d, k_d=k_d, k_f=k_f)))
    return replace(task, axes=tuple(axes))


def reference_setup(task: TaskConfig, sim: SimulationConfig, contact: ContactConfig,
                    admittance: AdmittanceConfig | None = None) -> ReferenceSetup:
    """The force axes' part of the experiment that contact references are built from.

    The references' period is the controller's, or the command period 1 / rate of the
    admittance outer loop (``controller.mode = "admittance"``).
    """
    axes = []
    for a in task.axes:
        if not a.is_force:
            continue
        c = a.contact
        assert c is not None and a.desired_force is not None  # a force axis has both
        axes.append(ForceAxisSetup(a.name, c.b_d, c.k_d, c.k_f, c.xe_estimate, c.ke_estimate,
                                   a.desired_force, a.fat))
    period = admittance.period if admittance is not None else sim.control_dt
    return ReferenceSetup(tuple(axes), period, sim.duration, contact.threshold)


def run_time_estimate(sim: SimulationConfig, nv: int = 7) -> float:
    """A rough wall time [s] of a run on this project's reference machine.

    From docs/performance.md: a plant step costs about 6 + 1.8 nv us, a control step
    35 + 5.3 nv us and a logged sample 2 us (nv: joints). Only for messages.
    """
    n = sim.duration / sim.dt
    n_ctrl = sim.duration / sim.control_dt
    n_log = sim.duration / sim.log_dt
    return 1e-6 * (n * (6.0 + 1.8 * nv) + n_ctrl * (35.0 + 5.3 * nv) + 2.0 * n_log)


def human_time(seconds: float) -> str:
    """``3.2 s``, ``12 min``, ``5.1 h``, ``40 days``, ``1e+09 years`` (rough figures)."""
    if not math.isfinite(seconds):
        return "forever"
    for unit, size in (("years", 3.15e7), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= 2 * size:
            return f"{seconds / size:.2g} {unit}"
    return f"{seconds:.2g} s"


def _simulation(t: Any) -> SimulationConfig:
    p = "simulation"
    t = as_table(t, p)
    check_keys(t, ("duration", "dt", "control_dt", "log_dt", "joint_limit_margin",
                   "max_steps", "forward_dynamics"), p)
    d = SimulationConfig()
    duration = as_positive(t.get("duration", d.duration), join(p, "duration"))
    dt = as_positive(t.get("dt", d.dt), join(p, "dt"))
    if dt > duration:
        raise ConfigError(join(p, "dt"), f"got {dt}; must not exceed duration {duration}")
    max_steps = as_int(t.get("max_steps", d.max_steps), join(p, "max_steps"), min=1,
                       max=10**12)
    steps = duration / dt  # inf when it overflows
    if not steps <= max_steps + 0.5:
        est = run_time_estimate(SimulationConfig(duration, dt, dt, dt))
        raise ConfigError(join(p, "dt"), f"got {dt:g} s for a duration of {duration:g} s: "
                          f"{steps:.3g} plant steps, more than simulation.max_steps = "
                          f"{max_steps} (that run would take roughly {human_time(est)}); "
                          "raise dt, shorten the duration, or raise simulation.max_steps")
    cdt = as_positive(t.get("control_dt", dt), join(p, "control_dt"))
    if cdt > duration:
        raise ConfigError(join(p, "control_dt"), f"got {cdt}; must not exceed duration "
                          f"{duration}")
    ratio = cdt / dt
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise ConfigError(
            join(p, "control_dt"), f"got {cdt}; must be an integer multiple (>= 1) of dt = {dt}"
        )
    ldt = as_positive(t.get("log_dt", cdt), join(p, "log_dt"))
    if ldt > duration / 2:
        raise ConfigError(join(p, "log_dt"), f"got {ldt}; must be at most half the duration "
                          f"({duration / 2:g} s), so that the run logs at least 3 samples")
    lratio = ldt / dt
    if abs(lratio - round(lratio)) > 1e-6 or round(lratio) < 1:
        raise ConfigError(
            join(p, "log_dt"), f"got {ldt}; must be an integer multiple (>= 1) of dt = {dt}"
        )
    margin = as_nonneg(t.get("joint_limit_margin", d.joint_limit_margin),
                       join(p, "joint_limit_margin"))
    fd = as_str(t.get("forward_dynamics", d.forward_dynamics), join(p, "forward_dynamics"),
                FORWARD_DYNAMICS)
    return SimulationConfig(duration, dt, cdt, ldt, margin, max_steps, fd)


#: values of ``simulation.forward_dynamics``
FORWARD_DYNAMICS = ("auto", "aba", "cholesky")
#: the ``[plant]`` keys that make the plant's model differ from the controller's, with
#: their no-change values
PLANT_MODEL_KEYS: tuple[tuple[str, Any], ...] = (
    ("urdf", None), ("mass_scale", 1.0), ("inertia_scale", 1.0), ("mass_spread", 0.0),
    ("inertia_spread", 0.0), ("com_spread", 0.0), ("links", {}), ("armature", 0.0))


def cholesky_problem(sim: SimulationConfig, plant: PlantConfig | None,
                     controller: ControllerConfig) -> str | None:
    """Why the plant of this config cannot take its forward dynamics from the
    controller's ``computeAllTerms`` (a = M^-1 (tau - J^T f - nle) by the Cholesky of the
    controller's M: ``simulation.forward_dynamics = "cholesky"``), or None where it can.

    It can where: the controller runs every plant step (control_dt = dt: one
    ``computeAllTerms`` at (q_k, v_k) serves the controller and the plant); the run is
    :class:`~fatimp_nd.compiled.CompiledRun`'s loop (not the admittance interface's
    hybrid loop); the plant is Pinocchio's on the controller's model (no ``[plant]`` key
    that changes the model: another URDF, masses, inertias, CoMs, armature). The plant's
    joint friction and actuator dynamics do not stand in the way: they enter as torques
    (the friction's dt D(v) on M's diagonal, as with aba). What needs the built robot
    (the two models exactly equal) :func:`fatimp_nd.compiled.cholesky_problem` checks.
    """
    ratio = int(round(sim.control_dt / sim.dt))
    if ratio != 1:
        return (f"simulation.control_dt = {sim.control_dt:g} s is {ratio} plant steps "
                f"(dt = {sim.dt:g} s): the Cholesky path is taken only where the "
                "controller's computeAllTerms serves every plant step")
    if controller.mode == "admittance":
        return ("controller.mode = \"admittance\" runs the hybrid loop, whose plant "
                "integrates with pin.aba")
    if plant is not None:
        if plant.engine != "pinocchio":
            return f"plant.engine = \"{plant.engine}\": that engine integrates the plant"
        for key, same in PLANT_MODEL_KEYS:
            val = getattr(plant, key)
            if (any(x != same for x in val) if isinstance(val, tuple) else val != same):
                return (f"plant.{key} makes the plant's model differ from the "
                        "controller's (its M and nle are not the controller's)")
    return None


def _robot(t: Any, base: Path) -> RobotConfig:
    p = "robot"
    t = as_table(t, p)
    check_keys(t, ("urdf", "name", "gravity", "q0", "v0", "srdf", "lock_joints",
                   "check_meshes", "effort_limit", "q0_ik", "package_dirs", "armature"), p)
    if ("urdf" in t) == ("name" in t):
        raise ConfigError(p, "give exactly one of 'urdf' (a path) or 'name' (a shipped "
                             "robot such as finger2dof, or an example-robot-data robot)")
    urdf = None
    if "urdf" in t:
        rel = _path_str(t["urdf"], join(p, "urdf"))
        urdf = (base / rel).resolve() if not Path(rel).is_absolute() else Path(rel)
        problem = special_file_problem(urdf)
        if problem == "file not found":
            where = urdf.parent if urdf.parent.is_dir() else base
            found = sorted(x.name for x in where.glob("*.urdf"))[:20]
            listing = f"; URDF files in {where}: {', '.join(found)}" if found else \
                f"; no .urdf files in {where}"
            raise ConfigError(join(p, "urdf"), f"file not found: {show_path(urdf)}{listing}")
        if problem is not None:
            raise ConfigError(join(p, "urdf"), f"{show_path(urdf)}: {problem}")
    name = _path_str(t["name"], join(p, "name")) if "name" in t else None
    gravity = as_float_list(t.get("gravity", (0.0, 0.0, -9.81)), join(p, "gravity"), 3)
    q0: Any = None
    if "q0" in t:
        q0 = (as_str(t["q0"], join(p, "q0")) if isinstance(t["q0"], str)
              else as_float_list(t["q0"], join(p, "q0")))
    v0 = as_float_list(t["v0"], join(p, "v0")) if "v0" in t else None
    srdf = None
    if "srdf" in t:
        rel = _path_str(t["srdf"], join(p, "srdf"))
        srdf = (base / rel).resolve() if not Path(rel).is_absolute() else Path(rel)
        problem = special_file_problem(srdf)
        if problem is not None:
            raise ConfigError(join(p, "srdf"), f"{show_path(srdf)}: {problem}")
    lock = t.get("lock_joints", [])
    if not isinstance(lock, list):
        raise ConfigError(join(p, "lock_joints"),
                          f"expected an array of joint names, got {show(lock)}")
    lock = tuple(_path_str(x, join(join(p, "lock_joints"), i)) for i, x in enumerate(lock))
    if len(set(lock)) != len(lock):
        twice = next(x for x in lock if lock.count(x) > 1)
        raise ConfigError(join(p, "lock_joints"), f"joint {show(twice)} is listed twice")
    check_meshes = as_bool(t.get("check_meshes", True), join(p, "check_meshes"))
    effort = None
    if "effort_limit" in t:
        effort = as_float_list(t["effort_limit"], join(p, "effort_limit"))
        for i, x in enumerate(effort):
            as_positive(x, join(join(p, "effort_limit"), i))
    q0_ik: dict[str, Any] | None = None
    if "q0_ik" in t:
        ip = join(p, "q0_ik")
        it = as_table(t["q0_ik"], ip)
        check_keys(it, ("position", "rpy", "frame", "tolerance", "axes", "seeds"), ip,
                   required=("position",))
        q0_ik = {"position": as_float_list(it["position"], join(ip, "position"), 3)}
        if "rpy" in it:
            q0_ik["rpy"] = as_float_list(it["rpy"], join(ip, "rpy"), 3)
        if "frame" in it:
            q0_ik["frame"] = as_str(it["frame"], join(ip, "frame"))
        q0_ik["tolerance"] = as_positive(it.get("tolerance", 1e-6), join(ip, "tolerance"))
        if "axes" in it:  # which world coordinates of the target to meet
            ax = _axis_names(it["axes"], join(ip, "axes"))
            if any(a.startswith("r") for a in ax) and "rpy" not in it:
                raise ConfigError(join(ip, "axes"), "rotation axes need a target orientation: "
                                  "give robot.q0_ik.rpy")
            q0_ik["axes"] = tuple(ax)
        q0_ik["seeds"] = as_int(it.get("seeds", 20), join(ip, "seeds"), min=0, max=10_000)
    pdirs = t.get("package_dirs", [])
    if not isinstance(pdirs, list):
        raise ConfigError(join(p, "package_dirs"), f"expected an array of directories, got "
                          f"{show(pdirs)}")
    dirs = []
    for i, d in enumerate(pdirs):
        rel = _path_str(d, join(join(p, "package_dirs"), i))
        dd = (base / rel).resolve() if not Path(rel).is_absolute() else Path(rel)
        if not dd.is_dir():
            raise ConfigError(join(join(p, "package_dirs"), i),
                              f"not a directory: {show_path(dd)}")
        dirs.append(dd)
    armature = None
    if "armature" in t:
        armature = as_float_list(t["armature"], join(p, "armature"))
        for i, x in enumerate(armature):
            as_nonneg(x, join(join(p, "armature"), i))
    return RobotConfig(urdf, name, gravity, q0, v0, srdf, lock, check_meshes,  # type: ignore
                       effort, q0_ik, tuple(dirs), armature)


#: the longest file path or name string a config may give
MAX_PATH_CHARS = 4096


def _path_str(value: Any, path: str) -> str:
    """A string naming a file, directory, robot or joint: no control characters
    (NUL included), at most :data:`MAX_PATH_CHARS` characters.
    """
    s = as_str(value, path)
    if not s:
        raise ConfigError(path, "got an empty string")
    if len(s) > MAX_PATH_CHARS:
        raise ConfigError(path, f"got a string of {len(s)} characters; at most "
                          f"{MAX_PATH_CHARS} are allowed")
    if escape(s) != s:
        raise ConfigError(path, f"got {show(s)}: holds a control character (NUL, newline, "
                          "escape...), which no file or joint name may")
    return s


def _free_space(t: Any, p: str, default: FreeSpaceGains) -> FreeSpaceGains:
    t = as_table(t, p)
    check_keys(t, ("m_d", "b_d", "k_d", "k_f"), p)
    def gain(k):
        v = t.get(k, getattr(default, k))
        return "auto" if v == "auto" else as_positive(v, join(p, k))

    g = FreeSpaceGains(
        m_d=as_positive(t.get("m_d", default.m_d), join(p, "m_d")),
        b_d=gain("b_d"),
        k_d=gain("k_d"),
        k_f=as_nonneg(t.get("k_f", default.k_f), join(p, "k_f")),
    )
    if g.b_d == "auto" and g.k_d != "auto":  # critically damped on the given stiffness
        g = replace(g, b_d=2.0 * math.sqrt(g.m_d * g.k_d))
    elif g.k_d == "auto" and g.b_d != "auto":
        g = replace(g, k_d=g.b_d * g.b_d / (4.0 * g.m_d))
    if g.b_d == "auto":  # both: build.py, from the inner bandwidth
        return g
    if g.b_d * g.b_d < 4.0 * g.m_d * g.k_d:  # products: inf, never an OverflowError
        raise ConfigError(
            join(p, "b_d"),
            f"got {g.b_d:g}: b_d^2 = {g.b_d * g.b_d:g} < 4 m_d k_d = {4 * g.m_d * g.k_d:g}: "
            f"eq. (33) needs real lambda, gamma; use b_d >= {2 * math.sqrt(g.m_d * g.k_d):g} N s/m "
            "(critically damped or more)",
        )
    return g



def _axis_names(value: Any, path: str) -> list[str]:
    """A non-empty array of distinct task-axis names from :data:`AXES` (``task.axes``,
    ``robot.q0_ik.axes``).
    """
    if not isinstance(value, list) or not value:
        raise ConfigError(path, f"expected a non-empty array of axis names from "
                          f"{', '.join(AXES)}; got {show(value)}")
    for i, a in enumerate(value):
        as_str(a, join(path, i), AXES)
    if len(set(value)) != len(value):
        raise ConfigError(path, f"an axis repeats: {show(value)}")
    return value

def _task(t: Any, axes_t: Any, fat_default: FatSettings) -> TaskConfig:
    p = "task"
    t = as_table(t, p)
    check_keys(t, ("frame", "axes", "rotation_rpy", "reference_rpy", "free_space",
                   "relative_to_start"), p, required=("frame", "axes"))
    frame = as_str(t["frame"], join(p, "frame"))
    names = _axis_names(t["axes"], join(p, "axes"))
    rpy = as_float_list(t.get("rotation_rpy", (0.0, 0.0, 0.0)), join(p, "rotation_rpy"), 3)
    fs_default = _free_space(t.get("free_space", {}), join(p, "free_space"), FreeSpaceGains())
    axes_t = as_table(axes_t, "axes")
    check_keys(axes_t, names, "axes")
    axes = tuple(_axis(a, axes_t.get(a, {}), fs_default, fat_default) for a in names)
    ref = (as_float_list(t["reference_rpy"], join(p, "reference_rpy"), 3)
           if "reference_rpy" in t else None)
    rel = as_bool(t.get("relative_to_start", False), join(p, "relative_to_start"))
    return TaskConfig(frame=frame, axes=axes, rotation_rpy=rpy,  # type: ignore[arg-type]
                      reference_rpy=ref, relative_to_start=rel)  # type: ignore[arg-type]


def _axis(name: str, t: Any, fs_default: FreeSpaceGains, fat_default: FatSettings) -> AxisConfig:
    p = f"axes.{name}"
    t = as_table(t, p)
    check_keys(t, ("control", "desired_position", "desired_force", "free_space", "contact",
                   "environment", "fat"), p)
    control = as_str(t.get("control", "position"), join(p, "control"), CONTROL_MODES)
    if control == "force" and name.startswith("r"):
        raise ConfigError(join(p, "control"), f"axis '{name}' is rotational: force (torque) "
                          "control about a rotation axis is not supported; use 'position'")
    xd = (profile_from_config(t["desired_position"], join(p, "desired_position"))
          if "desired_position" in t else None)
    fs = _free_space(t.get("free_space", {}), join(p, "free_space"), fs_default)
    if control == "position":
        for k in ("desired_force", "contact", "environment", "fat"):
            if k in t:
                raise ConfigError(join(p, k), f"only force-controlled axes take '{k}'; "
                                  f"set {p}.control = \"force\" or remove it")
        return AxisConfig(name, control, xd, fs)
    for k in ("desired_force", "contact", "environment"):
        if k not in t:
            raise ConfigError(join(p, k), "missing: a force-controlled axis needs "
                              "desired_force, contact and environment")
    fd = profile_from_config(t["desired_force"], join(p, "desired_force"))
    ct = as_table(t["contact"], join(p, "contact"))
    cp = join(p, "contact")
    check_keys(ct, ("b_d", "k_d", "k_f", "xe_estimate", "ke_estimate", "bandwidth"), cp,
               required=("xe_estimate", "ke_estimate"))
    # "auto" gains are NaN here and named in ContactGains.auto; auto_contact (called by
    # from_dict right after _task) replaces them, so a loaded config holds numbers only
    given: dict[str, float] = {}
    auto: list[str] = []
    for k, check in (("b_d", as_positive), ("k_d", as_positive), ("k_f", as_nonneg),
                     ("bandwidth", as_positive)):
        v = ct.get(k, "auto")
        if isinstance(v, str) and v == "auto":
            auto.append(k)
            given[k] = math.nan
        else:
            given[k] = check(v, join(cp, k))
    contact = ContactGains(
        b_d=given["b_d"], k_d=given["k_d"], k_f=given["k_f"],
        xe_estimate=as_float(ct["xe_estimate"], join(cp, "xe_estimate")),
        ke_estimate=as_positive(ct["ke_estimate"], join(cp, "ke_estimate")),
        auto=tuple(k for k in ("b_d", "k_d", "k_f") if k in auto),
        bandwidth="auto" if "bandwidth" in auto else given["bandwidth"],
    )
    et = as_table(t["environment"], join(p, "environment"))
    ep = join(p, "environment")
    check_keys(et, ("position", "stiffness", "damping", "hunt_crossley",
                    "hunt_crossley_exponent", "friction", "friction_velocity",
                    "viscous_friction"), ep, required=("position", "stiffness"))
    stiff = profile_from_config(et["stiffness"], join(ep, "stiffness"))
    if isinstance(stiff, Constant) and not stiff.value(0.0) > 0:
        raise ConfigError(join(ep, "stiffness"), f"got {stiff.value(0.0)}; expected a "
                          "stiffness > 0 N/m")
    surface = SurfaceConfig(
        position=profile_from_config(et["position"], join(ep, "position")),
        stiffness=stiff,
        damping=as_nonneg(et.get("damping", 0.0), join(ep, "damping")),
        hunt_crossley=as_nonneg(et.get("hunt_crossley", 0.0), join(ep, "hunt_crossley")),
        hunt_crossley_exponent=as_positive(et.get("hunt_crossley_exponent", 1.0),
                                           join(ep, "hunt_crossley_exponent")),
        friction=as_nonneg(et.get("friction", 0.0), join(ep, "friction")),
        friction_velocity=as_positive(et.get("friction_velocity", 1e-3),
                                      join(ep, "friction_velocity")),
        viscous_friction=as_nonneg(et.get("viscous_friction", 0.0),
                                   join(ep, "viscous_friction")),
    )
    if surface.damping > 0.0 and surface.hunt_crossley > 0.0:
        raise ConfigError(join(ep, "hunt_crossley"), "give either 'damping' (Kelvin-Voigt) or "
                          "'hunt_crossley', not both")
    fat = parse_settings(t["fat"], join(p, "fat"), fat_default) if "fat" in t else fat_default
    return AxisConfig(name, control, xd, fs, fd, contact, surface, fat)


def _contact(t: Any) -> ContactConfig:
    p = "contact"
    t = as_table(t, p)
    check_keys(t, ("detection", "time", "threshold", "blend_time"), p)
    d = ContactConfig()
    return ContactConfig(
        detection=as_str(t.get("detection", d.detection), join(p, "detection"),
                         ("scheduled", "threshold")),
        time=as_nonneg(t.get("time", d.time), join(p, "time")),
        threshold=as_positive(t.get("threshold", d.threshold), join(p, "threshold")),
        blend_time=("auto" if t.get("blend_time", d.blend_time) == "auto" else
                    as_nonneg(t["blend_time"], join(p, "blend_time"))),
    )


def _gain_vector(v: Any, p: str, m: int, allow_auto: bool) -> Any:
    if allow_auto and v == "auto":
        return "auto"
    if isinstance(v, list):
        vals = as_float_list(v, p, m)
        for i, x in enumerate(vals):
            as_nonneg(x, join(p, i))
        return vals
    what = "a number >= 0, an array with one per task axis" + (", or \"auto\"" if allow_auto
                                                              else "")
    if isinstance(v, str) or isinstance(v, bool) or not isinstance(v, int | float):
        raise ConfigError(p, f"got {show(v)}; expected {what}")
    return as_nonneg(v, p)


def _lambda_min(v: Any, p: str, m: int) -> Any:
    """``controller.lambda_min``: a number > 0 [kg], one > 0 per task axis, or ``"auto"``."""
    if isinstance(v, str):
        if v != "auto":
            raise ConfigError(p, f"got {show(v)}; expected a number > 0, an array with one "
                              "per task axis, or \"auto\"")
        return v
    if isinstance(v, list):
        vals = as_float_list(v, p, m)
        for i, x in enumerate(vals):
            as_positive(x, join(p, i))
        return vals
    return as_positive(v, p)


def _controller(t: Any, m: int) -> ControllerConfig:
    p = "controller"
    t = as_table(t, p)
    kinds = controllers.KINDS
    kind = as_str(t.get("kind", "fat"), join(p, "kind"), kinds)
    allowed = ["kind", "mode", "K", "bandwidth", "K1", "K2", "K3", "delta_z", "loop_gain",
               "lambda_min", "auto_bounds", "auto_margin", "auto_radius", "xddot_r",
               "force_derivative_cutoff",
               "force_feedforward", "integral", "integral_limit", "integral_contact", "posture",
               "singularity", "delay_compensation", "friction_compensation",
               "encoder_feedforward", *kinds]
    check_keys(t, allowed, p)
    d = ControllerConfig()
    for k in kinds:
        if k in t and k != kind:
            raise ConfigError(join(p, k), f"options for '{k}' given but controller.kind is "
                              f"'{kind}'")
    options = as_table(t.get(kind, {}), join(p, kind))
    dc_delay, dc_model, dc_cutoff, dc_curv = _delay_compensation(t.get("delay_compensation", 0.0),
                                             join(p, "delay_compensation"))
    ff_mode = as_str(t.get("force_feedforward", d.force_feedforward),
                     join(p, "force_feedforward"), ("measured", "desired", "none"))
    enc_k, enc_fc = _encoder_feedforward(t.get("encoder_feedforward"),
                                         join(p, "encoder_feedforward"), ff_mode)
    cc = ControllerConfig(
        kind=kind,
        mode=as_str(t.get("mode", d.mode), join(p, "mode"),
                    ("model_based", "robust", "admittance")),
        K=_gain_vector(t.get("K", d.K), join(p, "K"), m, True),
        bandwidth=("auto" if t.get("bandwidth", "auto") == "auto" else
                   as_positive(t["bandwidth"], join(p, "bandwidth"))),
        K1=_gain_vector(t.get("K1", d.K1), join(p, "K1"), m, True),
        K2=_gain_vector(t.get("K2", d.K2), join(p, "K2"), m, True),
        K3=_gain_vector(t.get("K3", d.K3), join(p, "K3"), m, True),
        delta_z=_number_or(t.get("delta_z", d.delta_z), join(p, "delta_z"), "sampled"),
        loop_gain=as_float(t.get("loop_gain", d.loop_gain), join(p, "loop_gain"), min=0.0,
                           min_open=True, max=2.0, max_open=True),
        lambda_min=_lambda_min(t.get("lambda_min", d.lambda_min), join(p, "lambda_min"), m),
        auto_bounds=as_str(t.get("auto_bounds", d.auto_bounds), join(p, "auto_bounds"),
                           ("norm", "per_axis")),
        auto_margin=as_float(t.get("auto_margin", d.auto_margin), join(p, "auto_margin"),
                             min=1.0),
        auto_radius=as_positive(t.get("auto_radius", d.auto_radius), join(p, "auto_radius")),
        xddot_r=as_str(t.get("xddot_r", d.xddot_r), join(p, "xddot_r"),
                       ("filtered", "model", "partial", "zero")),
        force_derivative_cutoff=as_positive(
            t.get("force_derivative_cutoff", d.force_derivative_cutoff),
            join(p, "force_derivative_cutoff")),
        force_feedforward=ff_mode,
        integral=as_nonneg(t.get("integral", d.integral), join(p, "integral")),
        integral_limit=_gain_vector(t.get("integral_limit", d.integral_limit),
                                    join(p, "integral_limit"), m, False),
        integral_contact=as_str(t.get("integral_contact", d.integral_contact),
                                join(p, "integral_contact"), ("hold", "reset")),
        delay_compensation=dc_delay,
        delay_model=dc_model,
        delay_cutoff=dc_cutoff,
        delay_curvature=dc_curv,
        friction_compensation=_friction_compensation(t.get("friction_compensation", "none"),
                                                     join(p, "friction_compensation")),
        encoder_stiffness=enc_k,
        encoder_cutoff=enc_fc,
        options=dict(options),
        posture=_posture(t.get("posture", {}), join(p, "posture")),
        singularity=_singularity(t.get("singularity", {}), join(p, "singularity")),
    )
    if cc.friction_compensation is not None and cc.mode != "model_based":
        raise ConfigError(join(p, "friction_compensation"), "compensates the joint friction "
                          "in the model-based inner law; controller.mode = "
                          f"\"{cc.mode}\" has no model (set it to \"none\")")
    return cc


def _encoder_feedforward(v: Any, p: str, ff_mode: str) -> tuple[float, float]:
    """``controller.encoder_feedforward``: a table ``{stiffness = k_c [N/m], cutoff = Hz}``
    (k_c >= 0, 0 = off; cutoff > 0), only with ``force_feedforward = "desired"``;
    (k_c, cutoff) or (0, 0) when absent.
    """
    if v is None:
        return 0.0, 0.0
    t = as_table(v, p)
    check_keys(t, ("stiffness", "cutoff"), p, required=("stiffness", "cutoff"))
    k = as_nonneg(t["stiffness"], join(p, "stiffness"))
    fc = as_positive(t["cutoff"], join(p, "cutoff"))
    if k > 0.0 and ff_mode != "desired":
        raise ConfigError(p, f"needs controller.force_feedforward = \"desired\" (got "
                          f"\"{ff_mode}\"): it adds the contact force's fast part to F_e = s f_d")
    return k, fc


#: the longest sensor-delay compensation, in control periods (its ring: nf x (this + 1))
DELAY_COMPENSATION_MAX_STEPS = 1000


DELAY_MODELS = ("extrapolate", "fat", "stiffness")


def _delay_compensation(v: Any, p: str) -> tuple[float, str, float, float]:
    """``controller.delay_compensation``: tau_c [s] (a number >= 0, 0 = off) or a table
    ``{delay = tau_c, model = "extrapolate" | "fat" | "stiffness", cutoff = Hz,
    curvature = Hz}``; (tau_c, model, cutoff, curvature).
    """
    d = ControllerConfig()
    model, cutoff, curv = d.delay_model, d.delay_cutoff, d.delay_curvature
    if isinstance(v, Mapping):
        check_keys(v, ("delay", "model", "cutoff", "curvature"), p, required=("delay",))
        model = as_str(v.get("model", model), join(p, "model"), DELAY_MODELS)
        cutoff = as_positive(v.get("cutoff", cutoff), join(p, "cutoff"))
        curv = as_nonneg(v.get("curvature", curv), join(p, "curvature"))
        if curv > 0.0 and model != "extrapolate":
            raise ConfigError(join(p, "curvature"), f"got {curv:g} Hz with model = "
                              f"\"{model}\": the curvature term extrapolates the surface "
                              "signal u of the \"extrapolate\" model only")
        v, p = v["delay"], join(p, "delay")
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ConfigError(p, f"got {show(v)}; expected the compensated sensor delay tau_c "
                          "[s], a number >= 0 (0: off), or a table {delay = tau_c, model = "
                          "\"extrapolate\" | \"fat\" | \"stiffness\", cutoff = Hz}")
    return as_nonneg(v, p), model, cutoff, curv


def _check_delay_compensation(cc: ControllerConfig, control_dt: float) -> None:
    """tau_c a whole number (>= 1, <= the maximum) of control periods; FAT only."""
    tau = cc.delay_compensation
    if tau == 0.0:
        return
    p = "controller.delay_compensation"
    if cc.kind != "fat" or cc.mode == "admittance":
        what = (f"controller.kind = \"{cc.kind}\"" if cc.kind != "fat"
                else "controller.mode = \"admittance\"")
        raise ConfigError(p, f"given with {what}: the compensation predicts the force with "
                          "the FAT reference's estimates (k_e', x_e', its weights) inside the "
                          "torque law, so it applies to controller.kind = \"fat\" in the "
                          "model_based and robust modes only")
    n = tau / control_dt
    k = int(round(n))
    if k < 1 or abs(n - k) > 1e-6 * max(1.0, n):
        near = max(k, 1)
        raise ConfigError(p, f"got {tau:g} s = {n:.4g} control periods ({control_dt:g} s): "
                          "the ring buffer counts whole periods; use "
                          f"{near * control_dt:g} ({near} period{'s' if near > 1 else ''})")
    if k > DELAY_COMPENSATION_MAX_STEPS:
        kmax = DELAY_COMPENSATION_MAX_STEPS
        raise ConfigError(p, f"got {tau:g} s = {k} control periods: the buffer is limited to "
                          f"{kmax} ({kmax * control_dt:g} s); over a longer window the "
                          "model's error, not the sensor, sets the force estimate")


def _admittance(raw: Mapping[str, Any], controller: ControllerConfig, task: TaskConfig,
                sim: SimulationConfig) -> AdmittanceConfig | None:
    """The ``[admittance]`` table: required for, and only allowed with, the admittance mode."""
    if controller.mode != "admittance":
        if "admittance" in raw:
            raise ConfigError("admittance", f"given but controller.mode is "
                              f"'{controller.mode}'; the table configures the admittance "
                              "interface (controller.mode = \"admittance\")")
        return None
    cfg = parse_admittance(raw.get("admittance", {}), sim.control_dt)
    check_free_space(task.axes, cfg)
    return cfg


def _number_or(v: Any, p: str, word: str) -> float | str:
    """A number > 0, or the string ``word``."""
    if isinstance(v, str):
        if v != word:
            raise ConfigError(p, f"got {show(v)}; expected a number > 0 or {show(word)}")
        return v
    return as_positive(v, p)


def _per_joint(v: Any, p: str) -> tuple[float, ...] | float:
    if isinstance(v, list):
        vals = as_float_list(v, p)
        for i, x in enumerate(vals):
            as_nonneg(x, join(p, i))
        return vals
    return as_nonneg(v, p)


def _friction_compensation(v: Any, p: str) -> FrictionCompensation | None:
    """``controller.friction_compensation``: "none", "urdf" or a table {urdf = bool,
    viscous, coulomb (one value or nv, >= 0), velocity > 0, scale in (0, 1.5]}.
    """
    if isinstance(v, str):
        as_str(v, p, ("none", "urdf"))
        return None if v == "none" else FrictionCompensation()
    if not isinstance(v, Mapping):
        raise ConfigError(p, f"got {show(v)}; expected \"none\", \"urdf\" or a table "
                          "{urdf = true, viscous = N m s/rad, coulomb = N m, velocity = "
                          "rad/s, scale = fraction}")
    check_keys(v, ("urdf", "viscous", "coulomb", "velocity", "scale"), p)
    d = FrictionCompensation()
    urdf = v.get("urdf", d.urdf)
    if not isinstance(urdf, bool):
        raise ConfigError(join(p, "urdf"), f"got {show(urdf)}; expected true or false")
    return FrictionCompensation(
        urdf=urdf,
        viscous=_per_joint(v.get("viscous", d.viscous), join(p, "viscous")),
        coulomb=_per_joint(v.get("coulomb", d.coulomb), join(p, "coulomb")),
        velocity=as_positive(v.get("velocity", d.velocity), join(p, "velocity")),
        scale=as_float(v.get("scale", d.scale), join(p, "scale"), min=0.0, min_open=True,
                       max=1.5))


def _posture(t: Any, p: str) -> PostureConfig:
    t = as_table(t, p)
    check_keys(t, ("kp", "kd", "q"), p)
    d = PostureConfig()
    q: Any = None
    if "q" in t:
        q = (as_str(t["q"], join(p, "q")) if isinstance(t["q"], str)
             else as_float_list(t["q"], join(p, "q")))
    return PostureConfig(_per_joint(t.get("kp", d.kp), join(p, "kp")),
                         _per_joint(t.get("kd", d.kd), join(p, "kd")), q)


def _singularity(t: Any, p: str) -> SingularityConfig:
    t = as_table(t, p)
    check_keys(t, ("cond_max", "damping"), p)
    d = SingularityConfig()
    cm = t.get("cond_max", d.cond_max)
    return SingularityConfig(
        cond_max="auto" if cm == "auto" else as_float(cm, join(p, "cond_max"), min=1.0,
                                                      min_open=True),
        damping=as_positive(t.get("damping", d.damping), join(p, "damping")),
    )


SENSOR_KEYS = ("preset", "noise_std", "bias", "cutoff", "order", "seed", "delay", "drift",
               "resolution", "range", "rate")


def _sensor(t: Any, control_dt: float) -> SensorConfig:
    p = "sensor"
    t = as_table(t, p)
    check_keys(t, SENSOR_KEYS, p)
    preset: Mapping[str, Any] = {}
    name = ""
    if "preset" in t:
        name = as_str(t["preset"], join(p, "preset"), sorted(PRESETS))
        preset = PRESETS[name]
    v = {**preset, **t}  # the table's own keys override the preset's
    d = SensorConfig()
    rng = v.get("range", d.range)
    cfg = SensorConfig(
        noise_std=as_nonneg(v.get("noise_std", 0.0), join(p, "noise_std")),
        bias=as_float(v.get("bias", 0.0), join(p, "bias")),
        cutoff=as_nonneg(v.get("cutoff", 0.0), join(p, "cutoff")),
        seed=as_int(v.get("seed", 0), join(p, "seed"), min=0, max=2**64 - 1),
        order=as_int(v.get("order", 1), join(p, "order"), min=1, max=2),
        delay=as_nonneg(v.get("delay", 0.0), join(p, "delay")),
        drift=as_float(v.get("drift", 0.0), join(p, "drift")),
        resolution=as_nonneg(v.get("resolution", 0.0), join(p, "resolution")),
        range=rng if rng == math.inf else as_positive(rng, join(p, "range")),
        rate=as_nonneg(v.get("rate", 0.0), join(p, "rate")),
        preset=name,
    )
    if 0.0 < cfg.delay < 0.5 * control_dt:
        raise ConfigError(join(p, "delay"), f"got {cfg.delay:g} s: below half a control "
                          f"period ({control_dt:g} s), it would round to no delay; the "
                          "delay is counted in whole control periods")
    return cfg


def _plant(t: Any, base: Path, dt: float) -> PlantConfig:
    p = "plant"
    t = as_table(t, p)
    keys = ("urdf", "mass_scale", "inertia_scale", "mass_spread", "inertia_spread",
            "com_spread", "seed", "links", "armature", "viscous_friction",
            "coulomb_friction", "friction_velocity", "urdf_dynamics", "torque_delay",
            "actuator_time_constant", "engine", "mujoco")
    check_keys(t, keys, p)
    engine = as_str(t.get("engine", "pinocchio"), join(p, "engine"), ENGINES)
    d = PlantConfig()
    urdf = None
    if "urdf" in t:
        rel = _path_str(t["urdf"], join(p, "urdf"))
        urdf = (base / rel).resolve() if not Path(rel).is_absolute() else Path(rel)
        problem = special_file_problem(urdf)
        if problem is not None:
            raise ConfigError(join(p, "urdf"), f"{show_path(urdf)}: {problem}")
    links: dict[str, LinkPerturbation] = {}
    lt = as_table(t.get("links", {}), join(p, "links"))
    for name, sub in lt.items():
        lp = join(join(p, "links"), name)
        sub = as_table(sub, lp)
        check_keys(sub, ("mass_scale", "inertia_scale", "com_offset"), lp)
        links[name] = LinkPerturbation(
            mass_scale=as_positive(sub.get("mass_scale", 1.0), join(lp, "mass_scale")),
            inertia_scale=as_positive(sub.get("inertia_scale", 1.0), join(lp, "inertia_scale")),
            com_offset=as_float_list(sub.get("com_offset", [0.0, 0.0, 0.0]),  # type: ignore
                                     join(lp, "com_offset"), 3),
        )
    spread = {}
    for k in ("mass_spread", "inertia_spread"):
        spread[k] = as_float(t.get(k, 0.0), join(p, k), min=0.0, max=1.0, max_open=True)
    delay = as_nonneg(t.get("torque_delay", d.torque_delay), join(p, "torque_delay"))
    if 0.0 < delay < 0.5 * dt:
        raise ConfigError(join(p, "torque_delay"), f"got {delay:g} s: below half a plant "
                          f"step (dt = {dt:g} s), it would round to no delay; the delay is "
                          "counted in whole plant steps")
    return PlantConfig(
        urdf=urdf,
        mass_scale=as_positive(t.get("mass_scale", 1.0), join(p, "mass_scale")),
        inertia_scale=as_positive(t.get("inertia_scale", 1.0), join(p, "inertia_scale")),
        mass_spread=spread["mass_spread"],
        inertia_spread=spread["inertia_spread"],
        com_spread=as_nonneg(t.get("com_spread", 0.0), join(p, "com_spread")),
        seed=as_int(t.get("seed", 0), join(p, "seed"), min=0, max=2**64 - 1),
        links=links,
        armature=_per_joint(t.get("armature", 0.0), join(p, "armature")),
        viscous_friction=_per_joint(t.get("viscous_friction", 0.0),
                                          join(p, "viscous_friction")),
        coulomb_friction=_per_joint(t.get("coulomb_friction", 0.0),
                                          join(p, "coulomb_friction")),
        friction_velocity=as_positive(t.get("friction_velocity", d.friction_velocity),
                                      join(p, "friction_velocity")),
        urdf_dynamics=as_bool(t.get("urdf_dynamics", True), join(p, "urdf_dynamics")),
        torque_delay=delay,
        actuator_time_constant=as_nonneg(t.get("actuator_time_constant", 0.0),
                                         join(p, "actuator_time_constant")),
        engine=engine,
        mujoco=_mujoco(t["mujoco"] if "mujoco" in t else {}, engine),
    )


#: values of ``plant.engine``
ENGINES = ("pinocchio", "mujoco")
#: values of ``plant.mujoco.integrator``
MUJOCO_INTEGRATORS = ("euler", "implicitfast", "rk4")


def _mujoco(t: Any, engine: str) -> MujocoConfig | None:
    """``[plant.mujoco]`` (None with the Pinocchio engine, where the table is an error)."""
    p = "plant.mujoco"
    t = as_table(t, p)
    if engine != "mujoco":
        if t:
            raise ConfigError(p, "is read only with plant.engine = \"mujoco\" (the engine "
                              f"is \"{engine}\")")
        return None
    check_keys(t, ("impedance", "tool_radius", "friction_rate", "impratio", "integrator"), p)
    d = MujocoConfig()
    return MujocoConfig(
        impedance=as_float(t.get("impedance", d.impedance), join(p, "impedance"),
                           min=1e-4, max=0.9999),
        tool_radius=as_positive(t.get("tool_radius", d.tool_radius), join(p, "tool_radius")),
        friction_rate=as_positive(t.get("friction_rate", d.friction_rate),
                                  join(p, "friction_rate")),
        impratio=as_float(t.get("impratio", d.impratio), join(p, "impratio"), min=1.0),
        integrator=as_str(t.get("integrator", d.integrator), join(p, "integrator"),
                          MUJOCO_INTEGRATORS),
    )


def _metrics(t: Any, sim: SimulationConfig) -> MetricsConfig:
    p = "metrics"
    duration = sim.duration
    t = as_table(t, p)
    check_keys(t, ("window_start", "window_end"), p)
    ws = as_nonneg(t.get("window_start", min(0.5, duration / 2)), join(p, "window_start"))
    we = t.get("window_end", math.inf)
    if we != math.inf:
        we = as_positive(we, join(p, "window_end"))
        if we <= ws:
            raise ConfigError(join(p, "window_end"), f"got {we}; must exceed window_start {ws}")
    if ws >= duration:
        raise ConfigError(join(p, "window_start"),
                          f"got {ws}; must be below simulation.duration = {duration}")
    # the window must hold a logged sample, or every metric would be empty (null)
    l_every = max(int(round(sim.log_dt / sim.dt)), 1)
    t_last = (sim.n_steps // l_every) * l_every * sim.dt
    first = math.ceil(ws / sim.log_dt - 1e-9) * sim.log_dt
    if first > min(we, t_last) + 1e-12:
        raise ConfigError(join(p, "window_start"), f"the window [{ws:g}, {we:g}] s holds no "
                          f"logged sample (simulation.log_dt = {sim.log_dt:g} s, last sample "
                          f"at {t_last:g} s); widen the window or log more often")
    return MetricsConfig(ws, we)
