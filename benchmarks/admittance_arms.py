"""The paper's case-1 surface on the Panda and the UR10: torque-level law against the
admittance interface of a position-controlled robot at 500 Hz.

    python benchmarks/admittance_arms.py [--kinds fat,impedance,jung,duan_avic,cao_dahi]
        [--duration 1.5] [--out FILE.md]

Each robot presses its tool down (task z = world -z) on a surface placed 5 mm below the
tool's start pose whose height and stiffness vary as in the paper's case 1 (+-4 mm with
period 2/3 s, k_e = 25 +- 10 kN/m with period 0.5 s), f_d = 20 + 5 sin(2 pi t / 0.5) N
after a 0.1 s ramp, estimates x_e' 4.4 mm beyond the mean surface and k_e' = 5e4 N/m
(the finger's case-1 errors), the other five axes held. Contact gains b_d = 100 N s/m,
k_d = 8000 N/m, k_f = 4 (the former torque-level case-1 gains of configs/panda_wipe.toml,
before stop 22).
Interfaces:

- ``torque``: ``controller.mode = "model_based"`` at 10 kHz (K = 50 N s/m);
- ``admittance``: ``controller.mode = "admittance"`` at 500 Hz, Panda with
  ``preset = "panda_fci"`` and ``rate = 500``, UR10 with ``preset = "ur_e_series"``;
  the servo runs at 10 kHz; the same gains;
- ``admittance_slow``: the same interface with gains for it: k_f = 1 (contact pole
  (k_d + k_f k_e) T_c / b_d = 0.66 at the mean k_e, against 2.16 with k_f = 4),
  jung / duan_avic / cao_dahi frequency 125 rad/s (b T_c / m = 0.5).

Prints (and writes with --out) one table: max |f - f_d| and RMS over [0.5 s, end],
contact losses, time without contact, the failure if the run stopped.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).parents[1]
sys.path.insert(0, str(REPO))

from fatimp_nd.build import build_robot, initial_state, task_space  # noqa: E402
from fatimp_nd.config import from_dict  # noqa: E402
from fatimp_nd.results import compute_metrics  # noqa: E402
from fatimp_nd.sim import Simulator  # noqa: E402

ROBOTS = {
    "panda": {"name": "panda", "q0": "default",
              "lock_joints": ["panda_finger_joint1", "panda_finger_joint2"],
              "frame": "panda_hand_tcp", "preset": {"preset": "panda_fci", "rate": 500.0}},
    "ur10": {"name": "ur10", "q0": [0.0, -1.9, 1.9, -1.57, -1.57, 0.0], "frame": "tool0",
             "preset": {"preset": "ur_e_series"}},
}


def raw_config(robot: str, kind: str, interface: str, duration: float, z0: float | None = None
               ) -> dict:
    """The experiment as a raw dict; z0 [m] is the tool's start coordinate on task z."""
    r = ROBOTS[robot]
    rob = {"name": r["name"], "q0": r["q0"]}
    if "lock_joints" in r:
        rob["lock_joints"] = r["lock_joints"]
    z0 = 0.0 if z0 is None else z0
    xe = z0 + 0.005  # task z points into the table: the surface 5 mm below the tool
    raw = {
        "name": f"{robot}_case1_{kind}_{interface}",
        "simulation": {"duration": duration, "dt": 1e-4, "control_dt": 1e-4, "log_dt": 1e-3},
        "robot": rob,
        "task": {"frame": r["frame"], "axes": ["x", "y", "z", "rx", "ry", "rz"],
                 "rotation_rpy": [math.pi, 0.0, 0.0],
                 "free_space": {"m_d": 1.0, "b_d": 200.0, "k_d": 1.0e4, "k_f": 1.0}},
        "axes": {
            "x": {"control": "position"}, "y": {"control": "position"},
            "rx": {"control": "position"}, "ry": {"control": "position"},
            "rz": {"control": "position"},
            "z": {
                "control": "force",
                "desired_position": {"type": "linear", "slope": 0.05, "offset": z0},
                "desired_force": {"type": "piecewise", "segments": [
                    {"start": 0.0, "profile": 0.0},
                    {"start": 0.1, "profile": {"type": "ramp", "t0": 0.1, "t1": 0.2,
                                               "v0": 0.0, "v1": 20.0}},
                    {"start": 0.2, "profile": {"type": "sine", "offset": 20.0,
                                               "amplitude": 5.0, "period": 0.5,
                                               "t0": 0.2}}]},
                "contact": {"b_d": 100.0, "k_d": 8000.0, "k_f": 4.0,
                            "xe_estimate": xe + 0.0044, "ke_estimate": 5.0e4},
                "environment": {
                    "position": {"type": "sine", "offset": xe, "amplitude": 0.004,
                                 "period": 2.0 / 3.0, "t0": 0.1},
                    "stiffness": {"type": "sine", "offset": 25000.0, "amplitude": 10000.0,
                                  "period": 0.5, "t0": 0.1}},
            },
        },
        "contact": {"detection": "scheduled", "time": 0.1, "blend_time": 0.05},
        "fat": {"terms": 11, "period": 2.0, "time_origin": "start",
                "rates": {"kdd": 10.0, "kd": 0.1, "kxd": 10.0, "kx": 1.0, "k": 0.1,
                          "kxx": 1.0}},
        "controller": {"kind": kind, "mode": "model_based", "K": 50.0},
        "metrics": {"window_start": 0.5},
    }
    if interface.startswith("admittance"):
        raw["controller"]["mode"] = "admittance"
        raw["admittance"] = dict(r["preset"])
    if interface == "admittance_slow":
        # gains for the 500 Hz command (docs/derivation.md, admittance): k_f = 1 puts the
        # first-order contact pole at (k_d + k_f k_e) T_c / b_d = 0.66 at the mean k_e
        # (0.86 at its peak), a third of the explicit limit 2 (k_f = 4: 2.16); the
        # zero-stiffness kinds get b T_c / m = 2 frequency T_c = 0.5
        raw["axes"]["z"]["contact"]["k_f"] = 1.0
        if kind in ("jung", "duan_avic", "cao_dahi"):
            raw["controller"][kind] = {"frequency": 125.0}
    return raw


def start_z(robot: str) -> float:
    """The tool's start coordinate on task z [m] (forward kinematics at q0)."""
    exp = from_dict(raw_config(robot, "fat", "torque", 1.0))
    rm = build_robot(exp)
    ts = task_space(exp, rm)
    q0, v0 = initial_state(exp, rm)
    ts.update_kinematics(q0, v0)
    return float(ts.x[2])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", default="fat,impedance,jung,duan_avic,cao_dahi")
    ap.add_argument("--robots", default="panda,ur10")
    ap.add_argument("--duration", type=float, default=1.5)
    ap.add_argument("--out")
    a = ap.parse_args(argv)
    rows = ["| robot | kind | interface | max \\|e_f\\| [N] | RMS [N] | contact losses | "
            "time without contact [s] | failure | wall [s] |",
            "|---|---|---|---:|---:|---:|---:|---|---:|"]
    for robot in a.robots.split(","):
        z0 = start_z(robot)
        for kind in a.kinds.split(","):
            for interface in ("torque", "admittance", "admittance_slow"):
                exp = from_dict(raw_config(robot, kind, interface, a.duration, z0))
                t0 = time.perf_counter()
                tr = Simulator(exp).run()
                wall = time.perf_counter() - t0
                m = compute_metrics(tr, exp.metrics.window_start, exp.metrics.window_end)
                mz = m["z"]
                fail = (m.get("failure") or "").replace("|", "/")[:80]

                def num(v, fmt="{:.3g}"):
                    return "-" if v is None or not np.isfinite(v) else fmt.format(v)

                row = (f"| {robot} | {kind} | {interface} | {num(mz.get('force_max_error'))} | "
                       f"{num(mz.get('force_rms_error'))} | {mz.get('contact_losses', '-')} | "
                       f"{num(mz.get('contact_loss_time'))} | {fail} | {wall:.1f} |")
                rows.append(row)
                print(row, flush=True)
    text = "\n".join(rows) + "\n"
    if a.out:
        Path(a.out).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
