"""How the compiled step's cost grows: Fourier terms, force axes, degrees of freedom.

    python benchmarks/cost_growth.py [--repeats 7] [--duration 0.2] [--simulator]

Each row is ``bench_step.bench_exp`` (floor = computeAllTerms + aba at the run's own
states, interleaved, medians) on a config derived from a shipped one:

- Fourier terms 5, 11, 21, 41: finger_case1 with ``[fat] terms``;
- force axes 1, 2, 3: panda_wipe with x, y made force axes too (their surfaces out
  of reach, f_d = 5 N; the FAT bank runs on every force axis after the scheduled contact);
- degrees of freedom 2, 6, 7, 32: the finger (x, y; z does not exist), the UR5, the
  Panda and TALOS (fixed base, left gripper), each with a task x, y, z, z in force.

Printed per row: the floor, computeAllTerms alone (cat), the step, the kernels' own work
(step - cat: controller, contact, forward dynamics by Cholesky, integration, log) and
that per unit of the varied size, which is constant where the cost grows linearly.

``--simulator`` adds ``Simulator.run``'s step (what ``fatimp run`` runs: ``CompiledRun``
with ``pin.aba`` on the plant's own Data; its step loop alone, ``timing.loop`` per step,
without the packing), its ratio to the floor, ``sim - floor`` (its cost above the floor)
and that per unit of the varied size.
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import sys
from pathlib import Path

from fatimp_nd import config
from fatimp_nd.kernels.slots import K

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_step import _short, timers  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
C = ROOT / "configs"


def _from(name: str, edit) -> config.Experiment:
    exp = config.load(C / name)
    raw = copy.deepcopy(dict(exp.raw))
    edit(raw)
    return config.from_dict(raw, source=exp.source)


def terms(n: int):
    def edit(raw):
        raw["fat"]["terms"] = n
    return _from("finger_case1.toml", edit)


def force_axes(n: int):
    def edit(raw):
        for a in ("x", "y")[: n - 1]:
            ax = raw["axes"][a]
            ax["control"] = "force"
            ax["desired_force"] = 5.0
            ax["contact"] = dict(raw["axes"]["z"]["contact"])
            ax["environment"] = {"position": 10.0, "stiffness": 25000.0}
    return _from("panda_wipe.toml", edit)


def dof(robot: str):
    if robot == "finger":
        return config.load(C / "finger_case1.toml")

    def edit(raw):
        raw["task"]["axes"] = ["x", "y", "z"]
        for a in ("rx", "ry", "rz"):
            raw["axes"].pop(a, None)
        raw["controller"]["K"] = raw["controller"]["K"][:3] \
            if isinstance(raw["controller"]["K"], list) else raw["controller"]["K"]
        raw["controller"].setdefault("posture", {"kp": 20.0, "kd": 4.0})
    if robot in ("ur5", "panda"):
        return _from({"ur5": "ur5_polish.toml", "panda": "panda_wipe.toml"}[robot], edit)
    exp = config.load(C / "panda_wipe.toml")  # TALOS: the Panda's task on the left gripper
    raw = copy.deepcopy(dict(exp.raw))
    edit(raw)
    raw["robot"] = {"name": "talos"}
    raw["task"]["frame"] = "gripper_left_base_link"
    raw["task"]["rotation_rpy"] = [0.0, 0.0, 0.0]
    raw["controller"]["posture"] = {"kp": 50.0, "kd": 5.0}
    from fatimp_nd.build import build_robot, task_space

    tmp = config.from_dict(raw, source=exp.source)
    r = build_robot(tmp)
    x0 = task_space(tmp, r).coordinates(r.neutral())
    raw["axes"]["x"]["desired_position"] = float(x0[0])
    raw["axes"]["y"]["desired_position"] = float(x0[1])
    raw["axes"]["z"]["desired_position"] = {"type": "linear", "slope": 0.05,
                                            "offset": float(x0[2])}
    raw["axes"]["z"]["environment"]["position"] = float(x0[2]) + 0.005
    raw["axes"]["z"]["contact"]["xe_estimate"] = float(x0[2]) + 0.005
    return config.from_dict(raw, source=exp.source)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--duration", type=float, default=0.2)
    p.add_argument("--simulator", action="store_true",
                   help="also time Simulator.run's step loop (fatimp run's: pin.aba, the "
                        "plant's own Data)")
    a = p.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f}; us per simulated step, medians of "
          f"{a.repeats} interleaved repeats, shared model")

    def timed_row(n, make):
        exp = make()
        fns, steps, failure = timers(exp, a.duration, separate=False)
        if a.simulator:
            from fatimp_nd.sim import Simulator

            sim = Simulator(_short(exp, a.duration))

            def sim_fn() -> float:
                sim.run()
                assert sim.compiled is not None  # every row runs on the driver
                cr = sim.compiled  # per step run (fewer where the run stops early)
                return cr.timing.loop / (int(cr.iw[K]) + 1) * 1e6

            fns["sim"] = sim_fn
        return n, fns, steps, failure

    groups = [("Fourier terms", [(n, lambda n=n: terms(n)) for n in (5, 11, 21, 41)]),
              ("force axes", [(n, lambda n=n: force_axes(n)) for n in (1, 2, 3)]),
              ("DOF", [(nv, lambda r=r: dof(r)) for r, nv in (("finger", 2), ("ur5", 6),
                                                               ("panda", 7), ("talos", 32))])]
    print(f"{'varied':14s} {'n':>3s} {'floor':>7s} {'cat':>7s} {'step':>7s} {'ratio':>6s} "
          f"{'step-cat':>9s} {'(step-cat)/n':>12s}"
          + (f" {'sim':>7s} {'ratio':>6s} {'sim-floor':>9s} {'(sim-floor)/n':>13s}"
             if a.simulator else ""))
    for what, rows in groups:
        # every size of a group timed in one interleaved loop: they share the load
        timed = [timed_row(n, make) for n, make in rows]
        res = {(n, k): [] for n, fns, _, _ in timed for k in fns}
        for _ in range(a.repeats + 1):
            for n, fns, _, _ in timed:
                for k, f in fns.items():
                    res[(n, k)].append(f())
        for n, fns, _, failure in timed:
            med = {k: statistics.median(res[(n, k)][1:]) for k in fns}
            ex = med["shared"] - med["cat"]
            fail = f"  (run stopped: {failure})" if failure else ""
            sim = ""
            if a.simulator:
                up = med["sim"] - med["floor"]
                sim = (f" {med['sim']:7.2f} {med['sim'] / med['floor']:6.2f} {up:9.2f} "
                       f"{up / n:13.3f}")
            print(f"{what:14s} {n:3d} {med['floor']:7.2f} {med['cat']:7.2f} "
                  f"{med['shared']:7.2f} {med['shared'] / med['floor']:6.2f} {ex:9.2f} "
                  f"{ex / n:12.3f}{sim}{fail}", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
