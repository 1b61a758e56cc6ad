"""Wall time of ``fatimp run CONFIG --no-plots --quiet`` in fresh processes, median of N.

    python benchmarks/bench_cli.py [--repeats 5] [--base SRC] [CONFIG ...]

Each repeat starts ``python -c 'fatimp_nd.cli.main(...)'`` in a new interpreter (imports,
config, build, kernel load, the load-time checks ``fatimp run`` prints, the run, the
files) and times it from outside. Variants, interleaved repeat by repeat: this tree with
the planned-path cache warm (a second run of the config: the usual case), this tree with
the cache off (``FATIMP_PATH_CACHE=0``: a first run), and with ``--base SRC`` another
source tree (``PYTHONPATH=SRC``, e.g. ``git archive`` of the base commit). Prints the
medians and min per variant and the load average before and after.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_MAIN = "import sys; from fatimp_nd.cli import main; sys.exit(main(sys.argv[1:]))"


def once(config: Path, env: dict) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", _MAIN, "run", str(config), "--no-plots",
                        "--quiet", "--out", str(Path(tmp) / "run")], check=True, env=env,
                       cwd=tmp, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return time.perf_counter() - t0


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("configs", nargs="*", default=[str(ROOT / "configs" / "finger_case1.toml"),
                                                  str(ROOT / "configs" / "panda_wipe.toml")])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--base", default=None, metavar="SRC")
    a = p.parse_args(argv)
    base_env = dict(os.environ)
    base_env.pop("FATIMP_PATH_CACHE", None)
    variants = {"this (path cache warm)": {**base_env, "PYTHONPATH": str(ROOT)},
                "this (path cache off)": {**base_env, "PYTHONPATH": str(ROOT),
                                          "FATIMP_PATH_CACHE": "0"}}
    if a.base:
        variants["base"] = {**base_env, "PYTHONPATH": a.base}
    print(f"load average {os.getloadavg()[0]:.2f}; fatimp run --no-plots --quiet, fresh "
          f"processes, {a.repeats} interleaved repeats; seconds")
    for c in a.configs:
        once(Path(c), variants["this (path cache warm)"])  # fills the path cache
        ts: dict[str, list[float]] = {v: [] for v in variants}
        for _ in range(a.repeats):
            for v, env in variants.items():
                ts[v].append(once(Path(c), env))
        for v, x in ts.items():
            print(f"{Path(c).stem:16s} {v:24s} median {statistics.median(x):.3f}  "
                  f"min {min(x):.3f}", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
