"""Where ``Simulator.run``'s time goes beyond the step loop, per step of a short run.

    python benchmarks/run_phases.py [--repeats 9] [--duration 0.3] [CONFIG ...]
    python benchmarks/run_phases.py --point [--repeats 41] [--duration 0.1] [CONFIG ...]

Per config, medians over the repeats [us per plant step]: the whole ``Simulator.run``
(``today`` of bench_step.py), ``CompiledRun``'s packing (``timing.pack``: the parts
reset and packed into the workspace, the Data views), the kernels' load check
(``timing.kernels``), the step loop (``timing.loop``) and the rest (the driver's choice
of forward dynamics, the trajectory copied and finished).

``--point``: a ``fatimp sweep`` point as sweep.py runs it, repeated in this process
(the config loaded once): ``Simulator(exp)`` (the build: robot, parts), ``run()`` split
into ``CompiledRun``'s packing, the kernels' load check, the loop and the rest, then
``compute_metrics``; medians [ms] and the share of the point outside the loop. Run it
with ``PYTHONPATH=<base tree>`` for the same figures of another tree.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

from bench_step import DEFAULT, ROOT, _short

from fatimp_nd import config
from fatimp_nd.sim import Simulator


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("configs", nargs="*", default=[str(ROOT / "configs" / c) for c in DEFAULT])
    p.add_argument("--repeats", type=int, default=9)
    p.add_argument("--duration", type=float, default=None, help="[s] (0.3; --point: 0.1)")
    p.add_argument("--point", action="store_true", help="a sweep point's phases [ms]")
    a = p.parse_args(argv)
    if a.point:
        point(a)
        return
    a.duration = 0.3 if a.duration is None else a.duration
    print(f"load average {os.getloadavg()[0]:.2f}; us per plant step, medians of "
          f"{a.repeats}")
    for c in a.configs:
        exp = _short(config.load(Path(c)), a.duration)
        sim = Simulator(exp)
        sim.run()  # warm
        rows = {"total": [], "pack": [], "kernels": [], "loop": [], "rest": []}
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            sim.run()
            tot = time.perf_counter() - t0
            tm = sim.compiled.timing
            n = sim.compiled.n_steps + 1
            for k, v in (("total", tot), ("pack", tm.pack), ("kernels", tm.kernels),
                         ("loop", tm.loop), ("rest", tot - tm.pack - tm.kernels - tm.loop)):
                rows[k].append(v / n * 1e6)
        med = {k: statistics.median(v) for k, v in rows.items()}
        print(f"{Path(c).stem:18s} forward {sim.compiled.forward:8s} " +
              "  ".join(f"{k} {v:6.2f}" for k, v in med.items()), flush=True)
    print(f"load average after {os.getloadavg()[0]:.2f}")


def point(a) -> None:
    """A sweep point's phases (sweep.py: build, run, metrics), medians [ms]."""
    from fatimp_nd import results

    dur = 0.1 if a.duration is None else a.duration
    print(f"load average {os.getloadavg()[0]:.2f}; a sweep point of {dur:g} s, ms, medians "
          f"of {a.repeats} (after 3 warm-up points); fatimp_nd from "
          f"{Path(results.__file__).parent}")
    for c in a.configs:
        exp = _short(config.load(Path(c)), dur)
        rows: dict[str, list[float]] = {k: [] for k in (
            "build", "pack", "kernels", "loop", "rest", "metrics", "point")}
        for i in range(a.repeats + 3):
            t0 = time.perf_counter()
            sim = Simulator(exp)
            t1 = time.perf_counter()
            traj = sim.run()
            t2 = time.perf_counter()
            results.compute_metrics(traj, exp.metrics.window_start, exp.metrics.window_end)
            t3 = time.perf_counter()
            tm = sim.compiled.timing
            if i < 3:
                continue
            for k, v in (("build", t1 - t0), ("pack", tm.pack), ("kernels", tm.kernels),
                         ("loop", tm.loop), ("rest", t2 - t1 - tm.pack - tm.kernels - tm.loop),
                         ("metrics", t3 - t2), ("point", t3 - t0)):
                rows[k].append(v * 1e3)
        med = {k: statistics.median(v) for k, v in rows.items()}
        out = 1.0 - med["loop"] / med["point"]
        print(f"{Path(c).stem:18s} " + "  ".join(f"{k} {v:6.3f}" for k, v in med.items())
              + f"  outside the loop {100 * out:.1f} %", flush=True)
    print(f"load average after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
