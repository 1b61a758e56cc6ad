"""The rows of docs/robots.md, "One wipe, every arm": configs/wipe_any_arm.toml with only
``[robot]`` and ``task.frame`` changed, run like ``fatimp run`` and scored over t >= 0.5 s.

    python benchmarks/wipe_any_arm.py [ARM ...] [--set KEY=JSON ...] [--condition NAME ...]

Prints one JSON line per arm (default: every arm below): max |f - f_d| on z [N], contact
losses, torque saturations, joint-speed violations and the peak speed / URDF limit, path
and orientation RMS [mm, mrad]. ``--set controller.K=[...]`` or
``--set simulation.control_dt=1e-3`` changes a key (dotted path, JSON value) on every arm.
``--condition NAME`` (repeatable: every arm runs under each, in turn) applies one issue-9
item-6 condition exactly as ``benchmarks/robustness.py`` defines it (its ``CONDITIONS``:
model_-20, model_+20, noise_0.2N, delay_2ms, filter_500Hz, rate_1kHz; ``nominal`` = none)
after the ``--set`` keys, and adds ``"condition"`` to each line; without it the output is
unchanged.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

UR_Q0 = [0.0, -1.9, 1.9, -1.57, -1.57, 0.0]
PANDA_LOCK = ["panda_finger_joint1", "panda_finger_joint2"]
#: arm -> ([robot] table, task.frame)
ARMS = {
    "panda": ({"name": "panda", "lock_joints": PANDA_LOCK, "q0": "default"}, "panda_hand_tcp"),
    "panda_collision": ({"name": "panda_collision", "lock_joints": PANDA_LOCK,
                         "q0": "default"}, "panda_hand_tcp"),
    **{n: ({"name": n, "q0": UR_Q0}, "tool0") for n in (
        "ur5", "ur5_limited", "ur5_gripper", "ur3", "ur10", "ur10_limited", "ur3_limited",
        "ur3_gripper")},
    "kinova": ({"name": "kinova", "q0": "arm_up"}, "j2s6s200_end_effector"),
    "xarm7": ({"name": "xarm7", "q0": [0, 0.3, 0, 1.2, 0, 0.9, 0]}, "link_eef"),
    "z1": ({"name": "z1", "lock_joints": ["jointGripper"],
            "q0": [0.0, 1.2, -1.2, 0.0, 0.0, 0.0]}, "gripperStator"),
    "baxter": ({"name": "baxter", "lock_joints": [
        "head_pan", "l_gripper_l_finger_joint", "l_gripper_r_finger_joint", "right_s0",
        "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2",
        "r_gripper_l_finger_joint", "r_gripper_r_finger_joint"],
        "q0": [0, -0.5, 0, 1.5, 0, 0.6, 0]}, "left_gripper"),
    "talos_arm": ({"name": "talos_arm", "lock_joints": ["gripper_left_joint"],
                   "q0": [1.0, 0.3, -1.5, 0.3, -0.3, 0.1]}, "wrist_left_ft_tool_link"),
    "tiago_no_hand": ({"name": "tiago_no_hand", "lock_joints": [
        "torso_lift_joint", "head_1_joint", "head_2_joint", "wheel_left_joint",
        "wheel_right_joint"], "q0": [0.2, -1.34, -0.2, 1.94, -1.57, 1.37, 0]},
        "arm_tool_link"),
    "bravo7_no_ee": ({"name": "bravo7_no_ee", "q0": [0, 2.0, 1.2, 0, 1.2, 0]},
                     "end_effector_ball"),
}


def conditions() -> dict:
    """benchmarks/robustness.py's item-6 conditions (name -> raw dict -> raw dict)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import robustness

    return {"nominal": lambda raw: raw, **robustness.CONDITIONS}


def raw_config(arm: str, changes: dict | None = None, condition: str | None = None) -> dict:
    """configs/wipe_any_arm.toml as a dict, with the arm's [robot] and task.frame, the
    changes (dotted key -> value) and then the condition (a name of :func:`conditions`)."""
    import tomllib

    raw = tomllib.loads((ROOT / "configs" / "wipe_any_arm.toml").read_text())
    robot, frame = ARMS[arm]
    raw["robot"], raw["task"]["frame"] = robot, frame
    for key, value in (changes or {}).items():
        d = raw
        ks = key.split(".")
        for k in ks[:-1]:
            d = d.setdefault(k, {})
        d[ks[-1]] = value
    return raw if condition is None else conditions()[condition](raw)


def row(arm: str, changes: dict | None = None, condition: str | None = None) -> dict:
    """The table's figures for one arm (under the condition, if given)."""
    from fatimp_nd.config import from_dict
    from fatimp_nd.results import compute_metrics
    from fatimp_nd.sim import Simulator

    exp = from_dict(raw_config(arm, changes, condition),
                    source=ROOT / "configs" / "wipe_any_arm.toml")
    m = compute_metrics(Simulator(exp).run(), 0.5)
    z = m["z"]
    head = {"arm": arm} if condition is None else {"arm": arm, "condition": condition}
    return {**head, "max_force_error_N": round(z["force_max_error"], 4),
            "contact_losses": z["contact_losses"], "torque_saturations": m["torque_saturations"],
            "speed_violations": m["velocity_violations"],
            "peak_speed_ratio": round(m["max_velocity_ratio"], 3),
            "path_rms_mm": round(m["path_rms_error"] * 1e3, 4),
            "orientation_rms_mrad": round(m["orientation_rms_error"] * 1e3, 4),
            "failure": m["failure"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("arms", nargs="*", help=f"default: all of {', '.join(ARMS)}")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=JSON")
    ap.add_argument("--condition", action="append", default=[], choices=list(conditions()),
                    help="an item-6 condition of benchmarks/robustness.py (repeatable)")
    a = ap.parse_args()
    bad = [x for x in a.arms if x not in ARMS]
    if bad:
        ap.error(f"unknown arm {bad[0]!r}; known: {', '.join(ARMS)}")
    changes = {}
    for kv in a.set:
        k, _, v = kv.partition("=")
        changes[k] = json.loads(v)
    for arm in a.arms or list(ARMS):
        for cond in a.condition or [None]:
            print(json.dumps(row(arm, changes, cond)), flush=True)


if __name__ == "__main__":
    main()
