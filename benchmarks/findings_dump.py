"""Every config's load-time findings and planned path, as JSON: run it on two trees and
compare the outputs (a change to the checks must not change what they print).

    python benchmarks/findings_dump.py [ROOT] > findings.json
    PYTHONPATH=<base tree> python <base tree>/benchmarks/findings_dump.py <base tree> > base.json
    cmp base.json findings.json

Per config of ``ROOT/configs`` (recursively; files that are not experiments are named
so): each finding's text and ``repr`` of its value (every digit), and the sha256 of the
planned path's arrays (``check.planned_path``: times, q, joint speeds, sigma ratio, task
coordinates), so the path is compared bit for bit even where it triggers no finding.
Set ``FATIMP_PATH_CACHE=0`` to compute every path (else the cache may answer).
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import numpy as np

from fatimp_nd import check, config
from fatimp_nd.build import build


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("root", nargs="?", default=str(Path(__file__).resolve().parents[1]),
                   help="the tree whose configs/ are checked (default: this one)")
    root = Path(p.parse_args(argv).root)
    out: dict[str, object] = {}
    for c in sorted((root / "configs").rglob("*.toml")):
        key = str(c.relative_to(root))
        try:
            exp = config.load(c)
        except Exception as e:  # noqa: BLE001 - a sweep spec, not an experiment
            out[key] = f"not an experiment: {type(e).__name__}"
            continue
        try:
            parts = build(exp)
        except Exception as e:  # noqa: BLE001
            out[key] = f"build: {type(e).__name__}: {e}"
            continue
        fs = check.findings(exp, parts)
        pp = check.planned_path(exp, parts)
        h = hashlib.sha256(b"".join(np.ascontiguousarray(a).tobytes() for a in pp))
        out[key] = {"findings": [[str(f), repr(f.value)] for f in fs],
                    "planned_path": h.hexdigest()}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
