"""The MuJoCo plant (``[plant] engine = "mujoco"``): same model, same spring, same runs.

Numbers: M(q) and free-space joint trajectories against Pinocchio's (the model conversion
and the integration), MuJoCo's static contact force against k_e (x - x_e) and against the
leak formula of docs/mujoco.md, the force's sign and frame, friction's direction, every
controller kind on both plants, and the user errors.
"""

from __future__ import annotations

import copy
import math
import sys
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

mujoco = pytest.importorskip("mujoco")

from fatimp_nd.build import build  # noqa: E402
from fatimp_nd.compare import configure  # noqa: E402
from fatimp_nd.config import from_dict, load  # noqa: E402
from fatimp_nd.controllers import KINDS  # noqa: E402
from fatimp_nd.exceptions import ConfigError  # noqa: E402
from fatimp_nd.plant_mujoco import MISSING, MujocoPlant  # noqa: E402
from fatimp_nd.results import compute_metrics  # noqa: E402
from fatimp_nd.sim import Simulator  # noqa: E402

from conftest import slow_except  # noqa: E402

REPO = Path(__file__).parents[1]
CONFIGS = REPO / "configs"

#: free-space tolerance over 0.1 s [rad]; measured <= 1e-14 (docs/mujoco.md)
FREE_SPACE_TOL = 1e-9


def raw_of(name: str) -> dict:
    return tomllib.loads((CONFIGS / f"{name}.toml").read_text())


def experiment(raw: dict, engine: str | None, duration: float | None = None, **plant):
    r = copy.deepcopy(raw)
    if engine is not None:
        r["plant"] = {**r.get("plant", {}), "engine": engine, **plant}
        if engine == "pinocchio":
            r["plant"].pop("mujoco", None)
    if duration is not None:
        r["simulation"]["duration"] = duration
        r["metrics"] = {"window_start": 0.0}
    return from_dict(r, source=CONFIGS / "x.toml")


def both(raw: dict, duration: float | None = None, **plant):
    out = []
    for eng in ("pinocchio", "mujoco"):
        sim = Simulator(experiment(raw, eng, duration, **plant))
        out.append((sim, sim.run()))
    return out


# ------------------------------------------------------------------ the model
@pytest.mark.parametrize("name", ["finger_case1", "panda_wipe"])
def test_mass_matrix_and_bias_equal_pinocchio(name):
    """M(q) and C(q, v) v + G(q) from MuJoCo equal Pinocchio's at random states."""
    parts = build(experiment(raw_of(name), "mujoco"))
    plant = parts.plant
    assert isinstance(plant, MujocoPlant)
    model = plant.robot.model
    data = model.createData()
    rng = np.random.default_rng(3)
    m, d = plant.model, plant.data
    for _ in range(5):
        q = pin.randomConfiguration(model)
        v = rng.standard_normal(plant.nv)
        plant.reset(q, v)
        mujoco.mj_forward(m, d)
        Mm = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, Mm)
        Mp = pin.crba(model, data, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        assert np.abs(Mm - Mp).max() <= 1e-12 * np.abs(Mp).max()
        h = pin.nonLinearEffects(model, data, q, v)
        assert np.abs(d.qfrc_bias - h).max() <= 1e-12 * max(np.abs(h).max(), 1.0)


@pytest.mark.parametrize("name,plant", [
    ("finger_case1", {}),
    ("panda_wipe", {}),
    ("finger_case1", {"viscous_friction": 2e-3, "torque_delay": 3e-4,
                      "actuator_time_constant": 1e-3}),
], ids=["finger", "panda", "finger-damping-actuators"])
def test_free_space_joint_trajectories_agree(name, plant):
    """Free space (the force axis made a position axis: no surface): the two plants'
    joint trajectories agree within FREE_SPACE_TOL over 0.1 s under the same controller,
    also with the [plant] table's viscous friction (MuJoCo's implicit damping) and
    actuator delay and lag.
    """
    raw = raw_of(name)
    axis = "x" if name.startswith("finger") else "z"
    ax = raw["axes"][axis]
    for key in ("desired_force", "contact", "environment", "fat"):
        ax.pop(key, None)
    ax["control"] = "position"
    (_, a), (_, b) = both(raw, 0.1, **plant)
    assert a.failure is None and b.failure is None
    moved = np.abs(a["q"] - a["q"][0]).max()
    assert moved > 1e-3  # the robot did move
    assert np.abs(a["q"] - b["q"]).max() <= FREE_SPACE_TOL
    assert np.abs(a["v"] - b["v"]).max() <= 1e3 * FREE_SPACE_TOL


def test_missing_mujoco_is_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco -> ImportError
    with pytest.raises(ConfigError) as e:
        build(experiment(raw_of("finger_case1"), "mujoco"))
    assert e.value.path == "plant.engine" and MISSING in str(e.value)
    assert "pip install 'fatimp_nd[mujoco]'" in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("plant,path", [
    ({"engine": "bullet"}, "plant.engine"),
    ({"mujoco": {"impedance": 1e-3}}, "plant.mujoco"),
    ({"engine": "mujoco", "mujoco": {"impedance": 1.0}}, "plant.mujoco.impedance"),
    ({"engine": "mujoco", "mujoco": {"tool_radius": 0.0}}, "plant.mujoco.tool_radius"),
    ({"engine": "mujoco", "mujoco": {"integrator": "rk2"}}, "plant.mujoco.integrator"),
    ({"engine": "mujoco", "mujoco": {"impratio": 0.5}}, "plant.mujoco.impratio"),
    ({"engine": "mujoco", "mujoco": {"solref": 1}}, "plant.mujoco.solref"),
])
def test_config_errors(plant, path):
    raw = raw_of("finger_case1")
    raw["plant"] = plant
    with pytest.raises(ConfigError) as e:
        from_dict(raw, source=CONFIGS / "x.toml")
    assert e.value.path == path


@pytest.mark.parametrize("key", ["hunt_crossley", "viscous_friction"])
def test_unmodelled_contact_terms_are_refused_at_build(key):
    raw = raw_of("finger_case1")
    raw["axes"]["x"]["environment"][key] = 1.0
    with pytest.raises(ConfigError) as e:
        build(experiment(raw, "mujoco"))
    assert e.value.path == f"axes.x.environment.{key}"


# ------------------------------------------------------------------ the contact
def _static(raw: dict, pen: float, ke: float, mu: float = 0.0):
    """The finger at rest with the tip pen [m] inside a surface of stiffness ke [N/m]."""
    r = copy.deepcopy(raw)
    q0 = np.array(r["robot"]["q0"])
    parts = build(experiment(r, "pinocchio"))
    ts = parts.task_space
    ts.update_contact(q0, np.zeros(2))
    x0 = float(ts.x[0])
    r["axes"]["x"]["environment"] = {"position": x0 - pen, "stiffness": ke}
    if mu:
        r["axes"]["x"]["environment"].update(friction=mu)
    plant = build(experiment(r, "mujoco")).plant
    return plant, q0


@pytest.mark.parametrize("ke", [1e3, 3.2e4, 1e5])
@pytest.mark.parametrize("pen", [1e-4, 2e-3])
def test_static_force_is_the_spring_at_equilibrium_and_leaks_eps_otherwise(ke, pen):
    """f_MuJoCo = k_e pen exactly under the load it balances; (1 - eps) k_e pen with no
    push (tau = G), eps = d A / (d A + (1 - d) A0); (1 + eps) k_e pen under twice the load.
    """
    plant, q0 = _static(raw_of("finger_case1"), pen, ke)
    model = plant.robot.model
    data = model.createData()
    G = pin.computeGeneralizedGravity(model, data, q0)
    plant.reset(q0, np.zeros(2))
    eps = plant.leak()[0]
    J = plant.ts.J[0].copy()
    spring = ke * pen
    for scale, expect, tol in ((1.0, 1.0, 1e-9), (0.0, 1.0 - eps, 1e-6),
                              (2.0, 1.0 + eps, 1e-6)):
        plant.data.qfrc_applied[:] = G + scale * J * spring
        f = plant.contact(0.0)
        assert f[0] > 0.0  # the robot pushes: the project's sign
        assert f[0] / spring == pytest.approx(expect, rel=0, abs=tol)
    assert 1e-4 < eps < 2e-3  # the finger's A/A0 ~ 10 at d = 1e-4 (docs/mujoco.md)
    assert plant.f[1] == 0.0  # frictionless: no tangential force


def test_no_force_outside_the_surface():
    plant, q0 = _static(raw_of("finger_case1"), -1e-4, 1e4)  # 0.1 mm short of it
    plant.reset(q0, np.zeros(2))
    assert not plant.contact(0.0).any()


def test_friction_opposes_the_slip_and_saturates_at_mu_fn():
    """Sliding at 1 m/s along +y: the force the robot exerts on the surface is along +y
    (as the Pinocchio plant's f_t = mu f_n tanh(s / v_eps) v_t / s), |f_y| = mu f_x, and the
    sensor's reading equals MuJoCo's mj_contactForce in the world.
    """
    mu = 0.3
    plant, q0 = _static(raw_of("finger_case1"), 1e-3, 1e4, mu=mu)
    ts = plant.ts
    model = plant.robot.model
    ts.update_contact(q0, np.zeros(2))
    J = ts.J.copy()
    for vy in (1.0, -1.0):  # fast: stopping the slip at the rate B_t needs > mu f_n
        v = np.linalg.solve(J, np.array([0.0, vy]))
        plant.reset(q0, v)
        G = pin.computeGeneralizedGravity(model, model.createData(), q0)
        plant.data.qfrc_applied[:] = G + J[0] * 10.0
        f = plant.contact(0.0)
        assert f[0] > 0.0
        assert np.sign(f[1]) == np.sign(vy)
        assert abs(f[1]) == pytest.approx(mu * f[0], rel=1e-6)
        d = plant.data
        assert d.ncon == 1
        c6 = np.zeros(6)
        mujoco.mj_contactForce(plant.model, d, 0, c6)
        fr = d.contact[0].frame.reshape(3, 3)
        fw = fr.T @ c6[:3]  # force of geom[0] on geom[1]
        tool = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, "fatimp_tool")
        on_surface = fw if d.contact[0].geom[0] == tool else -fw
        assert np.allclose(ts.R.T[:2] @ on_surface, f, rtol=0, atol=1e-9 * abs(f[0]))


# ------------------------------------------------------------------ runs
# quick: FAT and plain impedance on the MuJoCo plant; every other kind in the full suite
@pytest.mark.parametrize("kind", slow_except(sorted(KINDS), keep={
    sorted(KINDS).index("fat"), sorted(KINDS).index("impedance")}))
def test_every_kind_runs_on_the_mujoco_plant(kind):
    """0.15 s of case 1 (the approach, the impact, the first 70 ms in contact) on both
    plants: the same outcome to within 2 % of the force error and 1e-4 rad.
    """
    raw = configure(raw_of("finger_case1"), kind)
    (_, a), (sim, b) = both(raw, 0.15)
    assert isinstance(sim.plant, MujocoPlant)
    assert a.failure is None and b.failure is None
    ma, mb = compute_metrics(a, 0.0), compute_metrics(b, 0.0)
    assert (b["f"][:, 0] > 0).any()
    for key in ("force_max_error", "force_rms_error"):
        assert mb["x"][key] == pytest.approx(ma["x"][key], rel=0.02, abs=1e-3)
    assert mb["x"]["contact_losses"] == ma["x"]["contact_losses"]
    assert np.abs(a["q"] - b["q"]).max() < 1e-4


@pytest.mark.slow
@pytest.mark.parametrize("name", ["finger_case1_mujoco", "finger_case2_mujoco"])
def test_the_paper_cases_reproduce_on_mujoco(name):
    """The shipped MuJoCo configs give the Pinocchio plant's metrics over [0.5, 1] s:
    force errors within 1e-3 N, the same contact losses.
    """
    exp = load(CONFIGS / f"{name}.toml")
    base = load(CONFIGS / f"{name.removesuffix('_mujoco')}.toml")
    out = []
    for e in (base, exp):
        tr = Simulator(e).run()
        assert tr.failure is None
        out.append(compute_metrics(tr, e.metrics.window_start, e.metrics.window_end)["x"])
    pa, mj = out
    for key in ("force_max_error", "force_rms_error"):
        assert abs(mj[key] - pa[key]) < 1e-3
    assert mj["contact_losses"] == pa["contact_losses"]


def test_two_surfaces_panda_corner():
    """Two force axes, two mocap planes: 0.25 s of the corner on both plants."""
    raw = raw_of("panda_corner")
    (_, a), (_, b) = both(raw, 0.25)
    assert a.failure is None and b.failure is None
    assert (b["f"][:, a.axes.index("x")] > 0).any() and (b["f"][:, a.axes.index("z")] > 0).any()
    assert np.abs(a["f"] - b["f"]).max() < 0.05
    assert np.abs(a["q"] - b["q"]).max() < 1e-5


def test_the_mujoco_configs_are_their_base_plus_the_plant():
    """configs/*_mujoco*.toml = the base config with [plant], name, description (and the
    friction variant's two keys): no drift between the engines' configs.
    """
    paths = sorted(CONFIGS.glob("*_mujoco*.toml"))
    assert len(paths) >= 4
    for p in paths:
        var = tomllib.loads(p.read_text())
        base = raw_of(p.stem.split("_mujoco")[0])
        assert var.pop("plant")["engine"] == "mujoco"
        for key in ("name", "description"):
            var.pop(key)
            base.pop(key)
        if p.stem.endswith("_friction"):
            env = var["axes"]["z"]["environment"]
            assert env.pop("friction") > 0 and env.pop("friction_velocity") > 0
        assert var == base, p.name


def test_observe_fills_the_log_and_the_run_is_repeatable():
    """The logged x, x_e, k_e of a MuJoCo run come from observe(); a second run of the same
    Simulator repeats the first exactly.
    """
    sim = Simulator(experiment(raw_of("finger_case1"), "mujoco", 0.12))
    a = sim.run()
    b = sim.run()
    for k in ("q", "f", "x", "xe", "ke"):
        assert np.array_equal(a[k], b[k])
    assert np.isfinite(a["xe"]).all() and (a["ke"] > 0).all()
    pen = a["x"][:, 0] - a["xe"][:, 0]
    inside = pen > 1e-5
    assert inside.any()
    spring = a["ke"][inside, 0] * pen[inside]
    assert np.abs(a["f"][inside, 0] - spring).max() < 0.05 * spring.max()


def test_the_cli_runs_a_mujoco_config_and_replay_loads_it(tmp_path):
    from fatimp_nd.cli import main
    from fatimp_nd.replay import load_run

    raw = raw_of("finger_case1_mujoco")
    raw["simulation"]["duration"] = 0.05
    raw.pop("metrics")
    assert raw["robot"]["name"] == "finger2dof"  # shipped by name: runs from anywhere
    import tomli_w

    cfg = tmp_path / "c.toml"
    cfg.write_text(tomli_w.dumps(raw))
    assert main(["run", str(cfg), "--out", str(tmp_path / "run"), "--quiet", "--no-plots"]) == 0
    data = load_run(tmp_path / "run")
    assert data.exp.plant.engine == "mujoco"
    assert math.isfinite(float(data.traj["q"][-1, 0]))


def test_compare_runs_a_mujoco_scenario(tmp_path):
    from fatimp_nd.compare import execute, plan

    raw = raw_of("finger_case1_mujoco")
    raw["simulation"]["duration"] = 0.12
    raw["metrics"] = {"window_start": 0.0}
    assert raw["robot"]["name"] == "finger2dof"  # shipped by name: runs from anywhere
    import tomli_w

    cfg = tmp_path / "s.toml"
    cfg.write_text(tomli_w.dumps(raw))
    runs = plan([cfg], ["fat", "impedance"])
    assert len(runs) == 2
    for r in runs:
        assert from_dict(r.raw, source=r.source).plant.engine == "mujoco"
        out = execute(r)
        assert out.metrics["failure"] is None


def test_a_sweep_over_the_engine(tmp_path):
    """``fatimp sweep`` takes ``plant.engine`` as a swept key: the slider on both plants,
    the same force errors (the slider is the spring's 1-DOF case: eps = d exactly).
    """
    import csv
    import io

    import tomli_w

    from fatimp_nd import sweep, sweepspec
    from fatimp_nd.backends import SerialBackend
    from tests.slider import slider_raw

    raw = slider_raw("fat", fd=10.0, duration=0.06)
    raw["name"] = "slider"
    raw["metrics"] = {"window_start": 0.03}
    raw["plant"] = {"urdf_dynamics": False}
    p = tmp_path / "slider.toml"
    p.write_text(tomli_w.dumps(raw))
    res = sweep.run_sweep([p], [sweepspec.parse_set("plant.engine=pinocchio,mujoco")],
                          tmp_path / "s", backend=SerialBackend(), plots=False, progress=False)
    assert res.report.ran == 2
    rows = list(csv.DictReader(io.StringIO((tmp_path / "s" / "sweep.csv").read_text())))
    assert [r["plant.engine"] for r in rows] == ["pinocchio", "mujoco"]
    a, b = (float(r["x.force_max_error"]) for r in rows)
    assert a > 0 and b == pytest.approx(a, rel=1e-3, abs=1e-6)
