"""Where ``Simulator.run``'s step goes: its Pinocchio calls, the kernels, the log, Python.

    python benchmarks/step_parts.py [--repeats 15] [--duration 0.3] [CONFIG ...]

Per config, interleaved repeats (medians, us per simulated step) at the states of a
short run from t = 0:

- ``cat``, ``aba``, ``cjj``: ``computeAllTerms`` (the controller's, every control
  step), ``aba`` (the plant's, every step) and ``computeJointJacobians`` alone, replayed
  at the run's states; ``floor`` = cat + aba (bench_step's);
- ``loop``: ``Simulator.run``'s step loop (``CompiledRun(forward="aba")``,
  ``timing.loop`` per step: the Pinocchio calls, two kernel calls, Python between them);
- ``no log``: the same with the log off (``iw[LOGON] = 0``): the log rows' cost is
  ``loop - no log``;
- ``own cjj``: the loop with the plant's own ``computeJointJacobians`` every step
  (``kin_from_ctrl`` off);
- ``kernels + Python`` = loop - cat x (control steps / steps) - aba: the kernels'
  work (contact, sensor, controller, clip, log, integration, checks) and the
  interpreter's between the calls.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from fatimp_nd import config
from fatimp_nd.kernels import slots
from fatimp_nd.sim import Simulator

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_step import _short  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ("finger_case1.toml", "panda_wipe.toml", "ur5_polish.toml", "panda_wipe_1khz.toml")


def parts(path: Path, repeats: int, duration: float) -> dict:
    exp = _short(config.load(path), duration)
    sim = Simulator(exp)
    cr = sim.compiled_run()
    assert cr is not None
    rec = Simulator(_short(config.load(path), duration, exp.simulation.dt)).run()
    Q, V = np.ascontiguousarray(rec["q"]), np.ascontiguousarray(rec["v"])
    n = Q.shape[0]
    model = cr.cmodel
    d = model.createData()
    tau = np.zeros(model.nv)
    ce = cr.c_every

    def replay(fn) -> float:
        t0 = time.perf_counter()
        for k in range(n):
            fn(Q[k], V[k])
        return (time.perf_counter() - t0) / n * 1e6

    def loop(logon: bool, kin: bool):
        c = sim.compiled_run()
        assert c is not None
        c.kin_from_ctrl = kin and c.kin_from_ctrl
        c.iw[slots.LOGON] = int(logon)
        c._iw0[slots.LOGON] = int(logon)

        def f() -> float:
            c.reset()
            c.run()
            return c.timing.loop / (int(c.iw[slots.K]) + 1) * 1e6
        return f

    fns = {"cat": lambda: replay(lambda q, v: pin.computeAllTerms(model, d, q, v)),
           "aba": lambda: replay(lambda q, v: pin.aba(model, d, q, v, tau)),
           "cjj": lambda: replay(lambda q, v: pin.computeJointJacobians(model, d, q)),
           "empty": lambda: replay(lambda q, v: None),
           "loop": loop(True, True), "no log": loop(False, True),
           "own cjj": loop(True, False)}
    for f in fns.values():
        f()
    res: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for k, f in fns.items():
            res[k].append(f())
    med = {k: statistics.median(v) for k, v in res.items()}
    # the replays' own Python (a lambda call per state) is not Pinocchio's
    for k in ("cat", "aba", "cjj"):
        med[k] -= med["empty"]
    med["floor"] = med["cat"] + med["aba"]
    med["kernels + Python"] = med["loop"] - med["cat"] / ce - med["aba"]
    return med


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("configs", nargs="*", default=[str(ROOT / "configs" / c) for c in DEFAULT])
    p.add_argument("--repeats", type=int, default=15)
    p.add_argument("--duration", type=float, default=0.3)
    a = p.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f}; us per simulated step, medians of "
          f"{a.repeats} interleaved repeats")
    keys = ("floor", "cat", "aba", "cjj", "loop", "no log", "own cjj", "kernels + Python")
    for c in a.configs:
        m = parts(Path(c), a.repeats, a.duration)
        cols = "  ".join(f"{k} {m[k]:.2f}" for k in keys)
        print(f"{Path(c).stem:16s} {cols}   loop / floor {m['loop'] / m['floor']:.2f}x, "
              f"own cjj / floor {m['own cjj'] / m['floor']:.2f}x, log "
              f"{m['loop'] - m['no log']:.2f}", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
