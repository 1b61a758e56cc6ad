"""Issue 12: each input class gets one safe line, before simulating; nothing finished is lost."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from fatimp_nd import results, runner
from fatimp_nd.cli import main
from fatimp_nd.config import from_dict, load, parse_toml, toml_nesting
from fatimp_nd.exceptions import ConfigError, RobotError, RunDirError
from fatimp_nd.results import Trajectory, atomic_write
from fatimp_nd.robot import RobotModel
from fatimp_nd.rundir import MANIFEST, OutputDir, check_manifest
from fatimp_nd.safe import file_name_problem, one_line, show
from fatimp_nd.sim import Simulator
from tests.slider import slider_raw

REPO = Path(__file__).resolve().parents[1]
CORPUS = REPO / "tests" / "data" / "fuzz"


def _err(capsys, argv, rc=2) -> str:
    assert main(argv) == rc
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1, err
    return lines[0]


def _write(tmp_path, raw, name="c.toml") -> Path:
    p = tmp_path / name
    p.write_text(tomli_w.dumps(raw))
    return p


# ---------------------------------------------------------------- safe printing
def test_show_escapes_and_cuts():
    assert show("a\nb\x1b[31m") == "'a\\nb\\x1b[31m'"
    s = show("y" * 50_000_000)
    assert len(s) < 160 and s.endswith("(49999900 more characters)")
    assert show(10**5000) == "<an integer of about 5000 digits>"
    assert one_line("q = [1.\n 2.]\n") == "q = [1. 2.]"
    assert "\u202e" not in one_line("x\u202eevil")


@pytest.mark.parametrize("name,ok", [("case1", True), ("run a+b-1.5", True), ("../../x", False),
                                     ("/abs", False), (".hidden", False), ("x" * 101, False),
                                     ("a\x00b", False), ("", False), ("-rf", False)])
def test_run_names_are_plain_file_names(name, ok):
    assert (file_name_problem(name) is None) == ok


def test_unsafe_name_refused_and_nothing_written(tmp_path, capsys, monkeypatch):
    raw = slider_raw("fat")
    raw["name"] = "../../escape"
    monkeypatch.chdir(tmp_path)
    msg = _err(capsys, ["run", str(_write(tmp_path, raw)), "--quiet"])
    assert "'name': got '../../escape'" in msg and "path separator" in msg
    assert not (tmp_path / "runs").exists() and not (tmp_path.parent / "escape").exists()


def test_string_with_newline_is_escaped_in_the_error(tmp_path, capsys):
    raw = slider_raw("fat")
    raw["controller"]["kind"] = "fat\n\x1b[2Jevil"
    msg = _err(capsys, ["run", str(_write(tmp_path, raw)), "--quiet"])
    assert "'fat\\n\\x1b[2Jevil'" in msg


# ---------------------------------------------------------------- config reading
def test_non_utf8_config_names_the_byte_offset(tmp_path, capsys):
    p = tmp_path / "c.toml"
    text = tomli_w.dumps(slider_raw("fat"))
    p.write_bytes(b"# Gr\xfc\xdfe\n" + text.encode())
    msg = _err(capsys, ["run", str(p)])
    assert "not UTF-8 text: byte 0xfc at byte offset 4 (line 1, column 5)" in msg


def test_nesting_refused_before_tomllib():
    assert toml_nesting('a = "[[[["\nb = [[1]] # [[[[') == 2
    assert toml_nesting("a = '''[[[\n'''\nb = {c = [1]}") == 2
    assert toml_nesting('a = "\\\\"\nb = [[[2]]]') == 3
    with pytest.raises(ConfigError, match="nested 33 deep; at most 32"):
        parse_toml("a = " + "[" * 2000 + "]" * 2000)
    with pytest.raises(ConfigError, match="dotted keys"):
        parse_toml(".".join(f"k{i}" for i in range(40)) + " = 1")


def test_huge_integer_and_overflow(tmp_path):
    with pytest.raises(ConfigError, match="not a usable TOML document"):
        parse_toml("a = " + "1" * 5000)
    raw = slider_raw("fat")
    raw["axes"]["x"]["desired_force"] = 10**400
    with pytest.raises(ConfigError, match="within the float range"):
        from_dict(raw)


def test_step_guard_names_the_count_and_a_run_time():
    raw = slider_raw("fat")
    raw["simulation"].update(duration=1.0, dt=1e-9)
    with pytest.raises(ConfigError) as ei:
        from_dict(raw)
    msg = str(ei.value)
    assert "'simulation.dt'" in msg and "1e+09 plant steps" in msg
    assert "simulation.max_steps = 20000000" in msg and "roughly" in msg
    raw["simulation"].update(dt=5e-324, duration=1e308)
    with pytest.raises(ConfigError, match="inf plant steps"):
        from_dict(raw)
    raw["simulation"].update(dt=1e-4, duration=1.0, max_steps=100)
    with pytest.raises(ConfigError, match="more than simulation.max_steps = 100"):
        from_dict(raw)


def test_long_run_prints_an_estimate(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "LONG_RUN", 0.0)
    notes = []
    exp = from_dict(slider_raw("fat", duration=0.05))
    runner.run_experiment(exp, tmp_path / "r", plots=False, echo=notes.append)
    assert len(notes) == 1 and "500 plant steps of 0.0001 s" in notes[0]
    assert "roughly" in notes[0]


def test_log_dt_and_window_must_leave_samples():
    raw = slider_raw("fat", duration=0.5)
    raw["simulation"]["log_dt"] = 0.5
    with pytest.raises(ConfigError, match="'simulation.log_dt': got 0.5; must be at most half"):
        from_dict(raw)
    raw["simulation"]["log_dt"] = 0.2
    raw["metrics"] = {"window_start": 0.41}
    with pytest.raises(ConfigError, match="holds no logged sample"):
        from_dict(raw)


def test_period_below_a_microsecond():
    raw = slider_raw("fat")
    raw["axes"]["x"]["environment"]["stiffness"] = {"type": "triangle", "amplitude": 1.0,
                                                    "period": 5e-324, "offset": 2e4}
    with pytest.raises(ConfigError, match="at least 1e-06 s"):
        from_dict(raw)
    raw = slider_raw("fat")
    raw["fat"] = {"period": 5e-324}
    with pytest.raises(ConfigError, match="'fat.period'"):
        from_dict(raw)


@pytest.mark.parametrize("path", ["/proc/self/mem", "/dev/zero"])
def test_special_files_refused(tmp_path, capsys, path):
    msg = _err(capsys, ["run", path])
    assert path in msg
    raw = slider_raw("fat")
    raw["robot"]["urdf"] = path
    msg = _err(capsys, ["run", str(_write(tmp_path, raw))])
    assert "'robot.urdf'" in msg and ("special file" in msg or "not a regular file" in msg)


def test_duplicate_lock_joint(tmp_path):
    raw = slider_raw("fat")
    raw["robot"]["lock_joints"] = ["a", "a"]
    with pytest.raises(ConfigError, match="joint 'a' is listed twice"):
        from_dict(raw)


# ---------------------------------------------------------------- URDF
@pytest.mark.parametrize("name,match", [
    ("two_parents.urdf", "link 'b' has two parents"),
    ("cycle_no_root.urdf", "the joints form a cycle"),
    ("negative_mass.urdf", "mass = -1 kg"),
    ("negative_inertia.urdf", "not positive semi-definite"),
    ("not_psd_inertia.urdf", "not positive semi-definite"),
    ("triangle_violation.urdf", "violate the triangle inequality"),
    ("zero_mass_moving.urdf", "mass matrix is singular"),
    ("no_limit.urdf", "has no <limit>"),
    ("links_1001.urdf", "at most 1000"),
    ("moving_joints_129.urdf", "at most 128"),
    ("entity_bomb.urdf", "not valid XML"),
    ("external_entity.urdf", "reference to external entity"),
])
def test_urdf_checks(name, match):
    t0 = time.perf_counter()
    with pytest.raises(RobotError, match=match) as ei:
        RobotModel.from_urdf(CORPUS / "urdf" / name)
    assert "\n" not in str(ei.value)
    assert time.perf_counter() - t0 < 1.0


def test_giant_token_urdf_is_fast(tmp_path):
    p = tmp_path / "giant.urdf"
    p.write_bytes(b'<robot name="' + b"a" * (20 * 2**20) + b'"><link name="l"/></robot>')
    t0 = time.perf_counter()
    with pytest.raises(RobotError, match="no movable joints"):
        RobotModel.from_urdf(p)
    assert time.perf_counter() - t0 < 5.0  # was > 20 s at 60 MB (chunked parsing)


# ---------------------------------------------------------------- files
def test_atomic_write_refuses_symlinks_and_fifos(tmp_path):
    target = tmp_path / "target"
    target.write_text("keep")
    link = tmp_path / "link"
    link.symlink_to(target)
    with pytest.raises(RunDirError, match="is a symbolic link"):
        atomic_write(link, lambda p: Path(p).write_text("new"))
    assert target.read_text() == "keep" and link.is_symlink()
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(RunDirError, match="a device, FIFO or socket"):
        atomic_write(fifo, lambda p: Path(p).write_text("new"))
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_replay_html_onto_a_device_is_refused(tmp_path, capsys):
    run = tmp_path / "run"
    runner.run_experiment(from_dict(slider_raw("fat", duration=0.05)), run, plots=False)
    msg = _err(capsys, ["replay", str(run), "--html", "/dev/full"])
    assert "fatimp only replaces regular files" in msg
    assert os.path.exists("/dev/full") and not os.path.isfile("/dev/full")


def test_trajectory_loader_refuses_damaged_files(tmp_path):
    for case in ("npz_truncated", "npz_crc_damaged", "npz_empty", "npz_raw_pickle_member",
                 "npz_pickled_member", "meta_float_array", "meta_json_list", "t_decreasing"):
        with pytest.raises(RunDirError) as ei:
            Trajectory.load(CORPUS / "rundirs" / case)
        assert "\n" not in str(ei.value), case


# ---------------------------------------------------------------- run directories
def _run(tmp_path, out, duration=0.05, **kw):
    return runner.run_experiment(from_dict(slider_raw("fat", duration=duration)), out, **kw)


def test_run_dir_has_a_manifest_and_no_leftovers(tmp_path):
    res = _run(tmp_path, tmp_path / "r")
    m = check_manifest(res.directory, ("trajectory.npz", "config.toml", "metrics.json",
                                       "trajectory.csv", "force.png"))
    assert m["complete"] and m["kind"] == "run"
    assert not [p for p in res.directory.iterdir() if p.name.startswith(".")]


def test_interrupted_rerun_keeps_the_previous_run(tmp_path, monkeypatch):
    out = tmp_path / "r"
    _run(tmp_path, out, plots=False)  # the previous run: what it holds does not matter
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    import fatimp_nd.plots as plots

    def interrupted(traj, d, *args):
        raise KeyboardInterrupt

    monkeypatch.setattr(plots, "plot_all", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _run(tmp_path, out, duration=0.08)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    check_manifest(out, ("trajectory.npz", "config.toml"))


def test_output_failure_keeps_the_trajectory(tmp_path, monkeypatch):
    import fatimp_nd.plots as plots

    def full(traj, d, *args):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(plots, "plot_all", full)
    out = tmp_path / "r"
    with pytest.raises(RunDirError, match="could not write plots \\(No space left on device"):
        _run(tmp_path, out)
    m = check_manifest(out, ("trajectory.npz", "config.toml", "metrics.json"))
    assert not m["complete"] and m["missing"] == {"plots": "No space left on device"}
    assert len(Trajectory.load(out)["t"]) == 501


def test_trajectory_rescued_when_it_cannot_be_written(tmp_path, monkeypatch):
    def fail(self, d):
        if "fatimp-rescue-" not in str(d):
            raise OSError(errno.EROFS, "Read-only file system")
        return real(self, d)

    real = Trajectory.save_npz
    monkeypatch.setattr(Trajectory, "save_npz", fail)
    out = tmp_path / "r"
    with pytest.raises(RunDirError) as ei:
        _run(tmp_path, out)
    msg = str(ei.value)
    assert "cannot write trajectory.npz (Read-only file system)" in msg
    saved = Path(msg.split("saved to ")[1])
    assert len(Trajectory.load(saved.parent)["t"]) == 501
    assert not out.exists()


def test_rejected_config_leaves_no_directory(tmp_path, capsys):
    raw = slider_raw("fat")
    raw["task"]["frame"] = "no_such_frame"  # found only when the robot is built
    out = tmp_path / "deep" / "out"
    msg = _err(capsys, ["run", str(_write(tmp_path, raw)), "--out", str(out)])
    assert "'task.frame'" in msg
    assert not (tmp_path / "deep").exists()


def test_unwritable_out_refused_before_simulating(tmp_path, capsys, monkeypatch):
    calls = []
    monkeypatch.setattr(Simulator, "run", lambda self, progress=None: calls.append(1))
    (tmp_path / "file").write_text("x")
    msg = _err(capsys, ["run", str(_write(tmp_path, slider_raw("fat"))), "--out",
                        str(tmp_path / "file" / "out")])
    assert "cannot use this output directory (Not a directory)" in msg and calls == []


def test_replay_refuses_a_dir_without_manifest(tmp_path, capsys):
    res = _run(tmp_path, tmp_path / "r", plots=False)
    (res.directory / MANIFEST).unlink()
    msg = _err(capsys, ["replay", str(res.directory), "--html", str(tmp_path / "x.html")])
    assert "no manifest.json" in msg


def test_lock_refuses_a_second_writer(tmp_path):
    with OutputDir(tmp_path / "o").open():
        with pytest.raises(RunDirError, match=rf"another fatimp process \(pid {os.getpid()}\)"):
            OutputDir(tmp_path / "o").open()
    with OutputDir(tmp_path / "o").open() as od:  # released: free again
        od.commit()
    assert json.loads((tmp_path / "o" / MANIFEST).read_text())["files"] == {}


@pytest.mark.slow  # > 10 s: the full suite (CI) runs it; -m "not slow" skips it
def test_sigint_leaves_nothing_half_written(tmp_path):
    raw = slider_raw("fat", duration=8.0)
    cfg = _write(tmp_path, raw)
    out = tmp_path / "o"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    p = subprocess.Popen([sys.executable, "-m", "fatimp_nd.cli", "run", str(cfg), "--out",
                          str(out), "--quiet"], stderr=subprocess.PIPE, text=True, env=env,
                         # a shell's background job ignores SIGINT and its children inherit
                         # that: give the child the default handler, as a terminal would
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.perf_counter()
    while not (out / ".fatimp.lock").exists() and time.perf_counter() - t0 < 60:
        time.sleep(0.02)
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    assert p.wait(timeout=60) == 130
    assert p.stderr.read().strip() == "fatimp: interrupted"
    assert not out.exists()  # the directory it made is gone again


# ---------------------------------------------------------------- mid-run failures
def test_numerical_failure_mid_run_keeps_the_log():
    sim = Simulator(from_dict(slider_raw("fat", duration=0.2)))
    step = sim.ctrl.step
    calls = [0]

    def failing(t, q, v, f):
        calls[0] += 1
        if calls[0] > 1000:
            raise np.linalg.LinAlgError("Singular matrix")
        return step(t, q, v, f)

    sim.ctrl.step = failing
    traj = sim.run()
    assert "numerical failure" in traj.failure and "LinAlgError: Singular matrix" in traj.failure
    assert len(traj["t"]) == 1000 and traj["t"][-1] == pytest.approx(0.0999)


def test_non_finite_log_is_a_failure():
    raw = slider_raw("fat", duration=0.05)
    raw["axes"]["x"]["desired_position"] = {"type": "linear", "slope": 1e308, "offset": 1e308}
    traj = Simulator(from_dict(raw)).run()
    assert traj.failure is not None


# ---------------------------------------------------------------- compare, replay arguments
def test_compare_sets_checked_first(tmp_path, capsys):
    scen = _write(tmp_path, slider_raw("fat", duration=0.05), "s.toml")
    msg = _err(capsys, ["compare", str(scen), "--controllers", ",,"])
    assert "'--controllers'" in msg and "no controller" in msg
    msg = _err(capsys, ["compare"])
    assert "at least one scenario" in msg
    motion = slider_raw("fat", duration=0.05)
    motion["axes"]["x"] = {"control": "position"}
    mp = _write(tmp_path, motion, "m.toml")
    msg = _err(capsys, ["compare", str(mp), "--controllers", "fat", "--out",
                        str(tmp_path / "o")])
    assert "no force-controlled axis" in msg and not (tmp_path / "o").exists()


def test_argparse_errors_are_one_line(capsys):
    msg = _err(capsys, ["replay"])
    assert msg.startswith("fatimp: error: replay: the following arguments are required")
    msg = _err(capsys, ["replay", "x", "--fps", "abc"])
    assert "invalid float value" in msg


def test_replay_fps_bounds(tmp_path, capsys):
    res = _run(tmp_path, tmp_path / "r", plots=False)
    for fps in ("1e12", "nan", "0"):
        msg = _err(capsys, ["replay", str(res.directory), "--fps", fps, "--html",
                            str(tmp_path / "x.html")])
        assert "'--fps'" in msg
    assert not (tmp_path / "x.html").exists()


def test_load_still_reads_every_shipped_config():
    for p in sorted((REPO / "configs").rglob("*.toml")):
        load(p)


def test_check_log_size():
    with pytest.raises(ConfigError, match="GiB"):
        results.check_log_size(10**9, 100)


def test_huge_gain_is_no_overflow_error():
    """Found by the long fuzz profile: b_d * 1e300 raised OverflowError in the b_d^2 check."""
    raw = slider_raw("fat")
    raw["task"]["free_space"]["b_d"] = 2e303
    from_dict(raw)  # accepted (overdamped); the run itself is guarded
    raw["task"]["free_space"].update(b_d=1.0, k_d=1e308, m_d=1e308)
    with pytest.raises(ConfigError, match="'task.free_space.b_d'"):
        from_dict(raw)


def test_name_the_plot_font_lacks_prints_nothing(tmp_path, capsys):
    """Found by the long fuzz profile: matplotlib's missing-glyph warnings on stderr."""
    raw = slider_raw("fat", duration=0.05)
    raw["name"] = "d\U000ee0b5\U000fc303"
    assert main(["run", str(_write(tmp_path, raw)), "--out", str(tmp_path / "o"),
                 "--quiet"]) == 0
    assert capsys.readouterr().err == ""
