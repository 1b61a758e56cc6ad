"""The force sensor the controller reads: what it measures of the true contact force.

The true force f (m,) along the task axes [N] comes from the environment. The sensor
is called once per control period T_c (``control_dt``) and, per axis (the same model
on every axis), does this chain:

1. **Sampling** (``rate`` [Hz]): the sensor takes a new sample every
   ``every = max(1, round(1 / (rate T_c)))`` control periods and holds it in between
   (zero-order hold); ``rate = 0`` samples every period (``every = 1``). Its sample
   period is T_s = every T_c.
2. On a sample j (time t_j = j T_s): ``s = f + bias + drift t_j + sigma n_j`` with
   n_j ~ N(0, 1) (seeded), then **range saturation** ``s = clip(s, -range, range)``.
3. **Low-pass** of ``order`` 1 or 2 with -3 dB frequency ``cutoff`` f_c [Hz]:
   order 1 is y_j = y_{j-1} + alpha (s_j - y_{j-1}), alpha = 1 - exp(-2 pi f_c T_s)
   (the exact discretisation of the first-order lag 1 / (1 + s / w_c) for an input
   held over the sample, w_c = 2 pi f_c; its step response is 1 - (1 - alpha)^(j+1)).
   Order 2 is a critically damped pair of such stages in cascade, each with the
   stage frequency w_s = w_c / sqrt(sqrt(2) - 1) (= 1.554 w_c, so the pair is -3 dB at
   f_c): continuous 1 / (1 + s / w_s)^2, no overshoot; discrete step response
   1 - r^(j+1) (1 + (j+1)(1 - r)), r = exp(-w_s T_s). The filter starts settled at
   the first sample (no start-up transient).
4. **Quantisation** to ``resolution`` q [N]: y = q rint(y / q) (ties to even).
5. **Transport delay** (``delay`` [s]): the output reaches the controller
   k = round(delay / T_c) control periods later; before that it reads the first
   output (the sensor was at rest before t = 0).

Every stage is off by default; with the defaults the sensor returns the true force.
The chain is the kernel :func:`fatimp_nd.kernels.sensor.sensor_measure` (its one
source); :class:`ForceSensor` holds its settings and its state in a kernel workspace
(its own, or a run's once attached), no allocation per call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .exceptions import ArgumentError
from .own_workspace import IwSlot, OwnWorkspace

#: the -3 dB frequency of two identical first-order stages is this times theirs
_PAIR_3DB = math.sqrt(math.sqrt(2.0) - 1.0)


@dataclass(frozen=True)
class SensorConfig:
    """Force sensor model (``[sensor]``); see the module docstring for the chain.

    Attributes:
        noise_std: Gaussian noise standard deviation sigma [N], per sample.
        bias: constant offset [N].
        cutoff: low-pass -3 dB frequency [Hz]; 0 = no filter.
        seed: random seed (each run restarts from it).
        order: low-pass order, 1 or 2 (2: critically damped cascade).
        delay: transport delay [s], rounded to whole control periods.
        drift: bias drift [N/s]: the offset grows as bias + drift t.
        resolution: quantisation step [N]; 0 = none.
        range: saturation [N]: the output is clipped to [-range, range]; inf = none.
        rate: sampling rate [Hz]; 0 = every control period.
        preset: the ``[sensor] preset`` the defaults came from ("" = none).
    """

    noise_std: float = 0.0
    bias: float = 0.0
    cutoff: float = 0.0
    seed: int = 0
    order: int = 1
    delay: float = 0.0
    drift: float = 0.0
    resolution: float = 0.0
    range: float = math.inf
    rate: float = 0.0
    preset: str = ""


#: ``[sensor] preset`` tables: sensor models like real arm-mounted 6-axis F/T sensors.
#: Sources, value by value, in docs/configuration.md ("Sensor presets").
PRESETS: dict[str, dict[str, float]] = {
    # a 1 kHz 6-axis F/T sensor on an arm (ATI Axia80 rates and range, 0.1 N noise of
    # the Bota SensONE / Robotiq FT 300 class, 0.01 N output quantum)
    "ft_6axis_1khz": {"rate": 1000.0, "noise_std": 0.1, "resolution": 0.01,
                      "range": 500.0},
    # Robotiq FT 300(-S): 100 Hz data stream, 0.01 N quantum, 0.1 N noise, +-300 N
    "robotiq_ft300": {"rate": 100.0, "noise_std": 0.1, "resolution": 0.01,
                      "range": 300.0},
}


def sample_every(rate: float, control_dt: float) -> int:
    """Control periods per sensor sample: max(1, round(1 / (rate control_dt))); 1 if rate = 0."""
    if rate <= 0.0:
        return 1
    return max(1, int(round(1.0 / (rate * control_dt))))


def delay_steps(delay: float, dt: float) -> int:
    """A delay [s] in whole periods dt [s] (rounded to the nearest)."""
    return int(round(delay / dt))


class ForceSensor(OwnWorkspace):
    """The sensor chain of the module docstring for m axes, called every control period.

    Args:
        cfg: the sensor model.
        m: number of task axes.
        dt: the control period T_c [s] (the interval between :meth:`measure` calls).

    Deterministic for a given seed; :meth:`reset` restarts it exactly. The state lives
    in a run's workspace once attached, else in the sensor's own, built at the first
    :meth:`measure` or read of ``out`` (:class:`~fatimp_nd.own_workspace.OwnWorkspace`);
    until then in ``_pre``, the state the own workspace is built from.
    """

    _ATTACHED = frozenset({"_ws", "_f", "out", "_y1", "_y2", "_held", "_ring"})
    # the chain's integer state, in the workspace's iw (before any, in _pre's dict)
    _first = IwSlot("SENS_FIRST", bool)
    _calls = IwSlot("SENS_CALLS", int)  # control periods seen
    _samples = IwSlot("SENS_SAMPLES", int)  # samples taken
    _head = IwSlot("SENS_HEAD", int)  # ring slot of the newest output

    def __init__(self, cfg: SensorConfig, m: int, dt: float):
        if cfg.order not in (1, 2):
            raise ArgumentError(f"sensor order must be 1 or 2, got {cfg.order}")
        self.cfg = cfg
        self.m = m
        self.dt = dt
        self.rng = np.random.default_rng(cfg.seed)
        # every stage is decided here, once: the per-call code only branches on flags
        self.every = sample_every(cfg.rate, dt)
        self.sample_dt = self.every * dt  # T_s [s]
        self.k_delay = delay_steps(cfg.delay, dt)
        self.has_noise = cfg.noise_std > 0.0
        self.has_filter = cfg.cutoff > 0.0
        self.has_range = math.isfinite(cfg.range)
        self.has_quant = cfg.resolution > 0.0
        self.extended = (self.every > 1 or self.k_delay > 0 or cfg.drift != 0.0
                         or self.has_range or self.has_quant or cfg.order == 2)
        self.ideal = (cfg.noise_std == 0.0 and cfg.bias == 0.0 and cfg.cutoff == 0.0
                      and not self.extended)
        wc = 2.0 * math.pi * cfg.cutoff
        ws = wc / _PAIR_3DB if cfg.order == 2 else wc  # per-stage frequency [rad/s]
        self.alpha = 1.0 if cfg.cutoff == 0.0 else 1.0 - math.exp(-ws * self.sample_dt)
        self._noise = np.zeros((_NOISE_ROWS, m))  # standard normals, drawn ahead in chunks
        # the state before any workspace (out, y1, y2, held, ring; the iw slots): what the
        # own workspace is built from (reset keeps it at the start state)
        self._pre = (np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m),
                     np.zeros((self.k_delay + 1, m)), _initial_iw())
        self._iw = self._pre[5]
        self.reset()

    # ------------------------------------------------------------ kernels
    def pack(self, lay) -> None:
        """Declare the chain's constants, its present state and FTRUE, FMEAS (m) in a
        workspace layout (the kernel :func:`fatimp_nd.kernels.sensor.sensor_measure`).
        The noise buffer (NOISE) is the driver's: it draws the standard normals.
        """
        self._pack(lay, self._state())

    def _state(self) -> tuple:
        """The present state: the attached workspace's views, else ``_pre``."""
        if self._attached():
            return (self.out, self._y1, self._y2, self._held, self._ring, self._iw)
        return self._pre

    def _pack(self, lay, state: tuple) -> None:
        cfg, m = self.cfg, self.m
        out, y1, y2, held, ring, iw = state
        s = _slots()
        if lay.size("FTRUE") != m:
            lay.block("FTRUE", m)
        lay.set("SENS_IDEAL", int(self.ideal))
        lay.set("SENS_FIRST", int(iw[s.SENS_FIRST]))
        lay.set("SENS_NOISE", int(self.has_noise))
        lay.sc("SBIAS", cfg.bias)
        lay.sc("SSTD", cfg.noise_std)
        lay.sc("SALPHA", self.alpha)
        lay.block("FMEAS", out)
        lay.block("SY1", y1)
        lay.set("SENS_EXT", int(self.extended))
        lay.set("SENS_EVERY", self.every if self.extended else 1)
        lay.set("SENS_CALLS", int(iw[s.SENS_CALLS]))
        lay.set("SENS_SAMPLES", int(iw[s.SENS_SAMPLES]))
        lay.set("SENS_KDELAY", self.k_delay)
        lay.set("SENS_HEAD", int(iw[s.SENS_HEAD]))
        lay.set("SENS_ORDER2", int(cfg.order == 2))
        lay.set("SENS_FILT", int(self.has_filter))
        lay.set("SENS_RANGE", int(self.has_range))
        lay.set("SENS_QUANT", int(self.has_quant))
        lay.sc("SDRIFT", cfg.drift)
        lay.sc("SRANGE", cfg.range if self.has_range else 0.0)
        lay.sc("SRES", cfg.resolution)
        lay.sc("SDTS", self.sample_dt)
        lay.block("SY2", y2)
        lay.block("SHELD", held)
        lay.block("SRING", ring)

    def attach(self, ws) -> None:
        """The output ``out`` and the chain's state become views of ``ws``."""
        m = self.m
        self._ws = ws
        self._iw = ws.iw
        self._f = ws.view("FTRUE")
        self.out = ws.view("FMEAS")  # (m,) [N] what the controller reads
        self._y1 = ws.view("SY1")  # (m,) first filter stage
        self._y2 = ws.view("SY2")  # (m,) second stage (order 2)
        self._held = ws.view("SHELD")  # (m,) the last sample's output (before the delay)
        self._ring = ws.view("SRING", (self.k_delay + 1, m))  # (k + 1, m) delayed outputs

    def detach(self) -> None:
        """Back on the sensor's own workspace (the state stays in the last one; the own
        one, built now if it was not yet, has the state it had before the attach).
        """
        self._use_own()

    def _standalone(self):
        """The sensor's own workspace, built from ``_pre`` and attached."""
        from .kernels import layout, workspace

        lay = layout.Layout()
        lay.set("M", self.m)
        self._pack(lay, self._pre)
        lay.ptr("NOISE", self._noise)
        lay.set("NOISE_N", _NOISE_ROWS)
        lay.set("NOISE_K", _NOISE_ROWS)  # empty: the first noisy call draws a chunk
        ws = workspace.Workspace(lay, [self._noise])
        self.attach(ws)
        return ws

    def reset(self) -> None:
        """Back to the start of a run: reseed the noise, restart filter, hold and delay."""
        self.rng = np.random.default_rng(self.cfg.seed)
        for a in self._state()[:5]:
            a[...] = 0.0
        self._first = True
        self._calls = 0
        self._samples = 0
        self._head = 0
        if self._attached() and self._ws is self._own:
            self._iw[_slots().NOISE_K] = _NOISE_ROWS  # drawn afresh from the new stream

    def measure(self, f: np.ndarray) -> np.ndarray:
        """Measured force (m,) [N] from the true force f (m,) at this control period:
        the kernel ``sensor_measure`` (on the sensor's own workspace, which draws the
        noise; attached to a run's, the run draws it).
        """
        from .kernels.sim import E_SENSOR

        if f is not self._f:
            self._f[:] = f
        if self.has_noise and self._ws is self._own:
            s = _slots()
            iw = self._iw
            if iw[s.NOISE_K] >= _NOISE_ROWS:  # the same stream as one draw per sample
                self.rng.standard_normal(out=self._noise)
                iw[s.NOISE_K] = 0
        self._ws.call(E_SENSOR)
        return self.out


#: rows of standard normals a sensor on its own workspace draws at a time
_NOISE_ROWS = 256


def _initial_iw() -> dict[int, int]:
    """The chain's integer state at the start, by slot number (``iw`` before any)."""
    s = _slots()
    return {s.SENS_FIRST: 1, s.SENS_CALLS: 0, s.SENS_SAMPLES: 0, s.SENS_HEAD: 0}


def _slots():
    from .kernels import slots

    return slots
