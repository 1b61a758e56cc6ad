"""Any robot without expertise (issue 11): the stopped-run summary and units, loading and
inspect notices, IK and joint handling, tasks relative to the start pose, automatic gains."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fatimp_nd.cli import summary
from fatimp_nd.config import from_dict, load
from fatimp_nd.results import compute_metrics
from fatimp_nd.sim import Simulator

REPO = Path(__file__).parents[1]
FINGER = REPO / "urdf" / "finger2dof.urdf"
SLIDER = REPO / "urdf" / "slider1dof.urdf"


def _no_name(robot: dict) -> dict:
    """A [robot] table without ``name`` (the shipped configs name the finger; these
    tests give a URDF path instead)."""
    return {k: v for k, v in robot.items() if k != "name"}


def _raw(path: Path) -> dict:
    exp = load(path)
    return {k: (dict(v) if isinstance(v, dict) else v) for k, v in exp.raw.items()}


# ---------------------------------------------------------------- item 8: summary
def test_stopped_run_summary_says_how_far_and_has_no_nan_or_reversed_window():
    raw = _raw(REPO / "configs" / "finger_case1.toml")
    raw["robot"] = {**_no_name(raw["robot"]), "urdf": str(FINGER), "effort_limit": [1e-4, 1e-4]}
    raw["simulation"] = {**raw["simulation"], "duration": 0.6, "joint_limit_margin": 0.0}
    raw["metrics"] = {"window_start": 0.5}
    traj = Simulator(from_dict(raw)).run()
    assert traj.failure is not None
    m = compute_metrics(traj, 0.5)
    m["duration_planned"] = 0.6
    text = summary(m)
    t_end = float(traj["t"][-1])
    assert t_end < 0.5
    assert f"stopped early at t = {t_end:g} s of 0.6 s" in text
    assert "left its limits" in text
    assert "nan" not in text.lower() and f"[0.5, {t_end:.3g}]" not in text
    assert "no errors over the window" in text


def test_prismatic_robot_summary_labels_force_in_newton():
    from tests.slider import slider_raw

    exp = from_dict(slider_raw("fat", duration=0.2))
    m = compute_metrics(Simulator(exp).run(), 0.1)
    assert m["peak_joint_torque_unit"] == "N"
    text = summary(m)
    assert "peak joint effort" in text and " N," in text and "N m" not in text
    # the finger's revolute joints: N m
    raw = _raw(REPO / "configs" / "finger_case1.toml")
    raw["robot"] = {**_no_name(raw["robot"]), "urdf": str(FINGER)}
    raw["simulation"] = {**raw["simulation"], "duration": 0.05}
    raw["metrics"] = {"window_start": 0.0}
    m = compute_metrics(Simulator(from_dict(raw)).run(), 0.0)
    assert m["peak_joint_torque_unit"] == "N m" and "N m" in summary(m)


# ---------------------------------------------------------------- item 5: loading, inspect
def test_end_effector_candidates_match_whole_words_and_rank_tools_first():
    from fatimp_nd.robot import RobotModel, _words

    assert _words("LF_KNEE_link") == {"lf", "knee", "link"} and "ee" not in _words("knee")
    assert _words("gripperStator") == {"gripper", "stator"}
    assert RobotModel.from_name("panda").ee_candidates()[0] == "panda_hand_tcp"
    assert RobotModel.from_name("ur5").ee_candidates()[:2] == ["ee_link", "tool0"]
    tiago = RobotModel.from_name("tiago").ee_candidates()
    assert tiago[0] == "arm_tool_link"
    assert not [c for c in tiago if "wheel" in c or "screen" in c or "knee" in c]


def test_frame_shared_by_a_body_and_a_joint_is_taken_by_type(capsys):
    import pinocchio as pin

    from fatimp_nd.cli import main
    from fatimp_nd.robot import RobotModel

    z1 = RobotModel.from_name("z1")
    fid = z1.frame_id("gripperStator")
    assert z1.model.frames[fid].type == pin.FrameType.BODY
    assert z1.frame_names().count("gripperStator") == 1
    assert main(["inspect", "z1", "--frame", "gripperStator"]) == 0
    assert "diag Lambda" in capsys.readouterr().out


def test_notices_for_fixed_floating_base_other_model_and_missing_limits(tmp_path, capsys):
    from fatimp_nd.cli import main
    from fatimp_nd.robot import RobotModel

    assert any("floating base" in n and "fixes its root link" in n
               for n in RobotModel.from_name("solo12").notices)
    ur3 = RobotModel.from_name("ur3")
    assert any("maps 'ur3' to UR5Loader" in n for n in ur3.notices)
    assert not RobotModel.from_name("ur5").notices
    text = FINGER.read_text().replace('lower="-1.57" upper="1.57"', 'upper="1.57"', 1)
    if text == FINGER.read_text():
        import re

        text = re.sub(r'lower="[^"]*"', "", text, count=1)
    p = tmp_path / "open.urdf"
    p.write_text(text)
    r = RobotModel.from_urdf(p)
    assert any("gives no lower" in n and "unbounded" in n for n in r.notices)
    assert r.model.lowerPositionLimit[0] == -math.inf
    assert main(["inspect", str(p)]) == 0
    assert "notice: " in capsys.readouterr().out
    # an SDF model: one clear line, exit 2
    assert main(["inspect", "cassie"]) == 2
    err = capsys.readouterr().err
    assert "SDF model (cassie.sdf)" in err and "not found" not in err


def test_mimic_joint_left_free_is_refused_at_load():
    from fatimp_nd.exceptions import ConfigError

    raw = {"robot": {"name": "panda", "q0": [0, -0.785, 0, -2.356, 0, 1.571, 0.785, 0.02]},
           "task": {"frame": "panda_hand_tcp", "axes": ["x"]}, "axes": {},
           "simulation": {"duration": 0.01}, "metrics": {"window_start": 0.0}}
    raw["robot"]["lock_joints"] = ["panda_finger_joint2"]
    with pytest.raises(ConfigError, match=r"'robot.lock_joints'.*'panda_finger_joint2' mimics "
                       r"'panda_finger_joint1'.*lock both"):
        Simulator(from_dict(raw))


def test_package_dirs_from_the_absolute_urdf_path_and_inspect_options(tmp_path, monkeypatch,
                                                                        capsys):
    from fatimp_nd.cli import main
    from fatimp_nd.exceptions import RobotError
    from fatimp_nd.robot import RobotModel, default_package_dirs

    pkg = tmp_path / "mypkg"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    (pkg / "meshes" / "tip.stl").write_text("solid x\nendsolid x\n")
    text = FINGER.read_text().replace(
        "</robot>", '<link name="extra"><visual><geometry><mesh filename="package://mypkg/'
        'meshes/tip.stl"/></geometry></visual></link><joint name="ex" type="fixed">'
        '<parent link="tip"/><child link="extra"/></joint></robot>')
    (pkg / "urdf" / "r.urdf").write_text(text)
    monkeypatch.chdir(pkg / "urdf")
    assert default_package_dirs(Path("r.urdf"))[1] == str(pkg)
    assert RobotModel.from_urdf("r.urdf").nv == 2  # found through <tmp>/mypkg/meshes
    # a mesh nowhere: an error naming the ways out; --no-check-meshes / --package-dir
    (pkg / "meshes" / "tip.stl").rename(tmp_path / "tip.stl")
    with pytest.raises(RobotError, match="--no-check-meshes"):
        RobotModel.from_urdf("r.urdf")
    assert main(["inspect", "r.urdf", "--no-check-meshes"]) == 0
    other = tmp_path / "elsewhere" / "mypkg" / "meshes"
    other.mkdir(parents=True)
    (tmp_path / "tip.stl").rename(other / "tip.stl")
    assert main(["inspect", "r.urdf", "--package-dir", str(tmp_path / "elsewhere")]) == 0
    capsys.readouterr()


# ---------------------------------------------------------------- item 4: IK and joints
def _ik_raw(name, frame, **ik):
    return {"robot": {"name": name, "q0_ik": ik}, "task": {"frame": frame, "axes": ["x"]},
            "axes": {}, "simulation": {"duration": 0.01}, "metrics": {"window_start": 0.0}}


def test_ik_clamps_continuous_joint_robots_and_retries_seeds():
    """Bravo7 (three continuous joints, nq = 9, nv = 6): ten random reachable poses
    are all solved within the joint limits, from neutral (the issue: joint2 = 8.2 rad)."""
    import pinocchio as pin

    from fatimp_nd.build import build_robot, initial_state
    from fatimp_nd.robot import RobotModel

    r = RobotModel.from_name("bravo7_no_ee")
    assert (r.nq, r.nv) == (9, 6)
    fid = r.frame_id("end_effector_ball")
    rng = np.random.default_rng(3)
    rows, lo, hi = r.bounded_rows()
    for _ in range(10):
        qt = r.random_configuration(rng)
        d = r.model.createData()
        pin.framesForwardKinematics(r.model, d, qt)
        T = d.oMf[fid]
        exp = from_dict(_ik_raw("bravo7_no_ee", "end_effector_ball",
                                position=T.translation.tolist(),
                                rpy=pin.rpy.matrixToRpy(T.rotation).tolist()))
        q0, _ = initial_state(exp, build_robot(exp))
        assert ((q0[rows] >= lo - 1e-12) & (q0[rows] <= hi + 1e-12)).all()
        pin.framesForwardKinematics(r.model, d, q0)
        assert np.linalg.norm(d.oMf[fid].translation - T.translation) < 1e-6
        assert np.linalg.norm(pin.log3(d.oMf[fid].rotation.T @ T.rotation)) < 1e-6


def test_ik_partial_axes_on_a_planar_finger_and_zero_range_message():
    import pinocchio as pin

    from fatimp_nd.build import initial_state
    from fatimp_nd.exceptions import ConfigError
    from fatimp_nd.robot import RobotModel

    raw = _ik_raw("x", "tip", position=[0.06, 0.04, 0.5], axes=["x", "y"])
    raw["robot"] = {"urdf": str(FINGER), "q0_ik": raw["robot"]["q0_ik"]}
    exp = from_dict(raw)
    f = RobotModel.from_urdf(FINGER)
    q0, _ = initial_state(exp, f)
    d = f.model.createData()
    pin.framesForwardKinematics(f.model, d, q0)
    p = d.oMf[f.frame_id("tip")].translation
    assert abs(p[0] - 0.06) < 1e-6 and abs(p[1] - 0.04) < 1e-6  # z is ignored
    with pytest.raises(ConfigError, match="q0_ik.axes.*need a target orientation"):
        from_dict({**raw, "robot": {"urdf": str(FINGER), "q0_ik": {
            "position": [0.06, 0.04, 0.0], "axes": ["x", "rz"]}}})
    # the double pendulum's URDF ranges are [0, 0]: the message names them
    exp = from_dict(_ik_raw("double_pendulum", "link2", position=[0.1, 0.0, 0.1], seeds=2))
    with pytest.raises(ConfigError, match=r"empty range.*joint1, joint2"):
        initial_state(exp, RobotModel.from_name("double_pendulum"))


def test_q0_plain_angles_for_continuous_joints():
    from fatimp_nd.build import configuration
    from fatimp_nd.robot import RobotModel

    k = RobotModel.from_name("kinova")
    assert (k.nq, k.nv) == (9, 6)
    angles = [0.3, 2.9, 1.3, -2.07, 1.4, 0.5]
    q = configuration(angles, k, "robot.q0")
    assert q.size == 9
    back = [math.atan2(q[j.idx_q + 1], q[j.idx_q]) if j.nq == 2 else q[j.idx_q]
            for j in list(k.model.joints)[1:]]
    assert np.allclose(back, angles)


def test_joint_speed_limit_violations_are_counted(tmp_path):
    """The finger's URDF allows 20 rad/s; with a 2 rad/s limit the case-1 approach
    exceeds it: counted per control step like torque saturations, the run goes on."""
    text = FINGER.read_text().replace('velocity="20.0"', 'velocity="2.0"')
    p = tmp_path / "slow.urdf"
    p.write_text(text)
    raw = _raw(REPO / "configs" / "finger_case1.toml")
    raw["robot"] = {**_no_name(raw["robot"]), "urdf": str(p)}
    raw["simulation"] = {**raw["simulation"], "duration": 0.3}
    raw["metrics"] = {"window_start": 0.1}
    traj = Simulator(from_dict(raw)).run()
    m = compute_metrics(traj, 0.1)
    cdt = float(traj.meta["control_dt"])
    vmax = np.abs(traj["v"]).max(axis=0)  # (nv,) at the log rate
    assert m["max_velocity_ratio"] >= vmax.max() / 2.0 - 1e-12 and m["max_velocity_ratio"] > 1
    over = (np.abs(traj["v"]) > 2.0).any(axis=1).sum()  # logged samples with a violation
    log_every = round(float(traj["t"][1] - traj["t"][0]) / cdt)
    assert abs(m["velocity_violation_steps"] - over * log_every) <= 2 * log_every + 2
    assert m["velocity_violations"] >= m["velocity_violation_steps"] > 0
    assert "joint speed limit exceeded" in summary(m)
    raw["robot"].pop("name", None)
    raw["robot"]["urdf"] = str(FINGER)
    assert compute_metrics(Simulator(from_dict(raw)).run(), 0.1)["velocity_violations"] == 0


# ---------------------------------------------------------------- item 3: relative targets
def test_targets_relative_to_the_start_pose_match_the_absolute_config():
    """finger_case1 written relative to the tip's start (x0, y0): desired positions,
    the surface and x_e' as offsets. Same trajectory as the absolute config, to rounding."""
    import copy

    from fatimp_nd.build import build_robot, initial_state, start_coordinates

    raw = _raw(REPO / "configs" / "finger_case1.toml")
    raw["robot"] = {**_no_name(raw["robot"]), "urdf": str(FINGER)}
    raw["simulation"] = {**raw["simulation"], "duration": 0.25}
    raw["metrics"] = {"window_start": 0.1}
    exp = from_dict(raw)
    robot = build_robot(exp)
    x0 = start_coordinates(exp, robot, initial_state(exp, robot)[0])
    assert np.allclose(x0, [0.030, 0.015], atol=2e-6)
    rel = copy.deepcopy(raw)
    rel["task"]["relative_to_start"] = True
    ax, ay = rel["axes"]["x"], rel["axes"]["y"]
    ax["desired_position"] = {"type": "linear", "slope": 0.09, "offset": 0.030 - x0[0]}
    ax["contact"]["xe_estimate"] = 0.042 - x0[0]
    ax["environment"]["position"] = {**ax["environment"]["position"],
                                     "offset": 0.0375 - x0[0]}
    ay["desired_position"] = {"type": "linear", "slope": -0.06, "offset": 0.015 - x0[1]}
    a, b = Simulator(exp).run(), Simulator(from_dict(rel)).run()
    for key in ("q", "f", "xd", "xe", "tau"):
        assert np.allclose(a[key], b[key], rtol=0, atol=1e-9 * max(1.0, np.abs(a[key]).max()))
    assert np.allclose(b["xd"][0], [0.030, 0.015], atol=1e-12)
    # the default (no key) keeps coordinates absolute
    assert from_dict(raw).task.relative_to_start is False


# ---------------------------------------------------------------- item 1: automatic gains
def test_auto_gains_closed_form_on_the_slider():
    """Slider: Lambda = m = 0.1 kg exactly, one axis. omega = 0.02 / control_dt = 200 1/s:
    K = 20 N s/m; free space critically damped at omega / 2 (b_d = m_d omega, k_d =
    m_d omega^2 / 4); contact omega_c = 0.2 / control_dt = 2000 1/s with b_d = 100:
    k_d = omega_c b_d / 26, k_f k_e' = 25 k_d; blend = 2 pi sqrt(m / k_e')."""
    from fatimp_nd.build import auto_gains, build_robot, resolve_auto
    from tests.slider import slider_raw

    raw = slider_raw("fat")
    raw["controller"] = {"kind": "fat"}
    raw["task"].pop("free_space")
    for k in ("b_d", "k_d", "k_f"):
        raw["axes"]["x"]["contact"].pop(k)
    raw["contact"].pop("blend_time")
    exp = from_dict(raw)
    c = exp.task.axes[0].contact
    assert math.isclose(c.k_d, 2000.0 * 100.0 / 26.0, rel_tol=1e-12)
    assert math.isclose(c.k_f * 30000.0, 25.0 * c.k_d, rel_tol=1e-12) and c.b_d == 100.0
    robot = build_robot(exp)
    g = auto_gains(exp, robot)
    assert math.isclose(g.m_eff[0], 0.1, rel_tol=1e-12) and math.isclose(g.coupling, 1.0)
    assert math.isclose(g.bandwidth, 200.0) and math.isclose(g.K[0, 0], 20.0, rel_tol=1e-12)
    assert g.K_diag.tolist() == g.K[0].tolist()  # one axis: the two rules agree
    r = resolve_auto(exp, robot)
    fs = r.task.axes[0].free_space
    assert (fs.b_d, fs.k_d) == (200.0, 10000.0)
    t_mode = 2 * math.pi * math.sqrt(0.1 / 30000.0)
    assert r.contact.blend_time == pytest.approx(math.ceil(t_mode / 1e-4) * 1e-4, abs=1e-15)
    # the run tracks the force with these gains
    m = compute_metrics(Simulator(exp).run(), 0.3)
    assert m["failure"] is None and m["x"]["force_max_error"] < 0.05
    # numbers given override "auto"
    raw["controller"]["K"] = 7.0
    assert resolve_auto(from_dict(raw), robot).controller.K == 7.0


def test_auto_K_puts_every_inner_mode_at_the_bandwidth_on_6d_arms():
    """Lambda Zdot = -K Z with K = omega Lambda(q0): every eigenvalue of Lambda^-1 K at q0
    is omega, for the Panda (coupled 6-D task, kg and kg m^2 axes) and the Tiago arm
    (rotational Lambda ~ 1e-4 kg m^2); the diagonal rule (robust law) puts the largest
    at omega and leaves the slowest at 1.4 % (Tiago) and 1.9 % (Panda) of it; cond_max
    "auto" scales out the units."""
    from fatimp_nd.build import auto_gains, build_robot, resolve_auto

    exp = load(REPO / "configs" / "wipe_any_arm.toml")
    for robot_t, frame in (({"name": "panda", "lock_joints": ["panda_finger_joint1",
                                                              "panda_finger_joint2"],
                             "q0": "default"}, "panda_hand_tcp"),
                           ({"name": "tiago_no_hand"}, "arm_tool_link")):
        raw = _raw(REPO / "configs" / "wipe_any_arm.toml")
        raw["robot"], raw["task"]["frame"] = robot_t, frame
        e = from_dict(raw)
        robot = build_robot(e)
        g = auto_gains(e, robot)
        assert g.K.shape == (6, 6) and np.array_equal(g.K, g.K.T)
        rates = np.linalg.eigvals(np.linalg.solve(g.Lambda, g.K))
        assert np.allclose(rates, g.bandwidth, rtol=1e-8, atol=0)
        diag = np.linalg.eigvals(np.linalg.solve(g.Lambda, np.diag(g.K_diag))).real
        assert diag.max() == pytest.approx(g.bandwidth, rel=1e-8)
        assert 0.0 < diag.min() < 0.02 * g.bandwidth
        r = resolve_auto(e, robot)
        assert np.array_equal(np.asarray(r.controller.K), g.K)
        raw["controller"] = {**raw["controller"], "mode": "robust"}
        assert resolve_auto(from_dict(raw), robot).controller.K == g.K_diag.tolist()
        d = 1.0 / g.m_eff
        assert g.cond_max == pytest.approx(1e6 * d.max() / d.min(), rel=1e-12)
    assert exp.controller.K == "auto"


# ---------------------------------------------------------------- item 2: fatimp check
def _wipe(robot: dict, frame: str, **changes) -> dict:
    raw = _raw(REPO / "configs" / "wipe_any_arm.toml")
    raw["robot"], raw["task"] = robot, {**raw["task"], "frame": frame}
    for k, v in changes.items():
        d = raw
        ks = k.split("__")
        for x in ks[:-1]:
            d = d[x]
        d[ks[-1]] = v
    return raw


UR5 = {"name": "ur5", "q0": [0.0, -1.9, 1.9, -1.57, -1.57, 0.0]}


def test_check_path_effort_speed_and_conditioning():
    from fatimp_nd.check import findings

    keys = {f.key: f for f in findings(from_dict(_wipe(UR5, "tool0")))}
    assert not keys  # the UR5 wipe is fine
    # 2000 N through J^T: the wrist's 28 N m cannot hold it
    f = [x for x in findings(from_dict(_wipe(UR5, "tool0", axes__z__desired_force=2000.0)))
         if x.check == "effort along the path"]
    assert f and f[0].key == "axes.z.desired_force" and f[0].value > 1.0
    assert "wrist_1_joint" in str(f[0]) and "suggested axes.z.desired_force = x" in str(f[0])
    # a 100x faster circle exceeds the URDF velocity limits
    raw = _wipe(UR5, "tool0")
    raw["axes"]["y"]["desired_position"]["period"] = 0.02
    f = [x for x in findings(from_dict(raw)) if x.check == "joint speed along the path"]
    assert f and f[0].value > 1.0 and f[0].key.endswith("desired_position")
    # the TALOS arm's half_sitting posture: its 6-D task is singular (unit-free measure)
    f = [x for x in findings(from_dict(_wipe({"name": "talos_arm", "q0": "half_sitting",
                                              "lock_joints": ["gripper_left_joint"]},
                                             "wrist_left_ft_tool_link")))
         if x.check == "ill-conditioned axes"]
    assert f and f[0].key == "task.axes"
    # the wrist's own frame: on the last joint's axis, a tool frame suggested
    raw = _wipe(UR5, "wrist_3_link", task__axes=["x", "y", "z"])
    for a in ("rx", "ry", "rz"):
        raw["axes"].pop(a)
    f = [x for x in findings(from_dict(raw)) if x.key == "task.frame"]
    assert f and 'suggested task.frame = "ee_link"' in str(f[0])


def test_check_flags_empty_ranges_and_missing_limits(tmp_path):
    from fatimp_nd.build import build
    from fatimp_nd.check import robot_findings

    raw = {"robot": {"name": "double_pendulum"}, "task": {"frame": "link2", "axes": ["y"]},
           "axes": {}, "simulation": {"duration": 0.01}, "metrics": {"window_start": 0.0}}
    exp = from_dict(raw)
    f = robot_findings(exp, build(exp))
    assert [x for x in f if x.key == "robot.lock_joints" and "joint1" in str(x)]
    text = FINGER.read_text().replace('effort="5.0"', 'effort="0"', 1)
    p = tmp_path / "noeffort.urdf"
    p.write_text(text)
    raw = _raw(REPO / "configs" / "finger_case1.toml")
    raw["robot"] = {**_no_name(raw["robot"]), "urdf": str(p)}
    exp = from_dict(raw)
    f = robot_findings(exp, build(exp))
    assert [x for x in f if x.key == "robot.effort_limit" and "mcp" in str(x)]


def test_fatimp_check_exit_codes(tmp_path, capsys):
    from fatimp_nd.cli import main

    assert main(["check", str(REPO / "configs" / "panda_wipe.toml")]) == 0
    out = capsys.readouterr().out
    assert "controller.K (given) = [200, 200, 200, 2, 2, 0.5]" in out and "no findings" in out
    import tomli_w

    cfg = tmp_path / "heavy.toml"
    cfg.write_text(tomli_w.dumps(_wipe(UR5, "tool0", axes__z__desired_force=2000.0)))
    assert main(["check", str(cfg)]) == 1
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("fatimp: ")]
    assert lines and all(ln.startswith("fatimp: warning: axes.") or
                         ln.startswith("fatimp: warning: ") for ln in lines)
    cfg.write_text('[robot]\nname = "ur5"\n')
    assert main(["check", str(cfg)]) == 2
    assert capsys.readouterr().err.startswith("fatimp: error: ")


# ---------------------------------------------------------------- item 6: one wipe, every arm
WIPE_ARMS = {
    "panda": ({"name": "panda", "lock_joints": ["panda_finger_joint1", "panda_finger_joint2"],
               "q0": "default"}, "panda_hand_tcp"),
    "ur5": (UR5, "tool0"),
    "z1": ({"name": "z1", "lock_joints": ["jointGripper"],
            "q0": [0.0, 1.2, -1.2, 0.0, 0.0, 0.0]}, "gripperStator"),
    "kinova": ({"name": "kinova", "q0": "arm_up"}, "j2s6s200_end_effector"),
    "talos_arm": ({"name": "talos_arm", "lock_joints": ["gripper_left_joint"],
                   "q0": [1.0, 0.3, -1.5, 0.3, -0.3, 0.1]}, "wrist_left_ft_tool_link"),
    "tiago_no_hand": ({"name": "tiago_no_hand",
                       "lock_joints": ["torso_lift_joint", "head_1_joint", "head_2_joint",
                                       "wheel_left_joint", "wheel_right_joint"],
                       "q0": [0.2, -1.34, -0.2, 1.94, -1.57, 1.37, 0.0]}, "arm_tool_link"),
}


@pytest.mark.slow
@pytest.mark.parametrize("arm", sorted(WIPE_ARMS))
def test_wipe_any_arm_unchanged_on_six_arms(arm):
    """configs/wipe_any_arm.toml with only [robot] and task.frame changed (the robot's gains
    automatic, the contact target's the config's numbers):
    max force error <= 0.2 N after 0.5 s, no contact loss, no torque saturation, no joint
    speed above the URDF limit, path RMS <= 1 mm (docs/robots.md, "One wipe, every arm")."""
    robot, frame = WIPE_ARMS[arm]
    m = compute_metrics(Simulator(from_dict(_wipe(robot, frame))).run(), 0.5)
    assert m["failure"] is None
    z = m["z"]
    assert z["force_max_error"] <= 0.2 and z["contact_losses"] == 0
    assert m["torque_saturations"] == 0 and m["velocity_violations"] == 0
    assert m["path_rms_error"] <= 1e-3


@pytest.mark.slow
def test_tiago_wipe_full_matrix_K_decouples_the_axes():
    """Tiago arm: with the diagonal rule (K = omega m_eff / c, given as numbers) a Z error
    on one axis drives the others through Lambda^-1 K (1 m/s of Z_y: -1806 rad/s^2 on rx)
    and the slowest mode (2.8 1/s) undoes it slowly: orientation RMS 0.355 mrad on the
    shipped wipe; with K = omega Lambda(q0) ("auto") every mode is at omega: 0.0006 mrad
    (docs/robots.md)."""
    from fatimp_nd.build import auto_gains, build_robot

    robot, frame = WIPE_ARMS["tiago_no_hand"]
    auto = from_dict(_wipe(robot, frame))
    g = auto_gains(auto, build_robot(auto))
    m = compute_metrics(Simulator(auto).run(), 0.5)
    assert m["orientation_rms_error"] < 1e-5 and m["max_velocity_ratio"] < 0.5
    diag = from_dict(_wipe(robot, frame, controller__K=g.K_diag.tolist()))
    m = compute_metrics(Simulator(diag).run(), 0.5)
    assert m["orientation_rms_error"] > 1e-4


#: the circle as the wipe had it before the sine's ramp: a bare sine from 0.3 s
STEP_CIRCLE = {
    "x": {"type": "piecewise", "segments": [
        {"start": 0.0, "profile": 0.0},
        {"start": 0.3, "profile": {"type": "sum", "terms": [-0.05, {
            "type": "sine", "amplitude": 0.05, "period": 2.0, "t0": 0.3,
            "phase": math.pi / 2}]}}]},
    "y": {"type": "piecewise", "segments": [
        {"start": 0.0, "profile": 0.0},
        {"start": 0.3, "profile": {"type": "sine", "amplitude": 0.05, "period": 2.0,
                                   "t0": 0.3}}]},
}


@pytest.mark.slow
def test_talos_wipe_needs_the_circle_to_start_from_rest():
    """TALOS arm: the circle as a bare sine from t = 0.3 s (a 0 -> 0.16 m/s velocity step)
    saturates its joints at the step (114 samples with the auto gains, 40 with the
    diagonal rule); with ramp = 0.2 s none (test_wipe_any_arm_unchanged_on_six_arms)."""
    robot, frame = WIPE_ARMS["talos_arm"]
    raw = _wipe(robot, frame)
    for a in ("x", "y"):
        raw["axes"][a]["desired_position"] = STEP_CIRCLE[a]
    m = compute_metrics(Simulator(from_dict(raw)).run(), 0.5)
    assert m["torque_saturations"] > 0 and m["failure"] is None


def test_check_flags_a_velocity_step_the_effort_cannot_answer():
    """The TALOS arm with the bare-sine circle: xdot_d steps by 2 pi 0.05 / 2 = 0.157 m/s
    at 0.3 s; F = K dv (omega Lambda dv) through J^T plus gravity needs 1.7x
    arm_left_4's 17.86 N m (the run saturates there: test_talos_wipe_needs_...); the
    shipped ramped circle has no step (the approach's 0.05 m/s at t = 0 needs 0.11x)."""
    from fatimp_nd.build import build
    from fatimp_nd.check import step_findings

    robot, frame = WIPE_ARMS["talos_arm"]
    exp = from_dict(_wipe(robot, frame))
    assert step_findings(exp, build(exp)) == []
    raw = _wipe(robot, frame)
    for a in ("x", "y"):
        raw["axes"][a]["desired_position"] = STEP_CIRCLE[a]
    exp = from_dict(raw)
    (f,) = step_findings(exp, build(exp))
    assert f.key == "axes.y.desired_position" and f.value == pytest.approx(1.70, abs=0.01)
    assert "jumps by 0.157 at t = 0.3 s" in str(f) and "arm_left_4_joint" in str(f)


def test_auto_gains_at_a_singular_start_fall_back_to_the_diagonal_rule():
    """A stretched finger (q2 = 0): Lambda^-1 is singular, inv() of it is not positive
    definite in floating point; the auto gains fall back to the diagonal rule and the
    axes' own effective masses (positive, finite), so the run starts and the singularity
    shows in the run (a fuzzed config once ended in a math domain error here)."""
    import tomllib

    from fatimp_nd.build import auto_gains, build_robot

    from conftest import CONFIGS

    raw = tomllib.loads((CONFIGS / "finger_case1.toml").read_text())
    raw["robot"]["q0"] = [raw["robot"]["q0"][0], 0.0]
    raw["controller"]["K"] = "auto"
    exp = from_dict(raw, source=CONFIGS / "finger_case1.toml")
    robot = build_robot(exp)
    g = auto_gains(exp, robot, np.array(raw["robot"]["q0"]))
    np.testing.assert_array_equal(g.K, np.diag(g.K_diag))
    np.testing.assert_array_equal(g.Lambda, np.diag(g.m_eff))
    assert np.isfinite(g.K).all() and (np.diag(g.K) > 0).all()
    assert all(np.isfinite(t) and t > 0 for t in g.blend["x"][:1])
