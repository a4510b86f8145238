"""The benchmark of the controller extensions (SPEC 6.1) against the paper's law.

    python -m harness.studies.extensions [--out studies/extensions_grid.json]
                                         [--masters gauss-seidel,jacobi,libcosim] [--T 150]

Every method x {paper law, all extensions on} x both cases x both presets x
{Gauss-Seidel, Jacobi (the harness's master), libcosim} x {no limits, realistic
limits}: outcome (:func:`harness.metrics.classify`: ``ok``, ``lost``, ``diverged``
with its reason), RMSE and final-window mean of ``|e|`` [m], peak ``|X|, |M|, |N|``
of the command and of the force the plant applied, and the RMS estimation error of
the observer methods per channel over 60-99 s (case 1's disturbance is on over
50-100 s; case 2's always).

"All extensions on" is ``kinematic_law = 2``, ``saturation_handling = 2``,
``observer_force = 2`` (the controller's defaults for their own parameters).
"Realistic limits" are :data:`auvmodel.vehicle.REALISTIC_LIMITS` of the preset, set
on both the plant (its actuator saturates) and the controller (what it clips to and,
with anti-windup, accounts for). :func:`feasibility` gives, per preset and case, the
steady force and moments the reference path and the case's disturbance need, against
those limits.
"""
import argparse
import json
import math
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from auvmodel.vehicle import LIMIT_SOURCES, REALISTIC_LIMITS

from ..cases import CASES, METHODS, PRESETS
from ..metrics import classify, run_metrics

__all__ = ["EXTENSIONS", "LAWS", "MASTERS", "grid", "run_grid", "row_of", "feasibility",
           "mc_summary", "main"]

#: "all extensions on" (SPEC 6.1 controller selectors).
EXTENSIONS = {"kinematic_law": 2, "saturation_handling": 2, "observer_force": 2}
LAWS = {"paper": {}, "extensions": EXTENSIONS}
MASTERS = ("gauss-seidel", "jacobi", "libcosim")
LIMIT_SETS = ("none", "realistic")
#: Window of the RMS estimation error [s].
EST_WINDOW = (60.0, 99.0)
ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = ROOT / "studies" / "extensions_grid.json"


def spec_of(case, method, preset, law, master, limits, T=None):
    """The :class:`harness.cosim.master.RunSpec` of one grid point."""
    from ..cosim.master import RunSpec
    lim = dict(REALISTIC_LIMITS[preset]) if limits == "realistic" else {}
    return RunSpec(case=case, method=method, preset=preset, T=T,
                   scheme="gauss-seidel" if master == "gauss-seidel" else "jacobi",
                   controller={**LAWS[law], **lim}, plant=dict(lim))


def grid(methods=tuple(METHODS), cases=tuple(CASES), presets=tuple(PRESETS), laws=tuple(LAWS),
         masters=MASTERS, limits=LIMIT_SETS):
    """The grid points as dicts (case, method, preset, law, master, limits)."""
    return [dict(case=c, method=m, preset=p, law=law, master=ma, limits=li)
            for p in presets for c in cases for law in laws for li in limits for ma in masters
            for m in methods]


def row_of(point, res):
    """One result row of grid ``point`` from its :class:`RunResult`."""
    m = run_metrics(res)
    status, reason = classify(m)
    row = {**point, "status": status, "reason": reason, "t_reached": m.get("t_reached")}
    if len(res.data):
        tr = m["tracking"]
        row.update(rmse=tr["rmse"], final_mae=tr["final_mae_20s"], max_error=tr["max_error"])
        for n in ("X", "M", "N"):
            row[f"peak_{n}"] = float(np.max(np.abs(res.column(n))))
            row[f"peak_{n}_applied"] = float(np.max(np.abs(res.column(n + "_applied"))))
        if point["method"] in ("BDSC_ESO", "Proposed"):
            t = res.time
            w = (t >= EST_WINDOW[0]) & (t <= EST_WINDOW[1])
            if w.any():
                for ch, hat, true in (("u", "tau_du_hat", "tau_du"), ("q", "tau_dq_hat", "tau_dq"),
                                      ("r", "tau_dr_hat", "tau_dr")):
                    e = res.column(hat)[w] - res.column(true)[w]
                    row[f"est_rms_{ch}"] = float(np.sqrt(np.mean(e ** 2)))
    return row


def run_grid(points, fmu_dir=None, T=None, progress=True):
    """Run every point (libcosim points through :func:`harness.cosim.osp.run_libcosim`);
    returns the rows. A run an FMU rejects is a row with status ``failed``."""
    from ..cosim.fmu import FMUError
    from ..cosim.master import CoSimulation, find_fmus
    from ..cosim.osp import run_libcosim
    fmu_dir = find_fmus(fmu_dir)
    rows = []
    t0 = time.perf_counter()
    with CoSimulation(fmu_dir) as sim:
        for i, pt in enumerate(points):
            spec = spec_of(T=T, **pt)
            try:
                res = run_libcosim(spec, fmu_dir) if pt["master"] == "libcosim" else sim.run(spec)
                rows.append(row_of(pt, res))
            except (FMUError, RuntimeError) as e:
                rows.append({**pt, "status": "failed", "reason": str(e).splitlines()[0]})
            if progress and (i + 1) % 20 == 0:
                print(f"{i + 1}/{len(points)} runs, {time.perf_counter() - t0:.0f} s",
                      file=sys.stderr)
    return rows


def feasibility(preset, case, n=3001, vehicle=None):
    """The steady actuator effort the reference path and the case's disturbance need,
    against the preset's :data:`REALISTIC_LIMITS`.

    Along the reference (speed ``U``, body rates ``q_r = theta_r'`` and
    ``r_r = psi_r' cos(theta_r)``), the unactuated sway and heave of (3) settle at
    ``v = -(m1/d2) U r_r`` and ``w = (m1/d3) U q_r``
    (:func:`auvctl.kinematic.steady_flow_angles`), and (3) needs
    ``X = m1 U' + d1 U - m2 v r_r + m3 w q_r - tau_du``,
    ``M = m4 q_r' + d4 q_r + (m1 - m3) U w + W_GML sin(theta_r) - tau_dq`` and
    ``N = m5 r_r' + d5 r_r - (m1 - m2) U v - tau_dr``: the Munk moments of the settled
    sway and heave are most of what a turn at cruise needs (benchmark, case 2: 21.5 of
    24 N.m in yaw). Returns the peaks over the case's run of ``|X|, |M|, |N|`` (with and
    without the disturbance) and the limits.

    Parameters
    ----------
    preset : str
        Vehicle preset (its limits; its model unless ``vehicle`` is given).
    case : int
    n : int
        Samples of the run.
    vehicle : dict, optional
        Vehicle parameters overriding the preset's (a Monte Carlo draw's plant).
    """
    from auvplant.disturbances import SCENARIOS
    from auvplant.trajectories import SHAPES
    p = {**PRESETS[preset],
         **(vehicle or {})}
    c = CASES[case]
    t = np.linspace(0.0, c.T, n)
    ref = np.array([SHAPES[c.shape](ti) for ti in t])       # (x, y, z, xd, yd, zd, xdd, ...)
    xd, yd, zd = ref[:, 3], ref[:, 4], ref[:, 5]
    U = np.sqrt(xd ** 2 + yd ** 2 + zd ** 2)
    course = np.unwrap(np.arctan2(yd, xd))
    theta = np.arctan2(-zd, np.hypot(xd, yd))
    dt = t[1] - t[0]
    r_r = np.gradient(course, dt) * np.cos(theta)       # psi' = r / cos(theta)
    q_r = np.gradient(theta, dt)
    v = -p["m1"] / p["d2"] * U * r_r if p["d2"] > 0 else np.zeros_like(U)
    w = p["m1"] / p["d3"] * U * q_r if p["d3"] > 0 else np.zeros_like(U)
    sc = SCENARIOS[c.scenario]
    d = np.array([sc.value(ti, sc.segment(ti)) for ti in t])
    X0 = p["m1"] * np.gradient(U, dt) + p["d1"] * U - p["m2"] * v * r_r + p["m3"] * w * q_r
    M0 = (p["m4"] * np.gradient(q_r, dt) + p["d4"] * q_r + (p["m1"] - p["m3"]) * U * w
          + p["W_GML"] * np.sin(theta))
    N0 = p["m5"] * np.gradient(r_r, dt) + p["d5"] * r_r - (p["m1"] - p["m2"]) * U * v
    need = {"X": X0 - d[:, 0], "M": M0 - d[:, 3], "N": N0 - d[:, 4]}
    path = {"X": X0, "M": M0, "N": N0}
    lim = REALISTIC_LIMITS[preset]
    return {"preset": preset, "case": case, "U_max": float(U.max()),
            **{f"path_{k}": float(np.max(np.abs(v_))) for k, v_ in path.items()},
            **{f"need_{k}": float(np.max(np.abs(v_))) for k, v_ in need.items()},
            **{f"{k}_max": lim[f"{k}_max"] for k in ("X", "M", "N")},
            "feasible": all(np.max(np.abs(need[k])) < lim[f"{k}_max"] for k in need)}


def mc_summary(store, scheme, samples, note=""):
    """Counts of a Monte Carlo study's outcomes per method and case from its Parquet
    ``store`` (:func:`harness.studies.store.read_store`), with every run that is not
    ``ok`` listed (method, case, status, reason, values, and ``need_N``: the steady yaw
    moment the draw's plant needs on the path, :func:`feasibility`), and the spread of
    ``need_N`` over the draws per case (``need_N``: min, median, max, the 10 largest)."""
    from .store import read_store
    t = read_store(store, ["case", "method", "status", "reason", "values", "final_mae_20s"]).to_pylist()
    counts = {}
    need = {}       # (case, values) -> the draw's steady yaw-moment need on the path [N.m]
    for r in t:
        c = counts.setdefault(r["method"], {}).setdefault(str(r["case"]), {"ok": 0, "n": 0})
        c["n"] += 1
        c["ok"] += r["status"] == "ok"
        key = (r["case"], r["values"])
        if key not in need:
            draw = {k.split(".", 1)[1]: v for k, v in json.loads(r["values"]).items()
                    if k.startswith("plant.")}
            need[key] = feasibility("benchmark", r["case"], n=601, vehicle=draw)["need_N"]
    bad = [{**{k: r[k] for k in ("method", "case", "status", "reason", "values")},
            "need_N": need[(r["case"], r["values"])]} for r in t if r["status"] != "ok"]
    by_case = {}
    for (case, _), v in need.items():
        by_case.setdefault(str(case), []).append(v)
    needs = {c: {"min": min(v), "median": float(np.median(v)), "max": max(v),
                 "sorted_desc": sorted(v, reverse=True)[:10]} for c, v in by_case.items()}
    draws = [json.loads(v) for v in {r["values"] for r in t}]
    reversed_ = sum(d.get("plant.m1", 0.0) > d.get("plant.m2", math.inf) for d in draws)
    return {"scheme": scheme, "samples": samples, "runs": len(t), "counts": counts,
            "not_ok": bad, "need_N": needs, "draws_m1_above_m2": reversed_,
            "note": note, "commit": _commit(),
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def _commit():
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m harness.studies.extensions",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--fmus", default=None, help="folder of the built FMUs (default: build)")
    ap.add_argument("--masters", default=",".join(MASTERS))
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--T", type=float, default=None, help="run length [s] (default: the case's)")
    ap.add_argument("--mc-summary", nargs=3, metavar=("STORE", "SCHEME", "SAMPLES"),
                    help="instead of the grid: summarise a Monte Carlo study's store into --out")
    ap.add_argument("--note", default="", help="a note for --mc-summary")
    args = ap.parse_args(argv)
    if args.mc_summary:
        store, scheme, samples = args.mc_summary
        doc = mc_summary(store, scheme, int(samples), args.note)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
        print(f"{doc['runs']} runs summarised -> {args.out}")
        return 0
    masters = tuple(args.masters.split(","))
    methods = tuple(args.methods.split(","))
    bad = [m for m in masters if m not in MASTERS] + [m for m in methods if m not in METHODS]
    if bad:
        print(f"error: unknown master or method {', '.join(bad)}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    rows = run_grid(grid(methods=methods, masters=masters), args.fmus, args.T)
    doc = {"command": "python -m harness.studies.extensions " + " ".join(argv or sys.argv[1:]),
           "commit": _commit(), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
           "python": platform.python_version(), "wall_time_s": time.perf_counter() - t0,
           "extensions": EXTENSIONS, "limits": REALISTIC_LIMITS, "limit_sources": LIMIT_SOURCES,
           "estimation_window_s": EST_WINDOW,
           "feasibility": [feasibility(p, c) for p in PRESETS for c in CASES],
           "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1, allow_nan=True) + "\n", encoding="utf-8")
    n_ok = sum(r["status"] == "ok" for r in rows)
    print(f"{len(rows)} runs ({n_ok} ok) in {doc['wall_time_s']:.0f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
