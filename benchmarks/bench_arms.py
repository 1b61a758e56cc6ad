"""Time the control step and the plant step for the Panda and the UR5 beside the Pinocchio
floor (``pin.computeAllTerms`` + ``pin.aba`` on the same model), in the same run.

    PYTHONPATH=. python benchmarks/bench_arms.py [--repeats 7] [--steps 2000]
        [--out FILE.md]

Each figure is the median over ``repeats`` of the mean time of ``steps`` consecutive calls
along a real trajectory of the config (the states are recorded first, so every timed call
sees a realistic q, v and contact force). The control step is ``TaskController.step``
(kinematics, M, nle, Lambda, the FAT bank, references, null space); the plant step is one
simulator step (frame kinematics, contact force, ABA, integration), i.e. the body of
``Simulator.run`` without logging.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

REPO = Path(__file__).parents[1]
sys.path.insert(0, str(REPO))

from fatimp_nd.config import load  # noqa: E402
from fatimp_nd.sim import Simulator  # noqa: E402

CONFIGS = {"panda": "configs/panda_wipe.toml", "ur5": "configs/ur5_polish.toml"}


def _median_us(fn, steps: int, repeats: int) -> float:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(steps)
        out.append((time.perf_counter() - t0) / steps * 1e6)
    return statistics.median(out)


def bench(name: str, steps: int, repeats: int) -> dict[str, float]:
    """Median microseconds per call of the floor, the control step and the plant step."""
    exp = load(REPO / CONFIGS[name])
    sim = Simulator(exp)
    traj = sim.run()  # a real trajectory to replay states from
    qs, vs, fs, ts_ = traj["q"], traj["v"], traj["f"], traj["t"]
    sel = np.flatnonzero(ts_ >= 0.3)[:steps]  # in contact and moving
    n = sel.size
    model = sim.robot.model
    data = model.createData()
    tau = traj["tau"]

    def floor(k):
        for i in range(k):
            j = sel[i % n]
            pin.computeAllTerms(model, data, qs[j], vs[j])
            pin.aba(model, data, qs[j], vs[j], tau[j])

    ctrl = sim.ctrl
    ctrl.reset()

    def control(k):
        for i in range(k):
            j = sel[i % n]
            ctrl.step(float(ts_[j]), qs[j], vs[j], fs[j])

    env, ts, pdata, dt = sim.env, sim.ts, sim.ts.data, exp.simulation.dt
    jtf = np.zeros(model.nv)
    tot = np.zeros(model.nv)

    def plant(k):
        for i in range(k):
            j = sel[i % n]
            q = qs[j].copy()
            v = vs[j].copy()
            ts.update_contact(q, v)  # as Simulator.run
            f = env.evaluate(float(ts_[j]), ts.x, ts.xdot)
            ts.J.T.dot(f, out=jtf)
            np.subtract(tau[j], jtf, out=tot)
            a = pin.aba(model, pdata, q, v, tot)
            v += dt * a
            q += dt * v

    # parts of the control step, each timed alone at the state the step leaves behind
    cts, cr = ctrl.ts, ctrl.cref
    cdata = cts.data

    def part_update(k):
        for i in range(k):
            j = sel[i % n]
            cts.update(qs[j], vs[j])

    def part_cref(k):
        for _ in range(k):
            cr.step(0.3, ctrl.tau_c, ctrl._xf, ctrl._vf, ctrl._ff, ctrl.fdot, ctrl.fd,
                    ctrl.fd_d, ctrl.fd_dd, ctrl.in_contact, ctrl.feedforward, ctrl.dt)

    def part_inner(k):
        for i in range(k):
            ctrl._inner(cdata, fs[sel[i % n]])

    for fn in (floor, control, plant, part_update, part_cref, part_inner):  # warm-up
        fn(min(200, steps))
    out = {"nv": model.nv, "m": ts.m, "floor": _median_us(floor, steps, repeats),
           "control": _median_us(control, steps, repeats),
           "plant": _median_us(plant, steps, repeats)}
    ctrl.step(float(ts_[sel[-1]]), qs[sel[-1]], vs[sel[-1]], fs[sel[-1]])
    out["update"] = _median_us(part_update, steps, repeats)
    out["cref"] = _median_us(part_cref, steps, repeats)
    out["inner"] = _median_us(part_inner, steps, repeats)
    return out


def main(argv=None) -> int:
    """Run the benchmark, print the table and optionally write it as Markdown."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--out", help="also write the Markdown tables to this file")
    args = p.parse_args(argv)
    rows, parts = [], []
    for name in CONFIGS:
        r = bench(name, args.steps, args.repeats)
        rest = r["control"] - r["update"] - r["cref"] - r["inner"]
        parts.append(f"| {name} | {r['update']:.1f} | {r['cref']:.1f} | {r['inner']:.1f} | "
                     f"{rest:.1f} |")
        rows.append(
            f"| {name} | {r['nv']} | {r['m']} | {r['floor']:.1f} | {r['control']:.1f} | "
            f"{r['control'] / r['floor']:.2f} | {r['plant']:.1f} | {r['plant'] / r['floor']:.2f} | "
            f"{(r['control'] + r['plant']) / r['floor']:.2f} |")
    head = ("| robot | nv | task axes | floor [us] | control step [us] | control / floor | "
            "plant step [us] | plant / floor | (control + plant) / floor |\n"
            "|---|---|---|---|---|---|---|---|---|")
    table = head + "\n" + "\n".join(rows)
    table += ("\n\nParts of the control step [us]: TaskSpace.update (computeAllTerms + frame "
              "quantities), the FAT contact reference (FatContactTarget.step with its FatBank), "
              "the inner law (_inner: M^-1, Lambda, null space), and the rest of "
              "TaskController.step (profiles, phases, blending; by difference):\n\n"
              "| robot | TaskSpace.update | FAT contact reference | inner law | rest of step |\n"
              "|---|---|---|---|---|\n" + "\n".join(parts))
    print(table)
    if args.out:
        from fatimp_nd.results import atomic_write

        env = (f"Python {platform.python_version()}, Pinocchio {pin.__version__}, NumPy "
               f"{np.__version__}, {platform.machine()} ({platform.processor() or 'cpu'}); "
               f"medians of {args.repeats} repeats of {args.steps} calls")
        text = f"<!-- generated by benchmarks/bench_arms.py -->\n{table}\n\n{env}\n"
        atomic_write(Path(args.out), lambda f: Path(f).write_text(text))
    return 0


if __name__ == "__main__":
    sys.exit(main())
