"""Microseconds per control step and per plant step, beside the Pinocchio floor.

The floor is ``pin.computeAllTerms`` + ``pin.aba`` on the same model, measured in
the same run; ratios are what to compare across machines. Medians over repeats.

    python benchmarks/bench_step.py [--repeats 15] [--calls 2000] [CONFIG ...]

Default configs: the finger (case 1), the Panda wipe and the UR5 polish. Goal: one
simulated step (controller + plant) <= 8x the floor. ``benchmarks/bench_arms.py``
breaks the arms' control step into its parts.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from fatimp_nd import config
from fatimp_nd.sim import Simulator

ROOT = Path(__file__).resolve().parents[1]


def _median_us(fn, calls: int, repeats: int) -> float:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        out.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(out)


def bench(path: Path, calls: int, repeats: int) -> dict[str, float]:
    exp = config.load(path)
    sim = Simulator(exp)
    model = sim.robot.model
    data = model.createData()
    q = sim.q0.copy()
    v = np.full(model.nv, 0.1)
    tau = np.zeros(model.nv)

    def floor():
        pin.computeAllTerms(model, data, q, v)
        pin.aba(model, data, q, v, tau)

    # controller in its contact phase: run it to t_c + 0.05 s first
    ctrl = sim.ctrl
    ctrl.reset()
    dtc = exp.simulation.control_dt
    f = np.zeros(len(exp.task.axes))
    f[[i for i, a in enumerate(exp.task.axes) if a.is_force]] = 20.0
    t = 0.0
    while t < exp.contact.time + 0.05:
        ctrl.step(t, q, v, f)
        t += dtc
    state = {"t": t}

    def control():
        state["t"] += dtc
        ctrl.step(state["t"], q, v, f)

    ts, env = sim.ts, sim.env
    dt = exp.simulation.dt
    qq, vv = q.copy(), v.copy()
    jtf = np.zeros(model.nv)
    pdata = ts.data

    tau_tot = np.zeros(model.nv)
    dv = np.zeros(model.nv)

    def plant():  # the simulator's per-step plant work (sim.Simulator.run)
        ts.update_contact(qq, vv)
        fe = env.evaluate(0.3, ts.x, ts.xdot)
        ts.J.T.dot(fe, out=jtf)
        np.subtract(tau, jtf, out=tau_tot)
        a = pin.aba(model, pdata, qq, vv, tau_tot)
        np.multiply(a, dt, out=dv)
        np.add(v, dv, out=vv)  # v + dt a, from the fixed v: the same work each call
        np.multiply(vv, dt, out=dv)
        np.add(q, dv, out=qq)
        qq[:] = q

    res = {
        "floor_us": _median_us(floor, calls, repeats),
        "control_us": _median_us(control, calls, repeats),
        "plant_us": _median_us(plant, calls, repeats),
    }
    # whole simulated step, logging included, from a short run
    short = exp.with_changes(simulation=type(exp.simulation)(
        duration=min(exp.simulation.duration, 0.2), dt=dt, control_dt=dtc,
        log_dt=exp.simulation.log_dt, joint_limit_margin=exp.simulation.joint_limit_margin))
    walls = []
    for _ in range(max(3, repeats // 5)):
        s = Simulator(short, robot=sim.robot)
        t0 = time.perf_counter()
        s.run()
        walls.append((time.perf_counter() - t0) / round(short.simulation.duration / dt) * 1e6)
    res["sim_step_us"] = statistics.median(walls)
    return res


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("configs", nargs="*", default=[
        str(ROOT / "configs" / n) for n in ("finger_case1.toml", "panda_wipe.toml",
                                            "ur5_polish.toml", "panda_wipe_1khz.toml")])
    p.add_argument("--repeats", type=int, default=15)
    p.add_argument("--calls", type=int, default=2000)
    a = p.parse_args(argv)
    print(f"{'config':24s} {'floor':>8s} {'control':>8s} {'plant':>8s} {'ctl+plant':>9s} "
          f"{'sim step':>9s} {'ratio':>6s} {'sim ratio':>9s}   [us, median of {a.repeats}]")
    for c in a.configs:
        r = bench(Path(c), a.calls, a.repeats)
        both = r["control_us"] + r["plant_us"]
        print(f"{Path(c).stem:24s} {r['floor_us']:8.2f} {r['control_us']:8.2f} "
              f"{r['plant_us']:8.2f} {both:9.2f} {r['sim_step_us']:9.2f} "
              f"{both / r['floor_us']:6.1f} {r['sim_step_us'] / r['floor_us']:9.1f}")


if __name__ == "__main__":
    main()
