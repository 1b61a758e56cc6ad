"""How well each force model of the sensor-delay compensation predicts the force's change
over the delay window, on a run without delay (docs/derivation.md, "Sensor-delay
compensation").

    PYTHONPATH=. python benchmarks/delay_window.py [CONFIG] [--tau 2e-3] [--set KEY=VALUE ...]

From the logged trajectory (x, f, g_hat, gdot_hat of the FAT bank; log_dt must divide
tau), with g = k_e' (x - x_e') - f the quantity FAT estimates (fat-derivation.md), the
true change of g over the window dg(t) = g(t) - g(t - tau) against: the change of the
adapting g_hat(t) itself, the integral of gdot_hat over the window, and zero (the
``"stiffness"`` model, which predicts df = k_e' dx). The residual of a model is the
error of its f_pred; printed over the metrics window (max and RMS [N]).

    PYTHONPATH=. python benchmarks/delay_window.py --noise [CONFIG] [--set KEY=VALUE ...]

The noise gain instead (docs/results.md, "2 ms delay with the compensation"): the run with
white sensor noise (sigma 0.2 N, seed 1) minus the same run without, e_n = (f - f_d)_noisy
- (f - f_d)_clean on the first force axis: its RMS and max [N] over the metrics window, its
RMS over [0.09, 0.3] s (does it grow?) and the share of its power in frequency bands.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import robustness  # noqa: E402

from fatimp_nd import config  # noqa: E402
from fatimp_nd.sim import simulate  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default="configs/finger_case1_lownoise.toml")
    ap.add_argument("--tau", type=float, default=2e-3, help="the window [s]")
    ap.add_argument("--set", nargs="*", action="extend", default=[],
                    help="config keys, VALUE as TOML")
    ap.add_argument("--noise", action="store_true", help="the noise-induced force error")
    a = ap.parse_args(argv)
    p = Path(a.config)
    raw = robustness._set(tomllib.loads(p.read_text()), a.set)
    if a.noise:
        return noise_gain(p, raw)
    exp = config.from_dict(raw, source=p)
    tr = simulate(exp)
    t = tr["t"]
    dtl = float(t[1] - t[0])
    k = int(round(a.tau / dtl))
    ax = next(i for i, x in enumerate(exp.task.axes) if x.is_force)
    con = exp.task.axes[ax].contact
    x, f = tr["x"][:, ax], tr["f"][:, ax]
    g = float(con.ke_estimate) * (x - float(con.xe_estimate)) - f  # (n,) [N]
    gh, gdh = tr["g_hat"][:, 0], tr["gdot_hat"][:, 0]
    sel = ((t >= exp.metrics.window_start) & (t <= exp.metrics.window_end))[k:]
    dg = g[k:] - g[:-k]
    cum = np.concatenate([[0.0], np.cumsum(gdh[1:] * dtl)])  # int gdot_hat dt
    models = {"zero (stiffness)": np.zeros_like(dg), "g_hat(t) - g_hat(t - tau)":
              gh[k:] - gh[:-k], "int gdot_hat dt over the window": cum[k:] - cum[:-k]}
    print(f"{p.name}: window {k} x {dtl:g} s; max |dg| {np.abs(dg[sel]).max():.3f} N, "
          f"max |df| {np.abs(f[k:] - f[:-k])[sel].max():.3f} N, "
          f"max |k_e' dx| {np.abs(float(con.ke_estimate) * (x[k:] - x[:-k]))[sel].max():.3f} N")
    for name, est in models.items():
        e = (dg - est)[sel]
        print(f"  {name:34s} residual max {np.abs(e).max():.3f} N, RMS "
              f"{np.sqrt(np.mean(e * e)):.3f} N")
    return 0


def _force_error(p: Path, raw: dict) -> tuple[np.ndarray, np.ndarray, object]:
    exp = config.from_dict(raw, source=p)
    tr = simulate(exp)
    ax = next(i for i, x in enumerate(exp.task.axes) if x.is_force)
    return tr["t"], tr["f"][:, ax] - tr["fd"][:, 0], exp  # (n,), (n,) [s], [N]


def noise_gain(p: Path, raw: dict) -> int:
    """e_n = (f - f_d) with sigma 0.2 N sensor noise minus without: RMS, max, band shares."""
    t, e0, exp = _force_error(p, raw)
    t1, e1, _ = _force_error(p, robustness._set(raw, ["sensor.noise_std=0.2", "sensor.seed=1"]))
    if t1.size != t.size:  # one run stopped early (diverged): compare what both have
        n = min(t.size, t1.size)
        print(f"{p.name}: the {'noisy' if t1.size < t.size else 'clean'} run stopped at "
              f"t = {(t1 if t1.size < t.size else t)[n - 1]:.4g} s; comparing t <= "
              f"{t[n - 1]:.4g} s only")
        t, e0, e1 = t[:n], e0[:n], e1[:n]
    w = (t >= exp.metrics.window_start) & (t <= exp.metrics.window_end)
    if not w.any():
        print(f"{p.name}: no sample of the metrics window in both runs")
        return 1
    d = e1 - e0  # (n,) [N]
    pw = np.abs(np.fft.rfft(d[w] * np.hanning(w.sum()))) ** 2
    fr = np.fft.rfftfreq(int(w.sum()), float(t[1] - t[0]))  # [Hz]
    bands = ((0, 20), (20, 100), (100, 300), (300, 1000), (1000, np.inf))
    share = "  ".join(f"{lo:g}-{hi:g} Hz {100 * pw[(fr >= lo) & (fr < hi)].sum() / pw.sum():.0f} %"
                      for lo, hi in bands)
    early = (t >= 0.09) & (t <= 0.3)
    print(f"{p.name}: max |f - f_d| clean {np.abs(e0[w]).max():.4g} N, noisy "
          f"{np.abs(e1[w]).max():.4g} N; e_n RMS {d[w].std():.4g} N, max {np.abs(d[w]).max():.4g}"
          f" N, RMS over [0.09, 0.3] s {d[early].std():.4g} N; power: {share}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
