"""How far apart are the plant's two forward dynamics, run by run?

    python benchmarks/forward_dynamics_diff.py [--kinds] [--base DIR] [CONFIG ...]

Every shipped config (the runs of ``trajectory_regression.py``, with ``--kinds`` every
scenario with every controller kind too) is simulated twice through ``Simulator.run``:
``simulation.forward_dynamics = "aba"`` (``pin.aba`` on the plant's own Data) and
``"auto"`` (the Cholesky of the controller's M on one Data where it applies, else aba).
Per run it prints which one ``auto`` took, max |delta f| [N], max |delta q| [rad | m],
max |delta tau| [N m], and whether the stop time (logged samples), the early-stop
message, the contact-loss count or the saturation count changed (``MARGINAL``). With
``--base DIR`` (a ``trajectory_regression.py record`` directory) it also checks that
the aba run is the recorded one bit for bit.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from trajectory_regression import _file, _label, compare, default_configs, runs  # noqa: E402


def _exp(path: Path, kind: str | None, fd: str):
    from fatimp_nd import config

    exp = config.load(path)
    if kind is not None:
        from fatimp_nd.compare import configure

        exp = config.from_dict(configure(exp.raw, kind), source=exp.source)
    return exp.with_changes(simulation=replace(exp.simulation, forward_dynamics=fd))


def _losses(tr) -> int:
    from fatimp_nd.results import compute_metrics

    m = compute_metrics(tr)
    return sum(int(v.get("contact_losses", 0)) for v in m.values() if isinstance(v, dict))


def main(argv=None) -> int:
    from fatimp_nd.sim import Simulator

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("configs", nargs="*", type=Path)
    p.add_argument("--kinds", action="store_true")
    p.add_argument("--base", type=Path, help="a trajectory_regression.py record directory")
    a = p.parse_args(argv)
    configs = [c.resolve() for c in a.configs] or default_configs()
    n_chol = n_marg = n_base_bad = 0
    worst = {"f": 0.0, "q": 0.0}
    for c, kind in runs(configs, a.kinds):
        name = _label(c, kind)
        exp_a = _exp(c, kind, "aba")
        if getattr(exp_a.plant, "engine", "pinocchio") != "pinocchio":
            print(f"{name}: MuJoCo plant (neither)")
            continue
        ta = Simulator(exp_a).run()
        sim = Simulator(_exp(c, kind, "auto"))
        tc = sim.run()
        fwd = sim.compiled.forward if sim.compiled is not None else "hybrid (aba)"
        base = ""
        if a.base is not None:
            f = _file(a.base, c, kind)
            with np.load(f, allow_pickle=False) as z:
                old = {k: z[k] for k in z.files}
            st, _, _ = compare(old, dict(ta.arrays))
            base = "; aba == base" if st == "identical" else f"; aba vs base: {st}"
            n_base_bad += st != "identical"
        if fwd != "cholesky":
            same = all(np.array_equal(ta[k], tc[k], equal_nan=True) for k in ta.arrays)
            print(f"{name}: auto = {fwd} ({'identical' if same else 'DIFFERS'}){base}")
            continue
        n_chol += 1
        n = min(ta["t"].size, tc["t"].size)
        df = float(np.max(np.abs(ta["f"][:n] - tc["f"][:n])))
        dq = float(np.max(np.abs(ta["q"][:n] - tc["q"][:n])))
        dtau = float(np.max(np.abs(ta["tau"][:n] - tc["tau"][:n])))
        worst["f"], worst["q"] = max(worst["f"], df), max(worst["q"], dq)
        changes = []
        if ta["t"].size != tc["t"].size:
            changes.append(f"stop {ta['t'][-1]:.4f} -> {tc['t'][-1]:.4f} s")
        if ta.failure != tc.failure:
            changes.append(f"failure {ta.failure!r} -> {tc.failure!r}")
        la, lc = _losses(ta), _losses(tc)
        if la != lc:
            changes.append(f"contact losses {la} -> {lc}")
        if ta.meta.get("saturations") != tc.meta.get("saturations"):
            changes.append(f"saturations {ta.meta.get('saturations')} -> "
                           f"{tc.meta.get('saturations')}")
        n_marg += bool(changes)
        tail = ("; MARGINAL: " + ", ".join(changes)) if changes else ""
        print(f"{name}: auto = cholesky, max |df| {df:.3g} N, |dq| {dq:.3g}, |dtau| "
              f"{dtau:.3g}{tail}{base}", flush=True)
    print(f"{n_chol} runs on the Cholesky path; worst |df| {worst['f']:.3g} N, |dq| "
          f"{worst['q']:.3g}; {n_marg} with a changed stop, failure, contact-loss or "
          f"saturation count" + (f"; {n_base_bad} aba runs not the base's" if a.base else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
