import copy
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


@pytest.fixture
def case1_raw():
    """The parsed case-1 TOML (a fresh deep copy per test)."""
    return copy.deepcopy(tomllib.loads((CONFIGS / "finger_case1.toml").read_text()))


def load_raw(raw, name="finger_case1.toml"):
    from fatimp_nd import config

    return config.from_dict(raw, source=CONFIGS / name)


# ---------------------------------------------------------------- quick run and full suite
# The quick run (``-m "not slow"``) keeps a representative subset of each breadth
# parametrisation (every code path: each controller kind, plant kind, robot family,
# config directory) and gives the Hypothesis tests a fifth of their examples; the full
# suite (``python -m pytest``, CI) runs every case with every example
# (docs/reliability.md, "Tests").

_PARAM_SET = type(pytest.param(None))

#: True when the ``-m`` expression deselects the ``slow`` tests (set in pytest_configure,
#: which runs before the test modules are imported)
QUICK = False


def _deselects_slow(markexpr: str) -> bool:
    if not markexpr:
        return False
    try:
        from _pytest.mark.expression import Expression

        # a test marked slow only: is it selected?
        return not Expression.compile(markexpr).evaluate(lambda name, **kw: name == "slow")
    except Exception:  # another pytest: run everything the full way
        return False


def pytest_configure(config):
    global QUICK
    QUICK = _deselects_slow(config.getoption("markexpr", ""))


def examples(n: int) -> int:
    """Hypothesis ``max_examples``: n in the full suite, n // 5 in the quick run."""
    return max(n // 5, 10) if QUICK else n


def slow_except(values, keep):
    """Values for ``pytest.mark.parametrize`` with every case but those at the indices
    ``keep`` marked slow: the quick run runs the kept ones, the full suite all of them.
    A tuple is one case's arguments (several argnames); a ``pytest.param`` keeps its
    marks and id. The test ids are the same as without this helper."""
    keep = set(keep)
    assert keep <= set(range(len(values))), (keep, len(values))
    out = []
    for i, v in enumerate(values):
        if i in keep:
            out.append(v)
        elif isinstance(v, _PARAM_SET):
            out.append(pytest.param(*v.values, marks=(*v.marks, pytest.mark.slow), id=v.id))
        elif isinstance(v, tuple):
            out.append(pytest.param(*v, marks=pytest.mark.slow))
        else:
            out.append(pytest.param(v, marks=pytest.mark.slow))
    return out


# ---------------------------------------------------------------- CPU time per test
# ``--cpu-durations=N`` lists the N tests that took the most CPU time [s] (this process
# and the child processes it waited for: subprocess runs, process pools), setup and
# teardown included. It depends less on what else the machine runs than ``--durations``
# (wall time): +-30 % against 2-3x on the shared 2-thread machine (docs/reliability.md,
# "Tests"). A child reaped by a later test is counted there. Not collected under xdist.


def pytest_addoption(parser):
    parser.addoption("--cpu-durations", type=int, default=None, metavar="N",
                     help="list the N tests that used the most CPU time (0: all)")


_CPU: dict[str, float] = {}


def _cpu_now() -> float:
    import resource

    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    if item.config.getoption("cpu_durations") is None:
        yield
        return
    t0 = _cpu_now()
    yield
    _CPU[item.nodeid] = _cpu_now() - t0


def pytest_terminal_summary(terminalreporter, config):
    n = config.getoption("cpu_durations")
    if n is None or not _CPU:
        return
    rows = sorted(_CPU.items(), key=lambda kv: -kv[1])
    tr = terminalreporter
    tr.write_sep("=", f"CPU time per test: {len(rows)} tests, {sum(_CPU.values()):.1f} s in all")
    for nodeid, t in rows[:n] if n else rows:
        tr.write_line(f"{t:8.2f}s cpu  {nodeid}")
