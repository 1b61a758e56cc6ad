"""Whole runs on the kernels: compiled == plain Python bit for bit, both == today's
Simulator to 1e-9 N, every loop variant (shared / separate Data, Cholesky / aba,
copy mode, non-Euclidean joints), failures reported like Simulator's, the cache."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from fatimp_nd import config
from fatimp_nd.compare import configure
from fatimp_nd.compiled import CompiledRun
from fatimp_nd.config import from_dict
from fatimp_nd.kernels import jit
from fatimp_nd.sim import Simulator

from conftest import CONFIGS, slow_except

needs_numba = pytest.mark.skipif(not jit.JIT, reason="numba not installed or disabled")


def _short(name, duration, kind=None, **sections):
    exp = config.load(CONFIGS / name)
    raw = dict(exp.raw)
    if kind is not None:
        raw = configure(raw, kind)
    raw["simulation"] = {**raw.get("simulation", {}), "duration": duration}
    for sec, tab in sections.items():
        raw[sec] = {**raw.get(sec, {}), **tab}
    raw["metrics"] = {**raw.get("metrics", {}), "window_start": 0.0}
    return from_dict(raw, source=exp.source)


def _quiet(**kw):
    return {"notice": lambda m: None, **kw}


def _max_df(a, b):
    return float(np.max(np.abs(a["f"] - b["f"])))


def _assert_same_arrays(a, b):
    assert set(a.arrays) == set(b.arrays)
    for k in a.arrays:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


RUNS = [("finger_case1.toml", 0.3, None, {}),
        ("panda_wipe.toml", 0.25, None, {}),
        ("ur5_polish.toml", 0.2, None, {}),
        ("scenarios/static_stiff.toml", 0.2, "seraji_indirect", {}),
        ("scenarios/sine_surface.toml", 0.2, "jung", {}),
        ("finger_case1.toml", 0.2, None, {"sensor": {"noise_std": 0.2, "bias": 0.1,
                                                       "cutoff": 300.0, "seed": 3}}),
        ("finger_case1.toml", 0.2, None, {"simulation": {"duration": 0.2, "control_dt": 5e-4,
                                                           "log_dt": 1e-3}}),
        # issue 9 part B's options: the sampled boundary layer, the derivative-free
        # xddot_r, the force feed-forward, the rotor inertia (robot.armature)
        ("finger_case1_robust.toml", 0.3, None, {}),
        ("finger_case2_robust.toml", 0.3, None, {"controller": {"xddot_r": "model"}}),
        ("finger_case1.toml", 0.3, None, {"controller": {"xddot_r": "partial",
                                                         "force_feedforward": "desired"}}),
        ("finger_case1.toml", 0.3, None, {"controller": {"force_feedforward": "none"},
                                          "robot": {"armature": [5e-4, 2e-4]}})]


#: friction, Hunt-Crossley and actuator dynamics on the plant (the armature path of aba)
HYBRID_RUNS = [("finger_case1_realistic.toml", 0.15, None, {"plant": {
    "torque_delay": 2e-4, "actuator_time_constant": 1e-3}})]


@needs_numba
# quick: the finger, two baselines, the sensor and multirate runs; the arms, the robust
# mode and the xddot_r / feed-forward / armature variants in the full suite (each also in
# test_kernels_equal_todays_simulator below; the robust step on the Python kernels in
# test_kernels.py::test_controller_step_on_its_own_equals_the_run_workspace)
@pytest.mark.parametrize("name,dur,kind,sec", slow_except(RUNS, keep={0, 3, 4, 5, 6}))
def test_compiled_equals_plain_python_bit_for_bit(name, dur, kind, sec):
    exp = _short(name, dur, kind, **sec)
    a = CompiledRun(exp, **_quiet()).run()
    b = CompiledRun(exp, **_quiet(python=True)).run()
    _assert_same_arrays(a, b)
    assert a.meta == b.meta


@needs_numba
@pytest.mark.parametrize("name,dur,kind,sec", slow_except(  # quick: the finger, the plant's
    [RUNS[0], RUNS[3], RUNS[5], HYBRID_RUNS[0]], keep={0, 3}))  # friction and actuator
def test_simulators_loop_compiled_equals_plain_python_bit_for_bit(name, dur, kind, sec):
    """forward="aba" (Simulator.run's): the compiled loop (_aba_steps) and the kernels as
    Python on lists (_general_steps) give the same run."""
    exp = _short(name, dur, kind, **sec)
    a = CompiledRun(exp, **_quiet(forward="aba")).run()
    b = CompiledRun(exp, **_quiet(forward="aba", python=True)).run()
    _assert_same_arrays(a, b)
    assert a.meta == b.meta


# quick: all but the first robust-mode run (the second is robust too, xddot_r = "model")
@pytest.mark.parametrize("name,dur,kind,sec", slow_except(RUNS, keep=set(range(len(RUNS))) - {7}))
def test_kernels_equal_todays_simulator(name, dur, kind, sec):
    exp = _short(name, dur, kind, **sec)
    ref = Simulator(exp).run()
    tr = CompiledRun(exp, **_quiet()).run()
    assert _max_df(tr, ref) <= 1e-9
    assert np.max(np.abs(tr["q"] - ref["q"])) <= 1e-12
    for k in ("t", "fd", "phase", "xe", "ke"):
        np.testing.assert_array_equal(tr[k], ref[k], err_msg=k)
    # x_d holds the start value on rotation axes: log3 of R R_ref^T ~ 1e-20 there, where
    # numpy's matrix product and the kernel's loop round differently
    np.testing.assert_allclose(tr["xd"], ref["xd"], rtol=0, atol=1e-15)
    # counters equal; float diagnostics (max condition, max velocity ratio) of states that
    # agree to ~1e-12 agree to rounding
    assert tr.meta.keys() == ref.meta.keys()
    for key, val in ref.meta.items():
        if isinstance(val, float):
            assert tr.meta[key] == pytest.approx(val, rel=1e-9, abs=0.0), key
        else:
            assert tr.meta[key] == val, key


@pytest.mark.parametrize("opts", [{"shared": False}, {"forward": "aba"}])
@pytest.mark.parametrize("name", ["finger_case1.toml", "panda_wipe.toml"])
def test_loop_variants_equal_todays_simulator(name, opts):
    exp = _short(name, 0.2)
    ref = Simulator(exp).run()
    tr = CompiledRun(exp, **_quiet(**opts)).run()
    assert _max_df(tr, ref) <= 1e-9


def test_copy_mode_fallback_gives_the_same_run(monkeypatch):
    exp = _short("panda_wipe.toml", 0.1)
    notices = []
    monkeypatch.setattr(CompiledRun, "_frame_check", lambda self, w=None: False)
    tr = CompiledRun(exp, notice=notices.append).run()
    assert len([n for n in notices if "copying" in n]) == 1
    assert _max_df(tr, Simulator(exp).run()) <= 1e-9


def test_view_check_passes_on_the_installed_pinocchio():
    from fatimp_nd.kernels import slots

    for name in ("finger_case1.toml", "ur5_polish.toml"):
        notices = []
        cr = CompiledRun(_short(name, 0.01), notice=notices.append)
        cr.run()
        assert cr.iw[slots.FRAMECOPY] == 0 and not [n for n in notices if "copying" in n]
        cr2 = CompiledRun(_short(name, 0.01), **_quiet(python=True))
        cr2.run()
        assert cr2.iw[slots.FRAMECOPY] == 0


def test_non_euclidean_joints_integrate_on_the_manifold():
    import math

    raw = {"robot": {"name": "kinova", "q0": "arm_up"},
           "task": {"frame": "j2s6s200_end_effector", "axes": ["x", "y", "z", "rx", "ry", "rz"]},
           "axes": {"y": {"control": "position", "desired_position": {
               "type": "sum", "terms": [-0.029741, {"type": "sine", "amplitude": 0.02,
                                                    "period": 1.0, "phase": math.pi / 2}]}}},
           "simulation": {"duration": 0.1, "dt": 1e-4}, "metrics": {"window_start": 0.0},
           "controller": {"K": [50, 50, 50, 1, 1, 0.2], "posture": {"kp": 5.0, "kd": 1.0}}}
    exp = from_dict(raw)
    ref = Simulator(exp).run()
    tr = CompiledRun(exp, **_quiet()).run()
    assert tr.failure is None
    assert np.max(np.abs(tr["q"] - ref["q"])) <= 1e-11
    assert np.max(np.abs(tr["tau"] - ref["tau"])) <= 1e-8


def _finger_raw(**robot):
    r = {"robot": {"urdf": str(CONFIGS.parent / "urdf" / "finger2dof.urdf"),
                   "gravity": [0.0, -9.81, 0.0], "q0": [-0.458966, 2.409459], **robot},
         "task": {"frame": "tip", "axes": ["x", "y"]}, "axes": {},
         "simulation": {"duration": 0.5, "joint_limit_margin": 0.0},
         "metrics": {"window_start": 0.0}}
    return r


def test_failures_are_reported_like_the_simulator():
    exp = from_dict(_finger_raw(effort_limit=[1e-4, 1e-4]))
    ref = Simulator(exp).run()
    tr = CompiledRun(exp, **_quiet()).run()
    assert ref.failure is not None and "left its limits" in ref.failure
    assert tr.failure == ref.failure
    assert tr["t"].size == ref["t"].size
    assert tr.meta["saturations"] == ref.meta["saturations"] > 0


def test_saturation_counters_and_a_second_run_repeat_the_first():
    exp = _short("finger_case1.toml", 0.15, robot={"effort_limit": [0.05, 0.05]})
    cr = CompiledRun(exp, **_quiet())
    a = cr.run()
    cr.reset()
    b = cr.run()
    _assert_same_arrays(a, b)
    ref = Simulator(exp).run()
    assert a.meta["saturations"] == ref.meta["saturations"] > 0
    assert a.meta["saturated_steps"] == ref.meta["saturated_steps"]


# ------------------------------------------------------------------ cache across processes
_PROBE = textwrap.dedent("""
    import sys, time
    from fatimp_nd.kernels import jit, sim
    t0 = time.process_time()
    said = []
    jit.ensure_compiled(sim.ENTRY_POINTS, notice=said.append)
    print("COMPILED" if said else "LOADED", round(time.process_time() - t0, 2))
""")


@needs_numba
@pytest.mark.slow
def test_two_processes_on_a_cold_cache_compile_once(tmp_path):
    env = {**os.environ, "FATIMP_CACHE_DIR": str(tmp_path)}
    procs = [subprocess.Popen([sys.executable, "-c", _PROBE], env=env, text=True,
                              stdout=subprocess.PIPE) for _ in range(2)]
    outs = [p.communicate(timeout=900)[0].split() for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert sorted(o[0] for o in outs) == ["COMPILED", "LOADED"], outs
    again = subprocess.run([sys.executable, "-c", _PROBE], env=env, text=True,
                           capture_output=True, check=True).stdout.split()
    assert again[0] == "LOADED"


# ---------------------------------------------------------------- Simulator on the driver
HYBRID = [("finger_case1_realistic.toml", 0.15, None, {}),
          ("panda_corner.toml", 0.1, None, {}),
          ("scenarios/sine_surface.toml", 0.1, "duan_avic", {}),
          ("finger_case1.toml", 0.15, None, {"sensor": {"noise_std": 0.2, "cutoff": 300.0,
                                                          "delay": 3e-4, "rate": 5000.0,
                                                          "resolution": 0.01, "seed": 3},
                                               "plant": {"torque_delay": 2e-4,
                                                         "actuator_time_constant": 1e-3}})]


@pytest.mark.parametrize("name,dur,kind,sec", HYBRID)
def test_simulator_runs_the_driver_and_its_hybrid_loop_gives_the_same_run(name, dur, kind,
                                                                          sec):
    """Simulator.run is CompiledRun's loop (with forward_dynamics = "aba": pin.aba on the
    plant's Data); a controller whose step is replaced runs the hybrid loop, whose parts
    (plant, environment, sensor, clip, checks) call the same kernels: the two runs are
    equal bit for bit (the Cholesky path against it: tests/test_forward_dynamics.py)."""
    exp = _short(name, dur, kind, **{**sec, "simulation": {"forward_dynamics": "aba"}})
    sim = Simulator(exp)
    a = sim.run()
    assert isinstance(sim.compiled, CompiledRun) and sim.compiled.forward == "aba"
    hyb = Simulator(exp)
    step = hyb.ctrl.step
    hyb.ctrl.step = lambda t, q, v, f: step(t, q, v, f)
    b = hyb.run()
    assert hyb.compiled is None
    _assert_same_arrays(a, b)
    assert a.meta == b.meta
    # a second run of the same Simulator repeats the first (parts reset, re-packed; the
    # contact references' diagnostics keep their last value until contact, as before)
    c = sim.run()
    for k in ("q", "v", "tau", "f", "f_meas", "x", "xd", "Z"):
        np.testing.assert_array_equal(a[k], c[k], err_msg=k)


# slow: 28 config loads, 14 of them robust (0.2 s each for the auto bounds); the quick run
# starts most configs on Simulator.run (test_sim) and checks the driver above
@pytest.mark.slow
def test_every_shipped_config_but_mujoco_runs_on_the_driver():
    from pathlib import Path

    root = Path(CONFIGS)
    paths = sorted(root.glob("*.toml")) + sorted((root / "scenarios").rglob("*.toml"))
    n = 0
    for p in paths:
        exp = config.load(p)
        cr = Simulator(exp).compiled_run()
        if getattr(exp.plant, "engine", "pinocchio") == "mujoco":
            assert cr is None, p
        else:
            assert isinstance(cr, CompiledRun), p
            n += 1
    assert n >= 30


def test_parts_replaced_after_construction_run_in_the_hybrid_loop():
    exp = _short("finger_case1.toml", 0.15)
    sim = Simulator(exp)
    assert isinstance(sim.compiled_run(), CompiledRun)
    inner = sim.sensor

    class Halved:  # a sensor wrapper: not a ForceSensor, its measure must be called
        out = inner.out

        def reset(self):
            inner.reset()

        def measure(self, f):
            self.out = inner.measure(f) * 0.5
            return self.out

    sim.sensor = Halved()
    assert sim.compiled_run() is None
    tr = sim.run()
    assert sim.compiled is None and tr.failure is None
    np.testing.assert_array_equal(tr["f_meas"], 0.5 * tr["f"])  # the ideal sensor, halved
    ref = Simulator(exp).run()
    assert np.max(np.abs(tr["f"] - ref["f"])) > 1e-3  # the controller read the wrapper
