"""``simulation.forward_dynamics``: the plant's a = M^-1 (tau - J^T f - nle) from the
Cholesky of the controller's M (one Data, one computeAllTerms per step) against
``pin.aba`` on the plant's own Data; which one "auto" takes; compiled == Python on the
Cholesky path; the errors of "cholesky" where it does not apply."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from fatimp_nd import config
from fatimp_nd.compiled import CompiledRun, cholesky_problem
from fatimp_nd.config import from_dict
from fatimp_nd.exceptions import ConfigError, FatimpError
from fatimp_nd.kernels import jit
from fatimp_nd.sim import Simulator

from conftest import CONFIGS

needs_numba = pytest.mark.skipif(not jit.JIT, reason="numba not installed or disabled")
#: a [plant] table that leaves the model alone: joint friction and actuator dynamics
PLANT_TERMS = {"viscous_friction": 2e-5, "coulomb_friction": 2e-4,
               "actuator_time_constant": 5e-5}
PANDA_TERMS = {"viscous_friction": 0.1, "coulomb_friction": 0.2, "torque_delay": 1e-4,
               "actuator_time_constant": 2e-4}


def _exp(name, duration, fd="auto", **sections):
    exp = config.load(CONFIGS / name)
    raw = dict(exp.raw)
    raw["simulation"] = {**raw.get("simulation", {}), "duration": duration,
                         "forward_dynamics": fd}
    for sec, tab in sections.items():
        raw[sec] = {**raw.get(sec, {}), **tab}
    raw["metrics"] = {**raw.get("metrics", {}), "window_start": 0.0}
    return from_dict(raw, source=exp.source)


def _run(exp):
    sim = Simulator(exp)
    return sim, sim.run()


def _same(a, b):
    assert set(a.arrays) == set(b.arrays)
    for k in a.arrays:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert a.meta == b.meta


# ----------------------------------------------------------- Cholesky against aba
# Durations reach into the contact phase (first contact: finger_case1 0.083 s,
# panda_wipe 0.105 s), where the force differs at all: before it f = 0 on both paths.
# Measured (this machine, Pinocchio 4.1.0, numba on and off alike): finger_case1 0.3 s
# max |df| 1.23e-12 N, |dq| 8.9e-16 rad; panda_wipe 0.6 s |df| 1.12e-11 N, |dq| 4.9e-15
# rad. The bounds are ~10x those.
@pytest.mark.parametrize("name,dur,f_bound,q_bound", [
    ("finger_case1.toml", 0.3, 1e-11, 1e-14),
    ("panda_wipe.toml", 0.6, 1e-10, 5e-14)])
def test_cholesky_agrees_with_aba_to_rounding(name, dur, f_bound, q_bound):
    sa, ta = _run(_exp(name, dur, "aba"))
    sc, tc = _run(_exp(name, dur, "auto"))
    assert sa.compiled.forward == "aba" and not sa.compiled.shared
    assert sc.compiled.forward == "cholesky" and sc.compiled.shared
    assert ta.failure is None and tc.failure is None
    df = np.max(np.abs(ta["f"] - tc["f"]))
    dq = np.max(np.abs(ta["q"] - tc["q"]))
    assert 0.0 < df <= f_bound  # not identical: the other path ran
    assert 0.0 < dq <= q_bound
    np.testing.assert_array_equal(ta["t"], tc["t"])
    np.testing.assert_array_equal(ta["phase"], tc["phase"])
    assert np.max(np.abs(ta["tau"] - tc["tau"])) <= 1e3 * f_bound
    for key in ("saturations", "saturated_steps", "damped_steps", "velocity_violations"):
        assert ta.meta[key] == tc.meta[key], key


def test_explicit_cholesky_is_the_auto_run():
    _same(_run(_exp("finger_case1.toml", 0.15, "cholesky"))[1],
          _run(_exp("finger_case1.toml", 0.15, "auto"))[1])


# measured: finger 0.3 s |df| 1.93e-12 N, |dq| 1.3e-15 rad; panda 0.6 s |df| 1.52e-10 N,
# |dq| 1.9e-14 rad (the same saturation count, 4358)
@pytest.mark.parametrize("name,dur,terms,f_bound,q_bound", [
    ("finger_case1.toml", 0.3, PLANT_TERMS, 2e-11, 1e-14),
    ("panda_wipe.toml", 0.6, PANDA_TERMS, 1e-9, 1e-13)])
def test_cholesky_with_plant_friction_and_actuators_agrees_with_aba(name, dur, terms,
                                                                     f_bound, q_bound):
    """A [plant] table with only joint friction and actuator dynamics keeps the model
    (pin.Model == the controller's): one Data, friction as a torque plus dt D(v) on M's
    diagonal (kernel cholesky_diag), against aba with the armature A + dt D(v)."""
    sa, ta = _run(_exp(name, dur, "aba", plant=terms))
    sc, tc = _run(_exp(name, dur, "auto", plant=terms))
    assert sc.compiled.forward == "cholesky" and sc.compiled.shared
    assert sc.compiled.pmodel is not sc.compiled.cmodel  # the plant's own, equal, model
    assert np.any(ta["f"] != 0.0) and ta.failure is None and tc.failure is None
    assert 0.0 < np.max(np.abs(ta["q"] - tc["q"])) <= q_bound
    assert np.max(np.abs(ta["f"] - tc["f"])) <= f_bound
    assert ta.meta["saturations"] == tc.meta["saturations"]


def test_aba_is_the_hybrid_loop_and_cholesky_agrees_with_it():
    """forward_dynamics = "aba" gives the hybrid loop's run (Plant.advance: pin.aba) bit
    for bit; "auto" agrees with it to rounding."""
    exp = _exp("finger_case1.toml", 0.2)
    hyb = Simulator(exp)
    step = hyb.ctrl.step
    hyb.ctrl.step = lambda t, q, v, f: step(t, q, v, f)
    th = hyb.run()
    assert hyb.compiled is None
    _same(_run(_exp("finger_case1.toml", 0.2, "aba"))[1], th)
    tc = _run(exp)[1]
    assert 0.0 < np.max(np.abs(tc["q"] - th["q"])) <= 1e-14
    assert np.max(np.abs(tc["f"] - th["f"])) <= 1e-11


# ------------------------------------------------------------- compiled == Python
@needs_numba
@pytest.mark.parametrize("name,dur,sec", [("finger_case1.toml", 0.15, {}),
                                          ("panda_wipe.toml", 0.12, {}),
                                          ("finger_case1.toml", 0.15, {"plant": PLANT_TERMS}),
                                          ("panda_wipe.toml", 0.12, {"plant": PANDA_TERMS})])
def test_cholesky_path_compiled_equals_plain_python(name, dur, sec):
    """Simulator.run's Cholesky path and the same kernels as plain Python (lists)."""
    exp = _exp(name, dur, **sec)
    sim, a = _run(exp)
    assert sim.compiled.forward == "cholesky"
    b = CompiledRun(exp, forward="cholesky", python=True, notice=lambda m: None).run()
    assert np.max(np.abs(a["f"] - b["f"])) <= 1e-9
    _same(a, b)


_FALLBACK = textwrap.dedent("""
    import json, sys
    import numpy as np
    from fatimp_nd import config
    from fatimp_nd.config import from_dict
    from fatimp_nd.kernels import jit
    from fatimp_nd.sim import Simulator
    assert not jit.JIT
    exp = config.load(sys.argv[1])
    raw = dict(exp.raw)
    raw["simulation"] = {**raw["simulation"], "duration": 0.15}
    raw["plant"] = json.loads(sys.argv[2])
    raw["metrics"] = {"window_start": 0.0}
    sim = Simulator(from_dict(raw, source=exp.source))
    tr = sim.run()
    assert sim.compiled.forward == "cholesky"
    np.savez(sys.argv[3], **tr.arrays)
""")


@needs_numba
def test_numba_disabled_runs_the_same_cholesky_path(tmp_path):
    """FATIMP_JIT=0 (kernels/jit.py): Simulator.run on the kernels as Python gives the
    compiled run bit for bit (friction and actuators on, so cholesky_diag runs)."""
    out = tmp_path / "py.npz"
    env = {**os.environ, "FATIMP_JIT": "0"}
    subprocess.run([sys.executable, "-c", _FALLBACK, str(CONFIGS / "finger_case1.toml"),
                    json.dumps(PLANT_TERMS), str(out)], env=env, check=True, timeout=600)
    tr = _run(_exp("finger_case1.toml", 0.15, plant=PLANT_TERMS))[1]
    with np.load(out) as z:
        assert set(z.files) == set(tr.arrays)
        assert np.max(np.abs(z["f"] - tr["f"])) <= 1e-9
        for k in z.files:
            np.testing.assert_array_equal(z[k], tr[k], err_msg=k)


# ------------------------------------------------------------------ what auto takes
@pytest.mark.parametrize("sec", [
    {"plant": {"mass_scale": 1.1}},
    {"plant": {"armature": [1e-5, 0.0]}},
    {"plant": {"links": {"distal": {"com_offset": [0.001, 0.0, 0.0]}}}},
    {"simulation": {"control_dt": 5e-4, "log_dt": 1e-3}}])
def test_auto_takes_aba_where_the_cholesky_does_not_apply(sec):
    exp = _exp("finger_case1.toml", 0.05, **sec)
    sim = Simulator(exp)
    assert cholesky_problem(exp, sim.parts) is not None
    cr = sim.compiled_run()
    assert cr is not None and cr.forward == "aba" and not cr.shared


def test_auto_takes_the_cholesky_where_it_applies():
    for name, sec in (("finger_case1.toml", {}), ("ur5_polish.toml", {}),
                      ("finger_case1.toml", {"plant": PLANT_TERMS}),
                      ("finger_case1.toml", {"plant": {"mass_scale": 1.0}})):
        exp = _exp(name, 0.05, **sec)
        sim = Simulator(exp)
        assert cholesky_problem(exp, sim.parts) is None, (name, sec)
        cr = sim.compiled_run()
        assert cr.forward == "cholesky" and cr.shared, (name, sec)
        assert cr.pdata is cr.cdata


def test_a_plant_model_that_differs_after_the_build_keeps_aba():
    """The run-time check: a plant model not equal to the controller's (here its
    armature changed after the build) is not served by the controller's M."""
    exp = _exp("finger_case1.toml", 0.05, plant={"viscous_friction": 0.01})
    sim = Simulator(exp)
    sim.parts.plant.robot.model.armature = np.array([1e-5, 0.0])
    why = cholesky_problem(exp, sim.parts)
    assert why is not None and "not the controller's" in why
    assert sim.compiled_run().forward == "aba"
    with pytest.raises(ConfigError, match="simulation.forward_dynamics"):
        s2 = Simulator(_exp("finger_case1.toml", 0.05, "cholesky",
                            plant={"viscous_friction": 0.01}))
        s2.parts.plant.robot.model.armature = np.array([1e-5, 0.0])
        s2.compiled_run()


# ------------------------------------------------------------------------- errors
@pytest.mark.parametrize("sec,why", [
    ({"plant": {"mass_scale": 1.1}}, "plant.mass_scale makes the plant's model differ"),
    ({"plant": {"urdf": str(CONFIGS.parent / "urdf" / "finger2dof.urdf")}}, "plant.urdf"),
    ({"plant": {"armature": 1e-4}}, "plant.armature"),
    ({"simulation": {"control_dt": 5e-4, "log_dt": 1e-3}}, "control_dt = 0.0005 s is 5 "),
    ({"plant": {"engine": "mujoco"}}, "plant.engine = \"mujoco\"")])
def test_cholesky_where_it_does_not_apply_is_one_config_error(sec, why):
    with pytest.raises(ConfigError) as e:
        _exp("finger_case1.toml", 0.05, "cholesky", **sec)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith("'simulation.forward_dynamics': got \"cholesky\", but ")
    assert why in msg


def test_cholesky_with_the_admittance_interface_is_a_config_error():
    from test_admittance import adm_raw

    raw = adm_raw("fat", {"rate": 500.0})
    from_dict(raw)  # the admittance config itself loads
    raw["simulation"]["forward_dynamics"] = "cholesky"
    with pytest.raises(ConfigError, match="controller.mode = \"admittance\" runs the hybrid"):
        from_dict(raw)


def test_unknown_value_is_a_config_error():
    with pytest.raises(ConfigError, match="forward_dynamics.*did you mean 'cholesky'"):
        _exp("finger_case1.toml", 0.05, "chol")


def test_cholesky_in_the_hybrid_loop_is_an_error():
    sim = Simulator(_exp("finger_case1.toml", 0.05, "cholesky"))
    step = sim.ctrl.step
    sim.ctrl.step = lambda t, q, v, f: step(t, q, v, f)
    with pytest.raises(FatimpError, match="simulation.forward_dynamics.*hybrid loop"):
        sim.run()
