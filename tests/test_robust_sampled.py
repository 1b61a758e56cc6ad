"""The robust law's sampled-data boundary layer (issue 9, item 4), the bounds of eq. (29)
against the sampled M, C, G, robot.armature, the derivative-free xddot_r (item 5), the
desired-force feed-forward and the load-time gain checks (item 6, fatimp_nd/check.py)."""

import copy
import math
import tomllib

import numpy as np
import pinocchio as pin
import pytest

from fatimp_nd.build import auto_bounds
from fatimp_nd.check import Finding, findings, lambda_inverse
from fatimp_nd.exceptions import ConfigError
from fatimp_nd.results import compute_metrics
from fatimp_nd.sim import Simulator, simulate

from conftest import CONFIGS, load_raw, slow_except


def _robust(raw, **kw):
    r = copy.deepcopy(raw)
    r["controller"].update({"mode": "robust", "delta_z": "sampled", "K": 4.0, **kw})
    return r


def _raw(name):
    return copy.deepcopy(tomllib.loads((CONFIGS / name).read_text()))


def _checks(raw, name="finger_case1.toml"):
    return {f.check.split(" (")[0]: f for f in findings(load_raw(raw, name))}


def test_bounds_dominate_the_sampled_M_C_G_norms(case1_raw):
    """eq. (29): K1 >= |Lambda|, K2 >= |C_x xdot| / |xdot|^2, K3 >= |p| at fresh samples of
    the auto box (q0 +- auto_radius within the joint limits, other seed), and
    lambda_low <= lambda_min(Lambda) there; the margins measured: <= 0.67 of each bound."""
    sim = Simulator(load_raw(_robust(case1_raw)))
    c, model = sim.ctrl, sim.robot.model
    K1, K2, K3 = c.K1[0], c.K2[0], c.K3[0]
    T = sim.exp.simulation.control_dt
    lam_low = (c.K + 1.0 / c.law.layer_inv_gain) * T / sim.exp.controller.loop_gain
    np.testing.assert_allclose(lam_low, lam_low[0], rtol=1e-12)  # one lambda_low per law
    lam_low = lam_low[0]
    q0 = np.array(sim.exp.robot.q0)
    r = sim.exp.controller.auto_radius
    lo = np.maximum(model.lowerPositionLimit, q0 - r)
    hi = np.minimum(model.upperPositionLimit, q0 + r)
    rng = np.random.default_rng(11)
    data = model.createData()
    ts = sim.ts
    checked = 0
    for _ in range(80):
        q = lo + (hi - lo) * rng.random(2)
        ts.update_kinematics(q, np.zeros(2))
        J = ts.J.copy()
        sv = np.linalg.svd(J, compute_uv=False)
        if sv[-1] < 0.05 * sv[0]:
            continue
        Minv = pin.computeMinverse(model, data, q)
        Minv = np.triu(Minv) + np.triu(Minv, 1).T
        Lam = np.linalg.inv(J @ Minv @ J.T)
        g = pin.computeGeneralizedGravity(model, data, q)
        Jst = Lam @ J @ Minv
        assert np.linalg.norm(Lam, 2) <= K1
        assert np.linalg.norm(Jst @ g) <= K3
        assert np.linalg.eigvalsh(Lam)[0] >= lam_low
        # C_x xdot at unit task speed: J^{#T} C(q, v) v - Lambda Jdot v, v = J^-1 xdot
        for ang in np.linspace(0.0, math.pi, 5):
            xd = np.array([math.cos(ang), math.sin(ang)])
            v = np.linalg.solve(J, xd)
            ts.update_kinematics(q, v)
            mu = Jst @ (pin.nonLinearEffects(model, data, q, v) - g) - Lam @ ts.Jdv
            assert np.linalg.norm(mu) <= K2
        checked += 1
    assert checked >= 50


def test_auto_bounds_lower_value_is_the_sampled_minimum(case1_raw):
    sim = Simulator(load_raw(case1_raw))
    q0 = np.array(sim.exp.robot.q0)
    kM, kC, kG, kL = auto_bounds(sim.robot, sim.ts, q_center=q0, radius=1.0, lower=True)
    assert auto_bounds(sim.robot, sim.ts, q_center=q0, radius=1.0) == (kM, kC, kG)
    # the finger's task-space inertia: lambda_min ~ 2.8-3 g, far below lambda_max
    assert 2.0e-3 < kL < 3.0e-3 < kM


@pytest.mark.parametrize("loop_gain", slow_except([0.5, 1.0, 1.5], keep={1}))  # quick: one
def test_sampled_layer_slope_and_saturation_in_the_law(case1_raw, loop_gain):
    """The inner law itself (control.py), robust with delta_z = "sampled": for |Z| << delta
    its task force is -(loop_gain lambda_low / T) Z whatever K_s, lambda_low the sampled
    minimum eigenvalue / auto_margin; for |Z| >> delta, -K Z - K_s sign(Z) (the bound)."""
    sim = Simulator(load_raw(_robust(case1_raw, loop_gain=loop_gain)))
    c, T = sim.ctrl, sim.exp.simulation.control_dt
    q0 = np.array(sim.exp.robot.q0)
    kL = auto_bounds(sim.robot, sim.ts, q_center=q0, radius=1.0, lower=True)[3]
    budget = loop_gain * kL / sim.exp.controller.auto_margin / T  # [N s/m]
    v0 = np.array([0.3, -0.2])  # [rad/s] so that K2 |xdot| |xdot_r| is not 0
    c.step(0.0, q0, v0, np.zeros(2))
    data = c.ts.update(q0, v0)
    J = c.ts.J.copy()
    nx = np.linalg.norm(c.ts.xdot)
    Ks = (c.K1 * np.linalg.norm(c.xddot_r) + c.K2 * nx * np.linalg.norm(c.xdot_r) + c.K3)

    def force(z):
        c.Z[:] = z
        return np.linalg.solve(J.T, c._inner(data, np.zeros(2)).copy())

    for i in range(2):
        z = np.zeros(2)
        z[i] = 1e-7  # [m/s] << delta = K_s / g ~ 0.04 m/s
        slope = -(force(z) - force(-z))[i] / 2e-7
        assert slope == pytest.approx(budget, rel=1e-4)
        g = budget - c.K[i]
        for zi in (0.1, 1.0, 1e3):  # up to >> delta: the term saturates at the bound K_s
            z[i] = zi
            Fs = force(z)[i] + c.K[i] * zi
            assert Fs == pytest.approx(-Ks[i] * zi / (zi + Ks[i] / g), rel=1e-6)
            assert -Ks[i] < Fs < 0.0
        assert Fs == pytest.approx(-Ks[i], rel=1e-2)


def test_sampled_layer_rejects_K_above_the_budget(case1_raw):
    with pytest.raises(ConfigError, match="controller.K"):
        Simulator(load_raw(_robust(case1_raw, K=100.0)))


def test_sampled_delta_z_is_unused_by_the_model_based_law(case1_raw):
    """delta_z = "sampled" sizes the robust law's layer; the model-based law has none, so
    it builds with it (build.inner_law: delta_z nan; it raised a bare ValueError from the
    layout before) and steps as with the fixed layer: the same torques, bit for bit."""
    taus = []
    for dz in ("sampled", 1e-3):
        r = copy.deepcopy(case1_raw)
        r["controller"]["delta_z"] = dz
        sim = Simulator(load_raw(r))
        c, T = sim.ctrl, sim.exp.simulation.control_dt
        assert c.mode == "model_based" and math.isnan(c.delta_z) == (dz == "sampled")
        q, v = np.array(sim.exp.robot.q0), np.array([0.3, -0.2])  # [rad], [rad/s]
        taus.append([c.step(k * T, q + k * T * v, v, np.full(2, 0.1 * k)).copy()
                     for k in range(20)])  # f_meas [N]: into contact
    np.testing.assert_array_equal(taus[0], taus[1])
    assert np.isfinite(taus[0]).all()


def test_delta_z_and_new_keys_are_validated(case1_raw):
    for kw, key in (({"delta_z": "wide"}, "controller.delta_z"),
                    ({"loop_gain": 2.0}, "controller.loop_gain"),
                    ({"lambda_min": -1.0}, "controller.lambda_min"),
                    ({"xddot_r": "exact"}, "controller.xddot_r"),
                    ({"force_feedforward": "sensor"}, "controller.force_feedforward")):
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            load_raw(_robust(case1_raw, **kw))


def test_robot_armature_reaches_crba_for_controller_and_plant(case1_raw):
    r = copy.deepcopy(case1_raw)
    r["robot"]["armature"] = [5e-4, 2e-4]
    r["plant"] = {"armature": [1e-4, 0.0]}
    sim = Simulator(load_raw(r))
    q = np.array(sim.exp.robot.q0)
    from fatimp_nd.shipped import robot_urdf  # case 1 names the shipped finger

    m0 = pin.buildModelFromUrdf(str(sim.exp.robot.urdf or robot_urdf("finger2dof")))
    M0 = pin.crba(m0, m0.createData(), q)
    for model, arm in ((sim.robot.model, [5e-4, 2e-4]), (sim.plant.model, [6e-4, 2e-4])):
        M = pin.crba(model, model.createData(), q)
        np.testing.assert_allclose(np.diag(M - M0), arm, atol=1e-15)
    r["robot"]["armature"] = [5e-4]
    with pytest.raises(ConfigError, match=r"robot\.armature"):
        Simulator(load_raw(r))


def test_desired_force_feedforward_is_blend_times_fd(case1_raw):
    """F_e = s f_d on the force axis (s the contact blend), 0 on the position axis: two
    controllers fed the same inputs differ in tau by exactly J^T (s f_d - f_meas)."""
    sims = []
    for ff in ("measured", "desired"):
        r = copy.deepcopy(case1_raw)
        r["controller"]["force_feedforward"] = ff
        sims.append(Simulator(load_raw(r)))
    a, b = sims[0].ctrl, sims[1].ctrl
    q = np.array(sims[0].exp.robot.q0)
    v = np.zeros(2)
    f = np.array([3.0, 0.5])  # [N] a measured force on x and (spurious) on y
    dt = sims[0].exp.simulation.control_dt
    for k in range(int(round(0.09 / dt))):  # contact at 0.0833 s, blend 10 ms: s in (0, 1)
        ta = a.step(k * dt, q, v, f).copy()
        tb = b.step(k * dt, q, v, f).copy()
    s, fd = b.s_blend[0], b.fd[0]
    assert 0.0 < s < 1.0 and fd > 0.0
    J = sims[0].ctrl.ts.J
    np.testing.assert_allclose(tb - ta, J.T @ (np.array([s * fd, 0.0]) - f), atol=1e-12)


def test_shipped_configs_give_no_load_time_warning():
    for name in ("finger_case1.toml", "finger_case2.toml", "finger_case1_robust.toml",
                 "finger_case2_robust.toml", "finger_case1_continuous.toml",
                 "finger_case1_lownoise.toml"):
        assert findings(load_raw(_raw(name), name)) == [], name


def test_inner_loop_check_is_rho_T_Lambda_inv_K(case1_raw):
    r = copy.deepcopy(case1_raw)
    r["simulation"]["control_dt"] = 1e-3
    exp = load_raw(r)
    sim = Simulator(exp)
    Linv = lambda_inverse(sim.parts, exp)
    K = np.asarray(sim.ctrl.law.K, float)
    rho = float(np.max(np.abs(np.linalg.eigvals(1e-3 * Linv * K[None, :]))))
    f = {x.check.split(" (")[0]: x for x in findings(exp, sim.parts)}
    assert f["inner loop"].value == pytest.approx(rho, rel=1e-12)
    assert rho > 5.0  # the shipped K = 16 at 1 kHz: 5.5 (diverges from ~1.8)
    assert "FAT loop" in f and "contact loop rate" in f
    assert isinstance(f["inner loop"], Finding)
    s = str(f["inner loop"])
    assert "\n" not in s and s.startswith("controller.K: inner loop:")


def test_fixed_delta_z_warns_on_the_layer_and_the_K1_loop(case1_raw):
    r = copy.deepcopy(case1_raw)
    r["controller"].update(mode="robust", delta_z=1e-3)
    f = _checks(r)
    assert f["robust boundary layer"].value > 10.0  # ~18 at q0 (predicted chatter > 2)
    assert 3.0 < f["robust K1 loop"].value < 5.0  # K1 lambda_f T / lambda_min ~ 3.7
    assert "FAT loop through a non-cancelling inner loop" in f  # the shipped gains: P >> 1


def test_sensor_lag_checks(case1_raw):
    r = copy.deepcopy(case1_raw)
    r["sensor"] = {"cutoff": 500.0}
    assert "FAT loop vs sensor and actuator lag" in _checks(r)
    r = copy.deepcopy(case1_raw)
    r["sensor"] = {"delay": 2e-3}
    f = _checks(r)
    ff = f["measured-force feed-forward"]
    # tau / (pi sqrt(m_x / (2 k_e'))), m_x = 1 / (Lambda^-1)_xx at q0
    exp = load_raw(r)
    sim = Simulator(exp)
    mx = 1.0 / lambda_inverse(sim.parts, exp)[0, 0]
    assert ff.value == pytest.approx(2e-3 / (math.pi * math.sqrt(mx / 1e5)), rel=1e-9)
    r["controller"]["force_feedforward"] = "desired"
    assert "measured-force feed-forward" not in _checks(r)


@pytest.mark.slow
@pytest.mark.parametrize("scale", [0.8, 1.2])
def test_robust_case1_keeps_the_target_under_model_error(scale):
    """Item 4's target: the robust law with the nominal model, the plant +-20 % in every
    link's mass and inertia plus joint friction: max force error <= 0.1 N over [0.5, 1] s,
    no contact loss, y RMS <= 0.5 mm (measured 0.049 N, 0, ~0.01 mm)."""
    r = _raw("finger_case1_robust.toml")
    r["plant"] = {"mass_scale": scale, "inertia_scale": scale, "viscous_friction": 0.003,
                  "coulomb_friction": 0.003}
    m = compute_metrics(simulate(load_raw(r, "finger_case1_robust.toml")), 0.5)
    assert m["failure"] is None
    assert m["x"]["force_max_error"] <= 0.1 and m["x"]["contact_losses"] == 0
    assert m["y"]["position_rms_error"] <= 0.5e-3


@pytest.mark.slow
def test_printed_robust_law_still_fails_as_issue_9_reports(case1_raw):
    """The paper's fixed delta_z with the shipped contact gains: the chatter of cause 1-3
    (the run stops at a joint limit well before 0.5 s) - the reason "sampled" exists."""
    r = copy.deepcopy(case1_raw)
    r["controller"].update(mode="robust", delta_z=1e-3)
    r["simulation"]["duration"] = 0.3
    r["metrics"] = {"window_start": 0.1}  # below the shortened duration (checked at load)
    traj = simulate(load_raw(r))
    assert traj.failure is not None


@pytest.mark.slow
def test_derivative_free_xddot_r_runs_both_cases():
    """Item 5: xddot_r = "model" (edot_f from the FAT model) keeps both cases within
    0.1 N (measured 0.025 / 0.082 N) where "zero" diverges."""
    for name in ("finger_case1.toml", "finger_case2.toml"):
        r = _raw(name)
        r["controller"]["xddot_r"] = "model"
        m = compute_metrics(simulate(load_raw(r, name)), 0.5)
        assert m["failure"] is None and m["x"]["force_max_error"] < 0.1, name
        assert m["x"]["contact_losses"] == 0, name


def test_run_prints_each_finding_as_one_warning_line(case1_raw, tmp_path):
    from fatimp_nd.runner import run_experiment

    r = copy.deepcopy(case1_raw)
    r["simulation"].update(control_dt=1e-3, duration=0.02)
    r["metrics"] = {"window_start": 0.01}
    lines = []
    # the findings are printed before the run; the figures are not what this checks
    run_experiment(load_raw(r), tmp_path / "run", echo=lines.append, plots=False)
    warn = [x for x in lines if x.startswith("fatimp: warning: ")]
    assert any(x.startswith("fatimp: warning: controller.K: inner loop:") for x in warn)
    assert all("\n" not in x for x in warn)
    assert len(warn) == len(findings(load_raw(r)))


def test_robust_scenario_library_is_generated_and_loads():
    """configs/scenarios/robust/ (item 7) is exactly what benchmarks/robustness.py writes."""
    import subprocess
    import sys

    from fatimp_nd.config import load

    root = CONFIGS.parent
    r = subprocess.run([sys.executable, str(root / "benchmarks" / "robustness.py"),
                        "scenarios", "--check"], capture_output=True, text=True, cwd=root)
    assert r.returncode == 0, r.stdout + r.stderr
    files = sorted((CONFIGS / "scenarios" / "robust").glob("*.toml"))
    assert len(files) == 30
    for p in files:
        exp = load(p)
        assert exp.name == p.stem


def test_zoh_plant_substeps_converge_to_the_exact_hold():
    """m xddot = F - k x held over T: semi-implicit Euler with many sub-steps -> the closed
    form (cos, sin of w T); one sub-step is the simulator's plant at dt = control_dt."""
    from fatimp_nd.check import _zoh_plant

    T, m, k = 1e-4, 0.005, 35000.0
    P0, G0 = _zoh_plant(T, m, k, 0)
    w = math.sqrt(k / m)
    assert P0[0, 0] == pytest.approx(math.cos(w * T), rel=1e-14)
    assert G0[1] == pytest.approx(math.sin(w * T) / (m * w), rel=1e-14)
    P, G = _zoh_plant(T, m, k, 4000)
    np.testing.assert_allclose(P, P0, rtol=0, atol=2e-4 * np.abs(P0).max())
    np.testing.assert_allclose(G, G0, rtol=1e-3)  # first order in T / substeps
    P1, G1 = _zoh_plant(T, m, k, 1)
    assert G1[0] == pytest.approx(T * T / m, rel=1e-14)  # x+ = x + T v+: twice the hold's


def test_fat_loop_under_zero_order_hold_filtered_derivative(case1_raw):
    """The issue-9 finding: case 1's gains with the filtered force derivative are stable with
    the simulator's plant at dt = control_dt (rho < 1) and unstable on a continuous plant
    (measured: dt = 1e-5 / control_dt = 1e-4 stops at t = 0.244 s); the derivative-free
    edot_f (xddot_r = "model") is stable on both; the load-time check says so when the
    plant step is finer than the control period."""
    from fatimp_nd.check import sampled_fat_loop

    q = dict(kxd=10.0, kx=1.0, kdd=10.0, kd=0.1, kxx=1.0, k=0.1)
    wc = 2.0 * math.pi * 300.0
    args = (1e-4, 0.01, 35000.0, 16.0, 100.0, 32000.0, 8.0, 50000.0, q, 6.0, wc)
    assert sampled_fat_loop(*args, substeps=1) < 0.99
    assert sampled_fat_loop(*args, substeps=0) > 1.05
    assert sampled_fat_loop(*args, edot="model", substeps=0) < 0.95
    assert sampled_fat_loop(*args, edot="model", substeps=1) < 0.95
    r = copy.deepcopy(case1_raw)
    assert "FAT loop under a zero-order hold" not in _checks(r)  # dt = control_dt: stable
    r["simulation"]["dt"] = 1e-5
    f = _checks(r)["FAT loop under a zero-order hold"]
    assert f.value > 1.0 and f.key == "controller.xddot_r" and f.suggestion == '"model"'
    r["controller"]["xddot_r"] = "model"
    assert "FAT loop under a zero-order hold" not in _checks(r)
    c = _raw("finger_case1_continuous.toml")
    assert findings(load_raw(c, "finger_case1_continuous.toml")) == []


@pytest.mark.slow
def test_lownoise_case1_keeps_the_target_under_sensor_noise():
    """configs/finger_case1_lownoise.toml (item 6, noise): sigma = 0.2 N white sensor noise,
    seed 1: max force error <= 0.1 N over [0.5, 1] s, no contact loss, y RMS <= 0.5 mm
    (measured 0.0687 N; the shipped case 1 gives 1.01 N)."""
    name = "finger_case1_lownoise.toml"
    r = _raw(name)
    r["sensor"] = {"noise_std": 0.2, "seed": 1}
    m = compute_metrics(simulate(load_raw(r, name)), 0.5)
    assert m["failure"] is None
    assert m["x"]["force_max_error"] <= 0.1 and m["x"]["contact_losses"] == 0
    assert m["y"]["position_rms_error"] <= 0.5e-3


def test_zoh_check_takes_the_axis_gain_of_a_full_K(monkeypatch):
    """The automatic full K = omega Lambda(q0) at a control period coarser than the plant
    step (wipe_any_arm at 1 kHz): the zero-order-hold check used to raise a TypeError
    (float of a matrix row); it now models the axis with its apparent mass m_i =
    1 / (Lambda^-1)_ii and the gain (Lambda^-1 K)_ii m_i = omega m_i."""
    import fatimp_nd.check as chk

    raw = _raw("wipe_any_arm.toml")
    raw["simulation"]["control_dt"] = 1e-3
    exp = load_raw(raw, "wipe_any_arm.toml")
    seen = []
    real = chk._zoh_finding

    def spy(exp_, name, T, m, K, *a):
        seen.append((m, K))
        return real(exp_, name, T, m, K, *a)

    monkeypatch.setattr(chk, "_zoh_finding", spy)
    out = findings(exp)
    assert all(isinstance(f, Finding) for f in out)
    assert len(seen) == 1
    m, K = seen[0]
    omega = 100.0  # controller.bandwidth "auto" at 1 kHz: min(0.1 / T, 200) 1/s
    assert K == pytest.approx(omega * m, rel=1e-9)
