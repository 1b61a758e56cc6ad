"""The fuzz suite (quick profile): no traceback, hang, crash or lost work on any input.

Every case (see tests/fuzzlib.py) runs ``fatimp`` in a worker process with a time bound
and must end in one of: exit 0 with complete outputs, exit 1 with the log kept, exit 2
with exactly one ``fatimp: error: ...`` line and nothing left behind. The long profile
(>= 5,000 cases) is ``python benchmarks/fuzz_long.py``; a smaller slow-marked run of
it is below. Figures: docs/reliability.md.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, given, settings

import fuzzlib

#: per-case bound [s], well under any test timeout; the slowest accepted fuzz run takes ~7 s
CASE_TIMEOUT = 45.0
QUICK_CONFIGS = int(os.environ.get("FATIMP_FUZZ_QUICK", "40"))


@pytest.fixture(scope="module")
def worker():
    w = fuzzlib.Worker()
    yield w
    w.close()


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@pytest.fixture(scope="module")
def fixtures(base):
    return fuzzlib.fixtures(base)


def _judge(worker, cases, base):
    problems = []
    for case in cases:
        cls, problem, res = fuzzlib.run_case(worker, case, base, CASE_TIMEOUT)
        if problem:
            problems.append(f"[{case.kind}] {case.label}: {problem}")
    return problems


# slow: ~50 CLI cases (3 s), runs with figures; the quick run checks twelve of the crafted
# URDFs' refusals in-process (test_hardening.py::test_urdf_checks)
@pytest.mark.slow
def test_crafted_urdfs(worker, base):
    cases = fuzzlib.urdf_cases(base / "big", big=True)
    # a run on every URDF costs a config load each; inspect covers the parser for all,
    # the runs cover every fifth URDF and the big ones (the long profile runs them all)
    cases = [c for i, c in enumerate(cases) if c.argv[0] == "inspect" or i % 10 == 1
             or "big" in " ".join(c.argv + list(c.files))
             or "chain" in c.label or "giant" in c.label]
    assert len(cases) > 45
    assert _judge(worker, cases, base) == []


# slow: 33 CLI cases in the worker (2 s, its start included); the quick run loads eight of
# the corpus' damaged run directories in-process (test_hardening.py)
@pytest.mark.slow
def test_crafted_run_dirs(worker, base):
    cases = fuzzlib.rundir_cases()
    assert len(cases) >= 30
    assert _judge(worker, cases, base) == []


@pytest.mark.slow  # > 10 s: the full suite (CI) runs it; -m "not slow" skips it
def test_command_line_cases(worker, base, fixtures):
    cases = fuzzlib.cli_cases(*fixtures)
    assert len(cases) >= 40
    assert _judge(worker, cases, base) == []


@pytest.mark.slow  # > 10 s: the full suite (CI) runs it; -m "not slow" skips it
def test_mutated_configs(worker, base):
    problems: list[str] = []
    seen: dict[str, int] = {}

    @settings(max_examples=QUICK_CONFIGS, deadline=None, database=None, derandomize=True,
              phases=[Phase.generate], suppress_health_check=list(HealthCheck))
    @given(fuzzlib.config_cases())
    def check(case):
        cls, problem, _ = fuzzlib.run_case(worker, case, base, CASE_TIMEOUT)
        seen[cls] = seen.get(cls, 0) + 1
        if problem:
            problems.append(f"{case.label}: {problem}")

    check()
    assert problems == []
    assert sum(seen.values()) >= QUICK_CONFIGS // 2
    # that the strategy reaches both sides (accepted and refused configs) is asserted on a
    # larger sample below: 40 draws are too few for it (about 1 in 20 mutated configs is
    # accepted, so a derandomised stream can hold none after a change to the configs)


@pytest.mark.slow  # ~200 in-process loads
def test_config_strategy_reaches_both_sides(tmp_path):
    """The mutated-config strategy is not degenerate: of 200 derandomised draws, loaded
    in-process (config.load, what `fatimp run` does first), some are accepted and some
    refused with a FatimpError; anything else raised is a defect and fails the test."""
    from fatimp_nd import config
    from fatimp_nd.exceptions import FatimpError

    seen = {"accepted": 0, "refused": 0}

    @settings(max_examples=200, deadline=None, database=None, derandomize=True,
              phases=[Phase.generate], suppress_health_check=list(HealthCheck))
    @given(fuzzlib.config_cases())
    def check(case):
        p = tmp_path / "config.toml"
        p.write_bytes(case.files["config.toml"])
        try:
            config.load(p)
        except FatimpError:
            seen["refused"] += 1
        else:
            seen["accepted"] += 1

    check()
    print(f"mutated configs: {seen}")
    assert seen["accepted"] > 0 and seen["refused"] > 0, seen


def test_verdict_catches_what_it_must():
    """The judge itself: a traceback, two lines, a leftover output dir, a hang all fail."""
    case = fuzzlib.Case("config", "x", [], out="out")
    d = Path("/nonexistent-fuzz-dir")
    R = fuzzlib.Result
    assert fuzzlib.verdict(case, R("done", 2, "", "fatimp: error: x\n", 0.1), d) == \
        ("refused", None)
    assert fuzzlib.verdict(case, R("done", 2, "", "fatimp: error: x\ny\n", 0.1), d)[1]
    assert fuzzlib.verdict(case, R("done", 2, "", "Traceback (most recent call last):\n",
                                   0.1), d)[1] == "traceback on stderr"
    assert fuzzlib.verdict(case, R("done", 2, "", "fatimp: error: \x1b[2J\n", 0.1), d)[1]
    assert fuzzlib.verdict(case, R("timeout", None, "", "", 45), d)[1] == "timeout"
    assert fuzzlib.verdict(case, R("signal 11", None, "", "", 1), d)[1] == "signal 11"
    assert fuzzlib.verdict(case, R("done", 70, "", "fatimp: internal error: x\n", 1), d)[1]
    assert fuzzlib.verdict(case, R("done", 0, "", "", 1), d)[1].startswith("exit 0 but")


@pytest.mark.slow  # > 10 s: the full suite (CI) runs it; -m "not slow" skips it
def test_worker_survives_a_crash_and_a_hang(worker, base):
    """A case that kills the worker, or never answers, is reported and the next case runs."""
    w = fuzzlib.Worker()
    try:
        w.start()
        os.kill(w.proc.pid, signal.SIGSEGV)
        res = w.run(["inspect", "panda"], base, 5.0)
        assert res.status == "signal 11"
        w.start()
        w.proc.send_signal(signal.SIGSTOP)  # stuck: no answer within the bound
        t0 = time.perf_counter()
        res = w.run(["inspect", "panda"], base, 1.0, grace=2.0)
        assert res.status == "hang" and time.perf_counter() - t0 < 10
        res = w.run(["inspect", "nope-robot"], base, 30.0)
        assert res.status == "done" and res.rc == 2
    finally:
        w.close()


@pytest.mark.slow
def test_mutated_configs_slow(worker, base):
    """A larger run of the config strategies (the long profile is benchmarks/fuzz_long.py)."""
    problems: list[str] = []

    @settings(max_examples=400, deadline=None, database=None, derandomize=True,
              phases=[Phase.generate], suppress_health_check=list(HealthCheck))
    @given(fuzzlib.config_cases())
    def check(case):
        _, problem, _ = fuzzlib.run_case(worker, case, base, CASE_TIMEOUT)
        if problem:
            problems.append(f"{case.label}: {problem}")

    check()
    assert problems == []


@pytest.mark.slow  # > 10 s: the full suite (CI) runs it; -m "not slow" skips it
def test_two_runs_into_one_out_dir(tmp_path):
    """Two processes writing the same --out: the second is refused while the first runs,
    and the first completes with its outputs whole."""
    from tests.slider import slider_raw

    raw = slider_raw("fat", duration=20.0)  # ~9 s: the second starts while it runs
    raw["simulation"]["log_dt"] = 0.05  # small outputs
    cfg = tmp_path / "c.toml"
    cfg.write_text(fuzzlib.dump(raw))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "fatimp_nd.cli", "run", str(cfg), "--out", str(out), "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(fuzzlib.ROOT))
    first = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, env=env)
    lock = out / ".fatimp.lock"
    t0 = time.perf_counter()
    while not lock.exists() and time.perf_counter() - t0 < 60:
        time.sleep(0.02)
    assert lock.exists(), "the first run never took the lock"
    second = subprocess.run(cmd, stderr=subprocess.PIPE, text=True, env=env, timeout=120)
    still_running = first.poll() is None
    assert first.wait(timeout=300) == 0, first.stderr.read()
    assert still_running, "the first run ended before the second tried (machine too slow)"
    assert second.returncode == 2
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and "another fatimp process (pid " in lines[0], lines
    assert f"pid {first.pid})" in lines[0]
    from fatimp_nd.rundir import check_manifest

    m = check_manifest(out, ("trajectory.npz", "config.toml", "metrics.json"))
    assert m["complete"]
    assert not lock.exists() and not [p for p in out.iterdir() if p.name.startswith(".")]
