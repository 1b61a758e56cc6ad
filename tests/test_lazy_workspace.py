"""The parts' own kernel workspaces are built lazily (issue 10, item 5; own_workspace.py):
a run builds none for the controller, sensor, plant and environment; used on their
own the parts give the numbers of the run bit for bit; detach/attach keep the states."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

from fatimp_nd import config
from fatimp_nd.build import build
from fatimp_nd.compiled import CompiledRun
from fatimp_nd.kernels import workspace
from fatimp_nd.own_workspace import IwSlot
from fatimp_nd.sim import Simulator

from conftest import CONFIGS

FINGER = CONFIGS / "finger_case1.toml"
REALISTIC = CONFIGS / "finger_case1_realistic.toml"  # [plant] friction, noisy 2nd-order sensor


def _short(path, duration: float, log_every_control: bool = False):
    exp = config.load(path)
    sim = exp.simulation
    log_dt = sim.control_dt if log_every_control else sim.dt
    return dataclasses.replace(exp, simulation=dataclasses.replace(
        sim, duration=duration, log_dt=log_dt))


@pytest.fixture
def built(monkeypatch):
    """Records the qualified name of the function that constructs each Workspace."""
    callers: list[str] = []
    init = workspace.Workspace.__init__

    def counting(self, *a, **k):
        callers.append(sys._getframe(1).f_code.co_qualname)
        init(self, *a, **k)

    monkeypatch.setattr(workspace.Workspace, "__init__", counting)
    return callers


@pytest.mark.parametrize("path", [FINGER, REALISTIC], ids=lambda p: p.stem)
def test_a_run_builds_no_workspace_of_the_parts(built, path):
    exp = _short(path, 0.02)
    sim = Simulator(exp)
    standalone = [c for c in built if c.endswith("_standalone")]
    assert standalone == []  # the build: the parts' own workspaces are not built
    n = len(built)
    sim.run()
    assert built[n:] == ["CompiledRun._pack"]  # the run's, and nothing else
    sim.run()
    assert built[n + 1:] == ["CompiledRun._pack"]


def test_standalone_parts_replay_the_run_bit_for_bit():
    """Direct controller.step, sensor.measure, plant.contact/advance, environment.evaluate
    on freshly built parts (their own workspaces built at first use) give the compiled
    run's logged numbers exactly."""
    exp = _short(REALISTIC, 0.1)
    tr = Simulator(exp).run()
    p = build(exp)
    ctrl, sensor, plant = p.controller, p.sensor, p.plant
    every = round(exp.simulation.control_dt / exp.simulation.dt)
    plant.reset(p.q0, p.v0)
    for k in range(len(tr["t"]) - 1):
        f = plant.contact(tr["t"][k])
        np.testing.assert_array_equal(f, tr["f"][k])
        if k % every == 0:
            fm = sensor.measure(f)
            np.testing.assert_array_equal(fm, tr["f_meas"][k])
            tau = ctrl.step(tr["t"][k], tr["q"][k], tr["v"][k], fm)
            np.testing.assert_array_equal(tau, tr["tau"][k])
            np.testing.assert_array_equal(ctrl.Z, tr["Z"][k])
        plant.advance(tr["tau"][k])
        np.testing.assert_array_equal(plant.q, tr["q"][k + 1])
    assert ctrl.in_contact.all() and sensor._calls == len(tr["t"][:-1:every])
    env = build(exp).environment
    for k in range(len(tr["t"])):
        np.testing.assert_array_equal(env.evaluate(tr["t"][k], tr["x"][k], tr["xdot"][k]),
                                      tr["f"][k])


def test_views_exist_after_construction_and_reset(built):
    p = build(_short(FINGER, 0.02))
    ctrl, sensor = p.controller, p.sensor
    n = len(built)
    assert not ctrl._attached() and not sensor._attached()
    assert sensor._calls == 0 and sensor._first  # read before any workspace: no build
    assert len(built) == n
    np.testing.assert_array_equal(ctrl.tau, np.zeros(ctrl.nv))  # first read: one build
    assert built[n:] == ["TaskController._standalone"]
    ws = ctrl._ws
    assert ctrl.Z.shape == (ctrl.m,) and not ctrl.Z.any() and not ctrl.in_contact.any()
    assert ctrl.damped_steps == 0 and ctrl.max_condition == 1.0
    assert ctrl.Lam.shape == (ctrl.m, ctrl.m)
    assert len(built) == n + 1  # later reads use it
    q, v = p.q0, p.v0
    for k in range(1200):  # into contact (scheduled at 0.0833 s)
        ctrl.step(k * 1e-4, q, v, np.full(ctrl.m, 2.0))
    assert ctrl.in_contact.all() and ctrl.Z.any()
    ctrl.reset()
    assert not ctrl._attached() and len(built) == n + 1  # reset builds nothing ...
    assert not ctrl.in_contact.any() and not ctrl.Z.any()  # ... the next read does
    assert ctrl._ws is not ws and built[n + 1:] == ["TaskController._standalone"]
    np.testing.assert_array_equal(sensor.out, np.zeros(sensor.m))
    assert built[n + 2:] == ["ForceSensor._standalone"]


def test_detach_returns_to_the_own_workspace_with_its_state():
    exp = _short(REALISTIC, 0.02)
    p = build(exp)
    sensor, plant, env, ctrl = p.sensor, p.plant, p.environment, p.controller
    run = CompiledRun(exp, p)  # attaches every part to the run's workspace, builds none
    assert sensor._own is None and plant._own is None and env._own is None
    run.run()
    assert sensor._ws is run.ws and sensor._calls == 21  # control steps 0..20
    np.testing.assert_array_equal(plant.q, run.q)
    # the own workspace is built at the detach, in the state it had before the attach
    sensor.detach()
    assert sensor._ws is sensor._own and sensor._calls == 0 and not sensor.out.any()
    plant.detach()
    assert plant._ws is plant._own and env._ws is plant._own  # the environment with it
    np.testing.assert_array_equal(plant.q, p.q0)
    assert plant._head == 0 and not plant._started
    # used on its own, attached again, detached: the own state is kept
    fresh = build(exp).sensor
    sensor.reset()
    for k in range(5):
        f = np.array([k + 1.0])
        np.testing.assert_array_equal(sensor.measure(f), fresh.measure(f))
    own = sensor._own
    sensor.attach(run.ws)
    assert sensor._calls == 21
    sensor.detach()
    assert sensor._own is own and sensor._calls == 5
    np.testing.assert_array_equal(sensor.measure(np.array([6.0])),
                                  fresh.measure(np.array([6.0])))
    # the controller leaves the run's workspace at reset; the run keeps its state
    z = run.ws.view("Z").copy()
    ctrl.reset()
    assert not ctrl.Z.any() and ctrl._ws is not run.ws
    np.testing.assert_array_equal(run.ws.view("Z"), z)


def test_iw_slot_reads_and_writes_the_part_table():
    from fatimp_nd.kernels import slots

    class Part:
        calls = IwSlot("SENS_CALLS", int)
        first = IwSlot("SENS_FIRST", bool)

        def __init__(self, iw):
            self._iw = iw

    d = Part({slots.SENS_CALLS: 3, slots.SENS_FIRST: 1})
    assert d.calls == 3 and d.first is True
    d.calls, d.first = 7, False
    assert d._iw == {slots.SENS_CALLS: 7, slots.SENS_FIRST: 0}
    a = Part(np.zeros(slots.SENS_CALLS + 2, dtype=np.int64))
    a.calls = 9
    assert a._iw[slots.SENS_CALLS] == 9 and type(a.calls) is int
    assert Part.calls.slot == slots.SENS_CALLS and isinstance(Part.__dict__["first"], IwSlot)
