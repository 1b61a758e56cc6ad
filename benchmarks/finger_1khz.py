"""The bare finger at a 1 kHz controller: the contact resonance against the Nyquist frequency
(case 1) and the printed surface step against the sample period (case 2).

    PYTHONPATH=. python benchmarks/finger_1khz.py [--T 1e-3]

``case 1``: along the contact path (the tip on the surface, x = x_e(t) + f_d(t) / k_e(t),
y = y_d(t)) the tip's apparent mass in x with the other task force held, m_x = 1 /
(J M^-1 J^T)_xx [kg], the surface's k_e(t) and omega T = sqrt(k_e / m_x) T: the contact
mode sits at or above the Nyquist frequency pi / T where omega T >= pi (there the sampled
velocity feedback K Z turns from damping to anti-damping; docs/results.md "1 kHz: the
encoder feed-forward").

``case 2``: the printed surface step at t_s (x_e drops by d towards the finger): with the
torque held by the zero-order hold from the last sample before t_s, the tip on the
undamped contact spring (penetration p0 = f_d / k_e before the step) oscillates about its
pre-step equilibrium with amplitude d and leaves the surface after t_loss = acos(-p0 / d) /
omega; if that is shorter than the time to the next sample, no controller acting at the
samples can keep the contact (docs/results.md, "Case 2 at 1 kHz: the step bound").
"""

from __future__ import annotations

import argparse
import math
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin

from fatimp_nd import profiles
from fatimp_nd.check import sampled_fat_loop

ROOT = Path(__file__).resolve().parents[1]


def _finger():
    m = pin.buildModelFromUrdf(str(ROOT / "urdf" / "finger2dof.urdf"))
    d = m.createData()
    fid = m.getFrameId("tip")
    l1 = float(m.jointPlacements[2].translation[0])  # [m] mcp -> pip
    l2 = float(m.frames[fid].placement.translation[0])  # [m] pip -> tip
    return m, d, fid, l1, l2


def apparent_mass(x: float, y: float) -> float:
    """m_x = 1 / (J M^-1 J^T)_xx [kg] at the tip position (x, y) [m], branch q2 > 0."""
    m, d, fid, l1, l2 = _finger()
    c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    q2 = math.acos(max(-1.0, min(1.0, c2)))
    q1 = math.atan2(y, x) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    q = np.array([q1, q2])
    pin.computeJointJacobians(m, d, q)
    pin.framesForwardKinematics(m, d, q)
    J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[:2]  # (2, 2)
    M = pin.crba(m, d, q)
    M = np.triu(M) + np.triu(M, 1).T
    Li = J @ np.linalg.solve(M, J.T)  # (2, 2) [1/kg]
    return 1.0 / float(Li[0, 0])


def _profiles(name: str):
    raw = tomllib.loads((ROOT / "configs" / name).read_text())
    ax, ay = raw["axes"]["x"], raw["axes"]["y"]
    env = ax["environment"]
    def mk(v):
        return profiles.profile_from_config(v, "axes").value
    return (mk(env["position"]), mk(env["stiffness"]), mk(ax["desired_force"]),
            mk(ay["desired_position"]), float(raw["contact"]["time"]))


def case1(T: float) -> list[dict]:
    xe, ke, fd, yd, tc = _profiles("finger_case1.toml")
    rows = []
    for t in np.arange(0.1, 1.0001, 0.05):
        k = ke(t)
        x = xe(t) + fd(t) / k
        m = apparent_mass(x, yd(t))
        rows.append({"t": round(float(t), 3), "m_x_g": m * 1e3, "ke": k,
                     "omegaT": math.sqrt(k / m) * T})
    return rows


KCS = (0.0, 2000.0, 2500.0, 4000.0, 7000.0, 8000.0)  # [N/m] encoder feed-forward k_c


def sampled(T: float, name: str = "finger_case1_delay2ms.toml", kcs=KCS) -> list[dict]:
    """The linearised sampled force loop (:func:`fatimp_nd.check.sampled_fat_loop`: the
    model-based law, F_e = f_d, ``xddot_r = "model"``, the FAT estimators' integral, exact
    hold) of the config's gains at each case-1 path point (m_x, k_e of :func:`case1`) for
    each encoder feed-forward k_c (the config's cutoff): its spectral radius (< 1 stable)."""
    raw = tomllib.loads((ROOT / "configs" / name).read_text())
    c, ctl = raw["axes"]["x"]["contact"], raw["controller"]
    rates = {k: float(v) for k, v in raw["fat"]["rates"].items()}
    zz = 1.0 + (int(raw["fat"]["terms"]) - 1) // 2
    wcx = 2.0 * math.pi * float(ctl["encoder_feedforward"]["cutoff"])
    K = float(ctl["K"])
    rows = []
    for r in case1(T):
        rho = [sampled_fat_loop(T, r["m_x_g"] * 1e-3, r["ke"], K, float(c["b_d"]),
                                float(c["k_d"]), float(c["k_f"]), float(c["ke_estimate"]),
                                rates, zz, 1.0, "model", "desired", 0, (kc, wcx))
               for kc in kcs]
        rows.append({"t": r["t"], "rho": rho})
    return rows


def case2(T: float) -> dict:
    xe, ke, fd, yd, tc = _profiles("finger_case2.toml")
    ts = 0.25333  # [s] the printed step (finger_case2.toml, x_e's second segment)
    before, after = xe(ts - 1e-9), xe(ts)
    k, f = ke(ts), fd(ts)
    p0 = f / k  # [m] penetration before the step
    dstep = before - after  # [m] the surface's jump towards the finger
    m = apparent_mass(before + p0, yd(ts))
    w = math.sqrt(k / m)
    t_loss = math.acos(-p0 / dstep) / w
    t_next = math.ceil(ts / T - 1e-9) * T - ts
    v_sep = w * math.sqrt(dstep * dstep - p0 * p0)
    return {"t_s": ts, "step_mm": dstep * 1e3, "ke": k, "fd": f, "m_x_g": m * 1e3,
            "omega": w, "t_loss_ms": t_loss * 1e3, "t_next_sample_ms": t_next * 1e3,
            "v_separation": v_sep}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--T", type=float, default=1e-3, help="control period [s]")
    a = ap.parse_args(argv)
    print(f"case 1, T = {a.T:g} s (pi / T = {math.pi / a.T:.0f} rad/s)")
    print("| t [s] | m_x [g] | k_e [N/m] | omega T |")
    print("|---:|---:|---:|---:|")
    for r in case1(a.T):
        mark = " (>= pi)" if r["omegaT"] >= math.pi else ""
        print(f"| {r['t']:.2f} | {r['m_x_g']:.2f} | {r['ke']:.0f} | {r['omegaT']:.2f}{mark} |")
    print("\nsampled loop, finger_case1_delay2ms's gains, spectral radius per k_c [N/m]")
    print("| t [s] | " + " | ".join(f"{k:g}" for k in KCS) + " |")
    print("|---:|" + "---:|" * len(KCS))
    for r in sampled(a.T):
        print(f"| {r['t']:.2f} | " + " | ".join(f"{x:.4f}" for x in r["rho"]) + " |")
    c = case2(a.T)
    print(f"\ncase 2 step at t_s = {c['t_s']} s: x_e jumps {c['step_mm']:.2f} mm towards the "
          f"finger, k_e = {c['ke']:.0f} N/m, f_d = {c['fd']:.1f} N, m_x = {c['m_x_g']:.2f} g, "
          f"omega = {c['omega']:.0f} rad/s: held torque, the contact is lost "
          f"{c['t_loss_ms']:.3f} ms after the step (separation speed "
          f"{c['v_separation']:.1f} m/s); the next sample comes "
          f"{c['t_next_sample_ms']:.3f} ms after it")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
