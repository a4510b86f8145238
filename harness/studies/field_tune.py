"""Robust tuning of the field configuration over the scenario suite (SPEC 6.4).

    python -m harness.studies.field_tune [--method Proposed] [--param NAME=LOW:HIGH ...]
        [--maxiter 6] [--popsize 4] [--draws 2] [--T 150] [--max-time S] [--jobs N] [--out DIR]

Minimises :func:`field_objective` over controller parameters (the extensions' and the
method's gains; default :data:`DEFAULT_PARAMS`) with
:func:`scipy.optimize.differential_evolution`, as ``harness tune`` does, on top of the
field configuration :data:`auvctl.field.FIELD` and the benchmark vehicle's realistic
limits. Each candidate runs the *tuning set*:

- Gauss-Seidel, cases 1 and 2: a 0.5 m/s current from 4 directions (0, pi/2, pi,
  3 pi/2), mid navigation noise, a 0.1 s delay, the reduced limits, a 1 s thruster lag,
  each on the nominal plant and on ``draws`` plant draws (+-20 % uniform on m1..m5,
  d1..d5, seeded); the 20 m helix at 2 m/s, nominal plant.

The *holdout set*, never seen by the optimiser, is run once for the start and for the
best configuration: the other 4 current directions, a 0.2 s delay, the 40 m helix at
3 m/s, the remus100 survey, each under Gauss-Seidel and Jacobi, and the tuning
scenarios under Jacobi, on draws the tuning set does not use.

Objective, per run, then the mean over the set [m]::

    J_run = final-window MAE + 0.1 RMSE + w_tv TVn       (TVn as in harness.studies.tune)

a lost run (final-window MAE > 1 m) costs ``10 + min(final MAE, 100)``, a diverged one
``100 + 100 (1 - t_reached / T)``, a failed one 1000. The result (best parameters, J of
the start and of the best on both sets, every candidate's J, the spread of J over the
last generation, evaluations, wall time) goes to ``<out>/field_tuning_<method>.json``.

Cost: each candidate is ``2 x 8 x (1 + draws) + 1`` runs (49 with 2 draws, about 1 min of
one core at 1-1.5 s per 150-s run); ``(maxiter + 1) x popsize x parameters`` candidates.
"""
import json
import math
import time
from pathlib import Path

import numpy as np

from auvmodel.vehicle import REALISTIC_LIMITS

from ..cases import PRESETS
from .provenance import store_guids
from .targets import spec_of
from .tune import W_TV, expand_gain, penalty

__all__ = ["DEFAULT_PARAMS", "field_objective", "tuning_set", "holdout_set", "plant_draw",
           "candidate_controller", "tune_field", "DEFAULT_OUT"]

#: Parameters tuned by default and their bounds: extension parameters of SPEC 6.1 and the
#: method's gain groups (a group sets the u, q, r channels alike).
DEFAULT_PARAMS = {
    "Proposed": {"du_max": (0.05, 1.0), "L_los": (1.0, 10.0), "T_flow": (1.0, 30.0),
                 "rate_margin": (0.2, 0.95), "k1": (0.5, 20.0), "k2": (0.1, 10.0)},
    "NTSMC": {"du_max": (0.05, 1.0), "L_los": (1.0, 10.0), "T_flow": (1.0, 30.0),
              "rate_margin": (0.2, 0.95), "k1": (0.5, 40.0), "k2": (0.1, 30.0)},
}
MASS_DAMPING = ("m1", "m2", "m3", "m4", "m5", "d1", "d2", "d3", "d4", "d5")
DRAW_SEED = 2028
ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = ROOT / "results" / "field_tune"


def plant_draw(i, preset="benchmark", relative=0.2, seed=DRAW_SEED):
    """Plant masses and damping of draw ``i`` (0: the nominal preset): each uniform in
    ``nominal (1 +- relative)`` from ``numpy.random.default_rng([seed, i])``."""
    nominal = PRESETS[preset]
    if i == 0:
        return {}
    rng = np.random.default_rng([seed, i])
    return {n: float(nominal[n] * (1.0 + relative * rng.uniform(-1.0, 1.0))) for n in MASS_DAMPING}


def _base_points(scheme, cases=(1, 2)):
    pts = []
    for case in cases:
        pts += [dict(target="current", level=f"beta_c = {k}pi/4", k=k, case=case, scheme=scheme)
                for k in (0, 2, 4, 6)]
        pts += [dict(target="noise", level="mid", case=case, scheme=scheme),
                dict(target="delay", level="0.1 s", delay=0.1, case=case, scheme=scheme),
                dict(target="limits", level="reduced", case=case, scheme=scheme),
                dict(target="lag", level="1 s", case=case, scheme=scheme)]
    return pts


def tuning_set(draws=2):
    """``[(point, draw)]`` of the tuning set (module docstring)."""
    out = [(p, d) for p in _base_points("gauss-seidel") for d in range(draws + 1)]
    out += [(dict(target="helix", level="R20_U2", case=1, scheme="gauss-seidel"), 0)]
    return out


def holdout_set(draws=2, survey_U=1.5):
    """``[(point, draw)]`` of the holdout set: other directions, delay, helix and the
    survey in both orders, the tuning scenarios under Jacobi; its plant draws follow the
    tuning set's (``draws + 1`` ... ``2 draws``)."""
    out = []
    held = range(draws + 1, 2 * draws + 1) if draws else [0]
    for scheme in ("gauss-seidel", "jacobi"):
        for case in (1, 2):
            out += [(dict(target="current", level=f"beta_c = {k}pi/4", k=k, case=case,
                          scheme=scheme), d) for k in (1, 3, 5, 7) for d in held]
            out += [(dict(target="delay", level="0.2 s", delay=0.2, case=case, scheme=scheme), 0)]
        out += [(dict(target="helix", level="R40_U3", case=1, scheme=scheme), 0),
                (dict(target="survey", level=f"U = {survey_U:g} m/s", U=survey_U, case=1,
                      scheme=scheme, preset="remus100"), 0)]
    out += [(p, d) for p in _base_points("jacobi") for d in held]
    return out


def candidate_controller(method, names, x):
    """The controller values of a candidate: the field configuration, the method, and
    ``names`` (gain groups expanded, :func:`harness.studies.tune.expand_gain`) set to ``x``."""
    from auvctl.field import FIELD
    from ..cases import METHODS
    ctl = {**FIELD, "method": METHODS[method]}
    for name, v in zip(names, x):
        for p in expand_gain(method, name):
            ctl[p] = float(v)
    return ctl


def _spec(point, draw, controller):
    s = spec_of(point, controller)
    vehicle = plant_draw(draw, s.preset)
    return s.with_(plant={**s.plant, **vehicle}, method=_method_name(controller["method"]))


def _method_name(value):
    from ..cases import METHODS
    return {v: k for k, v in METHODS.items()}[value]


def field_objective(rows, w_tv=W_TV):
    """The mean of ``J_run`` (module docstring) over store-like rows (``status``,
    ``final_mae_20s``, ``rmse``, ``tv_X``..., ``T``, ``t_reached``, ``limits``) [m]."""
    parts = []
    for r in rows:
        cost = penalty(r)            # harness tune's penalties for runs that did not track
        if cost is None:
            lim = r["limits"]
            tvn = sum(r[f"tv_{c}"] / lim[f"{c}_max"] for c in "XMN" if lim[f"{c}_max"] > 0) / r["T"]
            cost = r["final_mae_20s"] + 0.1 * r["rmse"] + w_tv * tvn
        parts.append(cost)
    return float(np.mean(parts))


class _Runner:
    """Runs specs through :func:`harness.studies.execute.run_specs` with a cache by run id,
    kept in ``cache_path`` (JSON lines) when given: a tuning stopped and started again with
    the same FMUs reruns nothing (a line made by other FMUs, by their GUIDs, is not used)."""

    def __init__(self, fmu_dir, client, T, cache_path=None):
        self.fmu_dir, self.client, self.T, self.cache, self.runs = fmu_dir, client, T, {}, 0
        self.cache_path = Path(cache_path) if cache_path else None
        self.reused = 0
        if self.cache_path is not None and self.cache_path.is_file():
            from ..facts import GUID_COLUMNS
            from .provenance import build_guids
            want = {GUID_COLUMNS[n]: g for n, g in build_guids(fmu_dir, tuple(GUID_COLUMNS)).items()}
            for line in self.cache_path.read_text(encoding="utf-8").splitlines():
                rid, row = json.loads(line)
                if all(row.get(col) == g for col, g in want.items()):
                    self.cache[rid] = row
            self.reused = len(self.cache)

    def rows(self, specs):
        from .execute import run_specs
        from .study import run_id
        if self.T is not None:
            specs = [s.with_(T=self.T) for s in specs]
        ids = [run_id(s) for s in specs]
        todo = {i: s for i, s in zip(ids, specs) if i not in self.cache}
        done = run_specs(list(todo.items()), self.fmu_dir, self.client, progress=False)
        for i, row in done.items():
            s = todo[i]
            self.cache[i] = {**row, "T": s.end_time,
                             "limits": {k: s.controller.get(k, 0.0) for k in ("X_max", "M_max", "N_max")}}
        self.runs += len(todo)
        if self.cache_path is not None and done:
            self.cache_path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.cache_path, "a", encoding="utf-8") as f:
                for i in done:
                    f.write(json.dumps([i, self.cache[i]], default=float) + "\n")
        return [self.cache[i] for i in ids]


def tune_field(method="Proposed", params=None, maxiter=6, popsize=4, draws=2, T=None, seed=1,
               fmu_dir="build", client=None, out=None, progress=True, max_time=None):
    """Tune ``params`` (``{name: (low, high)}``) of the field configuration for ``method``.

    ``max_time`` [s]: a budget of wall time; the optimiser stops after the first generation
    that ends beyond it (the result says ``"stopped": "time budget"``), then the holdout runs.
    The runs are kept in ``<out>/runs_<method>.jsonl`` (see :class:`_Runner`).

    Returns the result dict of the module docstring (also written to
    ``<out>/field_tuning_<method>.json``)."""
    from scipy.optimize import differential_evolution
    from .targets import survey_speed
    params = dict(params or DEFAULT_PARAMS[method])
    for name, (lo, hi) in params.items():
        if not (0 < lo < hi and math.isfinite(hi)):
            raise ValueError(f"--param {name}: bounds ({lo!r}, {hi!r}) must satisfy 0 < low < high")
    names = list(params)
    out = Path(out or DEFAULT_OUT)
    runner = _Runner(fmu_dir, client, T, out / f"runs_{method}.jsonl")
    tune_pts = tuning_set(draws)
    log = []

    def evaluate(population):
        population = [np.asarray(x, float) for x in population]
        specs = [_spec(p, d, candidate_controller(method, names, x))
                 for x in population for p, d in tune_pts]
        rows = runner.rows(specs)
        n = len(tune_pts)
        js = [field_objective(rows[k * n:(k + 1) * n]) for k in range(len(population))]
        for x, j in zip(population, js):
            log.append({"x": [float(v) for v in x], "J": j})
        if progress:
            print(f"  field tune {method}: {len(log)} candidates, {runner.runs} runs, best J "
                  f"{min(e['J'] for e in log):.4f}", flush=True)
        return js

    t0 = time.perf_counter()
    stopped = []

    def budget(*_, **__):
        if max_time is not None and time.perf_counter() - t0 > max_time:
            stopped.append(len(log))
            return True
        return False
    res = differential_evolution(_unused, [params[n] for n in names], maxiter=maxiter,
                                 popsize=popsize, seed=seed, polish=False, tol=1e-6,
                                 updating="deferred", workers=lambda f, pop: evaluate(pop),
                                 init="sobol", callback=budget)
    start = candidate_controller(method, [], [])
    best = candidate_controller(method, names, res.x)
    U, _ = survey_speed()
    hold_pts = holdout_set(draws, U or 0.5)

    def score(ctl, pts):
        rows = runner.rows([_spec(p, d, ctl) for p, d in pts])
        return field_objective(rows), rows

    J_start, start_rows = score(start, tune_pts)
    H_start, hold_start = score(start, hold_pts)
    H_best, hold_best = score(best, hold_pts)
    last = [e["J"] for e in log[-len(res.population):]] if hasattr(res, "population") else []
    keep = ("status", "final_mae_20s", "rmse", "tv_X", "tv_M", "tv_N")

    def table(pts, rows):
        return [{**p, "draw": d, **{k: r.get(k) for k in keep}} for (p, d), r in zip(pts, rows)]
    result = {
        "method": method, "params": {n: float(v) for n, v in zip(names, res.x)},
        "bounds": {n: list(b) for n, b in params.items()},
        "controller": best, "J_tuning": float(res.fun), "J_tuning_start": J_start,
        "J_holdout": H_best, "J_holdout_start": H_start,
        "J_last_generation": {"min": min(last), "median": float(np.median(last)), "max": max(last)}
        if last else None,
        "candidates": log, "evaluations": len(log), "runs": runner.runs,
        "tuning_set": len(tune_pts), "holdout_set": len(hold_pts), "draws": draws, "T": T,
        "stopped": "time budget" if stopped else "maxiter or convergence", "max_time_s": max_time,
        "runs_reused": runner.reused,
        "fmu_guids": store_guids(list(runner.cache.values())),
        "wall_time_s": time.perf_counter() - t0,
        "holdout_best": table(hold_pts, hold_best), "holdout_start": table(hold_pts, hold_start),
        "tuning_start": table(tune_pts, start_rows),
        "optimizer": f"scipy.optimize.differential_evolution(maxiter={maxiter}, popsize={popsize}, "
                     f"seed={seed}, init='sobol', updating='deferred', polish=False)",
        "limits": REALISTIC_LIMITS["benchmark"],
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / f"field_tuning_{method}.json").write_text(json.dumps(result, indent=1, default=float),
                                                     encoding="utf-8")
    return result


def _unused(x):  # DE requires a func; the workers callable ignores it
    return 0.0


def main(argv=None):
    import argparse
    from .execute import connect
    from .tune import _parse_gain
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="Proposed", choices=list(DEFAULT_PARAMS))
    ap.add_argument("--param", action="append", default=[], metavar="NAME=LOW:HIGH")
    ap.add_argument("--maxiter", type=int, default=6)
    ap.add_argument("--popsize", type=int, default=4)
    ap.add_argument("--draws", type=int, default=2)
    ap.add_argument("--T", type=float, default=None)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--max-time", type=float, default=None, metavar="SECONDS",
                    help="stop the optimiser after the first generation past this wall time")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--fmus", default="build")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    try:
        params = dict(_parse_gain(p) for p in args.param) if args.param else None
    except ValueError as e:
        ap.error(str(e))
    kw = dict(method=args.method, params=params, maxiter=args.maxiter, popsize=args.popsize,
              draws=args.draws, T=args.T, seed=args.seed, fmu_dir=args.fmus, out=args.out,
              max_time=args.max_time)
    if args.jobs == 1:
        r = tune_field(**kw)
    else:
        with connect(args.jobs, None) as client:
            r = tune_field(**kw, client=client)
    print(f"{r['method']}: J tuning {r['J_tuning_start']:.4f} -> {r['J_tuning']:.4f} m, holdout "
          f"{r['J_holdout_start']:.4f} -> {r['J_holdout']:.4f} m; {r['evaluations']} candidates, "
          f"{r['runs']} runs in {r['wall_time_s']:.0f} s; "
          + ", ".join(f"{k} = {v:.4g}" for k, v in r["params"].items()))
    return 0


if __name__ == "__main__":      # the local dask cluster starts worker processes
    raise SystemExit(main())
