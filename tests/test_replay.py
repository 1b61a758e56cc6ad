"""fatimp replay: the HTML export's content and size, keyframes against the run, errors."""

from __future__ import annotations

import base64
import gzip
import re
import shutil
import struct
from pathlib import Path

import matplotlib
import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from fatimp_nd.cli import main
from fatimp_nd.config import load
from fatimp_nd.exceptions import RobotError
from fatimp_nd.replay import build_scene, frame_indices, load_run, replay_run
from fatimp_nd.results import Trajectory
from fatimp_nd.runner import run_experiment

REPO = Path(__file__).parents[1]
FINGER = REPO / "configs" / "finger_case1.toml"
HTML_BOUND = 600_000  # [bytes] the finger's 1 s replay at 60 fps (measured 0.37 MB)

PANDA_TOML = """
name = "panda_position"
[simulation]
duration = 0.05
dt = 1e-3
control_dt = 1e-3
log_dt = 1e-3
[robot]
name = "panda"
lock_joints = ["panda_finger_joint1", "panda_finger_joint2"]  # a mimic pair: locked together
q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
[task]
frame = "panda_hand"
axes = ["x", "y", "z"]
[axes.x]
control = "position"
[axes.y]
control = "position"
[axes.z]
control = "position"
[controller]
kind = "fat"
[metrics]
window_start = 0.0
"""


@pytest.fixture(scope="session")
def finger_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("finger_run")
    run_experiment(load(FINGER), out, plots=False)
    return out


@pytest.fixture(scope="session")
def finger_html(finger_run, tmp_path_factory) -> Path:
    html = tmp_path_factory.mktemp("html") / "finger.html"
    assert main(["replay", str(finger_run), "--html", str(html)]) == 0
    return html


def short_finger_run(out: Path, urdf: Path | None = None, duration: float = 0.01,
                     check_meshes: bool = True) -> Path:
    """A 10 ms finger run (optionally on another URDF) into out."""
    text = FINGER.read_text()
    if not check_meshes:  # the simulation itself does not need meshes
        text = text.replace("[robot]\n", "[robot]\ncheck_meshes = false\n", 1)
    text = text.replace("duration = 1.0 ", f"duration = {duration} ")
    text = text.replace("window_start = 0.5", "window_start = 0.0")
    text = re.sub(r'^name = "finger2dof".*$',
                  f'urdf = "{urdf or REPO / "urdf" / "finger2dof.urdf"}"', text, count=1,
                  flags=re.M)
    cfg = out.parent / f"{out.name}.toml"
    cfg.write_text(text)
    run_experiment(load(cfg), out, plots=False)
    return out


def decode_commands(html: str) -> list[dict]:
    """The meshcat commands embedded in an exported HTML page."""
    data = re.search(r'var FATIMP_DATA = "([A-Za-z0-9+/=]*)";', html).group(1)
    raw = gzip.decompress(base64.b64decode(data))
    out, off = [], 0
    while off < len(raw):
        (n,) = struct.unpack_from("<I", raw, off)
        out.append(umsgpack.unpackb(raw[off + 4: off + 4 + n]))
        off += 4 + n
    return out


def animation(commands: list[dict]) -> dict[str, dict[str, dict]]:
    """path -> track name -> track, from the (single) set_animation command."""
    anims = [c for c in commands if c["type"] == "set_animation"]
    assert len(anims) == 1
    return {a["path"]: {t["name"]: t for t in a["clip"]["tracks"]}
            for a in anims[0]["animations"]}


# ---------------------------------------------------------------------------- export
def test_html_export_exists_small_and_standalone(finger_html, capsys):
    size = finger_html.stat().st_size
    assert 50_000 < size < HTML_BOUND
    text = finger_html.read_text()
    # nothing to fetch: no script or link element with a src/href
    assert not re.search(r"<script[^>]+src=", text)
    assert not re.search(r"<link[^>]+href=", text)
    assert "FATIMP_VIEWER" in text and "DecompressionStream" in text


def test_cli_prints_size(finger_run, tmp_path, capsys):
    html = tmp_path / "r.html"
    assert main(["replay", str(finger_run), "--html", str(html)]) == 0
    out = capsys.readouterr().out
    m = re.search(r"wrote .*r\.html: ([0-9.]+) MB", out)
    assert m and abs(float(m.group(1)) - html.stat().st_size / 1e6) < 0.01
    assert "mm per N" in out and "k_e from" in out


def test_keyframes_robot_and_surface(finger_run, finger_html):
    cmds = decode_commands(finger_html.read_text())
    anim = animation(cmds)
    traj = Trajectory.load(finger_run)
    t = traj["t"]
    idx, tf = frame_indices(t, 60.0)
    assert len(idx) == 61  # 1 s at 60 fps, both ends
    robot = [p for p in anim if "/robot/visuals/" in p]
    assert sorted(p.rsplit("/", 1)[1] for p in robot) == ["distal_0", "palm_0", "proximal_0"]
    for p in robot:
        assert set(anim[p]) == {".position", ".quaternion"}
        assert len(anim[p][".position"]["keys"]) == 61
    # the distal link's keyframes are Pinocchio's geometry placements at q(t_k)
    run = load_run(finger_run)
    model, vm = run.robot.model, run.visual_model
    d, gd = model.createData(), vm.createData()
    gid = vm.getGeometryId("distal_0")
    keys = anim[[p for p in robot if p.endswith("distal_0")][0]][".position"]["keys"]
    for k in (0, 20, 45, 60):
        pin.forwardKinematics(model, d, traj["q"][idx[k]])
        pin.updateGeometryPlacements(model, d, vm, gd)
        np.testing.assert_allclose(keys[k]["value"], gd.oMg[gid].translation, atol=1e-12)
        assert keys[k]["time"] == pytest.approx(tf[k] - t[0], abs=1e-12)
    # the surface: its face (centre - thickness/2 along +x) is x_e(t_k) ...
    surf = anim["/meshcat/fatimp/surface_x"]
    box = [c for c in cmds
           if c["type"] == "set_object" and c["path"] == "/meshcat/fatimp/surface_x"]
    thick = box[0]["object"]["geometries"][0]["depth"]
    # its static pose: normal (the box's local z) along the force axis, world +x here
    tfs = [c for c in cmds if c["type"] == "set_transform"
           and c["path"] == "/meshcat/fatimp/surface_x"]
    assert len(tfs) == 1
    T = np.array(tfs[0]["matrix"]).reshape(4, 4).T  # meshcat sends column-major
    np.testing.assert_allclose(T[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(T[0, 3] - thick / 2, traj["xe"][idx[0], 0], atol=1e-12)
    pos = np.array([k["value"] for k in surf[".position"]["keys"]])
    np.testing.assert_allclose(pos[:, 0] - thick / 2, traj["xe"][idx, 0], atol=1e-12)
    # ... and its colour is viridis of k_e scaled from its min to max over the run
    ke = traj["ke"][:, 0]
    s = (ke[idx] - ke.min()) / (ke.max() - ke.min())
    cols = np.array([k["value"] for k in surf["slab.material.color"]["keys"]])
    np.testing.assert_allclose(cols, matplotlib.colormaps["viridis"](s)[:, :3], atol=1e-12)
    assert surf["slab.material.color"]["type"] == "color"
    # the force arrow and the trace have tracks too
    assert {".position", ".quaternion", ".scale"} <= set(anim["/meshcat/fatimp/force"])
    trace = [p for p in anim if "/trace/" in p]
    assert len(trace) == 60 and all(set(anim[p]) == {".visible"} for p in trace)


def test_force_arrow_length_is_force_times_scale(finger_run):
    scene = build_scene(load_run(finger_run))
    scale = scene.legend["force_scale"]
    assert scale == pytest.approx(1e-3)  # 1 mm per N for a ~9 cm finger and 35 N
    anim = animation(scene.commands)
    shaft = anim["/meshcat/fatimp/force/shaft"][".scale"]["keys"]
    head = anim["/meshcat/fatimp/force/head"][".position"]["keys"]
    hscale = anim["/meshcat/fatimp/force/head"][".scale"]["keys"]
    traj = Trajectory.load(finger_run)
    idx, _ = frame_indices(traj["t"], 60.0)
    hlen = 0.05 * scene.legend["size"]
    for k in (30, 45, 60):
        f = float(np.linalg.norm(traj["f_meas"][idx[k]]))
        g = hscale[k]["value"][0]
        length = shaft[k]["value"][1] + g * hlen  # shaft + head
        assert length == pytest.approx(scale * f, rel=1e-9)
        assert head[k]["value"][1] == pytest.approx(shaft[k]["value"][1] + g * hlen / 2)


def test_fps_and_speed(finger_run):
    run = load_run(finger_run)
    s30 = build_scene(run, speed=1.0, fps=30)
    s60x2 = build_scene(run, speed=2.0, fps=60)
    assert s30.frames == 31
    assert s60x2.duration == pytest.approx(0.5)
    keys = animation(s60x2.commands)["/meshcat/fatimp/surface_x"][".position"]["keys"]
    assert keys[60]["time"] == pytest.approx(0.5)


@pytest.mark.slow  # ~4 s: reads and gzips 10 MB of Collada meshes
def test_panda_run_replays_with_meshes(tmp_path, capsys):
    cfg = tmp_path / "panda.toml"
    cfg.write_text(PANDA_TOML)
    run_experiment(load(cfg), tmp_path / "run", plots=False)
    html = tmp_path / "panda.html"
    assert main(["replay", str(tmp_path / "run"), "--html", str(html)]) == 0
    cmds = decode_commands(html.read_text())
    meshes = [c for c in cmds if c["type"] == "set_object" and "/robot/visuals/" in c["path"]]
    assert len(meshes) == 11  # panda_link0..7, hand, two fingers: Collada read by trimesh
    for c in meshes:
        geo = c["object"]["geometries"][0]
        assert geo["type"] == "BufferGeometry" and "color" in geo["data"]["attributes"]
    anim = animation(cmds)
    assert len([p for p in anim if "/robot/visuals/" in p]) == 11
    assert html.stat().st_size < 4_500_000  # measured 3.0 MB, mostly the meshes
    assert "MB" in capsys.readouterr().out


def test_collada_node_transforms_are_applied():
    """The UR5's shoulder.dae (3 parts) as the replay reads it matches its collision STL.

    Meshcat 0.3.2's in-browser Collada loader shows the UR5's caps off their links, so
    the replay reads Collada files with trimesh; this checks that reading (extent and
    diffuse colours), not the browser.
    """
    import trimesh

    from fatimp_nd.replay import collada_mesh
    from fatimp_nd.robot import RobotModel

    robot = RobotModel.from_name("ur5")
    base = Path(robot.urdf_path).parents[1] / "meshes" / "ur5"
    v, f, c = collada_mesh(str(base / "visual" / "shoulder.dae"))
    stl = trimesh.load(str(base / "collision" / "shoulder.stl"))
    np.testing.assert_allclose(v.min(axis=0), stl.bounds[0], atol=0.005)  # [m]
    np.testing.assert_allclose(v.max(axis=0), stl.bounds[1], atol=0.005)
    # colours are the file's diffuse colours: dark grey and the UR blue
    blue = np.array([0.3136, 0.4344, 0.512])
    assert np.any(np.all(np.abs(c - blue) < 0.01, axis=1))
    assert f.max() < len(v)


# ---------------------------------------------------------------------------- live
def _listening(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp*) listening on port."""
    out = []
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(name).read_text().splitlines()[1:]
        except OSError:  # pragma: no cover
            continue
        for ln in lines:
            f = ln.split()
            addr, p = f[1].rsplit(":", 1)
            if int(p, 16) == port and f[3] == "0A":
                out.append(addr)
    return out


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc/net/tcp")
def test_live_server_listens_on_localhost_only(finger_run):
    import asyncio

    from tornado.websocket import websocket_connect

    scene = replay_run(finger_run, hold=False, echo=lambda *a: None)
    srv = scene.server
    try:
        web_port = int(re.search(r":(\d+)/", srv.web_url).group(1))
        zmq_port = int(srv.zmq_url.rsplit(":", 1)[1])
        assert srv.web_url.startswith("http://127.0.0.1:")
        for port in (web_port, zmq_port):
            addrs = _listening(port)
            assert addrs and all(a == "0100007F" for a in addrs), (port, addrs)

        async def receive() -> list[str]:
            ws = await websocket_connect(f"ws://127.0.0.1:{web_port}/")
            got = []
            while True:
                # up to 10 s for each message until set_animation, then 0.5 s of silence
                wait = 0.5 if "set_animation" in got else 10.0
                try:
                    m = await asyncio.wait_for(ws.read_message(), wait)
                except TimeoutError:
                    break
                if m is None:
                    break
                got.append(umsgpack.unpackb(m)["type"])
            ws.close()
            return got

        got = asyncio.run(receive())
        assert got.count("set_animation") == 1 and got[-1] == "set_animation"
        assert got.count("set_object") == sum(c["type"] == "set_object" for c in scene.commands)
    finally:
        srv.close()
    assert srv.proc.poll() is not None


# ---------------------------------------------------------------------------- errors
def _one_line_error(capsys, argv) -> str:
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fatimp: error: "), err
    return lines[0]


def test_error_no_such_directory(tmp_path, capsys):
    msg = _one_line_error(capsys, ["replay", str(tmp_path / "nope")])
    assert "no such run directory" in msg


@pytest.mark.parametrize("missing", ["trajectory.npz", "config.toml"])
def test_error_missing_file(finger_run, tmp_path, capsys, missing):
    d = tmp_path / "run"
    shutil.copytree(finger_run, d)
    (d / missing).unlink()
    msg = _one_line_error(capsys, ["replay", str(d), "--html", str(tmp_path / "x.html")])
    assert f"missing {missing}" in msg and str(d) in msg
    assert not (tmp_path / "x.html").exists()


def test_error_trajectory_from_another_robot(finger_run, tmp_path, capsys):
    d = tmp_path / "mixed"
    d.mkdir()
    shutil.copy(finger_run / "trajectory.npz", d)
    (d / "config.toml").write_text(PANDA_TOML)
    # assembled by hand: no manifest, so not a run directory written whole
    msg = _one_line_error(capsys, ["replay", str(d), "--html", str(tmp_path / "x.html")])
    assert "no manifest.json" in msg
    # even with a manifest that vouches for both files, the robots must match
    from fatimp_nd.rundir import OutputDir

    with OutputDir(d).open() as od:
        for name in ("trajectory.npz", "config.toml"):
            shutil.move(d / name, od.stage / name)
        od.commit()
    msg = _one_line_error(capsys, ["replay", str(d), "--html", str(tmp_path / "x.html")])
    assert "recorded on robot" in msg and "example-robot-data:panda" in msg
    assert "finger2dof" in msg


def test_error_mesh_not_found(tmp_path, capsys):
    urdf = tmp_path / "finger_mesh.urdf"
    text = (REPO / "urdf" / "finger2dof.urdf").read_text()
    text = text.replace('<cylinder radius="0.008" length="0.040"/>\n      </geometry>\n'
                        '      <material name="skin_dark"/>',
                        '<mesh filename="meshes/distal.stl"/>\n      </geometry>\n'
                        '      <material name="skin_dark"/>', 1)
    assert "meshes/distal.stl" in text
    urdf.write_text(text)
    with pytest.raises(RobotError, match="mesh 'meshes/distal.stl' not found"):
        short_finger_run(tmp_path / "run0", urdf)  # checked when the robot loads
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "distal.stl").write_text("solid x\nendsolid x\n")
    run = short_finger_run(tmp_path / "run", urdf)
    (tmp_path / "meshes" / "distal.stl").unlink()  # gone after the run
    msg = _one_line_error(capsys, ["replay", str(run), "--html", str(tmp_path / "x.html")])
    assert "distal.stl" in msg and str(urdf) in msg and "check_meshes" in msg


def test_replay_draws_link_frames_where_meshes_are_missing(tmp_path, capsys):
    """A run with robot.check_meshes = false replays, and so does --no-check-meshes: the
    link whose mesh is missing is drawn as a frame triad (three boxes, 6 cm)."""
    urdf = tmp_path / "finger_mesh.urdf"
    text = (REPO / "urdf" / "finger2dof.urdf").read_text()
    text = text.replace('<cylinder radius="0.008" length="0.040"/>\n      </geometry>\n'
                        '      <material name="skin_dark"/>',
                        '<mesh filename="meshes/distal.stl"/>\n      </geometry>\n'
                        '      <material name="skin_dark"/>', 1)
    urdf.write_text(text)
    run = short_finger_run(tmp_path / "run", urdf, check_meshes=False)
    data = load_run(run)
    names = [g.name for g in data.visual_model.geometryObjects]
    triad = [n for n in names if "_frame_" in n]
    assert len(triad) == 3 and {n[-1] for n in triad} == set("xyz")
    boxes = [g for g in data.visual_model.geometryObjects if g.name in triad]
    assert all(abs(max(g.geometry.halfSide) * 2 - 0.06) < 1e-12 for g in boxes)
    scene = build_scene(data)
    assert any(p.endswith(triad[0]) for p in scene.tracks)
    html = tmp_path / "x.html"
    assert main(["replay", str(run), "--html", str(html), "--no-check-meshes"]) == 0
    assert html.is_file()


def test_error_bad_speed(finger_run, tmp_path, capsys):
    msg = _one_line_error(capsys, ["replay", str(finger_run), "--speed", "0",
                                   "--html", str(tmp_path / "x.html")])
    assert "--speed" in msg


def test_run_replay_chains(tmp_path, monkeypatch, capsys):
    """``fatimp run --replay`` replays the run it just wrote."""
    import fatimp_nd.replay as rp

    seen = []
    monkeypatch.setattr(rp, "replay_run", lambda d, *a, **k: seen.append(Path(d)))
    text = FINGER.read_text().replace("duration = 1.0 ", "duration = 0.01 ")
    text = text.replace("window_start = 0.5", "window_start = 0.0")
    text = re.sub(r'^name = "finger2dof".*$', f'urdf = "{REPO / "urdf" / "finger2dof.urdf"}"',
                  text, count=1, flags=re.M)
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    assert main(["run", str(cfg), "--out", str(tmp_path / "r"), "--quiet", "--no-plots",
                 "--replay"]) == 0
    assert seen == [tmp_path / "r"]
