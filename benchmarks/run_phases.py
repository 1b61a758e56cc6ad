"""Where ``Simulator.run``'s time goes beyond the step loop, per step of a short run.

    python benchmarks/run_phases.py [--repeats 9] [--duration 0.3] [CONFIG ...]

Per config, medians over the repeats [us per plant step]: the whole ``Simulator.run``
(``today`` of bench_step.py), ``CompiledRun``'s packing (``timing.pack``: the parts
reset and packed into the workspace, the Data views), the kernels' load check
(``timing.kernels``), the step loop (``timing.loop``) and the rest (the driver's choice
of forward dynamics, the trajectory copied and finished).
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
    p.add_argument("--duration", type=float, default=0.3)
    a = p.parse_args(argv)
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


if __name__ == "__main__":
    main()
