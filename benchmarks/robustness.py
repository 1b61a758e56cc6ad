"""Robustness of configs under the issue-9 item-6 conditions, and the robust scenario library.

    python benchmarks/robustness.py shipped [CONFIG ...] [--conditions NAME ...] [--jobs N]
                                    [--set KEY=VALUE ...]
    python benchmarks/robustness.py scenarios [--check]
    python benchmarks/robustness.py margins [--out DIR] [--jobs N]
    python benchmarks/robustness.py noise-model CONFIG [--set KEY=VALUE ...] [--lam KG]

``shipped``: every config (default ``configs/*.toml``) nominal and under each condition of
:data:`CONDITIONS` (one at a time), its own controller; one JSON line per run with the
first force axis' max / RMS error over the config's metrics window, contact losses, the
path and orientation RMS errors, and whether the config's target holds (:func:`target`).

``scenarios``: writes ``configs/scenarios/robust/<base>__<condition>.toml`` for the bases of
:data:`SCENARIO_BASES` (the base's text with the condition's keys set); ``--check`` only
compares (exit 1 if a file differs or is missing). ``fatimp compare`` runs over them.

``shipped --conditions`` also takes :data:`EXTRA_CONDITIONS` (the 2 ms delay with its
compensation, the noise on seeds 2-5).

``noise-model``: the single-force-axis linear model of the sensor-noise path
(docs/results.md, "A Panda wipe for every item-6 condition"): the noise-to-true-force
transfer G(s), its peak and the predicted RMS of the noise-induced force error for white
noise sigma = 0.2 N per control period.

``margins``: for each finger case and controller (fat model-based, fat robust law, impedance,
jung, seraji_direct, lee_buss), the sensor-delay sweep of :data:`DELAYS`, the noise sweep of
:data:`NOISES` and the model-error sweep of :data:`SCALES`; writes ``margins.jsonl``,
``margins.md`` (the largest value each survives without contact loss or failure) and
``force_error_vs_delay.png`` into ``--out`` (default ``runs/robust_margins``).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import re
import sys
import time
import tomllib
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
ROBUST_DIR = CONFIGS / "scenarios" / "robust"


def _merge(raw: dict, table: str, keys: dict) -> dict:
    raw = copy.deepcopy(raw)
    raw[table] = {**dict(raw.get(table, {})), **keys}
    return raw


def _model(scale: float) -> Callable[[dict], dict]:
    def f(raw: dict) -> dict:  # the plant's links x scale; the controller keeps the URDF
        p = dict(raw.get("plant", {}))
        return _merge(raw, "plant", {"mass_scale": scale * p.get("mass_scale", 1.0),
                                     "inertia_scale": scale * p.get("inertia_scale", 1.0)})
    return f


def _filter(raw: dict) -> dict:  # a 500 Hz first-order sensor low-pass (or the config's lower)
    s = dict(raw.get("sensor", {}))
    if s.get("cutoff", 0.0) and s["cutoff"] <= 500.0:
        return copy.deepcopy(raw)
    return _merge(raw, "sensor", {"cutoff": 500.0, "order": 1})


def _rate(raw: dict) -> dict:  # the controller at 1 kHz (or the config's slower rate)
    # every config runs with its own gains (the robust finger configs' K = 0.4 N s/m fits
    # the sampled layer's budget loop_gain lambda_low / T = 1.9 N s/m at 1 kHz)
    raw = copy.deepcopy(raw)
    raw["simulation"]["control_dt"] = max(1e-3, raw["simulation"].get("control_dt", 0.0))
    return raw


#: condition name -> what it does to a parsed config (item 6 of issue 9)
CONDITIONS: dict[str, Callable[[dict], dict]] = {
    "model_-20": _model(0.8),
    "model_+20": _model(1.2),
    "noise_0.2N": lambda r: _merge(r, "sensor", {"noise_std": 0.2, "seed": 1}),
    "delay_2ms": lambda r: _merge(r, "sensor", {"delay": 2e-3}),
    "filter_500Hz": _filter,
    "rate_1kHz": _rate,
}

def _delay_compensated(raw: dict) -> dict:
    """The 2 ms sensor delay with the config's own compensation, or tau_c = 2 ms (the
    delay, ``model = "extrapolate"``, cutoff 100 Hz: the key's defaults) if it has none."""
    raw = _merge(raw, "sensor", {"delay": 2e-3})
    if not raw.get("controller", {}).get("delay_compensation"):
        raw = _merge(raw, "controller", {"delay_compensation": 2e-3})
    return raw


def _noise_seed(seed: int) -> Callable[[dict], dict]:
    return lambda raw: _merge(raw, "sensor", {"noise_std": 0.2, "seed": seed})


#: further conditions for ``shipped --conditions`` only (not in the default list, not in
#: the scenario library): the delay with its compensation, the noise on other seeds
EXTRA_CONDITIONS: dict[str, Callable[[dict], dict]] = {
    "delay_2ms_comp": _delay_compensated,
    **{f"noise_0.2N_s{k}": _noise_seed(k) for k in range(2, 6)},
}

#: TOML text of each condition, appended to / replaced in a base's text (scenario files)
CONDITION_TEXT = {
    "model_-20": ("[plant]   # controller-model error: the plant's links -20 %\n"
                  "mass_scale = 0.8\ninertia_scale = 0.8\n"),
    "model_+20": ("[plant]   # controller-model error: the plant's links +20 %\n"
                  "mass_scale = 1.2\ninertia_scale = 1.2\n"),
    "noise_0.2N": ("[sensor]  # white sensor noise, sigma per sample\n"
                   "noise_std = 0.2   # [N]\nseed = 1\n"),
    "delay_2ms": "[sensor]  # transport delay of the force signal\ndelay = 2e-3   # [s]\n",
    "filter_500Hz": ("[sensor]  # first-order low-pass of the force signal\n"
                     "cutoff = 500.0   # [Hz]\norder = 1\n"),
    "rate_1kHz": None,  # control_dt replaced in [simulation]
}

#: the scenario library's bases: label -> config (relative to configs/)
SCENARIO_BASES = {
    "case1": "finger_case1.toml",
    "case1_robust": "finger_case1_robust.toml",
    "case2": "finger_case2.toml",
    "case2_robust": "finger_case2_robust.toml",
    "panda_wipe": "panda_wipe.toml",
}


def target(m: dict) -> tuple[bool, str]:
    """The config's target: finger (issue 9 item 4): max force error <= 0.1 N, y RMS <= 0.5 mm;
    arms (docs/results.md, item 6 of the arms issue): <= 0.2 N, path RMS <= 1 mm, orientation
    RMS <= 0.01 rad; all: no failure, no contact loss on any force axis."""
    if m["failure"]:
        return False, "failure"
    fmax = 0.1 if m["robot"] == "finger" else 0.2
    why = []
    for ax in m["force_axes"]:
        if not ax["max"] <= fmax:
            why.append(f"{ax['axis']} max {ax['max']:.3g} N > {fmax}")
        if ax["losses"]:
            why.append(f"{ax['axis']} {ax['losses']} losses")
    pmax = 0.5e-3 if m["robot"] == "finger" else 1e-3
    if m["path_rms"] is not None and not m["path_rms"] <= pmax:
        why.append(f"path RMS {m['path_rms'] * 1e3:.3g} mm > {pmax * 1e3:g}")
    if m["orientation_rms"] is not None and not m["orientation_rms"] <= 0.01:
        why.append(f"orientation RMS {m['orientation_rms']:.3g} rad > 0.01")
    return not why, "; ".join(why)


def run_raw(raw: dict, source: Path) -> dict:
    """Simulate a parsed config; the metrics :func:`target` reads."""
    from fatimp_nd import config
    from fatimp_nd.results import compute_metrics
    from fatimp_nd.sim import simulate

    exp = config.from_dict(raw, source=source)
    t0 = time.perf_counter()
    traj = simulate(exp)
    m = compute_metrics(traj, exp.metrics.window_start, exp.metrics.window_end)
    out = {"failure": None if m["failure"] is None else
           f"{str(m['failure'])[:80]} (t = {m['duration']:.3f} s)",
           "robot": "finger" if "finger" in str(exp.robot.urdf or exp.robot.name or "")
           else "arm",
           "force_axes": [{"axis": ax.name, "max": m[ax.name]["force_max_error"],
                           "rms": m[ax.name]["force_rms_error"],
                           "losses": m[ax.name]["contact_losses"]} for ax in exp.force_axes],
           "path_rms": m.get("path_rms_error"), "orientation_rms": m.get("orientation_rms_error"),
           "saturations": m["torque_saturations"], "seconds": round(time.perf_counter() - t0, 1)}
    out["target"], out["why"] = target(out)
    return out


def _job(args: tuple) -> dict:
    label, cond, raw, source = args
    r = run_raw(raw, Path(source))
    return {"config": label, "condition": cond, **r}


def _pool(jobs: list, n: int):
    if n <= 1:
        for j in jobs:
            yield _job(j)
        return
    with ProcessPoolExecutor(max_workers=min(n, 2)) as ex:  # the machine: 2 shared cores
        yield from ex.map(_job, jobs)


def _set(raw: dict, items: list[str]) -> dict:
    """``KEY.PATH=VALUE`` (VALUE as TOML) set in a copy of raw."""
    raw = copy.deepcopy(raw)
    for it in items:
        key, _, val = it.partition("=")
        t = raw
        *head, last = key.split(".")
        for h in head:
            t = t.setdefault(h, {})
        t[last] = tomllib.loads(f"v = {val}")["v"]
    return raw


def shipped(paths: list[Path], conditions: list[str], jobs: int,
            sets: list[str] | None = None) -> int:
    known = {**CONDITIONS, **EXTRA_CONDITIONS}
    for c in conditions:
        if c not in known:
            print(f"robustness: unknown condition {c!r}; one of {', '.join(known)}",
                  file=sys.stderr)
            return 2
    work = []
    for p in paths:
        raw = _set(tomllib.loads(p.read_text()), sets or [])
        for c in ["nominal", *conditions]:
            work.append((p.stem, c, raw if c == "nominal" else known[c](raw), str(p)))
    for r in _pool(work, jobs):
        print(json.dumps(r), flush=True)
    return 0


# ---- the scenario library ---------------------------------------------------------------

def scenario_text(base: str, cond: str) -> str:
    """The robust scenario's TOML text: the base config's, moved to configs/scenarios/robust/
    (relative paths two levels deeper), renamed, with the condition's keys."""
    src = (CONFIGS / SCENARIO_BASES[base]).read_text()
    raw = tomllib.loads(src)
    for table in ("plant", "sensor"):
        if table in raw:
            raise ValueError(f"{base}: has [{table}]; the generator appends its own")
    name = f"{base}__{cond}"
    head = (f"# Robust scenario library (issue 9, item 7): configs/{SCENARIO_BASES[base]} with\n"
            f"# one item-6 condition, {cond}. Generated by benchmarks/robustness.py scenarios;\n"
            "# edit the base or the generator, not this file.\n")
    txt = re.sub(r'(?m)^name = ".*"$', f'name = "{name}"', src, count=1)
    txt = re.sub(r'"\.\./urdf/', '"../../../urdf/', txt)
    if cond == "rate_1kHz":
        txt, n = re.subn(r"(?m)^control_dt = [0-9.e-]+(.*)$",
                         r"control_dt = 1e-3  # [s] 1 kHz controller (the condition)", txt)
        if n != 1:
            raise ValueError(f"{base}: no control_dt line")
        # the paper configs' K (16) diverges at 1 kHz; the robust bases run their own K
        # (0.4 N s/m, within the sampled layer's 1 kHz budget), the arms theirs
        sampled = raw["controller"].get("delta_z") == "sampled"
        if "finger" in SCENARIO_BASES[base] and not sampled:  # the inner loop within the rate
            k_line = ("K = 2.5                   # [N s/m] the inner loop within 1 kHz: "
                      "rho(T Lambda^-1 K) = 0.86 (the shipped 16 gives 5.5 and diverges "
                      "in free space at t = 0.005 s for every kind)")
        else:
            k_line = None
        if k_line is not None:
            txt, n = re.subn(r"(?m)^K = [0-9.e-]+(.*)$", k_line, txt)
            if n != 1:
                raise ValueError(f"{base}: no K line")
    else:
        txt = txt.rstrip("\n") + "\n\n" + CONDITION_TEXT[cond]
    return head + txt


def scenarios(check: bool) -> int:
    bad = 0
    want = {}
    for b in SCENARIO_BASES:
        for c in CONDITIONS:
            want[ROBUST_DIR / f"{b}__{c}.toml"] = scenario_text(b, c)
    if not check:
        ROBUST_DIR.mkdir(parents=True, exist_ok=True)
    for p, txt in want.items():
        if check:
            if not p.exists() or p.read_text() != txt:
                print(f"out of date: {p.relative_to(ROOT)}")
                bad += 1
        else:
            p.write_text(txt)
    if check:
        extra = set(ROBUST_DIR.glob("*.toml")) - set(want)
        for p in sorted(extra):
            print(f"not generated: {p.relative_to(ROOT)}")
            bad += 1
    print(f"{len(want)} scenario files {'checked' if check else 'written'}; {bad} differ")
    return 1 if bad else 0


# ---- the noise path, linear model -------------------------------------------------------

def _mean(v) -> float:
    """A profile's mean: a number, or a sine's offset."""
    return float(v["offset"]) if isinstance(v, dict) else float(v)


def noise_model(raw: dict, lam: float, sigma: float = 0.2) -> dict:
    """One force axis in contact, linearised (docs/results.md, "A Panda wipe for every
    item-6 condition"): the inner law cancels the robot exactly, so (Lambda s + K) Z = d,
    d = F_e - f_e (n when F_e is measured, -df when it is f_d); the contact target gives
    b_d Z = (b_d s + k_d) df / k_e + (k_f + c K_F(s)) e_m, e_m = df + n, where the FAT bank's
    map from e_f to b_d gdot_hat + k_d g_hat is LTI, -c k_e' K_F(s) with K_F(s) = 1/s +
    sum_k s / (s^2 + (k w)^2) (kernel Z(t).Z(tau)), c = (b_d^2 (q_kxd + q_kdd + q_kxx)
    + k_d^2 (q_kx + q_kd)) / k_e'; the filtered derivative in xddot_r adds
    Lambda (k_f / b_d)(1 - H(s)) s e_m to d. Returns c, gamma = c k_e / b_d [1/s^2], the FAT
    loop (b_d / k_e) s^2 + (k_d / k_e + k_f) s + c Z.Z: omega_n [rad/s] and zeta, the peak of
    |G| = |df / n| and its frequency [Hz], and the RMS [N] of df for white n of sigma per
    control period T (variance sigma^2 T 2 int_0^(1/2T) |G|^2 df)."""
    import numpy as np

    ax = next(a for a in raw["axes"].values() if a.get("control") == "force")
    con, env = ax["contact"], ax.get("environment", {})
    b, k, kf, kep = (float(con[x]) for x in ("b_d", "k_d", "k_f", "ke_estimate"))
    ke = _mean(env.get("stiffness", kep))
    fat, ctl = raw.get("fat", {}), raw["controller"]
    q = fat["rates"]
    h = (int(fat.get("terms", 11)) - 1) // 2
    wb = 2 * math.pi / float(fat.get("period", 1.4))
    names = list(raw["task"]["axes"])
    iz = next(i for i, n in enumerate(names) if raw["axes"].get(n, {}).get("control") == "force")
    K = ctl["K"][iz] if isinstance(ctl["K"], list) else float(ctl["K"])
    T = float(raw["simulation"].get("control_dt", raw["simulation"]["dt"]))
    wf = 2 * math.pi * float(ctl.get("force_derivative_cutoff", 300.0))
    c = (b * b * (q["kxd"] + q["kdd"] + q["kxx"]) + k * k * (q["kx"] + q["kd"])) / kep
    df = 0.5 / T / 100000
    f = (np.arange(100000) + 0.5) * df  # [Hz] midpoints, off the basis harmonics
    s = 2j * math.pi * f
    kF = 1.0 / s + sum(s / (s * s + (j * wb) ** 2) for j in range(1, h + 1))
    P, C, R = (b * s + k) / ke, kf + c * kF, b / (lam * s + K)
    M = 0.0
    if ctl.get("xddot_r", "filtered") == "filtered":
        M = R * lam * kf / b * (1 - wf / (s + wf)) * s
    if ctl.get("force_feedforward", "measured") == "measured":
        G = (R - C + M) / (P + C - M)
    else:
        G = (M - C) / (P + C + R - M)
    g2 = np.abs(G) ** 2
    i = int(np.argmax(np.abs(G)))
    # the closed-loop modes: zeros of s prod(s^2 + (k w)^2) (b_d s + k_d + k_f k_e + c k_e
    # K_F(s)) / k_e, the force error's poles; the slow ones lie between the harmonics
    P_ = np.polynomial.polynomial
    res = [np.array([(j * wb) ** 2, 0.0, 1.0]) for j in range(1, h + 1)]
    prod = np.array([1.0])
    for r in res:
        prod = P_.polymul(prod, r)
    poly = P_.polymul(P_.polymul([0.0, 1.0], prod), [k / ke + kf, b / ke])
    kpoly = prod.copy()
    for j in range(h):
        other = np.array([0.0, 0.0, 1.0])
        for m, r in enumerate(res):
            if m != j:
                other = P_.polymul(other, r)
        kpoly = P_.polyadd(kpoly, other)
    modes = sorted((z for z in P_.polyroots(P_.polyadd(poly, c * kpoly)) if z.imag >= 0),
                   key=lambda z: z.imag)
    a2, a1, a0 = b / ke, k / ke + kf, c * (1 + h)
    return {"c": c, "gamma": c * ke / b, "omega_n": math.sqrt(a0 / a2),
            "zeta": a1 / (2 * math.sqrt(a0 * a2)), "peak": float(np.abs(G[i])),
            "peak_hz": float(f[i]), "rms": sigma * math.sqrt(T * 2 * g2.sum() * df),
            "contact_rate": (k + kf * kep) / b, "terms": 2 * h + 1,
            "slow_modes_hz": [round(float(z.imag) / (2 * math.pi), 3) for z in modes
                              if 0.0 < z.imag < (h + 0.5) * wb],
            "slow_decay": max((-float(z.real) for z in modes if 0.0 < z.imag < (h + 0.5) * wb),
                              default=0.0)}


# ---- margins ----------------------------------------------------------------------------

DELAYS = (0.0, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3)  # [s]
NOISES = (0.1, 0.2, 0.5)  # [N]
SCALES = (0.8, 1.2, 0.5, 1.5)  # plant link scale (pairs: +-20 %, +-50 %)
#: label -> (base config, controller kind)
MARGIN_RUNS = {
    "fat (model-based)": ("{c}.toml", "fat"),
    "fat (robust law)": ("{c}_robust.toml", "fat"),
    "impedance": ("{c}.toml", "impedance"),
    "jung": ("{c}.toml", "jung"),
    "seraji_direct": ("{c}.toml", "seraji_direct"),
    "lee_buss": ("{c}.toml", "lee_buss"),
}


def margins(out: Path, jobs: int) -> int:
    from fatimp_nd.compare import configure

    out.mkdir(parents=True, exist_ok=True)
    work = []
    for case in ("finger_case1", "finger_case2"):
        for label, (base, kind) in MARGIN_RUNS.items():
            p = CONFIGS / base.format(c=case)
            raw = configure(tomllib.loads(p.read_text()), kind)
            tag = f"{case}|{label}"
            for d in DELAYS:
                work.append((tag, f"delay={d:g}",
                             _merge(raw, "sensor", {"delay": d}) if d else raw, str(p)))
            for s in NOISES:
                work.append((tag, f"noise={s:g}",
                             _merge(raw, "sensor", {"noise_std": s, "seed": 1}), str(p)))
            for s in SCALES:
                work.append((tag, f"scale={s:g}", _model(s)(raw), str(p)))
    rows = []
    with (out / "margins.jsonl").open("w") as fh:
        for r in _pool(work, jobs):
            rows.append(r)
            fh.write(json.dumps(r) + "\n")
            fh.flush()
            print(json.dumps(r), flush=True)
    write_margins(rows, out)
    return 0


def _survives(r: dict, base: dict | None = None) -> bool:
    """No failure, and no more contact losses than ``base`` (the unperturbed run) had."""
    if r["failure"] is not None:
        return False
    n0 = [0] * len(r["force_axes"]) if base is None or base["failure"] else \
        [a["losses"] for a in base["force_axes"]]
    return all(a["losses"] <= b for a, b in zip(r["force_axes"], n0, strict=True))


def write_margins(rows: list[dict], out: Path) -> None:
    """margins.md (largest delay / noise / model error survived) and the delay plot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by: dict[str, dict[str, dict]] = {}
    for r in rows:
        by.setdefault(r["config"], {})[r["condition"]] = r
    lines = ["| case | controller | nominal max [N] (losses) | max delay [ms] | max noise "
             "sigma [N] | max model error [%] | at 2 ms delay | at sigma 0.2 N | at x0.8 / x1.2 |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]

    def largest(d: dict, key: str, vals, f=lambda v: v) -> str:
        ok = None
        for v in vals:  # increasing: the largest value below the first failure
            r = d.get(f"{key}={v:g}")
            if r is None or not _survives(r, d.get("delay=0")):
                break
            ok = v
        if ok is None:
            return f"< {f(vals[0]):g}"
        return f">= {f(ok):g}" if ok == vals[-1] else f"{f(ok):g}"  # >=: all tested survived

    fig, axs = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for tag, d in by.items():
        case, label = tag.split("|")
        ok_pair = None
        for e in sorted({round(abs(s - 1.0), 6) for s in SCALES}):  # +-e: both must survive
            rs = [d.get(f"scale={1.0 + sg * e:g}") for sg in (-1.0, 1.0)]
            if not all(r is not None and _survives(r, d.get("delay=0")) for r in rs):
                break
            ok_pair = e
        top = max(round(abs(x - 1.0), 6) for x in SCALES)
        me = "< 20" if ok_pair is None else ((">= " if ok_pair == top else "")
                                             + f"{100 * ok_pair:g}")

        def fmax(key, d=d):
            r = d.get(key)
            if r is None or r["failure"]:
                return "fails"
            s = f"{r['force_axes'][0]['max']:.3g}"
            return s + (f" ({r['force_axes'][0]['losses']} L)"
                        if r["force_axes"][0]["losses"] else "")
        lines.append(f"| {case} | {label} | {fmax('delay=0')} | "
                     f"{largest(d, 'delay', DELAYS[1:], lambda v: v * 1e3)} "
                     f"| {largest(d, 'noise', NOISES)} | "
                     f"{me} | "
                     f"{fmax('delay=0.002')} | {fmax('noise=0.2')} | "
                     f"{fmax('scale=0.8')} / {fmax('scale=1.2')} |")
        ax = axs[0 if case.endswith("1") else 1]
        xs, ys = [], []
        for dl in DELAYS:
            r = d.get(f"delay={dl:g}")
            if r is None:
                continue
            e = r["force_axes"][0]["max"]
            bad = not _survives(r, d.get("delay=0")) or not math.isfinite(e)
            xs.append(max(dl, 5e-5) * 1e3)
            ys.append(min(e, 100.0) if not bad else 100.0)
        ax.plot(xs, ys, "o-", label=label)
    for ax, t in zip(axs, ("case 1", "case 2"), strict=True):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.axhline(0.1, color="k", lw=0.8, ls="--")
        ax.set_ylim(1e-3, 300.0)
        ax.set_xlabel("sensor transport delay [ms] (0 drawn at 0.05)")
        ax.set_title(f"{t}: max force error, [0.5, 1] s\n(100: fails or loses contact)")
        ax.grid(True, which="both", alpha=0.3)
    axs[0].set_ylabel("max |f - f_d| [N]")
    axs[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "force_error_vs_delay.png", dpi=110)
    (out / "margins.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    a1 = sub.add_parser("shipped")
    a1.add_argument("configs", nargs="*", type=Path)
    a1.add_argument("--conditions", nargs="*", default=list(CONDITIONS))
    a1.add_argument("--jobs", type=int, default=1)
    a1.add_argument("--set", nargs="*", action="extend", default=[], metavar="KEY=VALUE",
                    help="config keys to set first (VALUE as TOML), e.g. plant.mass_scale=1.2")
    a2 = sub.add_parser("scenarios")
    a2.add_argument("--check", action="store_true")
    a3 = sub.add_parser("margins")
    a3.add_argument("--out", type=Path, default=ROOT / "runs" / "robust_margins")
    a3.add_argument("--jobs", type=int, default=1)
    a3.add_argument("--table-only", action="store_true", help="re-read margins.jsonl")
    a4 = sub.add_parser("noise-model")
    a4.add_argument("config", type=Path)
    a4.add_argument("--set", nargs="*", action="extend", default=[], metavar="KEY=VALUE")
    a4.add_argument("--lam", type=float, default=5.0,
                    help="Lambda [kg] of the force axis (Panda at q0: ~5)")
    a = ap.parse_args(argv)
    if a.cmd == "noise-model":
        m = noise_model(_set(tomllib.loads(a.config.read_text()), a.set), a.lam)
        print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in m.items()}))
        return 0
    if a.cmd == "shipped":
        return shipped(a.configs or sorted(CONFIGS.glob("*.toml")), a.conditions, a.jobs,
                       a.set)
    if a.cmd == "scenarios":
        return scenarios(a.check)
    if a.table_only:
        rows = [json.loads(x) for x in (a.out / "margins.jsonl").read_text().splitlines()]
        write_margins(rows, a.out)
        return 0
    return margins(a.out, a.jobs)


if __name__ == "__main__":
    sys.exit(main())

