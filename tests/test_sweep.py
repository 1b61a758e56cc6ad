"""``fatimp sweep``: key paths, point generation, validation, the store, outputs, backends."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import tomllib

import pytest
import tomli_w

from fatimp_nd import sweep, sweepspec
from fatimp_nd.backends import ProcessBackend, SerialBackend
from fatimp_nd.cli import main
from fatimp_nd.config import from_dict, load
from fatimp_nd.exceptions import ConfigError
from tests.slider import slider_raw


def slider_file(tmp_path, name="slider", duration=0.06, **kw):
    raw = slider_raw("fat", fd=10.0, duration=duration, **kw)
    raw["name"] = name
    raw["metrics"] = {"window_start": duration / 2}
    raw["fat"] = {"rates": {"kdd": 10.0, "kd": 0.1, "kxd": 10.0, "kx": 1.0, "k": 0.1,
                            "kxx": 1.0}}
    p = tmp_path / f"{name}.toml"
    p.write_text(tomli_w.dumps(raw))
    return p


def rows_of(path):
    return list(csv.DictReader(io.StringIO(path.read_text())))


# ------------------------------------------------------------------ key paths and values
def test_key_paths_parse_and_reject():
    k = sweepspec.parse_key("controller.K[1]")
    assert k.tokens == ("controller", "K", 1) and not k.scale
    assert sweepspec.parse_key("fat.rates*").scale
    assert sweepspec.parse_key("axes.x.fat.rates.kx").tokens == ("axes", "x", "fat", "rates",
                                                                  "kx")
    for bad in ("", "x.", "[1]", "a..b", "a b", "a[x]", "a.1"):
        with pytest.raises(ConfigError, match="not a key path"):
            sweepspec.parse_key(bad)


def test_set_values_ranges_and_distributions():
    a = sweepspec.parse_set("axes.x.contact.k_d=8000,16000.5")
    assert a.values == (8000, 16000.5)
    assert sweepspec.parse_set("f=linspace(1.0, 2.0, 5)").values == (1.0, 1.25, 1.5, 1.75, 2.0)
    assert sweepspec.parse_set("f=linspace(0, 0.3, 4)").values == (0.0, 0.1, 0.2, 0.3)
    assert sweepspec.parse_set("f=logspace(100.0, 10000.0, 3)").values == (100.0, 1000.0,
                                                                            10000.0)
    assert sweepspec.parse_set("t=linspace(5, 13, 5)").values == (5, 7, 9, 11, 13)
    assert all(isinstance(v, int) for v in sweepspec.parse_set("t=linspace(5, 13, 5)").values)
    assert sweepspec.parse_set("controller.kind=fat,jung").values == ("fat", "jung")
    assert sweepspec.parse_set("controller.K=[1, 2],[3, 4]").values == ([1, 2], [3, 4])
    prof = sweepspec.parse_set('d={type = "sine", offset = 1.0, amplitude = 2.0, '
                               'period = 0.5},3.0').values
    assert prof[0]["type"] == "sine" and prof[1] == 3.0
    assert sweepspec.parse_set("s=uniform(0, 0.2)").dist == ("uniform", (0, 0.2))
    for bad, msg in (("k", "expected KEY=V1"), ("k=nope(1)", "unknown range"),
                     ("k=linspace(1, 2)", "takes"), ("k=logspace(0, 1, 3)", "> 0"),
                     ("k=loguniform(0, 1)", "low > 0"), ("k=uniform(2, 1)", "low <= high")):
        with pytest.raises(ConfigError, match=msg):
            sweepspec.parse_set(bad)


def test_grid_zip_random_and_seeds():
    a = [sweepspec.parse_set("a=1,2"), sweepspec.parse_set("b=x,y,z")]
    grid = sweepspec.points(sweepspec.merge(None, a))
    assert len(grid) == 6
    assert grid[0] == {"a": 1, "b": "x"} and grid[1] == {"a": 1, "b": "y"}  # first key slowest
    assert grid[5] == {"a": 2, "b": "z"}
    with pytest.raises(ConfigError, match="same number of values"):
        sweepspec.merge(None, a, mode="zip")
    z = sweepspec.points(sweepspec.merge(None, [sweepspec.parse_set("a=1,2,3"),
                                                sweepspec.parse_set("b=4,5,6")], mode="zip"))
    assert z == [{"a": 1, "b": 4}, {"a": 2, "b": 5}, {"a": 3, "b": 6}]
    u = sweepspec.parse_set("u=uniform(0, 1)")
    with pytest.raises(ConfigError, match="need --random"):
        sweepspec.merge(None, [u])
    r1 = sweepspec.points(sweepspec.merge(None, [u], mode="random", samples=5, seed=3))
    r2 = sweepspec.points(sweepspec.merge(None, [u], mode="random", samples=5, seed=3))
    r3 = sweepspec.points(sweepspec.merge(None, [u], mode="random", samples=5, seed=4))
    assert r1 == r2 and r1 != r3 and all(0 <= p["u"] <= 1 for p in r1)
    # adding a key does not change what the others draw
    r4 = sweepspec.points(sweepspec.merge(None, [u, sweepspec.parse_set("v=randint(1, 3)")],
                                          mode="random", samples=5, seed=3))
    assert [p["u"] for p in r4] == [p["u"] for p in r1]
    assert {p["v"] for p in r4} <= {1, 2, 3}
    s = sweepspec.points(sweepspec.merge(None, a[:1], seeds=3, seed=10))
    assert [p["sensor.seed"] for p in s] == [10, 11, 12, 10, 11, 12]
    with pytest.raises(ConfigError, match="swept twice"):
        sweepspec.merge(None, [sweepspec.parse_set("a=1"), sweepspec.parse_set("a=2")])
    with pytest.raises(ConfigError, match="overlap"):
        sweepspec.merge(None, [sweepspec.parse_set("fat.rates.kx=1"),
                               sweepspec.parse_set("fat.rates*=2")])


def test_apply_sets_creates_indexes_and_scales():
    raw = {"controller": {"K": [1.0, 2.0], "kind": "fat"}, "fat": {"rates": {"kx": 1.0,
                                                                          "k": 0.5}}}
    sweepspec.apply(raw, sweepspec.parse_key("controller.K[1]"), 7.0)
    sweepspec.apply(raw, sweepspec.parse_key("axes.x.fat.rates.kx"), 3.0)
    sweepspec.apply(raw, sweepspec.parse_key("fat.rates*"), 4.0)
    assert raw["controller"]["K"] == [1.0, 7.0]
    assert raw["axes"]["x"]["fat"]["rates"]["kx"] == 3.0
    assert raw["fat"]["rates"] == {"kx": 4.0, "k": 2.0}
    with pytest.raises(ConfigError, match="not an array"):
        sweepspec.apply({"controller": {"K": 4.0}}, sweepspec.parse_key("controller.K[0]"), 1)
    with pytest.raises(ConfigError, match="out of range"):
        sweepspec.apply(raw, sweepspec.parse_key("controller.K[2]"), 1)
    with pytest.raises(ConfigError, match="nothing to scale"):
        sweepspec.apply({}, sweepspec.parse_key("fat.rates*"), 2.0)


# ------------------------------------------------------------------ the [sweep] table
def test_sweep_table_is_checked_at_load_and_ignored_by_run(tmp_path, capsys):
    p = slider_file(tmp_path)
    raw = tomllib.loads(p.read_text())
    raw["sweep"] = {"mode": "grid", "set": {"axes.x.contact.k_d": [4000.0, 8000.0],
                                            "fat.period": {"linspace": [1.0, 2.0, 3]}}}
    from_dict(raw, source=p)  # accepted
    spec = sweepspec.from_table(raw["sweep"])
    assert len(sweepspec.points(spec)) == 6
    p.write_text(tomli_w.dumps(raw))
    assert main(["run", str(p), "--out", str(tmp_path / "run"), "--quiet", "--no-plots"]) == 0
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["x"]
    for bad, where in (({"mode": "grid", "sets": {}}, "sweep.sets"),
                       ({"mode": "spiral"}, "sweep.mode"),
                       ({"set": {"a": 3.0}}, 'sweep.set."a"'),
                       ({"set": {"a": {"uniform": [0, 1]}}}, "need --random")):
        raw["sweep"] = bad
        with pytest.raises(ConfigError, match=where.replace(".", r"\.")
                           if "need" not in where else where):
            from_dict(raw, source=p)


def test_sweep_from_the_table_and_set_overrides(tmp_path):
    p = slider_file(tmp_path)
    raw = tomllib.loads(p.read_text())
    raw["sweep"] = {"set": {"axes.x.contact.k_d": [4000.0, 8000.0]}}
    p.write_text(tomli_w.dumps(raw))
    res = sweep.run_sweep([p], [sweepspec.parse_set("axes.x.contact.k_f=2,4,8")],
                          tmp_path / "s", backend=SerialBackend(), plots=False, progress=False)
    rows = rows_of(tmp_path / "s" / "sweep.csv")
    assert len(rows) == 6 == res.report.ran
    assert [(float(r["axes.x.contact.k_d"]), int(r["axes.x.contact.k_f"])) for r in rows] == [
        (kd, kf) for kd in (4000.0, 8000.0) for kf in (2, 4, 8)]
    # the directory's configs/ rerun the same sweep: nothing left to run
    res2 = sweep.run_sweep([tmp_path / "s" / "configs" / "slider.toml"], [], tmp_path / "s",
                           backend=SerialBackend(), plots=False, progress=False)
    assert res2.report.ran == 0 and res2.report.stored == 6


# ------------------------------------------------------------------ validation
def test_every_point_is_checked_before_anything_runs(tmp_path, capsys):
    p = slider_file(tmp_path)
    out = tmp_path / "s"
    code = main(["sweep", str(p), "--set", "axes.x.contact.k_d=8000,-1", "--set",
                 "fat.period=1,2", "--out", str(out), "--jobs", "1", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("fatimp: error: ")
    assert "'axes.x.contact.k_d'" in err and "sweep point 2 of 4" in err
    assert "axes.x.contact.k_d=-1, fat.period=1" in err
    assert not out.exists()  # nothing ran, nothing written
    code = main(["sweep", str(p), "--set", "axes.x.contact.k_dd=1,2", "--out", str(out)])
    assert code == 2 and "did you mean 'k_d'" in capsys.readouterr().err
    code = main(["sweep", str(p), "--set", "robot.q0[3]=1,2", "--out", str(out)])
    assert code == 2 and "out of range" in capsys.readouterr().err
    code = main(["sweep", str(p), "--set", "robot.q0=[0.0, 1.0]", "--out", str(out)])
    assert code == 2 and "robot.q0" in capsys.readouterr().err  # a build (robot) check
    code = main(["sweep", str(p), "--out", str(out)])
    assert code == 2 and "nothing to sweep" in capsys.readouterr().err


# ------------------------------------------------------------------ tables and the store
def test_table_columns_hash_version_and_kind_sweep(tmp_path):
    p = slider_file(tmp_path)
    res = sweep.run_sweep([p], [sweepspec.parse_set("controller.kind=fat,jung,impedance"),
                                sweepspec.parse_set("controller.jung.frequency=500,1000")],
                          tmp_path / "s", backend=SerialBackend(), plots=False,
                          progress=False)
    rows = rows_of(tmp_path / "s" / "sweep.csv")
    assert len(rows) == 6
    header = next(csv.reader(io.StringIO((tmp_path / "s" / "sweep.csv").read_text())))
    assert header[:4] == ["point", "config", "controller.kind", "controller.jung.frequency"]
    assert header[-3:] == ["config_hash", "fatimp_version", "fatimp_code"]
    assert {"x.force_rms_error", "x.contact_losses", "peak_joint_torque", "failure"} <= set(
        header)
    from fatimp_nd._version import __version__

    assert {r["fatimp_version"] for r in rows} == {__version__}
    for r, pt in zip(rows, res.points, strict=True):
        assert r["config_hash"] == pt.digest and len(pt.digest) == 64
        # the hash is sha256 of the canonical config, the URDF by its content
        doc = json.loads(json.dumps(pt.raw))
        urdf = doc["robot"]["urdf"]
        doc["robot"]["urdf"] = "sha256:" + hashlib.sha256(open(urdf, "rb").read()).hexdigest()
        assert pt.digest == sweepspec.digest(doc)
    # kinds: the fat and impedance points drop the jung table, so they run once each
    assert len({r["config_hash"] for r in rows}) == 4 and res.report.ran == 4
    kinds = [load_kind(pt.raw) for pt in res.points]
    assert kinds == ["fat", "fat", "jung", "jung", "impedance", "impedance"]
    # the table's numbers are a plain run's
    from fatimp_nd.results import compute_metrics
    from fatimp_nd.sim import simulate

    exp = from_dict(res.points[3].raw)
    m = compute_metrics(simulate(exp), exp.metrics.window_start)["x"]
    assert float(rows[3]["x.force_rms_error"]) == m["force_rms_error"]  # bit for bit


def load_kind(raw):
    return from_dict(raw).controller.kind


class Interrupting:
    """A run function that raises KeyboardInterrupt at its (k+1)-th call."""

    def __init__(self, k):
        self.k, self.calls = k, 0

    def __call__(self, task):
        self.calls += 1
        if self.calls > self.k:
            raise KeyboardInterrupt
        return sweep.run_task(task)


class Counting:
    def __init__(self):
        self.calls = 0

    def __call__(self, task):
        self.calls += 1
        return sweep.run_task(task)


def test_a_killed_sweep_resumes_running_exactly_the_rest(tmp_path):
    p = slider_file(tmp_path)
    spec = sweepspec.merge(None, [sweepspec.parse_set("axes.x.contact.k_d=4000,6000,8000"),
                                  sweepspec.parse_set("axes.x.contact.k_f=2,4")])
    bases = [sweep.load_base(p)]
    points = sweep.plan(bases, spec)
    store = sweep.prepare_out(tmp_path / "s", bases, spec, "")
    with pytest.raises(KeyboardInterrupt):
        sweep.evaluate(points, SerialBackend(), store, run=Interrupting(4))
    lines = (tmp_path / "s" / "results.jsonl").read_text().splitlines()
    assert len(lines) == 4  # what finished is stored, nothing else
    # a crash in the middle of a write leaves a torn last line: ignored, run again
    with open(tmp_path / "s" / "results.jsonl", "a") as fh:
        fh.write(lines[3][: len(lines[3]) // 2])
    store = sweep.Store(tmp_path / "s")
    assert len(store.rows) == 4 and store.torn == 1
    c = Counting()
    rep = sweep.evaluate(points, SerialBackend(), store, run=c)
    assert c.calls == 2 and rep.ran == 2 and rep.stored == 4
    store = sweep.Store(tmp_path / "s")
    assert len(store.rows) == 6 and store.torn == 1
    c = Counting()
    assert sweep.evaluate(points, SerialBackend(), store, run=c).ran == 0 and c.calls == 0


def test_rows_of_other_code_are_not_reused(tmp_path):
    p = slider_file(tmp_path)
    args = dict(backend=SerialBackend(), plots=False, progress=False)
    sweep.run_sweep([p], [sweepspec.parse_set("axes.x.contact.k_d=4000,8000")], tmp_path / "s",
                    **args)
    path = tmp_path / "s" / "results.jsonl"
    rows = [json.loads(x) for x in path.read_text().splitlines()]
    rows[0]["fatimp_code"] = "0" * 16
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    res = sweep.run_sweep([p], [sweepspec.parse_set("axes.x.contact.k_d=4000,8000")],
                          tmp_path / "s", **args)
    assert res.report.ran == 1 and res.store.stale == 1


def test_same_sweep_same_bytes_and_parquet(tmp_path):
    p = slider_file(tmp_path, sensor={"noise_std": 0.05})
    argv = ["sweep", str(p), "--set", "axes.x.contact.k_d=uniform(4000, 9000)", "--set",
            "fat.period=choice(1.0, 2.0)", "--random", "3", "--seeds", "2", "--seed", "7",
            "--jobs", "1", "--no-plots", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 0
    assert main([*argv, "--out", str(tmp_path / "b")]) == 0
    a = (tmp_path / "a" / "sweep.csv").read_bytes()
    assert a == (tmp_path / "b" / "sweep.csv").read_bytes()
    rows = rows_of(tmp_path / "a" / "sweep.csv")
    assert len(rows) == 6 and [r["sensor.seed"] for r in rows] == ["7", "8"] * 3
    assert rows[0]["x.force_rms_error"] != rows[1]["x.force_rms_error"]  # the seed matters
    assert main([*argv[:-4], "--seed", "8", "--jobs", "1", "--no-plots", "--quiet", "--out",
                 str(tmp_path / "c")]) == 0
    assert (tmp_path / "c" / "sweep.csv").read_bytes() != a
    pq = pytest.importorskip("pyarrow.parquet")
    t = pq.read_table(tmp_path / "a" / "sweep.parquet").to_pylist()
    assert [r["x.force_rms_error"] for r in t] == [float(r["x.force_rms_error"]) for r in rows]
    assert [r["config_hash"] for r in t] == [r["config_hash"] for r in rows]


def test_summary_plots_and_keep_runs(tmp_path):
    p = slider_file(tmp_path)
    res = sweep.run_sweep([p], [sweepspec.parse_set("axes.x.contact.k_d=4000,8000"),
                                sweepspec.parse_set("fat.period=1.0,2.0")], tmp_path / "s",
                          backend=SerialBackend(), keep_runs=True, progress=False)
    names = {f.name for f in res.files}
    assert {"x_force_rms_error_vs_axes_x_contact_k_d.png",
            "x_force_rms_error_vs_fat_period.png", "x_force_rms_error_heatmap.png"} <= names
    runs = sorted((tmp_path / "s" / "runs").iterdir())
    assert len(runs) == 4
    for d in runs:
        assert {"trajectory.npz", "metrics.json", "config.toml"} <= {f.name for f in
                                                                      d.iterdir()}
        assert any(pt.digest.startswith(d.name) for pt in res.points)
    exp = load(runs[0] / "config.toml")  # a kept run's config reruns as is
    assert exp.task.frame == "tip"


def test_a_second_process_cannot_write_the_same_sweep(tmp_path):
    from fatimp_nd.exceptions import RunDirError
    from fatimp_nd.rundir import OutputDir

    p = slider_file(tmp_path)
    with OutputDir(tmp_path / "s", "sweep").open():  # another sweep holds the directory
        with pytest.raises(RunDirError, match="another fatimp process"):
            sweep.run_sweep([p], [sweepspec.parse_set("fat.period=1,2")], tmp_path / "s",
                            backend=SerialBackend(), plots=False, progress=False)
    assert not (tmp_path / "s" / "results.jsonl").exists()  # nothing ran


def test_the_tables_are_committed_with_a_manifest(tmp_path):
    from fatimp_nd.rundir import STAGING_PREFIX, check_manifest

    p = slider_file(tmp_path)
    out = tmp_path / "s"
    out.mkdir()
    (out / (STAGING_PREFIX + "killed")).mkdir()  # left by a sweep killed with SIGKILL
    (out / (STAGING_PREFIX + "killed") / "sweep.csv").write_text("half")
    args = dict(backend=SerialBackend(), plots=False, progress=False)
    res = sweep.run_sweep([p], [sweepspec.parse_set("fat.period=1,2")], out, **args)
    m = check_manifest(out, ["sweep.csv", "timings.csv"])  # sizes and sha256 verified
    assert m["kind"] == "sweep" and m["complete"]
    assert {f.name for f in res.files} >= {"sweep.csv", "timings.csv"}
    left = sorted(q.name for q in out.iterdir() if q.name.startswith("."))
    assert left == []  # no staging directory, stale or new, and no lock file
    first = (out / "sweep.csv").read_bytes()
    res = sweep.run_sweep([p], [sweepspec.parse_set("fat.period=1,2")], out, **args)
    assert res.report.ran == 0 and (out / "sweep.csv").read_bytes() == first
    check_manifest(out, ["sweep.csv", "timings.csv"])


def test_progress_line_without_a_terminal():
    buf = io.StringIO()
    pr = sweep.Progress(4, "sweep", tty=False, interval=0.0, stream=buf)
    for k in range(4):
        pr.update(failed=k == 1)
    lines = buf.getvalue().splitlines()
    assert len(lines) == 4
    assert lines[-1].startswith("fatimp sweep: 4/4 runs (100 %), 1 failed, 0 errors, ")
    assert "ETA 0:00:00" in lines[-1]
    # a resumed search: 6 of 10 runs come from the store at once, then one run takes 2 s
    buf = io.StringIO()
    pr = sweep.Progress(10, "tune", tty=False, interval=1e9, stream=buf)
    pr.skip(6)
    assert pr.line(pr.t0 + 1.0).endswith("ETA ?")  # no run yet: no rate
    pr.update()
    assert pr.line(pr.t0 + 2.0).startswith("fatimp tune: 7/10 runs (70 %)")
    assert pr.line(pr.t0 + 2.0).endswith("ETA 0:00:06")  # 3 left at 2 s each, not 0:00:01


def test_several_configs_and_errors_are_reported(tmp_path, capsys):
    a = slider_file(tmp_path, "a")
    b = slider_file(tmp_path, "b", xe=0.006)
    res = sweep.run_sweep([a, b], [sweepspec.parse_set("axes.x.contact.k_d=4000,8000")],
                          tmp_path / "s", backend=SerialBackend(), plots=False,
                          progress=False)
    rows = rows_of(tmp_path / "s" / "sweep.csv")
    assert [r["config"] for r in rows] == ["a", "a", "b", "b"]
    assert res.report.ran == 4

    def boom(task):
        raise ValueError("no")

    pts = res.points
    store = sweep.Store(tmp_path / "t")
    rep = sweep.evaluate(pts, SerialBackend(), store, run=boom, max_errors=3)
    assert rep.stopped and len(rep.errors) == 3 and rep.ran == 0
    errs = (tmp_path / "t" / "errors.jsonl").read_text().splitlines()
    assert len(errs) == 3 and "ValueError: no" in json.loads(errs[0])["error"]


def test_a_sweep_reproduces_compare_runs(tmp_path):
    """The sweeps that replaced the ad-hoc benchmark scripts give compare's numbers."""
    from fatimp_nd.compare import execute, plan

    p = slider_file(tmp_path)
    runs = plan([p], ["jung"], {"noise_std": 0.05, "cutoff": 0.0, "seed": 1},
                {"jung": {"frequency": 500.0}})
    want = execute(runs[1]).metrics  # the noisy copy
    assert runs[1].scenario == "slider+noise"
    sweep.run_sweep([p], [sweepspec.parse_set(s) for s in (
        "controller.kind=jung", "controller.jung.frequency=500.0", "sensor.noise_std=0.05",
        "sensor.seed=1")], tmp_path / "s", backend=SerialBackend(), plots=False,
        progress=False)
    row = rows_of(tmp_path / "s" / "sweep.csv")[0]
    assert float(row["x.force_rms_error"]) == want["force_rms_error"]
    assert int(row["x.contact_losses"]) == want["contact_losses"]


# ------------------------------------------------------------------ backends
def _four_point_sweep(tmp_path, out, backend, **kw):
    p = slider_file(tmp_path)
    return sweep.run_sweep([p], [sweepspec.parse_set("axes.x.contact.k_d=4000,8000"),
                                 sweepspec.parse_set("fat.period=1.0,2.0")], tmp_path / out,
                           backend=backend, plots=False, progress=False, **kw)


def test_local_pool_gives_the_serial_table(tmp_path):
    _four_point_sweep(tmp_path, "serial", SerialBackend())
    with ProcessBackend(2) as b:
        _four_point_sweep(tmp_path, "pool", b, batch=3)
    assert (tmp_path / "serial" / "sweep.csv").read_bytes() == \
        (tmp_path / "pool" / "sweep.csv").read_bytes()


@pytest.mark.slow  # a local Dask cluster: 2 worker processes that import fatimp_nd and
# load the kernels (10 s unloaded, 256 s at load 10)
def test_dask_local_cluster_gives_the_same_table_and_leaves_nothing(tmp_path):
    pytest.importorskip("distributed")
    from multiprocessing import resource_tracker

    import psutil

    from fatimp_nd.backends import DaskBackend

    _four_point_sweep(tmp_path, "serial", SerialBackend())
    resource_tracker.ensure_running()  # lives as long as this process: not the cluster's
    before = {c.pid for c in psutil.Process().children(recursive=True)}
    b = DaskBackend("local", workers=2, timeout=60)
    try:
        assert b.workers == 2
        addr = b.client.scheduler.address
        assert addr.startswith("tcp://127.0.0.1:")
        _four_point_sweep(tmp_path, "dask", b)
        _four_point_sweep(tmp_path, "dask_ship", b, ship_urdf=True)
        # a running scheduler, by its address (what --dask tcp://host:8786 does)
        with DaskBackend(addr, timeout=60) as remote:
            assert remote.workers == 2
            _four_point_sweep(tmp_path, "dask_remote", remote, batch=2)
    finally:
        b.close()
    assert (tmp_path / "serial" / "sweep.csv").read_bytes() == \
        (tmp_path / "dask" / "sweep.csv").read_bytes() == \
        (tmp_path / "dask_ship" / "sweep.csv").read_bytes() == \
        (tmp_path / "dask_remote" / "sweep.csv").read_bytes()
    new = [c for c in psutil.Process().children(recursive=True) if c.pid not in before]
    _, left = psutil.wait_procs(new, timeout=20)  # worker processes may take a moment
    left = [c for c in left if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]
    assert not left, f"processes left behind: {[c.cmdline() for c in left]}"


def test_backend_errors_are_one_line(tmp_path, capsys):
    p = slider_file(tmp_path)
    code = main(["sweep", str(p), "--set", "fat.period=1,2", "--jobs", "0", "--out",
                 str(tmp_path / "s")])
    assert code == 2 and "--jobs" in capsys.readouterr().err
    code = main(["sweep", str(p), "--set", "fat.period=1,2", "--dask", "nonsense", "--out",
                 str(tmp_path / "s")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("fatimp: error: --dask") and len(err.splitlines()) == 1


def test_shipping_a_urdf_with_relative_meshes_is_refused(tmp_path):
    urdf = tmp_path / "m.urdf"
    urdf.write_text('<robot name="m"><link name="a"><visual><geometry><mesh '
                    'filename="meshes/a.stl"/></geometry></visual></link></robot>')
    with pytest.raises(ConfigError, match="relative to the URDF"):
        sweep._urdf_text({"robot": {"urdf": str(urdf)}}, {})
    assert sweep._urdf_text({"robot": {"name": "panda"}}, {}) is None


def test_flatten_metrics_keeps_every_number():
    met = {"window": [0.5, 1.0], "x": {"force_rms_error": 0.1, "contact_losses": 0},
           "y": {"position_rms_error": 1e-6}, "peak_joint_torque": 1.5, "failure": None,
           "name": "n", "controller": "fat"}
    flat = sweep.flatten_metrics(met)
    assert flat == {"x.force_rms_error": 0.1, "x.contact_losses": 0,
                    "y.position_rms_error": 1e-6, "window_start": 0.5, "window_end": 1.0,
                    "peak_joint_torque": 1.5, "failure": None}
    assert sweep._cell(0.1 + 0.2) == "0.30000000000000004"  # exact
    assert float(sweep._cell(math.pi)) == math.pi
