"""The analyses of the report's studies: pure functions of runs and store rows.

Each function here takes :class:`harness.cosim.master.RunResult` objects (or the store's
rows, :func:`harness.studies.store.read_store`) and returns plain numbers, dicts and
lists; none runs a simulation (:func:`harness.paper.study_report.study_sections` runs
them, through :func:`harness.studies.execute.run_tasks`), draws a figure or writes
Markdown (the renderers in :mod:`harness.paper.study_report` format what these return).
The physics is the packages': the yaw-rate terms and the steady state of (7) are
:func:`auvctl.kinematic.kinematic_law` and :func:`auvctl.kinematic.steady_offsets`, the
flow angles :func:`auvctl.kinematic.flow_angles`; the outcome and the tolerances of the
convergence criteria are :mod:`harness.metrics`'; gains, switch times and the final
window :mod:`harness.facts`'. The field targets' thresholds and rules are
:mod:`harness.studies.targets`' (:func:`field_targets` applies them criterion by criterion).
"""
import math

import numpy as np

from ..facts import CASES, METHODS, PRESETS, final_window, switch_times
from ..metrics import classify, estimation, run_metrics, window_tolerance

__all__ = ["controller_params", "r_d_terms", "sliding_rmse", "settling_time", "case2_mechanism",
           "case1_steady_state", "window_table", "observer_summary", "outcome_spread",
           "limits_summary", "field_target_runs", "field_targets", "field_configuration"]


def controller_params(spec):
    """The :class:`auvctl.params.ControllerParams` a run's controller had: its preset's
    model, its method and its parameter values over the controller's defaults."""
    from auvctl.params import ControllerParams
    return ControllerParams(**{**PRESETS[spec.preset], "method": METHODS[spec.method],
                               **spec.controller})


def _gains(p):
    return (p.k_x, p.k_y, p.k_z, p.k_theta, p.k_psi, p.o)


def _inputs(res, k):
    """The controller's measurement and reference inputs of a run at sample ``k``."""
    from auvctl.params import INPUT_NAMES, N_MEASUREMENT, N_REFERENCE
    inputs = [float(res.column(n)[k]) for n in INPUT_NAMES[:N_MEASUREMENT + N_REFERENCE]]
    return inputs[:N_MEASUREMENT], inputs[N_MEASUREMENT:]


def r_d_terms(res, k=0):
    """The three terms of the yaw-rate command of (7) at sample ``k`` [rad/s]:
    ``-k_psi sin(psi_e)``, ``psi_r_term`` and ``-v_p y_e cos(theta_r)`` (before the factor
    ``cos(theta)``), computed by the controller's own law
    (:func:`auvctl.kinematic.kinematic_law`) from the run's measurement and reference at
    that sample, with the run's controller parameters (``k_psi``, ``yaw_reference_term``)."""
    from auvctl.kinematic import kinematic_law
    from ..facts import selector
    p = controller_params(res.spec)
    measurement, reference = _inputs(res, k)
    literal = p.yaw_reference_term == selector("controller", "yaw_reference_term", "paper_literal")
    return kinematic_law(_gains(p), literal, measurement, reference, yaw_terms=True)


def sliding_rmse(t, err, window):
    """Centred sliding-window RMSE of ``err`` over ``window`` seconds (same length as ``t``)."""
    t, err = np.asarray(t), np.asarray(err, float)
    dt = t[1] - t[0]
    n = max(1, int(round(window / dt)))
    c = np.concatenate([[0.0], np.cumsum(err ** 2)])
    out = np.empty_like(err)
    for i in range(len(err)):
        lo, hi = max(0, i - n // 2), min(len(err), i + n // 2 + 1)
        out[i] = math.sqrt((c[hi] - c[lo]) / (hi - lo))
    return out


def settling_time(t, srmse, t_switch, t_end, tol):
    """Seconds after ``t_switch`` until the sliding RMSE stays <= ``tol`` until ``t_end``
    (None if it never does)."""
    seg = (t >= t_switch) & (t < t_end - 1e-9)
    ts, bad = t[seg], srmse[seg] > tol
    if not bad.any():
        return 0.0
    last = np.nonzero(bad)[0][-1]
    return None if last == len(ts) - 1 else float(ts[last + 1] - t_switch)


def _peak(res, name):
    return float(np.max(np.abs(res.column(name))))


def case2_mechanism(series):
    """The case-2 mechanism runs ``{name: RunResult}``: per run its outcome (the metrics'
    rule), where it stopped, its final-window error, the yaw-rate command at t = 0 and its
    three terms (:func:`r_d_terms`) and the peaks of ``|r_d|, |r|, |v|, |u_d|, |N|``; and,
    for the run named ``paper setting``, the start: heading error [deg], ``y_e`` [m], path
    speed ``v_p`` [m/s] (:func:`auvctl.kinematic.reference_angles`) and ``m1`` [kg].
    Returns ``{"runs": {name: {...}}, "base": {...} or None}``."""
    from auvctl.kinematic import reference_angles
    runs = {}
    for name, res in series.items():
        m = run_metrics(res)
        status, _ = classify(m)
        tr = m.get("tracking", {})
        runs[name] = {"status": status, "t_reached": m["t_reached"],
                      "final_mae_20s": tr.get("final_mae_20s"), "final_window_s": tr.get("final_window_s"),
                      "r_d0": float(res.column("r_d")[0]), "terms": r_d_terms(res),
                      **{f"max_{n}": _peak(res, n) for n in ("r_d", "r", "v", "u_d", "N")}}
    base = None
    res = series.get("paper setting")
    if res is not None:
        rates = [float(res.column(n)[0]) for n in ("xd_r", "yd_r", "zd_r", "xdd_r", "ydd_r", "zdd_r")]
        base = {"psi_e0_deg": abs(math.degrees(res.column("psi_e")[0])),
                "y_e0": float(res.column("y_e")[0]), "v_p": reference_angles(*rates)[0],
                "m1": controller_params(res.spec).m1}
    return {"runs": runs, "base": base}


def case1_steady_state(series):
    """The steady state of (7) over each run's final window (:func:`harness.facts.final_window`):
    the means of ``y_e``, ``z_e``, ``psi_e``, ``theta_e``, the offsets (7) predicts from the
    angle errors with the run's gains (:func:`auvctl.kinematic.steady_offsets`, per
    sample, then the mean), the flow angles ``beta = atan2(v, u)``, ``alpha = atan2(w, u)``
    (:func:`auvctl.kinematic.flow_angles`, means) and the mean of ``|e|``. Returns
    ``{name: {...}}`` [m, rad]."""
    from auvctl.kinematic import flow_angles, reference_angles, steady_offsets
    out = {}
    for name, res in series.items():
        t = res.time
        last = t >= t[-1] - final_window(res.spec.end_time)
        c = {n: res.column(n)[last] for n in ("y_e", "z_e", "psi_e", "theta_e", "u", "v", "w",
                                               "xd_r", "yd_r", "zd_r", "xdd_r", "ydd_r", "zdd_r")}
        gains = _gains(controller_params(res.spec))
        pred, flow = [], []
        for k in range(len(c["y_e"])):
            v_p, theta_r = reference_angles(*(float(c[n][k]) for n in
                                              ("xd_r", "yd_r", "zd_r", "xdd_r", "ydd_r", "zdd_r")))[:2]
            pred.append(steady_offsets(gains, float(c["theta_e"][k]), float(c["psi_e"][k]), v_p, theta_r))
            flow.append(flow_angles((0.0,) * 5 + tuple(float(c[n][k]) for n in ("u", "v", "w"))))
        pred, flow = np.array(pred), np.array(flow)
        e = np.linalg.norm(res.columns(("x", "y", "z"))[last] - res.columns(("x_r", "y_r", "z_r"))[last], axis=1)
        out[name] = {"ye": float(np.mean(c["y_e"])), "ze": float(np.mean(c["z_e"])),
                     "pred_ye": float(np.mean(pred[:, 0])), "pred_ze": float(np.mean(pred[:, 1])),
                     "psi_e": float(np.mean(c["psi_e"])), "theta_e": float(np.mean(c["theta_e"])),
                     "beta": float(np.mean(flow[:, 0])), "alpha": float(np.mean(flow[:, 1])),
                     "mae": float(np.mean(e))}
    return out


_HAT = ("tau_du_hat", "tau_dq_hat", "tau_dr_hat")
_TRUE = ("tau_du", "tau_dq", "tau_dr")


def window_table(series, window=1.0):
    """Sliding-window settling times and steady RMSE after each switch, for the runs of one
    case ``{name: RunResult}``: ``(tol, curves, [(name, t_switch, times, steady)])``.

    The tolerance per channel is :func:`harness.metrics.window_tolerance` of the jumps of
    the true disturbance at the case's switches (those of the longest run); a segment
    (switch to the next switch, or to the case's end) a run did not complete is left out;
    ``steady`` is the RMSE from the switch + 5 s to the segment's end."""
    ref = max(series.values(), key=lambda r: len(r.time))
    case = ref.spec.case
    switches = switch_times(case)
    est = estimation(ref.time, ref.columns(_HAT), ref.columns(_TRUE), switches, float(ref.time[-1]) + ref.spec.h)
    jumps = {}
    for c in est["convergence"]:
        if c["t_switch"] in switches:
            jumps.setdefault(c["channel"], []).append(c["jump"])
    if not jumps:
        return None, {}, []
    from ..facts import CHANNELS
    tol = [window_tolerance(jumps.get(ch, [0.0])) for ch in CHANNELS]
    bounds = (*switches, CASES[case].T)
    curves, table = {}, []
    for name, res in series.items():
        err = res.columns(_HAT) - res.columns(_TRUE)
        s = np.column_stack([sliding_rmse(res.time, err[:, i], window) for i in range(3)])
        curves[name] = (res.time, s)
        for ts, te in zip(bounds, bounds[1:]):
            if te > res.time[-1] + res.spec.h + 1e-9:
                continue          # the run did not complete the segment: nothing to compare
            inseg = (res.time >= ts) & (res.time < te - 1e-9)
            ss = np.column_stack([sliding_rmse(res.time[inseg], err[inseg, i], window) for i in range(3)])
            times = [settling_time(res.time[inseg], ss[:, i], ts, te, tol[i]) for i in range(3)]
            seg = (res.time >= ts + 5) & (res.time < te)
            steady = [float(np.sqrt(np.mean(err[seg, i] ** 2))) for i in range(3)]
            table.append((name, ts, times, steady))
    return tol, curves, table


def _spread(values):
    if not values:
        return None
    return {"median": float(np.median(values)), "p95": float(np.percentile(values, 95)),
            "min": min(values), "max": max(values)}


def outcome_spread(rows, methods, cases=tuple(CASES)):
    """Outcome counts and the spread of ``rmse`` and ``final_mae_20s`` over the finished
    runs (``ok`` or ``lost``) of store ``rows``, per ``(case, method)`` in the order of
    ``cases`` and ``methods`` (groups without rows left out): ``{(case, method): {"runs",
    "ok", "lost", "diverged" (with ``failed``), "rmse", "final_mae_20s"}}``, each spread
    ``{median, p95, min, max}`` or None."""
    out = {}
    for case in cases:
        for method in methods:
            sub = [r for r in rows if r["case"] == case and r["method"] == method]
            if not sub:
                continue
            good = [r for r in sub if r["status"] in ("ok", "lost")]
            out[(case, method)] = {
                "runs": len(sub), "ok": sum(r["status"] == "ok" for r in sub),
                "lost": sum(r["status"] == "lost" for r in sub),
                "diverged": sum(r["status"] in ("diverged", "failed") for r in sub),
                "rmse": _spread([r["rmse"] for r in good]),
                "final_mae_20s": _spread([r["final_mae_20s"] for r in good])}
    return out


def observer_summary(table, sto, eso, explicit):
    """The observers' figures of a :func:`window_table` ``table`` whose runs are named
    ``sto`` (the implicit STO), ``eso`` and ``explicit`` (the explicit STO): the STO's
    longest settling time (None if a channel/switch pair did not settle) and how many did
    not, the ESO's median settling time and how many did not, and each run's mean steady
    surge RMSE over its switches (None without a row) [s, N]."""
    by, st = {}, {}
    for name, _, times, steady in table:
        by.setdefault(name, []).extend(times)
        st.setdefault(name, []).append(steady)
    s_times = by.get(sto, [])
    e_times = [x for x in by.get(eso, []) if x is not None]

    def steady_u(name):
        return float(np.mean([s[0] for s in st[name]])) if name in st else None
    return {"sto_settle": max(s_times) if s_times and None not in s_times else None,
            "sto_unsettled": sum(x is None for x in s_times),
            "eso_median": float(np.median(e_times)) if e_times else None,
            "eso_unsettled": sum(x is None for x in by.get(eso, [])),
            "sto_steady_u": steady_u(sto), "eso_steady_u": steady_u(eso),
            "explicit_steady_u": steady_u(explicit)}


def limits_summary(rows, unlimited, limits, methods):
    """The runs under actuator ``limits`` (store ``rows``) against the unlimited paper runs
    (``unlimited``: ``{"case1_<method>": metrics}``): how many runs, how many diverged (or
    failed), how many are ``ok``, and the range of the peak ``|X|`` [N] the unlimited
    case-1 runs of ``methods`` that finished commanded."""
    peaks = [unlimited[f"case1_{m}"]["control"]["max_abs_X"] for m in methods
             if f"case1_{m}" in unlimited and unlimited[f"case1_{m}"].get("status") == "ok"
             and "control" in unlimited[f"case1_{m}"]]
    return {"limits": limits, "n": len(rows),
            "diverged": sum(r["status"] in ("diverged", "failed") for r in rows),
            "ok": sum(r["status"] == "ok" for r in rows),
            "peak_X_lo": min(peaks) if peaks else None, "peak_X_hi": max(peaks) if peaks else None}


def field_target_runs(rows):
    """The rows of the field targets (``studies/field_targets.json``, written by
    :mod:`harness.studies.targets`) with what the verdicts read from them: per row (in the
    file's order) its ``target``, ``level``, ``case``, ``scheme``, ``status``, final-window
    error ``final_mae`` [m], the share ``sat_N`` of the time the yaw moment sits at its
    limit, the total-variation ratios ``tv_ratio`` ``{X, M, N: TV / TV of the same case and
    stepping order without noise}`` (noise rows only; None without a noise-free row), the
    worst ``line_error`` [m] of a survey (None without lines) and the controller's log lines
    ``messages``. The reference runs without noise (target ``noise_free``) are rows too."""
    free = {(r["case"], r["scheme"]): r for r in rows if r["target"] == "noise_free"}
    out = []
    for r in rows:
        ratio = None
        if r["target"] == "noise":
            f = free.get((r["case"], r["scheme"]))
            if f and f.get("tv_X") and r.get("tv_X") is not None:
                ratio = {n: r[f"tv_{n}"] / f[f"tv_{n}"] for n in "XMN"}
        lines = r.get("line_errors")
        out.append({"target": r["target"], "level": r["level"], "case": r["case"],
                    "scheme": r["scheme"], "status": r["status"], "final_mae": r.get("final_mae"),
                    "rmse": r.get("rmse"), "sat_N": r.get("sat_N"), "tv_ratio": ratio,
                    "line_error": max(lines.values()) if lines else None, "lines": lines,
                    "messages": list(r.get("messages", [])), "t_reached": r.get("t_reached"),
                    "reason": r.get("reason", "")})
    return out


def _criterion(name, values, threshold, strict=False):
    """The worst of ``values`` ``[(value or None, run)]`` against ``threshold`` (``<=``, or
    ``<`` if ``strict``): a missing value fails and is the worst."""
    missing = [run for v, run in values if v is None]
    have = [(v, run) for v, run in values if v is not None]
    if missing:
        worst, at = None, missing[0]
    elif have:
        worst, at = max(have, key=lambda x: x[0])
    else:
        return None
    ok = worst is not None and (worst < threshold if strict else worst <= threshold)
    return {"criterion": name, "worst": worst, "threshold": threshold, "strict": strict,
            "pass": ok, "at": (at["case"], at["level"]),
            "excess": None if ok or worst is None else worst - threshold,
            "ratio": None if worst is None or not threshold else worst / threshold}


def _count(name, bad, n):
    """A criterion that counts runs: passes when none of the ``n`` runs is ``bad``."""
    return {"criterion": name, "worst": len(bad), "threshold": 0, "of": n, "pass": not bad,
            "at": (bad[0]["case"], bad[0]["level"]) if bad else None, "runs": bad,
            "excess": len(bad) or None, "ratio": None}


def field_targets(rows, feasible=None):
    """The verdict of each field target per stepping order, criterion by criterion.

    ``rows`` are the rows of ``studies/field_targets.json``; ``feasible`` maps a helix's
    level to whether its steady need fits the limits (:func:`harness.studies.extensions.feasibility`;
    a level not in it counts as feasible). The rules are those of
    :func:`harness.studies.targets.verdicts`, split into criteria, each with its worst run:

    * ``outcome``: every run finished ``ok`` (a survey with line errors: did not fail);
    * ``error``: the final-window error [m] at most the target's threshold
      (:data:`harness.studies.targets.TARGETS`); for the survey the worst line error;
    * ``noise`` also ``sat_N`` (share of the time the yaw moment is at its limit, below
      :data:`~harness.studies.targets.SAT_SHARE`) and ``tv_ratio`` (the largest TV ratio
      over X, M, N, at most :data:`~harness.studies.targets.TV_RATIO`);
    * ``helix``: the infeasible levels need a controller log line that names the capped
      rate (``log``) instead of the error; the feasible ones the above.

    Returns ``{target: {"asks", "threshold", "by_scheme": {scheme: {"pass", "runs",
    "criteria": [...], "headline"}}, "master_dependent"}}`` in the order of ``TARGETS``,
    targets without rows left out. A criterion is ``{"criterion", "worst", "threshold",
    "pass", "at": (case, level), "excess" (worst - threshold for a miss), "ratio" (worst /
    threshold)}`` (a count of runs: ``worst`` the number of bad runs of ``of``, ``runs``
    them); ``headline`` is the criterion a reader needs first: a failed one without a value,
    else the failed one furthest over its threshold, else a failed count, else the error."""
    from ..studies.targets import SAT_SHARE, SCHEMES, TARGETS, TV_RATIO
    feasible = feasible or {}
    runs = field_target_runs(rows)
    out = {}
    for t, (thr, asks) in TARGETS.items():
        by = {}
        for scheme in SCHEMES:
            mine = [r for r in runs if r["target"] == t and r["scheme"] == scheme]
            if not mine:
                continue
            if t == "helix":
                tracked = [r for r in mine if feasible.get(r["level"], True)]
                capped = [r for r in mine if not feasible.get(r["level"], True)]
            else:
                tracked, capped = mine, []
            survey = [r for r in tracked if t == "survey" and r["lines"]]
            bad = [r for r in tracked if (r["status"] == "failed" if r in survey else r["status"] != "ok")]
            crit = [_count("outcome", bad, len(tracked))] if tracked else []
            err = _criterion("error", [(r["line_error"] if r in survey else r["final_mae"], r)
                                       for r in tracked], thr)
            crit += [err] if err else []
            if t == "noise":
                crit.append(_criterion("sat_N", [(r["sat_N"], r) for r in tracked], SAT_SHARE,
                                       strict=True))
                crit.append(_criterion("tv_ratio", [(max(r["tv_ratio"].values()) if r["tv_ratio"]
                                                     else None, r) for r in tracked], TV_RATIO))
            if capped:
                silent = [r for r in capped if not any("rate" in m for m in r["messages"])]
                crit.append(_count("log", silent, len(capped)))
            failed = sorted((c for c in crit if not c["pass"]), key=lambda c: (
                0 if c["worst"] is None else 1 if c["ratio"] is not None else 2, -(c["ratio"] or 0.0)))
            headline = failed[0] if failed else (err or crit[0])
            by[scheme] = {"pass": not failed, "runs": len(mine), "criteria": crit,
                          "headline": headline}
        if by:
            out[t] = {"asks": asks, "threshold": thr, "by_scheme": by,
                      "master_dependent": len({v["pass"] for v in by.values()}) > 1}
    return out


def field_configuration(field, measured=None):
    """The field configuration against the paper's law: ``(rows, differences)``.

    ``rows``: per parameter of ``field`` (``{name: value}``, :data:`auvctl.field.FIELD`) in
    the order of the controller's parameter table (:func:`auvctl.field.field_rows`):
    ``{"name", "paper" (its start value), "field", "unit", "description", "item"}``, ``item``
    the selector item's name for a selector (None otherwise). ``differences``: the
    parameters where ``measured`` (the configuration a result was made with, e.g. the
    ``controller`` of ``studies/field_targets.json``) differs from ``field``, ``{name:
    (field value or None, measured value or None)}``; empty when they agree or ``measured``
    is None."""
    from auvctl.field import field_rows
    from ..facts import SELECTORS
    items = {name: {v: k for k, v in table.items()} for name, table in SELECTORS["controller"].items()}
    rows = [{"name": name, "paper": start, "field": value, "unit": unit, "description": desc,
             "item": items[name].get(int(value)) if name in items else None}
            for name, start, value, unit, desc in field_rows(field)]
    diff = {}
    if measured is not None:
        for name in sorted(set(field) | set(measured)):
            a, b = field.get(name), measured.get(name)
            if a is None or b is None or float(a) != float(b):
                diff[name] = (a, b)
    return rows, diff
