"""Simulator and closed-loop properties: energy, closed-form steady state, bumpless switch."""

import copy
import tomllib

import numpy as np
import pinocchio as pin
import pytest

from fatimp_nd.build import make_controller
from fatimp_nd.control import TaskController
from fatimp_nd.sim import Simulator, simulate

from conftest import CONFIGS, load_raw, slow_except


def short(raw, duration):
    r = copy.deepcopy(raw)
    r["simulation"]["duration"] = duration
    r.pop("metrics", None)
    return r


class ZeroTorque(TaskController):
    def step(self, t, q, v, f_meas):
        super().step(t, q, v, f_meas)
        self.tau[:] = 0.0
        return self.tau


def _free_swing_energy(raw, dt):
    r = short(raw, 0.5)
    r["axes"]["x"]["environment"]["position"] = 1.0  # surface far away: no contact
    r["robot"]["q0"] = [-0.3, 1.2]
    r["robot"]["v0"] = [2.0, -3.0]
    r["simulation"].update(joint_limit_margin=100.0, dt=dt, control_dt=dt, log_dt=1e-3)
    exp = load_raw(r)
    sim = Simulator(exp)
    sim.ctrl = make_controller(exp, sim.robot, cls=ZeroTorque)
    tr = sim.run()
    assert tr.failure is None
    model = sim.robot.model
    data = model.createData()
    E, P = [], []
    for q, v in zip(tr["q"], tr["v"], strict=True):
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        P.append(pin.computePotentialEnergy(model, data, q))
        E.append(0.5 * v @ M @ v + P[-1])
    return np.array(E), np.array(P), tr


def test_energy_conserved_without_torque_or_contact(case1_raw):
    """Zero torque, no contact: total energy drifts by < 2 % of the energy exchanged
    between kinetic and potential over the swing, and the drift shrinks linearly with
    dt (semi-implicit Euler in (q, v) is first order; with a configuration-dependent
    M it is not exactly symplectic, so a small drift remains)."""
    E1, P1, tr = _free_swing_energy(case1_raw, 1e-4)
    E2, _, _ = _free_swing_energy(case1_raw, 2e-5)
    exchanged = np.ptp(P1)  # energy moved between kinetic and potential [J]
    assert np.ptp(tr["q"][:, 1]) > 0.5  # it really swung
    assert np.ptp(E1) < 0.02 * exchanged
    assert np.ptp(E2) < 0.3 * np.ptp(E1)  # first-order convergence (ideal ratio 0.2)


@pytest.mark.parametrize("ke,ke_est,xe_est", [(25000.0, 40000.0, 0.039), (60000.0, 30000.0, 0.036)])
def test_plain_impedance_steady_state_error_closed_form(case1_raw, ke, ke_est, xe_est):
    """FAT disabled = plain impedance target; against a static spring the steady-state
    force error is Delta f_ss = [f_d (1/k_e - 1/k_e') - (x_e' - x_e)] / (1/K + 1/k_e),
    with Delta f = f_d - f and K = k_d / k_f (eq. 1 with Omega = -k_d f_d / k_e')."""
    r = short(case1_raw, 0.6)
    xe, fd = 0.0375, 10.0
    x = r["axes"]["x"]
    x["environment"] = {"position": xe, "stiffness": ke}
    x["desired_force"] = {"type": "step", "t0": 0.0833, "before": 0.0, "after": fd}
    x["contact"].update({"k_d": 4000.0, "k_f": 4.0, "b_d": 100.0, "xe_estimate": xe_est,
                         "ke_estimate": ke_est})
    r["axes"]["y"]["desired_position"] = 0.0125
    r["fat"]["enabled"] = False
    tr = simulate(load_raw(r))
    assert tr.failure is None
    K = 4000.0 / 4.0
    expect = (fd * (1 / ke - 1 / ke_est) - (xe_est - xe)) / (1 / K + 1 / ke)
    got = fd - tr["f"][-1, 0]
    assert got == pytest.approx(expect, rel=2e-3)
    assert abs(expect) > 0.5  # the case is not trivial


def _max_step_change(tr):
    return np.abs(np.diff(tr["tau"], axis=0)).max(axis=1)  # (N-1,) [N m per control step]


def test_contact_switch_is_bumpless(case1_raw):
    """With the C2 blend, the torque at the phase switch changes no faster than the
    contact target itself makes it change later (its f_d ramp and the ramp's corner at
    0.1333 s); without the blend it jumps by far more."""
    runs = {}
    blend_time = case1_raw["contact"]["blend_time"]
    for bt in (0.0, blend_time):
        r = short(case1_raw, 0.14)
        r["contact"]["blend_time"] = bt
        runs[bt] = simulate(load_raw(r))
    tr = runs[blend_time]
    nb = int(round(blend_time / 1e-4))
    t = tr["t"]
    d = _max_step_change(tr)
    k = int(np.argmax(tr["phase"][:, 0] > 0))
    assert t[k] == pytest.approx(0.0833, abs=1e-4)
    before = d[k - 50:k - 1].max()
    blend = d[k - 1:k + nb].max()
    after = t[:-1] > t[k] + blend_time + 0.005  # the contact target alone, blend over
    demand = d[after].max()
    assert d[k - 1] <= 2 * before + 1e-9  # the switch step itself: nothing new
    assert blend <= demand
    d0 = _max_step_change(runs[0.0])
    assert d0[k - 1:k + 2].max() > 10 * demand  # an unblended switch does jump


def test_deterministic(case1_raw):
    r = short(case1_raw, 0.12)
    a = simulate(load_raw(r))
    b = simulate(load_raw(r))
    np.testing.assert_array_equal(a["tau"], b["tau"])
    np.testing.assert_array_equal(a["f"], b["f"])


def test_control_rate_slower_than_plant_holds_torque(case1_raw):
    r = short(case1_raw, 0.12)
    r["simulation"]["control_dt"] = 5e-4
    r["simulation"]["log_dt"] = 1e-4
    tr = simulate(load_raw(r))
    tau = tr["tau"]
    # zero-order hold: torque changes only every 5 plant steps
    changes = np.flatnonzero(np.abs(np.diff(tau[:, 0])) > 0) + 1
    assert changes.size > 10
    assert np.all(changes % 5 == 0)


def test_threshold_contact_detection(case1_raw):
    r = short(case1_raw, 0.15)
    r["contact"] = {"detection": "threshold", "threshold": 0.5, "blend_time": 0.002}
    tr = simulate(load_raw(r))
    k = int(np.argmax(tr["phase"][:, 0] > 0))
    assert tr["f_meas"][k, 0] > 0.5
    assert tr["f_meas"][k - 1, 0] <= 0.5
    assert tr.failure is None


def test_joint_limit_excursion_stops_with_partial_log(case1_raw):
    r = short(case1_raw, 0.5)
    r["axes"]["x"]["environment"]["position"] = 1.0
    r["axes"]["y"]["desired_position"] = {"type": "linear", "slope": -1.0, "offset": 0.015}
    r["simulation"]["joint_limit_margin"] = 0.0
    tr = simulate(load_raw(r))
    assert tr.failure is not None and "left its limits" in tr.failure
    assert "t = " in tr.failure and "state q" in tr.failure
    assert 0 < tr["t"].size < 5001
    assert np.isfinite(tr["q"]).all()


ALL_CONFIGS = sorted(CONFIGS.rglob("*.toml"))


def test_the_config_list_is_not_empty():
    assert len(ALL_CONFIGS) > 50


def _quick_configs(paths):
    """Every config but the robust-mode ones (0.2 s each: the load samples M, C, G for the
    auto bounds) of which the first at the top and the first in each directory stay."""
    keep, seen = set(), set()
    for i, p in enumerate(paths):
        robust = "robust" in p.stem.split("__")[0]
        if not robust or p.parent not in seen:
            keep.add(i)
        if robust:
            seen.add(p.parent)
    return keep


# the full suite loads and starts every config; the quick run all but the further
# robust-mode ones
@pytest.mark.parametrize("p", slow_except(ALL_CONFIGS, keep=_quick_configs(ALL_CONFIGS)),
                         ids=lambda p: str(p.relative_to(CONFIGS)))
def test_every_config_loads_and_starts(p):
    """Every configs/**/*.toml loads and simulates its first 20 ms."""
    from fatimp_nd import config

    raw = tomllib.loads(p.read_text())
    raw.setdefault("simulation", {})["duration"] = 0.02
    raw.pop("metrics", None)
    exp = config.from_dict(raw, source=p)
    tr = simulate(exp)
    assert tr.failure is None, p
    assert np.isfinite(tr["tau"]).all(), p
