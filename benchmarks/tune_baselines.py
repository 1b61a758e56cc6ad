"""Sweep each baseline's main knob over the scenario library (docs/results.md).

    PYTHONPATH=. python benchmarks/tune_baselines.py [KIND ...] [--noise STD] [--jobs N]

Prints, per setting, the geometric mean of the RMS force error over the
library, the scenarios with a failure or a contact loss, and every RMS value.
"""

import argparse
import glob
import math
from pathlib import Path

from fatimp_nd.compare import plan, run_all

GRID = {
    "seraji_indirect": [{"forgetting_time": v} for v in (0.002, 0.005, 0.01, 0.02, 0.05)],
    "seraji_direct": [{"bandwidth": v} for v in (100.0, 300.0, 600.0, 1000.0, 2000.0, 4000.0)],
    "jung": [{"sigma_fraction": a, "frequency": w} for a in (0.1, 0.25, 0.5)
             for w in (300.0, 600.0, 1000.0, 1500.0, 2000.0, 3000.0, 5000.0)],
    "lee_buss": [{"gamma": v} for v in (30.0, 100.0, 300.0, 1000.0, 3000.0, 10000.0, 30000.0)],
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("kinds", nargs="*", default=list(GRID))
    ap.add_argument("--noise", type=float, default=0.0)
    ap.add_argument("--cutoff", type=float, default=0.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--scenarios", default="configs/scenarios/*.toml")
    ap.add_argument("--only", help="python filter on the setting o, e.g. \"o['gamma'] > 5\"")
    a = ap.parse_args()
    scen = sorted(Path(p) for p in glob.glob(a.scenarios))
    noise = {"noise_std": a.noise, "cutoff": a.cutoff, "seed": 1} if a.noise else None
    for kind in a.kinds:
        for opt in GRID[kind]:
            if a.only and not eval(a.only, {"o": opt}):  # noqa: S307 (a local tuning script)
                continue
            runs = plan(scen, [kind], noise, {kind: opt})
            if noise:
                runs = [r for r in runs if r.scenario.endswith("+noise")]
            outs = run_all(runs, jobs=a.jobs, progress=False)
            rms = {o.scenario: o.metrics["force_rms_error"] for o in outs}
            bad = [o.scenario for o in outs if o.metrics.get("failure")]
            lost = [o.scenario for o in outs if o.metrics.get("contact_losses")]
            gm = math.exp(sum(math.log(max(v, 1e-9)) for v in rms.values()) / len(rms))
            print(kind, opt, f"geomean {gm:.4g}", "failed", bad, "lost", lost,
                  " ".join(f"{k[:10]}={v:.3g}" for k, v in rms.items()), flush=True)


if __name__ == "__main__":
    main()
