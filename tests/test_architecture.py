"""The package's layering holds: data flows one way, no import circle, plug-ins stay plug-ins.

Imports are read from the source (module level and inside functions alike), so a
lazy import cannot hide a circle.
"""

import ast
import functools
import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

PKG = Path(__file__).resolve().parents[1] / "fatimp_nd"

#: bottom to top; a module may import its own layer (without a circle) and those below
LAYERS = [
    {"_version", "safe", "exceptions", "validate", "shipped"},
    {"profiles", "urdf_check", "robot", "task_space", "environment", "sensor", "free_space",
     "results", "rundir", "plant", "plant_mujoco", "sweepspec", "backends", "servo", "kernels",
     "own_workspace"},
    {"controllers"},
    {"config", "control", "admittance"},
    {"build"},
    {"sim", "compiled", "check"},
    {"plots", "runner", "sweep_plots"},
    {"api", "compare", "init", "inspect", "replay", "sweep", "tune", "cli", "__init__"},
]


def _unit(path: Path) -> str:
    """The layer unit of a module: its top-level name under fatimp_nd."""
    rel = path.relative_to(PKG).with_suffix("")
    return rel.parts[0]


def _module(path: Path) -> str:
    rel = path.relative_to(PKG).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(["fatimp_nd", *parts])


@functools.cache  # the tests below read each file's imports; parse once
def _imports(path: Path) -> frozenset[str]:
    """Every fatimp_nd module ``path`` imports (absolute names)."""
    tree = ast.parse(path.read_text())
    me = _module(path)
    pkg = me if path.name == "__init__.py" else me.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("fatimp_nd"):
                if node.module or not node.level:  # "from . import x" imports x only
                    out.add(mod)
                for a in node.names:  # "from . import fat" imports a module
                    cand = f"{mod}.{a.name}"
                    if (PKG.parent / (cand.replace(".", "/") + ".py")).is_file() or \
                            (PKG.parent / cand.replace(".", "/")).is_dir():
                        out.add(cand)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("fatimp_nd"))
    out.discard(me)
    return frozenset(out)


def _graph() -> dict[str, frozenset[str]]:
    return {_module(p): _imports(p) for p in PKG.rglob("*.py")}


def test_no_import_circle():
    g = _graph()
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in g.get(n, ()):
            if m not in g:
                continue
            if state.get(m) == 1:
                raise AssertionError("import circle: " + " -> ".join(stack[stack.index(m):]
                                                                     + [m]))
            if m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in g:
        if n not in state:
            visit(n)
    assert len(g) > 25


def test_every_module_has_a_layer_and_imports_only_downwards():
    layer = {u: i for i, units in enumerate(LAYERS) for u in units}
    for p in PKG.rglob("*.py"):
        unit = _unit(p)
        assert unit in layer, f"{p.relative_to(PKG)} is in no layer of this test"
        for m in _imports(p):
            target = m.split(".")[1] if m.count(".") else "__init__"
            if target == unit:
                continue
            assert layer[target] <= layer[unit], (
                f"{p.relative_to(PKG)} (layer {layer[unit]}) imports {m} "
                f"(layer {layer[target]}): data must flow one way")


def test_controller_kinds_import_neither_config_nor_control():
    for p in (PKG / "controllers").glob("*.py"):
        bad = {m for m in _imports(p) if m.split(".")[1] in ("config", "control", "build",
                                                              "sim", "runner")}
        assert not bad, f"controllers/{p.name} imports {sorted(bad)}"


def test_registry_lists_every_kind_module_with_the_plugin_interface():
    from fatimp_nd.controllers import KINDS, REGISTRY

    assert KINDS[0] == "fat"
    files = {p.stem for p in (PKG / "controllers").glob("*.py")} - {"__init__", "base",
                                                                     "reference"}
    assert {m.__name__.rsplit(".", 1)[1] for m in REGISTRY.values()} == files
    for kind, m in REGISTRY.items():
        assert m.KIND == kind
        for name in ("SPECS", "options", "make_reference"):
            assert hasattr(m, name), f"{kind} lacks {name}"


def test_importing_the_package_changes_no_other_module():
    """Loading every module twice in a fresh interpreter state gives the same registry:
    nothing appends to another module's state at import time."""
    names = [k for k in sys.modules if k.startswith("fatimp_nd")]
    saved = {k: sys.modules.pop(k) for k in names}
    try:
        c1 = importlib.import_module("fatimp_nd.config")
        kinds1 = tuple(importlib.import_module("fatimp_nd.controllers").KINDS)
        importlib.import_module("fatimp_nd.cli").build_parser()
        importlib.import_module("fatimp_nd.compare")
        kinds2 = tuple(importlib.import_module("fatimp_nd.controllers").KINDS)
        assert kinds1 == kinds2
        assert not hasattr(c1, "CONTROLLER_KINDS")
    finally:
        for k in [k for k in sys.modules if k.startswith("fatimp_nd")]:
            del sys.modules[k]
        sys.modules.update(saved)


def test_trajectory_regression_compare_detects_changes():
    sys.path.insert(0, str(PKG.parent / "benchmarks"))
    try:
        from trajectory_regression import compare
    finally:
        sys.path.pop(0)
    a = {"t": np.arange(3.0), "f": np.array([[1.0], [2.0], [np.nan]])}
    assert compare(a, {k: v.copy() for k, v in a.items()})[0] == "identical"
    b = {"t": a["t"], "f": a["f"] + np.array([[0.0], [1e-13], [0.0]])}
    status, worst, where = compare(a, b)
    assert status == "close" and worst == pytest.approx(1e-13, rel=1e-3) and where == "f"
    assert compare(a, {"t": a["t"]})[0] == "different"
    assert compare(a, {"t": a["t"], "f": a["f"][:2]})[0] == "different"


def test_the_documented_new_kind_works_as_one_module(monkeypatch):
    """docs/architecture.md's example kind, loaded as a module of controllers/, runs."""
    import re
    import types

    import fatimp_nd.controllers as ctl
    from fatimp_nd.config import from_dict
    from fatimp_nd.sim import simulate
    from tests.slider import slider_raw

    text = (PKG.parent / "docs" / "architecture.md").read_text()
    code = re.search(r"```python\n(\"\"\"``my_kind``.*?)```", text, re.S).group(1)
    mod = types.ModuleType("fatimp_nd.controllers.my_kind")
    mod.__package__ = "fatimp_nd.controllers"
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    exec(compile(code, "architecture.md", "exec"), mod.__dict__)  # noqa: S102
    monkeypatch.setattr(ctl, "REGISTRY", {**ctl.REGISTRY, "my_kind": mod})
    monkeypatch.setattr(ctl, "KINDS", (*ctl.KINDS, "my_kind"))
    raw = slider_raw("my_kind", fd=10.0, ke=25000.0, xe=0.005, duration=0.3)
    traj = simulate(from_dict(raw))
    assert traj.failure is None
    late = traj["t"] > 0.2
    assert np.max(np.abs(traj["f"][late, 0] - 10.0)) < 1e-3
    raw["controller"]["my_kind"] = {"bogus": 1.0}
    from fatimp_nd.exceptions import ConfigError

    with pytest.raises(ConfigError, match="controller.my_kind.bogus"):
        from_dict(raw)
