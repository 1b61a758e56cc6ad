"""Case 1 at a 1 kHz controller on the geared finger (robot.armature = 2e-3 kg m^2, the
Faulhaber 1524 with n = 190 of docs/finger.md): the numbers behind docs/results.md, "Case 1
at a 1 kHz controller on a geared finger: the noise bound". No config is shipped (the
noise target is not met); these tests pin the design "D2" (finger_case1_lownoise with the
keys of :data:`D2`) and the bound: the FAT bank passes the sensor noise up to its loop
crossover omega_n, and the omega_n case 1 needs is far above the 1 kHz noise budget."""

from __future__ import annotations

import math
import sys
import tomllib

import numpy as np
import pinocchio as pin
import pytest

from fatimp_nd.check import sampled_fat_loop

from conftest import CONFIGS, load_raw

sys.path.insert(0, str(CONFIGS.parent / "benchmarks"))
import robustness  # noqa: E402

BASE = "finger_case1_lownoise.toml"
RATES = {"kdd": 10.0, "kd": 0.1, "kxd": 10.0, "kx": 1.0, "k": 0.1, "kxx": 1.0}  # printed case 1
#: the best geared 1 kHz design of docs/results.md (K [N s/m], b_d [N s/m], k_f, rates x2)
D2 = ["robot.armature=[2e-3,2e-3]", "simulation.dt=1e-4", "simulation.control_dt=1e-3",
      "controller.K=300.0", "axes.x.contact.b_d=800.0", "axes.x.contact.k_f=16.0",
      "fat.rates={kdd=20.0,kd=0.2,kxd=20.0,kx=2.0,k=0.2,kxx=2.0}",
      # D2 was measured before the base took the encoder feed-forward (finger6): off here
      "controller.encoder_feedforward={stiffness=0.0,cutoff=160.0}"]
LAM = 1.5  # [kg] Lambda_xx along case 1's path, 1.24-1.69 kg (test below)
SIGMA, T = 0.2, 1e-3  # [N] per sample, [s]


def _raw(sets=()) -> dict:
    return robustness._set(tomllib.loads((CONFIGS / BASE).read_text()), [*D2, *sets])


def test_d2_loads():
    exp = load_raw(_raw(), BASE)
    assert exp.simulation.control_dt == pytest.approx(1e-3)
    assert list(exp.robot.armature) == [2e-3, 2e-3]


def test_task_inertia_of_the_geared_finger():
    """Lambda_xx = 1 / (J M^-1 J^T)_xx at q0 with the armature on M's diagonal: 1.258 kg
    (bare: 4.8 g); the inner loop's sampled rate K T / lambda_min stays under 2."""
    m = pin.buildModelFromUrdf(str(CONFIGS.parent / "urdf" / "finger2dof.urdf"))
    q = np.array([-0.458966, 2.409459])
    out = []
    for a in (0.0, 2e-3):
        m.armature[:] = a
        d = m.createData()
        pin.computeJointJacobians(m, d, q)
        pin.framesForwardKinematics(m, d, q)
        J = pin.getFrameJacobian(m, d, m.getFrameId("tip"), pin.LOCAL_WORLD_ALIGNED)[:2]
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        out.append(np.linalg.inv(J @ np.linalg.inv(M) @ J.T))  # (2, 2) [kg]
    assert 0.004 < out[0][0, 0] < 0.006
    assert 1.2 < out[1][0, 0] < 1.3
    assert 300.0 * T / np.linalg.eigvalsh(out[1])[0] < 2.0


def test_d2_noise_model_and_its_crossover():
    """omega_n = sqrt(c Z.Z k_e / b_d) (793 rad/s, Z.Z = 6, k_e the mean 25 kN/m); the
    predicted noise-induced RMS (0.180 N; measured 0.176 N) is at least the flat-band
    sigma sqrt(T omega_n / pi) and over 5x the ~0.03 N that max <= 0.1 N allows."""
    m = robustness.noise_model(_raw(), lam=LAM)
    b, k = 800.0, 8000.0
    c = (b * b * 2 * (10.0 + 10.0 + 1.0) + k * k * 2 * (1.0 + 0.1)) / 50000.0
    assert m["c"] == pytest.approx(c, rel=1e-12)
    assert m["omega_n"] == pytest.approx(math.sqrt(c * 6 * 25000.0 / b), rel=1e-12)
    flat = SIGMA * math.sqrt(T * m["omega_n"] / math.pi)
    assert m["rms"] >= flat
    assert 0.15 < m["rms"] < 0.21
    # the same loop at 10 kHz: the per-sample sigma's density sigma^2 T is 10x lower
    m10 = robustness.noise_model(_raw(["simulation.control_dt=1e-4"]), lam=LAM)
    assert 2.9 < m["rms"] / m10["rms"] < 3.3


@pytest.mark.parametrize("b, kd, kf, s, terms", [
    (1600.0, 8000.0, 16.0, 1.0, 11), (1800.0, 8000.0, 8.0, 1.0, 11),
    (1800.0, 8000.0, 8.0, 3.0, 3), (800.0, 32000.0, 16.0, 0.3, 1)])
def test_the_bound_fast_banks_pass_the_noise(b, kd, kf, s, terms):
    """Every bank with omega_n >= 450 rad/s (what case 1's nominal 0.1 N needed, measured)
    has a predicted noise RMS >= 0.12 N at sigma 0.2 N, 1 kHz: 4x the budget."""
    rates = "{" + ",".join(f"{n}={v * s}" for n, v in RATES.items()) + "}"
    m = robustness.noise_model(_raw([f"axes.x.contact.b_d={b}", f"axes.x.contact.k_d={kd}",
                                     f"axes.x.contact.k_f={kf}", f"fat.rates={rates}",
                                     f"fat.terms={terms}"]), lam=LAM)
    assert m["omega_n"] >= 450.0
    assert m["rms"] >= 0.12


def test_sampled_fat_loop_d2_stable_lownoise_gains_not():
    """The sampled force loop (exact hold, 10 plant sub-steps) over m = 1.0-2.0 kg and
    k_e = 15-35 kN/m: D2 rho 0.885; the lownoise contact gains (b_d 3200, k_f 4) with the
    printed rates rho 1.067 (measured: leaves the joint range at t = 0.166 s)."""
    def rho(b, kf, s):
        q = {n: v * s for n, v in RATES.items()}
        return max(sampled_fat_loop(T, m, ke, 300.0, b, 8000.0, kf, 50000.0, q, 6.0,
                                    2 * math.pi * 300.0, "model", "desired", 10)
                   for m in (1.0, 1.25, 1.66, 2.0) for ke in (15e3, 25e3, 35e3))
    assert rho(800.0, 16.0, 2.0) < 0.9
    assert rho(3200.0, 4.0, 1.0) > 1.05


@pytest.mark.slow
def test_d2_nominal_meets_the_finger_target():
    """Ideal sensor, 1 kHz: measured 0.0840 N max, y RMS 0.014 mm, no contact loss."""
    from fatimp_nd.results import compute_metrics
    from fatimp_nd.sim import simulate

    m = compute_metrics(simulate(load_raw(_raw(), BASE)), 0.5)
    assert m["failure"] is None
    assert m["x"]["force_max_error"] <= 0.1  # [N] over [0.5, 1] s
    assert m["x"]["contact_losses"] == 0
    assert m["y"]["position_rms_error"] <= 0.5e-3  # [m]


@pytest.mark.slow
def test_d2_under_sensor_noise_misses_it():
    """sigma 0.2 N, seed 1: measured 0.662 N max (why no config ships: the noise bound)."""
    from fatimp_nd.results import compute_metrics
    from fatimp_nd.sim import simulate

    r = _raw()
    r["sensor"] = {"noise_std": SIGMA, "seed": 1}
    m = compute_metrics(simulate(load_raw(r, BASE)), 0.5)
    assert m["failure"] is None
    assert m["x"]["force_max_error"] > 0.4  # [N]: 4x the target, as the bound predicts
