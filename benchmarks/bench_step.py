"""A whole simulated step (controller + plant + logging) against Pinocchio's floor.

The floor is ``pin.computeAllTerms`` + ``pin.aba`` on the same model at the run's own
states (q_k, v_k), replayed; the steps are the loop of a short run from t = 0 (approach,
contact transient and contact, logged at the config's log rate). Every repeat times the
floor and each variant in turn (interleaved), so the ratios share the machine's load;
medians over the repeats. The load average is printed before and after.

    python benchmarks/bench_step.py [--repeats 9] [--duration 0.3] [--today] [--aba]
                                    [--hybrid] [--own-kinematics] [--python] [CONFIG ...]

Variants:

- ``shared``: controller and plant on one model and one pin.Data (one computeAllTerms
  per step serves the controller, the contact kinematics and the forward dynamics);
- ``separate``: the plant on a model of its own (a copy of the controller's: what a
  perturbed plant costs), its own computeAllTerms every step, the controller's at
  control steps;
- ``today`` (``--today``): ``Simulator.run`` as a whole (what ``fatimp run`` runs:
  ``CompiledRun``'s loop, its packing included, with ``simulation.forward_dynamics`` as
  the config has it, default ``"auto"``: the Cholesky of the controller's M on one Data
  where controller and plant share the model and control runs every step, else
  ``pin.aba`` on the plant's own Data);
- ``today_aba`` (``--aba``): ``Simulator.run`` with ``forward_dynamics = "aba"`` (what
  ``fatimp run`` ran before the key);
- ``own_kin`` (``--own-kinematics``): ``Simulator.run`` with ``forward_dynamics = "aba"``
  and the plant's own ``computeJointJacobians`` every step (``CompiledRun.kin_from_ctrl``
  off: the aba loop before the contact kinematics were read from the controller's
  ``computeAllTerms``);
- ``hybrid`` (``--hybrid``): ``Simulator.run`` with the controller's ``step`` replaced
  (a plug-in controller): the hybrid loop, every part's method on the kernels;
- ``python`` (``--python``): the kernels run as plain Python (numba off).

Default configs: finger_case1, panda_wipe, ur5_polish (10 kHz control), panda_wipe_1khz.
Targets (issue 10): shared <= 2x (finger), <= 1.5x (panda, ur5); separate <= 3x / <= 2x.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

from fatimp_nd import config
from fatimp_nd.compiled import CompiledRun
from fatimp_nd.kernels import jit, slots

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ("finger_case1.toml", "panda_wipe.toml", "ur5_polish.toml", "panda_wipe_1khz.toml")


def _short(exp, duration: float, log_dt: float | None = None, forward: str | None = None):
    s = exp.simulation
    return exp.with_changes(simulation=dataclasses.replace(
        s, duration=min(s.duration, duration), log_dt=s.log_dt if log_dt is None else log_dt,
        forward_dynamics=s.forward_dynamics if forward is None else forward))


def _quiet(msg: str) -> None:
    pass


def bench(path: Path, repeats: int, duration: float, today: bool, python: bool,
          hybrid: bool = False, own_kin: bool = False, aba: bool = False) -> dict:
    """Medians [us per step] of the floor and each variant for the config at ``path``."""
    return bench_exp(config.load(path), repeats, duration, today, python, hybrid=hybrid,
                     own_kin=own_kin, aba=aba)


def bench_exp(exp, repeats: int, duration: float, today: bool = False, python: bool = False,
              separate: bool = True, hybrid: bool = False, own_kin: bool = False,
              aba: bool = False) -> dict:
    """:func:`bench` for an Experiment."""
    fns, n, failure = timers(exp, duration, today, python, separate, hybrid, own_kin, aba)
    for f in fns.values():  # warm-up: kernels loaded, caches warm
        f()
    res = {k: [] for k in fns}
    for _ in range(repeats):
        for k, f in fns.items():
            res[k].append(f())
    out = {k: statistics.median(v) for k, v in res.items()}
    out["_min"] = {k: min(v) for k, v in res.items()}
    out["_n"] = n
    out["_failure"] = failure
    return out


def timers(exp, duration: float, today: bool = False, python: bool = False,
           separate: bool = True, hybrid: bool = False, own_kin: bool = False,
           aba: bool = False):
    """({name: fn() -> us per step}, steps, failure) for the floor and each variant."""
    short = _short(exp, duration)
    # the states of the run, for the floor (log every step)
    rec = CompiledRun(_short(exp, duration, exp.simulation.dt), notice=_quiet).run()
    Q, V = np.ascontiguousarray(rec["q"]), np.ascontiguousarray(rec["v"])
    n = Q.shape[0]
    runs = {"shared": CompiledRun(short, notice=_quiet)}
    model = runs["shared"].cmodel
    if separate:
        runs["separate"] = CompiledRun(short, plant_model=pin.Model(model), notice=_quiet)
    if python:
        runs["python"] = CompiledRun(short, python=True, notice=_quiet)
    fdata = model.createData()
    tau = np.zeros(model.nv)

    def floor() -> float:
        cat, aba = pin.computeAllTerms, pin.aba
        t0 = time.perf_counter()
        for k in range(n):
            cat(model, fdata, Q[k], V[k])
            aba(model, fdata, Q[k], V[k], tau)
        return (time.perf_counter() - t0) / n * 1e6

    def cat_only() -> float:
        cat = pin.computeAllTerms
        t0 = time.perf_counter()
        for k in range(n):
            cat(model, fdata, Q[k], V[k])
        return (time.perf_counter() - t0) / n * 1e6

    def step(cr):
        def f() -> float:
            cr.reset()
            cr.run()
            # the steps it ran: n_steps + 1, or fewer where the run stops early (K is the
            # step whose checks failed)
            return cr.timing.loop / (int(cr.iw[slots.K]) + 1) * 1e6
        return f

    fns = {"floor": floor, **{k: step(c) for k, c in runs.items()}}
    if not separate:
        fns["cat"] = cat_only
    def whole_run(sim) -> Callable[[], float]:  # Simulator.run, us per step
        def f() -> float:
            t0 = time.perf_counter()
            sim.run()
            return (time.perf_counter() - t0) / n * 1e6
        return f

    if today or aba:
        from fatimp_nd.sim import Simulator

        if today:
            fns["today"] = whole_run(Simulator(short))
        if aba:
            fns["today_aba"] = whole_run(Simulator(_short(exp, duration, forward="aba")))
    if own_kin:
        from fatimp_nd.sim import Simulator

        own = Simulator(_short(exp, duration, forward="aba"))

        def own_fn() -> float:
            t0 = time.perf_counter()
            cr = own.compiled_run()  # what Simulator.run does, with the plant's own call
            assert cr is not None
            cr.kin_from_ctrl = False
            cr.run()
            return (time.perf_counter() - t0) / n * 1e6

        fns["own_kin"] = own_fn
    if hybrid:
        from fatimp_nd.sim import Simulator

        hyb = Simulator(short)
        step = hyb.ctrl.step
        hyb.ctrl.step = lambda t, q, v, f: step(t, q, v, f)

        def hybrid_fn() -> float:
            t0 = time.perf_counter()
            hyb.run()
            return (time.perf_counter() - t0) / n * 1e6

        fns["hybrid"] = hybrid_fn
    return fns, n, rec.failure


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("configs", nargs="*", default=[str(ROOT / "configs" / c) for c in DEFAULT])
    p.add_argument("--repeats", type=int, default=9)
    p.add_argument("--duration", type=float, default=0.3, help="simulated seconds per run")
    p.add_argument("--today", action="store_true", help="also time Simulator.run")
    p.add_argument("--aba", action="store_true",
                   help="also time Simulator.run with simulation.forward_dynamics = 'aba'")
    p.add_argument("--python", action="store_true", help="also time the kernels as Python")
    p.add_argument("--hybrid", action="store_true",
                   help="also time Simulator.run's hybrid loop (a replaced controller step)")
    p.add_argument("--own-kinematics", action="store_true",
                   help="also time Simulator.run with the plant's own computeJointJacobians "
                        "every step (CompiledRun.kin_from_ctrl off)")
    a = p.parse_args(argv)
    print(f"numba compiled: {jit.JIT}; Python {platform.python_version()}, Pinocchio "
          f"{pin.__version__}, NumPy {np.__version__}, {platform.machine()}; "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"us per simulated step, median of {a.repeats} interleaved repeats "
          f"({a.duration} s runs from t = 0); ratio = step / floor")
    for c in a.configs:
        r = bench(Path(c), a.repeats, a.duration, a.today, a.python, a.hybrid,
                  a.own_kinematics, a.aba)
        fl = r["floor"]
        mn = r["_min"]
        cols = "  ".join(f"{k} {v:7.2f} ({v / fl:5.2f}x, min {mn[k] / mn['floor']:.2f}x)"
                         for k, v in r.items() if not k.startswith("_") and k != "floor")
        print(f"{Path(c).stem:22s} floor {fl:6.2f}  {cols}   [{r['_n']} steps]", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
