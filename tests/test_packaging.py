"""The package as users get it: shipped robot and configs, fatimp init, the built wheel
(which runs with no checkout), typing, the project files."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from fatimp_nd import shipped
from fatimp_nd.cli import main
from fatimp_nd.init import init_config

from conftest import CONFIGS, ROOT

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_every_package_directory_is_in_the_wheel_list():
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    code = {".".join(p.parent.relative_to(ROOT).parts)
            for p in (ROOT / "fatimp_nd").rglob("__init__.py")}
    assert code <= listed, f"packages missing from pyproject.toml: {sorted(code - listed)}"
    mapped = PYPROJECT["tool"]["setuptools"]["package-dir"]
    for pkg, folder in mapped.items():
        assert pkg in listed and (ROOT / folder).is_dir(), (pkg, folder)
    assert mapped["fatimp_nd.data.urdf"] == "urdf"  # no second copy of the data
    assert not (ROOT / "fatimp_nd" / "data").exists()


def test_shipped_names_resolve_to_the_repository_files():
    assert shipped.data_root() == ROOT  # a checkout: the top-level urdf/ and configs/
    assert shipped.robot_urdf("finger2dof") == ROOT / "urdf" / "finger2dof.urdf"
    names = shipped.configs()
    on_disk = [p for sub in (".", "scenarios", "scenarios/robust", "sweeps")
               for p in (CONFIGS / sub).glob("*.toml")]
    assert sorted(names.values()) == sorted(on_disk)
    assert {p.parent for p in CONFIGS.rglob("*.toml")} == {p.parent for p in on_disk}
    assert shipped.config_path("case1__delay_2ms") == \
        CONFIGS / "scenarios" / "robust" / "case1__delay_2ms.toml"
    assert shipped.config_path("static_soft") == CONFIGS / "scenarios" / "static_soft.toml"
    with pytest.raises(shipped.FrameError, match="unknown shipped config 'finger_case9'"):
        shipped.config_path("finger_case9")


# the robustness variants differ from their base config by one table (a test of
# test_scenarios.py checks them against their generator): one of them stands for the 30
_INIT_NAMES = sorted(n for n in shipped.configs() if not n.startswith("scenarios/robust/"))
_INIT_NAMES.append("scenarios/robust/case1__delay_2ms")


@pytest.mark.parametrize("name", _INIT_NAMES)
def test_init_from_every_shipped_config_loads_anywhere(tmp_path, monkeypatch, name):
    """A copy made by fatimp init is self-contained: it loads from another directory."""
    from fatimp_nd import config

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    path = init_config("mine", name)
    assert path == Path("mine.toml")
    text = path.read_text()
    assert text.startswith("# mine: written by 'fatimp init' from the shipped config ")
    exp = config.load(path)
    assert exp.name == "mine"
    original = config.load(shipped.config_path(name))
    assert exp.robot.urdf is None and exp.robot.name == original.robot.name
    assert {k: v for k, v in exp.raw.items() if k != "name"} == \
        {k: v for k, v in original.raw.items() if k != "name"}  # all but the name
    # the comments came along
    assert text.count("#") > 3


def test_init_cli(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["init", "my_case", "--from", "finger_case2"]) == 0
    assert "wrote my_case.toml (from finger_case2)" in capsys.readouterr().out
    assert main(["init", "my_case"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists" in err and "--force" in err
    assert main(["init", "my_case", "--force"]) == 0
    assert 'name = "my_case"' in (tmp_path / "my_case.toml").read_text()
    assert main(["init", "x", "--from", "finger_cas1"]) == 2
    err = capsys.readouterr().err
    assert "'--from'" in err and "did you mean 'finger_case1'" in err
    assert main(["init", ".hidden"]) == 2
    assert main(["init", "--list"]) == 0
    out = capsys.readouterr().out
    assert "finger_case1" in out and "scenarios/static_soft" in out


def test_run_takes_a_shipped_config_name(tmp_path, capsys):
    assert main(["run", "scenarios/static_stiff", "--out", str(tmp_path / "r"), "--quiet",
                 "--no-plots"]) == 0
    assert (tmp_path / "r" / "trajectory.csv").is_file()


def test_project_files():
    lic = (ROOT / "LICENSE").read_text()
    assert lic.startswith("BSD 3-Clause License")
    assert PYPROJECT["project"]["license"]["text"] == "BSD-3-Clause"
    cff = (ROOT / "CITATION.cff").read_text()
    assert "cff-version: 1.2.0" in cff
    assert ("Adaptive Impedance Control for Unknown Time-Varying Environment Position and "
            "Stiffness") in cff
    assert 'family-names: "Azlan"' in cff and 'family-names: "Yamaura"' in cff
    readme = (ROOT / "README.md").read_text()
    blocks = [b.split("\n", 1)[1].strip() for b in readme.split("```bash")[1:3]]
    assert blocks[0].startswith("python3 -m venv") and "fatimp run" in blocks[0]
    assert blocks[1].startswith("python3 -m venv") and "python -m pytest" in blocks[1]
    assert "python3.11" not in readme
    image = [ln for ln in readme.splitlines() if ln.startswith("![")]
    assert image, "the README shows a figure"
    rel = image[0].split("(", 1)[1].rstrip(")")
    assert (ROOT / rel).is_file(), rel


BENCHMARKS = sorted((ROOT / "benchmarks").glob("*.py"))

# Runs each script given as `python SCRIPT --help` would (run as __main__, its directory
# first on sys.path), one after the other in one process (one import of numpy,
# Pinocchio and fatimp_nd for all: 1 s of CPU, not 0.6 s per script); prints
# {script: [exit code, stdout, stderr tail]} as JSON.
_HELP_ALL = r"""
import contextlib, io, json, os, runpy, sys, traceback
base = list(sys.path[1:])
res = {}
for script in sys.argv[1:]:
    sys.argv = [script, "--help"]
    sys.path[:] = [os.path.dirname(script)] + base
    out, err = io.StringIO(), io.StringIO()
    code = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            runpy.run_path(script, run_name="__main__")
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        except BaseException:
            traceback.print_exc()
            code = 1
    res[script] = [code, out.getvalue(), err.getvalue()[-1000:]]
sys.__stdout__.write(json.dumps(res))
"""


@pytest.fixture(scope="module")
def benchmark_help():
    out = subprocess.run([sys.executable, "-c", _HELP_ALL, *map(str, BENCHMARKS)],
                         capture_output=True, text=True, timeout=120, cwd=ROOT,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout)


@pytest.mark.parametrize("script", BENCHMARKS, ids=lambda p: p.name)
def test_benchmark_help_starts_nothing_long(script, benchmark_help):
    code, stdout, stderr = benchmark_help[str(script)]
    assert code == 0, stderr
    assert stdout.lstrip().startswith("usage:")


def test_no_package_module_is_exempt_from_mypy():
    """Every fatimp_nd module is checked with the [tool.mypy] settings: no override of
    ours (a "fatimp_nd..." module pattern) silences errors, nor a file-level comment
    (``# mypy: ignore-errors``, a ``# type: ignore`` before the code), so
    :func:`test_mypy_is_clean` covers the whole package."""
    cfg = PYPROJECT["tool"]["mypy"]
    silencing = {"ignore_errors", "disable_error_code", "follow_imports"}
    assert not silencing & cfg.keys(), sorted(silencing & cfg.keys())
    for o in cfg.get("overrides", []):
        mods = [o["module"]] if isinstance(o["module"], str) else o["module"]
        ours = [m for m in mods if m.split(".")[0] == "fatimp_nd"]
        assert not (ours and silencing & o.keys()), (ours, sorted(silencing & o.keys()))
    for path in sorted((ROOT / "fatimp_nd").rglob("*.py")):
        text = path.read_text()
        head = text.split("\n\n", 1)[0]  # the first paragraph: before any code
        assert "ignore-errors" not in text and "# type: ignore" not in head, path


@pytest.mark.slow
def test_mypy_is_clean():
    """``mypy --no-incremental`` (the [tool.mypy] settings) exits 0 on the whole package."""
    pytest.importorskip("mypy")
    out = subprocess.run([sys.executable, "-m", "mypy", "--no-incremental"], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-3000:]


@pytest.mark.slow
def test_built_wheel_runs_a_shipped_config_without_the_checkout(tmp_path):
    """Build the wheel from a copy of the sources, install only it (no dependencies: they
    are this environment's) into a directory, and run from an empty directory."""
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, src / name)
    for name in ("fatimp_nd", "urdf", "configs"):
        shutil.copytree(ROOT / name, src / name,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    wheels = tmp_path / "wheels"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run(pip + ["wheel", "--no-deps", "-w", str(wheels), str(src)], check=True,
                   timeout=600, capture_output=True)
    (wheel,) = wheels.glob("fatimp_nd-*.whl")
    import zipfile

    names = set(zipfile.ZipFile(wheel).namelist())
    assert "fatimp_nd/data/urdf/finger2dof.urdf" in names
    assert "fatimp_nd/data/configs/finger_case1.toml" in names
    assert "fatimp_nd/data/configs/scenarios/static_soft.toml" in names
    assert "fatimp_nd/data/configs/scenarios/robust/case1__delay_2ms.toml" in names
    assert "fatimp_nd/data/configs/sweeps/finger_case1_contact_gains.toml" in names
    assert "fatimp_nd/py.typed" in names
    target = tmp_path / "site"
    subprocess.run(pip + ["install", "--no-deps", "--target", str(target), str(wheel)],
                   check=True, timeout=600, capture_output=True)
    work = tmp_path / "work"
    work.mkdir()
    # the wheel's package first on the path (before any checkout or editable install)
    env = {**os.environ, "PYTHONPATH": str(target), "MPLBACKEND": "agg"}
    where = subprocess.run([sys.executable, "-c", "import fatimp_nd, fatimp_nd.shipped as s; "
                            "print(fatimp_nd.__file__); print(s.data_root())"],
                           cwd=work, env=env, capture_output=True, text=True, check=True)
    pkg_file, data_root = where.stdout.split()
    assert Path(pkg_file).is_relative_to(target)
    assert Path(data_root) == target / "fatimp_nd" / "data"
    fatimp = [sys.executable, "-m", "fatimp_nd.cli"]
    ran = subprocess.run(fatimp + ["init", "mine", "--from", "finger_case1"], cwd=work, env=env,
                         capture_output=True, text=True)
    assert ran.returncode == 0, ran.stderr
    text = (work / "mine.toml").read_text().replace("duration = 1.0 ", "duration = 0.2 ")
    text = text.replace("window_start = 0.5 ", "window_start = 0.1 ")
    (work / "mine.toml").write_text(text)
    ran = subprocess.run(fatimp + ["run", "mine.toml", "--quiet"], cwd=work, env=env,
                         capture_output=True, text=True, timeout=600)
    assert ran.returncode == 0, ran.stderr
    assert (work / "runs" / "mine" / "force.png").is_file()
    ran = subprocess.run(fatimp + ["inspect", "finger2dof"], cwd=work, env=env,
                         capture_output=True, text=True, timeout=300)
    assert ran.returncode == 0 and "fatimp_nd:finger2dof" in ran.stdout
