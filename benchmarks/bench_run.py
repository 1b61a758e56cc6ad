"""A whole run end to end, phase by phase, in a fresh process, against the floor.

    python benchmarks/bench_run.py [--repeats 3] [--duration 1.0] [CONFIG ...]
    python benchmarks/bench_run.py --plot-variants RUN_DIR [K]   # what would cut the plots
                                                                 # (K: K times the samples)

Each repeat starts a new interpreter that imports fatimp_nd, loads the config, builds
the parts, loads (or compiles) the kernels, runs the step loop, computes the metrics,
runs the load-time gain checks (``fatimp_nd.check.findings``, which ``fatimp run``
prints before it starts), writes trajectory.npz / trajectory.csv / metrics.json and the
plots, timing each phase (``build`` includes loading the kernels in a fresh process);
``path`` = ``compiled`` (``CompiledRun`` with its defaults: one pin.Data, Cholesky) or
``python`` (``Simulator.run``, what ``fatimp run`` does: since the driver switch the
compiled loop with ``pin.aba`` on the plant's Data; before it, the Python loop).
Medians over repeats. ``--sweep N`` adds N runs in one process (the n-th run's cost,
as in a sweep or a compare of short runs); ``--base SRC`` runs another source tree
(``PYTHONPATH=SRC``) interleaved with this one. The floor is
``computeAllTerms`` + ``aba`` per step at the run's own states, times the step count
(measured in this process). Printed: seconds per phase, the share of the run spent
outside the step loop, and (whole run) / (floor x steps).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parents[1]

_CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
from pathlib import Path
import numpy as np
from fatimp_nd import config
from fatimp_nd.results import compute_metrics, write_json
t_imp = time.perf_counter()
path, mode, duration, out = sys.argv[1], sys.argv[2], float(sys.argv[3]), Path(sys.argv[4])
n_runs, plots = int(sys.argv[5]), sys.argv[6] == "1"


def one(t0, out):
    exp = config.load(path)
    s = exp.simulation
    exp = exp.with_changes(simulation=type(s)(duration=min(s.duration, duration), dt=s.dt,
                           control_dt=s.control_dt, log_dt=s.log_dt,
                           joint_limit_margin=s.joint_limit_margin))
    t_cfg = time.perf_counter()
    ph = {"config": t_cfg - t0}
    if mode == "compiled":
        from fatimp_nd.build import build
        from fatimp_nd.compiled import CompiledRun
        parts = build(exp)
        t1 = time.perf_counter()
        cr = CompiledRun(exp, parts=parts, notice=lambda m: None)
        ph["build"] = t1 - t_cfg + cr.timing.pack
        traj = cr.run()
        ph["kernels"] = cr.timing.kernels
        ph["loop"] = cr.timing.loop
        steps = cr.n_steps + 1
    else:
        from fatimp_nd.sim import Simulator
        sim = Simulator(exp)
        t1 = time.perf_counter()
        ph["build"] = t1 - t_cfg
        traj = sim.run()
        cr = getattr(sim, "compiled", None)  # Simulator.run on the compiled driver
        if cr is not None:
            ph["build"] += cr.timing.pack
            ph["kernels"] = cr.timing.kernels
            ph["loop"] = cr.timing.loop
        else:  # the Python loop (before the driver, or the hybrid loop)
            ph["kernels"] = 0.0
            ph["loop"] = time.perf_counter() - t1
        steps = int(round(exp.simulation.duration / exp.simulation.dt)) + 1
    t2 = time.perf_counter()
    from fatimp_nd.check import findings  # what fatimp run prints before it starts
    findings(exp, sim.parts if mode != "compiled" else parts)
    ph["checks"] = time.perf_counter() - t2
    t2 = time.perf_counter()
    m = compute_metrics(traj, exp.metrics.window_start, exp.metrics.window_end)
    t3 = time.perf_counter()
    ph["metrics"] = t3 - t2
    out.mkdir(parents=True, exist_ok=True)
    traj.save(out)
    write_json(out / "metrics.json", m)
    t4 = time.perf_counter()
    ph["save"] = t4 - t3
    if plots:
        from fatimp_nd.plots import plot_all
        plot_all(traj, out)
    ph["plots"] = time.perf_counter() - t4
    ph["total"] = time.perf_counter() - t0
    ph["steps"] = steps
    return ph


for i in range(n_runs):
    t_start = t0 if i == 0 else time.perf_counter()
    ph = one(t_start, out / str(i))
    ph["imports"] = t_imp - t0 if i == 0 else 0.0
    if i == 0:
        ph["config"] -= t_imp - t0
    print("RESULT " + json.dumps(ph), flush=True)
"""


def floor_us(path: Path, duration: float) -> float:
    """computeAllTerms + aba per step [us] at the states of a compiled run."""
    from fatimp_nd import config
    from fatimp_nd.compiled import CompiledRun

    exp = config.load(path)
    s = exp.simulation
    exp = exp.with_changes(simulation=type(s)(duration=min(s.duration, duration), dt=s.dt,
                           control_dt=s.control_dt, log_dt=s.dt,
                           joint_limit_margin=s.joint_limit_margin))
    cr = CompiledRun(exp, notice=lambda m: None)
    tr = cr.run()
    Q, V = np.ascontiguousarray(tr["q"]), np.ascontiguousarray(tr["v"])
    model = cr.cmodel
    d = model.createData()
    tau = np.zeros(model.nv)
    out = []
    for _ in range(5):
        t0 = time.perf_counter()
        for k in range(Q.shape[0]):
            pin.computeAllTerms(model, d, Q[k], V[k])
            pin.aba(model, d, Q[k], V[k], tau)
        out.append((time.perf_counter() - t0) / Q.shape[0] * 1e6)
    return statistics.median(out)


def child(path: Path, mode: str, duration: float, runs: int = 1, plots: bool = True,
          pythonpath: str | None = None) -> list[dict]:
    """Phase times of ``runs`` runs in one new interpreter (the first one pays the
    imports and the kernel load); ``pythonpath`` runs another source tree (a base
    worktree, for before/after in one session).
    """
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    with tempfile.TemporaryDirectory() as tmp:
        r = subprocess.run([sys.executable, "-c", _CHILD, str(path), mode, str(duration),
                            tmp, str(runs), "1" if plots else "0"], capture_output=True,
                           text=True, check=True, env=env, cwd=tmp)
    return [json.loads(x[7:]) for x in r.stdout.splitlines() if x.startswith("RESULT ")]


KEYS = ("imports", "config", "build", "kernels", "loop", "checks", "metrics", "save", "plots",
        "total")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("configs", nargs="*", default=[str(ROOT / "configs" / "finger_case1.toml")])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--duration", type=float, default=1.0)
    p.add_argument("--paths", default="python,compiled")
    p.add_argument("--sweep", type=int, default=0, metavar="N",
                   help="also: N runs in one process (a sweep of short runs), the per-run "
                        "cost of runs 2..N (medians), with and without plots")
    p.add_argument("--base", default=None, metavar="SRC",
                   help="a second source tree (e.g. a detached worktree of main) run "
                        "interleaved with this one, as PYTHONPATH=SRC")
    a = p.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f}; medians of {a.repeats} fresh processes; "
          "seconds")
    trees = [("this", None)] + ([("base", a.base)] if a.base else [])
    for c in a.configs:
        fl = floor_us(Path(c), a.duration)
        for mode in a.paths.split(","):
            rs: dict[str, list[dict]] = {t: [] for t, _ in trees}
            for _ in range(a.repeats):  # interleaved: this, base, this, base, ...
                for tree, src in trees:
                    rs[tree] += child(Path(c), mode, a.duration, pythonpath=src)
            for tree, _ in trees:
                med = {k: statistics.median(r[k] for r in rs[tree]) for k in KEYS}
                steps = rs[tree][0]["steps"]
                outside = 1.0 - med["loop"] / med["total"]
                no_plots = med["total"] - med["plots"]
                cols = " ".join(f"{k} {med[k]:.3f}" for k in KEYS)
                print(f"{Path(c).stem} [{mode}] ({tree}) {cols}")
                print(f"    outside the loop: {100 * outside:.1f} % of the run "
                      f"({100 * (1 - med['loop'] / no_plots):.1f} % without plots); "
                      f"loop / (floor x {steps} steps) = "
                      f"{med['loop'] / (fl * 1e-6 * steps):.2f}x, "
                      f"whole run without plots / (floor x steps) = "
                      f"{no_plots / (fl * 1e-6 * steps):.1f}x (floor {fl:.2f} us)",
                      flush=True)
        if a.sweep:
            sweep(Path(c), a, trees)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


def sweep(path: Path, a, trees) -> None:
    """The n-th run's cost in one process: ``a.sweep`` runs of ``a.duration`` s, in
    ``a.repeats`` processes per tree, the trees interleaved (this, base, this, ...);
    medians over runs 2..N of every process. Also printed: the share outside the loop of
    a ``fatimp sweep`` point (sweep.py runs build + loop + metrics: no checks, no files).
    """
    for plots in (True, False):
        rs: dict[str, list[dict]] = {t: [] for t, _ in trees}
        for _ in range(a.repeats):
            for tree, src in trees:
                rs[tree] += child(path, "python", a.duration, runs=a.sweep, plots=plots,
                                  pythonpath=src)[1:]
        for tree, _ in trees:
            med = {k: statistics.median(r[k] for r in rs[tree]) for k in KEYS}
            cols = " ".join(f"{k} {med[k]:.4f}" for k in KEYS if k not in ("imports",))
            print(f"{path.stem} sweep of {a.sweep} x {a.duration:g} s in one process "
                  f"({tree}, {'with' if plots else 'no'} plots), per run (runs 2..N, "
                  f"{a.repeats} processes): {cols}")
            pt = statistics.median(r["build"] + r["loop"] + r["metrics"] for r in rs[tree])
            print(f"    outside the loop: {100 * (1 - med['loop'] / med['total']):.1f} % of a "
                  f"run; a sweep.py point (build + loop + metrics {pt:.4f} s): "
                  f"{100 * (1 - med['loop'] / pt):.1f} %", flush=True)


def upsampled(traj, k: int):
    """``traj`` with k times the samples (k (N - 1) + 1; float series linearly
    interpolated in t, int series held): a long run's line lengths for the plots."""
    from fatimp_nd.results import Trajectory

    t = traj["t"]
    n = t.size
    tn = np.linspace(t[0], t[-1], k * (n - 1) + 1)
    out = {}
    for name, a in traj.arrays.items():
        if a.shape[:1] != (n,):
            out[name] = a
        elif a.dtype.kind == "f":
            a2 = a.reshape(n, -1)
            b = np.zeros((tn.size, a2.shape[1]))
            for j in range(a2.shape[1]):
                b[:, j] = np.interp(tn, t, a2[:, j])
            out[name] = b.reshape((tn.size,) + a.shape[1:])
        else:
            out[name] = a[np.minimum(np.searchsorted(t, tn), n - 1)]
    out["t"] = tn
    return Trajectory(out, traj.meta)


def plot_variants(run_dir: Path, repeats: int = 3, upsample: int = 1) -> None:
    """What would cut the plots' time, tried on a run directory's trajectory: the four
    figures as PNG (in memory, warm: after one untimed pass) as they were (``savefig``);
    as ``plot_all`` writes them since branch overhead4 (``plots.write_png``: one drawing
    pass; and with ``plots.decimated``: min/max envelopes of long lines); with every line
    of more than 2000 points drawn at every 10th point (a bound on what decimation could
    save); without matplotlib's pre-draw pass (the layout computed once, then the private
    ``Figure._layout_engine`` cleared); with PNG ``compress_level=1``. Interleaved, min of
    ``repeats``; the pixels that differ from the figures as they are, per figure.
    """
    import io

    from PIL import Image

    from fatimp_nd import plots as P
    from fatimp_nd.results import Trajectory

    traj = Trajectory.load(run_dir)
    if upsample > 1:  # ``--plot-variants RUN_DIR K``: K times the samples
        traj = upsampled(traj, upsample)

    def png(fig, variant: str):
        kw = {}
        if variant == "no pre-draw pass":
            fig.set_dpi(P.DEFAULT_DPI)
            fig.get_layout_engine().execute(fig)
            fig._layout_engine = None
        elif variant == "lines at 1/10":
            for ax in fig.axes:
                for ln in ax.get_lines():
                    x, y = ln.get_data()
                    if len(x) > 2000:
                        ln.set_data(x[::10], y[::10])
        elif variant == "compress_level=1":
            kw = {"pil_kwargs": {"compress_level": 1}}
        elif variant == "one pass":  # plots.write_png: what plot_all does since overhead4
            buf = io.BytesIO()
            assert P.write_png(fig, buf, P.DEFAULT_DPI)
            return np.asarray(Image.open(buf)), len(buf.getvalue())
        elif variant == "one pass + envelope":  # ... with the lines' envelopes (plot_all)
            buf = io.BytesIO()
            with P.decimated(fig, P.DEFAULT_DPI):
                assert P.write_png(fig, buf, P.DEFAULT_DPI)
            return np.asarray(Image.open(buf)), len(buf.getvalue())
        buf = io.BytesIO()
        fig.savefig(buf, dpi=P.DEFAULT_DPI, format="png", **kw)
        return np.asarray(Image.open(buf)), len(buf.getvalue())

    variants = ("as they are", "lines at 1/10", "no pre-draw pass", "compress_level=1",
                "one pass", "one pass + envelope")
    times: dict[str, list[float]] = {v: [] for v in variants}
    out: dict[str, dict] = {}
    for r in range(repeats + 1):
        for v in variants:
            t, imgs = 0.0, {}
            for name, make in P.FIGURES.items():
                fig = make(traj)
                t0 = time.perf_counter()
                imgs[name] = png(fig, v)
                t += time.perf_counter() - t0
            if r:  # the first pass warms matplotlib's caches
                times[v].append(t)
            out[v] = imgs
    ref = out["as they are"]
    for v in variants:
        diff = {n: int((out[v][n][0] != ref[n][0]).any(axis=-1).sum()) for n in ref}
        size = sum(out[v][n][1] for n in ref) / sum(ref[n][1] for n in ref)
        print(f"plots {v:>18}: {min(times[v]):.3f} s for {len(ref)} figures "
              f"({min(times[v]) / min(times['as they are']):.2f}x), PNG bytes {size:.2f}x, "
              f"pixels changed {diff}", flush=True)


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--plot-variants":
        plot_variants(Path(sys.argv[2]), upsample=int(sys.argv[3]) if len(sys.argv) > 3 else 1)
    else:
        main()
