"""The studies section of ``make paper``'s REPORT.md.

:func:`study_sections` runs the studies that explain the reproduction's main
findings, on one dask LocalCluster, stores them under ``results/studies/``
(Parquet, keyed by run id: a second ``make paper`` reuses them), draws their
figures into ``results/figures/studies/`` and returns the Markdown:

1. the mechanism of the case-2 divergence (runs that isolate it, time series
   of the commanded ``r_d`` and ``u_d``, maps of the converging region over the
   dynamic gains and over ``o``);
2. the origin of the case-1 residual (plant sway/heave damping, the steady
   state of (7));
3. every method under actuator limits near real authority;
4. the tuned comparison (gains from ``studies/tuned_gains.json``, written by
   ``python -m harness tune``) against the paper's gains, both cases, both
   presets, and a Monte Carlo robustness check of the tuned gains (a small one
   here; ``studies/robustness_mc.toml`` is the full one, summarised when its
   store exists);
5. the STO/ESO convergence claim of case 1 judged with a sliding-window RMSE.

Every number in the text comes from these runs.
"""
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from .cases import CASES, METHODS, PRESETS
from .execute import connect, run_study
from .master import RunSpec
from .store import read_store
from .study import load_study, parse_study
from .tune import LIMITS, LIMIT_SOURCES, REALISTIC_LIMITS, W_TV, objective

__all__ = ["study_sections", "sliding_rmse", "settling_time", "r_d_terms"]

STUDIES = Path(__file__).resolve().parents[1] / "studies"
ORDER = ("Proposed", "NTSMC", "BDSC_ESO", "BSMC")


def _f(x, nd=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.{nd}g}"


# -- analysis helpers ------------------------------------------------------------------
def r_d_terms(res, k=0):
    """The three terms of the yaw-rate command of (7) at sample ``k`` [rad/s]:
    ``-k_psi sin(psi_e)``, ``psi_r_term`` and ``-v_p y_e cos(theta_r)`` (before the factor
    ``cos(theta)``), computed by the controller's own law
    (:func:`auvctl.kinematic.kinematic_law`) from the run's measurement and reference at
    that sample, with the run's controller parameters (``k_psi``, ``yaw_reference_term``)."""
    from auvctl.controller import PAPER_LITERAL
    from auvctl.kinematic import kinematic_law
    from auvctl.params import INPUT_NAMES, ControllerParams
    spec = res.spec
    p = ControllerParams(**{**PRESETS[spec.preset], "method": METHODS[spec.method],
                            **spec.controller})
    inputs = [float(res.column(n)[k]) for n in INPUT_NAMES]
    return kinematic_law((p.k_x, p.k_y, p.k_z, p.k_theta, p.k_psi, p.o),
                         p.yaw_reference_term == PAPER_LITERAL, inputs[:10], inputs[10:],
                         yaw_terms=True)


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


# -- running ---------------------------------------------------------------------------
def _series(client, fmu_dir, specs):
    """``{name: RunResult}`` of ``{name: RunSpec}``, run on the client's workers."""
    from .studies import simulate
    fdir = str(Path(fmu_dir).resolve())
    futs = {n: client.submit(simulate, s, fdir, None, True, pure=False) for n, s in specs.items()}
    return {n: f.result()[1] for n, f in futs.items()}


def _say(progress, text):
    """One progress line on stderr (``make paper`` shows what it is doing)."""
    if progress:
        print(text, file=sys.stderr, flush=True)


def _study(doc_or_path, sdir, fmu_dir, client, T=None, name=None, quick_grid=None, samples=None,
           progress=False):
    if isinstance(doc_or_path, (str, Path)):
        from .study import tomllib
        with open(doc_or_path, "rb") as f:
            doc = tomllib.load(f)
    else:
        doc = dict(doc_or_path)
    if name:
        doc["name"] = name
    if T is not None:
        doc["T"] = T
    if quick_grid:
        doc["grid"] = {k: v[::2] for k, v in doc.get("grid", {}).items()}
    if samples is not None and "monte_carlo" in doc:
        doc["monte_carlo"] = {**doc["monte_carlo"], "samples": samples}
    study = parse_study(doc, fmu_dir)
    _say(progress, f"studies: {study.name}")
    summary = run_study(study, sdir / study.name, fmu_dir, client=client, progress=progress)
    rows = read_store(sdir / study.name / "store").to_pylist()
    from .study import plan_runs
    wanted = {r.run_id for r in plan_runs(study, fmu_dir)}
    return study, [r for r in rows if r["run_id"] in wanted], summary


def _tuned():
    p = STUDIES / "tuned_gains.json"
    return json.loads(p.read_text()) if p.exists() else {}


def _fixed_for(tuned, preset, limits):
    fixed = dict(limits)
    for method, by in tuned.items():
        t = by.get(preset) or by.get("benchmark")
        if t:
            fixed.update(t["parameters"])
    return fixed


# -- figures ---------------------------------------------------------------------------
def _plot_case2(series, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    for name, res in series.items():
        t = res.time
        sel = t <= 70.0
        axes[0].plot(t[sel], np.clip(res.column("r_d")[sel], -4, 4), lw=0.8, label=name)
        axes[1].plot(t[sel], res.column("u_d")[sel], lw=0.8)
        axes[2].plot(t[sel], res.column("v")[sel], lw=0.8)
        axes[3].plot(t[sel], np.degrees(res.column("theta")[sel]), lw=0.8)
    for ax, lab in zip(axes, ("commanded yaw rate r_d [rad/s]\n(clipped to +-4)", "commanded surge u_d [m/s]",
                              "sway velocity v [m/s]", "pitch theta [deg]")):
        ax.set_ylabel(lab, fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=2, fontsize=7)
    fig.suptitle("Case 2, Proposed: the runs that isolate the divergence (first 70 s)", fontsize=10)
    fig.tight_layout(rect=(0, 0.08, 1, 0.97))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _plot_srmse(curves, path, tol):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for name, (t, s) in curves.items():
        for i, ax in enumerate(axes):
            ax.plot(t, s[:, i], lw=0.9, label=name)
    for i, (ax, ch) in enumerate(zip(axes, ("u [N]", "q [N.m]", "r [N.m]"))):
        ax.set_ylabel(f"window RMSE {ch}", fontsize=8)
        ax.set_yscale("log")
        for ts in (50.0, 100.0):
            ax.axvline(ts, color="k", lw=0.5, ls=":")
        ax.axhline(tol[i], color="grey", lw=0.6, ls="--")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Case 1: sliding-window (1 s) RMSE of the disturbance estimate; dashed: tolerance",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# -- the sections ----------------------------------------------------------------------
def _status_cell(r):
    if r["status"] == "diverged":
        return f"diverged at {_f(r.get('t_reached'), 4)} s"
    if r["status"] == "lost":
        return f"lost (final {r.get('final_window_s') or 20:g} s MAE {_f(r.get('final_mae_20s'))} m)"
    if r["status"] == "failed":
        return "failed: " + r.get("reason", "")[:80]
    return "converged"


def _case2_section(series, fig, maps):
    md = ["### Why case 2 diverges", ""]
    md += ["Runs of Proposed in case 2 that each change one thing (time series in "
           "`figures/studies/case2_mechanism.png`). r_d(0) is the yaw-rate command of (7) at "
           "t = 0, split into its three terms -k_psi sin(psi_e) + psi_r' - v_p y_e cos(theta_r).", "",
           "| run | outcome | r_d(0) [rad/s] = terms | max abs(r_d) [rad/s] | max abs(r) [rad/s] | "
           "max abs(v) [m/s] | max abs(u_d) [m/s] | max abs(N) [N.m] |", "|---|---|---|---|---|---|---|---|"]
    for name, res in series.items():
        from .metrics import run_metrics
        from .metrics import classify
        m = run_metrics(res)
        status, _ = classify(m)
        cell = _status_cell({"status": status, "t_reached": m["t_reached"],
                             "final_mae_20s": m.get("tracking", {}).get("final_mae_20s"),
                             "final_window_s": m.get("tracking", {}).get("final_window_s")})
        terms = r_d_terms(res)
        md.append(f"| {name} | {cell} | {_f(res.column('r_d')[0])} = {_f(terms[0])} + {_f(terms[1])} "
                  f"+ {_f(terms[2])} | {_f(np.max(np.abs(res.column('r_d'))))} | "
                  f"{_f(np.max(np.abs(res.column('r'))))} | {_f(np.max(np.abs(res.column('v'))))} | "
                  f"{_f(np.max(np.abs(res.column('u_d'))))} | {_f(np.max(np.abs(res.column('N'))))} |")
    outcome = {}
    for name, res in series.items():
        from .metrics import outcome as run_outcome, run_metrics
        outcome[name] = run_outcome(run_metrics(res))
    base = series.get("paper setting")
    if base is not None:
        terms = r_d_terms(base)
        m1 = base.spec.controller.get("m1", PRESETS[base.spec.preset]["m1"])
        conv = [n for n, o in outcome.items() if o == "ok"]
        notconv = [n for n, o in outcome.items() if o != "ok"]
        md += ["", f"Mechanism. At t = 0 the vehicle heads {_f(abs(math.degrees(base.column('psi_e')[0])), 3)} deg "
               f"off the path tangent with y_e = {_f(base.column('y_e')[0])} m. The term -v_p y_e cos(theta_r) "
               f"of (7), a lateral-error gain of v_p = 2 rad/s per metre with no bound, asks for "
               f"{_f(terms[2])} rad/s, against {_f(terms[0])} rad/s from the heading term: the command "
               f"r_d(0) = {_f(base.column('r_d')[0])} rad/s"
               + (" turns the vehicle the long way round. " if terms[0] * terms[2] < 0
                  and abs(terms[2]) > abs(terms[0]) else ". ") + "The "
               f"unsaturated dynamic level delivers it (peak abs(r) = {_f(np.max(np.abs(base.column('r'))))} "
               f"rad/s, abs(N) up to {_f(np.max(np.abs(base.column('N'))))} N.m), and the Coriolis term "
               f"m1 u r (m1 = {m1:g} kg) of the sway equation (2) turns the spin into sway velocity "
               f"(peak abs(v) = {_f(np.max(np.abs(base.column('v'))))} m/s), which (7) neglects (it is "
               "derived with v = w = 0 in the error dynamics) and which feeds y_e, hence r_d, again. "
               "Whether this loop dies out or ends at the pitch singularity depends on details, which "
               "is why case 2 is knife-edge. Converged: " + (", ".join(conv) or "none") +
               ". Not converged: " + (", ".join(notconv) or "none") + "."
               + (" The undisturbed run fails too: the disturbance (47) is not the cause."
                  if outcome.get("no disturbance (plant.scenario = 0)", "ok") != "ok" else ""), ""]
    md += [""]
    for study, rows in maps:
        n_ok = sum(r["status"] == "ok" for r in rows)
        by = {}
        for r in rows:
            by.setdefault(r["method"], []).append(r)
        per = "; ".join(f"{m}: {sum(r['status'] == 'ok' for r in rs)} of {len(rs)} converged, "
                        f"{sum(r['status'] == 'diverged' for r in rs)} diverged, "
                        f"{sum(r['status'] == 'lost' for r in rs)} lost" for m, rs in sorted(by.items()))
        md.append(f"- `{study.name}` ({len(rows)} runs, figure `figures/studies/{study.name}_map.png`): "
                  f"{per}. {study.description.strip()}")
        for method, rs in sorted(by.items()):
            ok = sorted((tuple(sorted(json.loads(r["values"]).items())) for r in rs if r["status"] == "ok"))
            if ok:
                md[-1] += f" {method} converged at: " + ", ".join(
                    "(" + ", ".join(f"{_key_of(k, method)}={v:g}" for k, v in o) + ")"
                    for o in ok) + "."
    md += [""]
    return md


def _key_of(key, method):
    """The name of a (possibly tied) grid key as ``method`` sees it: its own part of
    ``Proposed_k1_u+...+NTSMC_k1_u`` without the method prefix (``k1_u``)."""
    parts = key.split("+")
    mine = [p for p in parts if p.startswith(method + "_")]
    return (mine[0] if mine else parts[0]).replace(method + "_", "")


def _case1_section(rows, series):
    md = ["### Where the case-1 residual comes from", ""]
    ds = sorted({json.loads(r["values"])["plant.d2+plant.d3"] for r in rows})
    md += ["Final 20 s MAE of abs(e) [m] against the plant's sway and heave damping d2 = d3 "
           "(`studies/case1_residual.toml`; the controller keeps its model d2 = d3 = 100):", "",
           "| method | " + " | ".join(f"d = {d:g}" for d in ds) + " |", "|---" * (len(ds) + 1) + "|"]
    for method in ORDER:
        sub = {json.loads(r["values"])["plant.d2+plant.d3"]: r for r in rows if r["method"] == method}
        if sub:
            md.append(f"| {method} | " + " | ".join(
                _f(sub[d].get("final_mae_20s"), 3) if sub[d]["status"] != "diverged" else "div."
                for d in ds) + " |")
    md += ["", "Steady state of (7) over the last 20 s (means). In steady tracking r = r_d and "
           "psi' = psi_r', so the yaw line of (7) leaves y_e = -k_psi sin(psi_e) / (v_p cos(theta_r)); "
           "likewise q = q_d and theta' = theta_r' leave z_e = k_theta sin(theta_e) / (v_p cos(psi_e) - "
           "k_z sign(sin theta_e) / (o + abs(sin theta_e))). An underactuated vehicle that moves along "
           "the path with sway and heave velocities v, w must point its body off the path tangent by "
           "the sideslip and attack angles, psi_e = -atan(v/u) and theta_e = atan(w/u); (7) reads "
           "that offset as an error and balances it with a position error:", "",
           "| run | y_e [m] | predicted y_e [m] | psi_e [rad] | -atan(v/u) [rad] | z_e [m] | "
           "predicted z_e [m] | theta_e [rad] | atan(w/u) [rad] | final 20 s MAE [m] |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    first = None
    for name, res in series.items():
        t = res.time
        last = t >= t[-1] - 20.0
        c = {n: res.column(n)[last] for n in ("y_e", "z_e", "psi_e", "theta_e", "u", "v", "w",
                                               "xd_r", "yd_r", "zd_r")}
        h = np.hypot(c["xd_r"], c["yd_r"])
        v_p = np.sqrt(h ** 2 + c["zd_r"] ** 2)
        ct_r = np.cos(np.arctan2(c["zd_r"], h))
        g = {"k_psi": 3.0, "k_theta": 5.0, "k_z": 0.45, "o": 1.0, **res.spec.controller}
        st = np.sin(c["theta_e"])
        pred_y = np.mean(-g["k_psi"] * np.sin(c["psi_e"]) / (v_p * ct_r))
        pred_z = np.mean(g["k_theta"] * st / (v_p * np.cos(c["psi_e"])
                                              - g["k_z"] * np.sign(st) / (g["o"] + np.abs(st))))
        e = np.linalg.norm(res.columns(("x", "y", "z"))[last] - res.columns(("x_r", "y_r", "z_r"))[last], axis=1)
        row = dict(ye=np.mean(c["y_e"]), ze=np.mean(c["z_e"]), mae=np.mean(e),
                   beta=np.mean(np.arctan2(c["v"], c["u"])), alpha=np.mean(np.arctan2(c["w"], c["u"])))
        first = first or row
        md.append(f"| {name} | {_f(row['ye'])} | {_f(pred_y)} | {_f(np.mean(c['psi_e']))} | "
                  f"{_f(-row['beta'])} | {_f(row['ze'])} | {_f(pred_z)} | "
                  f"{_f(np.mean(c['theta_e']))} | {_f(row['alpha'])} | {_f(row['mae'])} |")
    if first:
        md += ["", f"With the paper's gains the lateral and vertical offsets y_e = {_f(first['ye'])} m and "
               f"z_e = {_f(first['ze'])} m make abs(e) = {_f(math.hypot(first['ye'], first['ze']))} m "
               f"(the run's final 20 s MAE is {_f(first['mae'])} m): the residual is the steady state "
               "of (7) for a vehicle that crabs (sideslip atan(v/u) = "
               f"{_f(first['beta'])} rad, attack atan(w/u) = {_f(first['alpha'])} rad), not a "
               "dynamic-level or observer error, which is why every method shows it and k_x cannot "
               "change it. It scales with k_psi and k_theta and falls like 1/d with the plant's "
               "sway and heave damping (smaller v, w). Through parameters it can only be traded "
               "(smaller k_psi, k_theta); what removes it is a kinematic law that aims the velocity "
               "vector instead of the body axis (psi_e + atan(v/u) and theta_e - atan(w/u) in (7), "
               "sideslip-compensated guidance), a change to the controller FMU that this study does "
               "not make.", ""]
    md += [""]
    return md


def _limits_section(studies, main):
    md = ["### Every method under actuator limits near real authority", ""]
    for preset, (study, rows) in studies.items():
        lim = REALISTIC_LIMITS[preset]
        md += [f"**{preset}**: X_max = {lim['X_max']:g} N, M_max = N_max = {lim['M_max']:g} N.m "
               f"({LIMIT_SOURCES[preset]}).", "",
               "| case | method | outcome with limits | RMSE [m] | unlimited: outcome, peak abs(X) [N], "
               "abs(M), abs(N) [N.m] |", "|---|---|---|---|---|"]
        for r in sorted(rows, key=lambda r: (r["case"], ORDER.index(r["method"]))):
            u = (main.get(preset) or {}).get(f"case{r['case']}_{r['method']}", {})
            uc = u.get("control", {})
            ustat = u.get("status", "n/a")
            md.append(f"| {r['case']} | {r['method']} | {_status_cell(r)} | {_f(r.get('rmse'))} | "
                      f"{ustat}, {_f(uc.get('max_abs_X'))}, {_f(uc.get('max_abs_M'))}, "
                      f"{_f(uc.get('max_abs_N'))} |")
        md += [""]
    return md


def _comparison_section(rows_by, tuned):
    md = ["### A fair comparison: every method tuned with one objective under the same limits", ""]
    if not tuned:
        md += ["`studies/tuned_gains.json` is missing: run `python -m harness tune --method M` per "
               "method (see the README) to fill this section.", ""]
        return md
    any_t = next(iter(next(iter(tuned.values())).values()))
    optimizers = sorted({(preset, t["optimizer"]) for by_preset in tuned.values()
                         for preset, t in by_preset.items()})
    opt_text = "; ".join(f"{o} ({preset})" for preset, o in optimizers)
    md += [f"Objective (`harness/tune.py`): {any_t['objective']}, w_tv = {W_TV:g} m.s; optimiser "
           f"{opt_text}; the same settings for every method of a preset (population per tuned gain); both cases, T = 150 s. "
           "Tuned gains (`studies/tuned_gains.json`, "
           "produced by `python -m harness tune` and not re-tuned by `make paper`):", "",
           "| method | preset tuned on | tuned gains | J tuned [m] | J paper's gains [m] | candidates "
           "(generations) |", "|---|---|---|---|---|---|"]
    for method in ORDER:
        for preset, t in sorted(tuned.get(method, {}).items()):
            md.append(f"| {method} | {preset} | " + ", ".join(f"{k} = {v:.4g}" for k, v in t["gains"].items())
                      + f" | {_f(t['J'], 4)} | {_f(t['J_paper'], 4)} | {t['evaluations']} "
                      f"({t['generations'] + 1}) |")
    md += ["", "Evaluated here, under the comparison limits (benchmark X_max = "
           f"{LIMITS['benchmark']['X_max']:g} N, M_max = N_max = {LIMITS['benchmark']['M_max']:g} N.m; "
           f"remus100 {LIMITS['remus100']['X_max']:g} N, {LIMITS['remus100']['M_max']:g} N.m; a preset "
           "without its own tuning uses the benchmark-tuned gains). Cells: RMSE of abs(e) [m] or the "
           "outcome, and the objective J:", "",
           "| preset | method | case 1 paper's gains | case 1 tuned | case 2 paper's gains | case 2 tuned | "
           "J paper's | J tuned |", "|---|---|---|---|---|---|---|---|"]
    for preset in PRESETS:
        for method in ORDER:
            cells, js = [], []
            for gains in ("paper", "tuned"):
                rs = [r for r in rows_by.get((preset, gains), []) if r["method"] == method]
                js.append(objective(sorted(rs, key=lambda r: r["case"]), LIMITS[preset]) if len(rs) == 2
                          else None)
            for case in (1, 2):
                for gains in ("paper", "tuned"):
                    r = next((r for r in rows_by.get((preset, gains), [])
                              if r["method"] == method and r["case"] == case), None)
                    cells.append("n/a" if r is None else (_f(r.get("rmse"), 4) if r["status"] == "ok"
                                                          else _status_cell(r)))
            md.append(f"| {preset} | {method} | " + " | ".join(cells) + f" | {_f(js[0], 4)} | {_f(js[1], 4)} |")
    md += [""]
    return md


def _mc_summary(rows, title):
    md = [title, "", "| case | method | runs | converged | lost | diverged | RMSE median [m] | "
          "RMSE 95th pct [m] | final 20 s MAE median [m] | 95th pct [m] |", "|---" * 10 + "|"]
    for case in (1, 2):
        for method in ORDER:
            sub = [r for r in rows if r["case"] == case and r["method"] == method]
            if not sub:
                continue
            good = [r for r in sub if r["status"] in ("ok", "lost")]
            rm = [r["rmse"] for r in good]
            fm = [r["final_mae_20s"] for r in good]
            pct = (lambda a, q: float(np.percentile(a, q)) if a else None)
            md.append(f"| {case} | {method} | {len(sub)} | {sum(r['status'] == 'ok' for r in sub)} | "
                      f"{sum(r['status'] == 'lost' for r in sub)} | "
                      f"{sum(r['status'] in ('diverged', 'failed') for r in sub)} | {_f(pct(rm, 50), 4)} | "
                      f"{_f(pct(rm, 95), 4)} | {_f(pct(fm, 50), 4)} | {_f(pct(fm, 95), 4)} |")
    return md + [""]


def _sto_section(series, fig):
    md = ["### The STO/ESO convergence claim, case 1, with a criterion for a time-varying disturbance", ""]
    window = 1.0
    curves, table = {}, []
    ref = next(iter(series.values()))
    true = ref.columns(("tau_du", "tau_dq", "tau_dr"))
    t = ref.time
    jumps = []
    for ts in (50.0, 100.0):
        k = np.searchsorted(t, ts)
        if k + 1 < len(t):
            jumps.append(np.abs(true[k + 1] - true[k - 1]))
    if not jumps:
        return md + [f"(The runs end at {t[-1] + ref.spec.h:g} s, before the first switch at 50 s.)", ""]
    tol = [max(0.5, 0.1 * max(j[i] for j in jumps)) for i in range(3)]
    for name, res in series.items():
        err = res.columns(("tau_du_hat", "tau_dq_hat", "tau_dr_hat")) - res.columns(("tau_du", "tau_dq", "tau_dr"))
        s = np.column_stack([sliding_rmse(res.time, err[:, i], window) for i in range(3)])
        curves[name] = (res.time, s)
        for ts, te in ((50.0, 100.0), (100.0, 150.0)):
            if ts >= res.time[-1]:
                continue
            # the window stays inside the segment [ts, te): no samples of the next segment
            inseg = (res.time >= ts) & (res.time < te - 1e-9)
            ss = np.column_stack([sliding_rmse(res.time[inseg], err[inseg, i], window) for i in range(3)])
            times = [settling_time(res.time[inseg], ss[:, i], ts, te, tol[i]) for i in range(3)]
            seg = (res.time >= ts + 5) & (res.time < te)
            steady = [float(np.sqrt(np.mean(err[seg, i] ** 2))) for i in range(3)]
            table.append((name, ts, times, steady))
    _plot_srmse(curves, fig / "sto_eso_window_rmse_case1.png", tol)
    md += ["The paper states the claim for case 1 (Fig. 3: ESO ~3 s at the switches t = 50 s and "
           "100 s, STO immediately). The pointwise criterion of SPEC 7 (error inside max(0.5, 5 % of "
           "the jump) for the rest of the segment) is strict for a disturbance that keeps varying "
           "(6 cos(0.7 t) N.m). Here: the centred 1-s sliding-window RMSE of tau_d_hat - tau_d must "
           "stay below tol = max(0.5, 10 % of the larger jump) per channel "
           f"(u {tol[0]:.3g} N, q {tol[1]:.3g} N.m, r {tol[2]:.3g} N.m) until the next switch "
           "(figure `figures/studies/sto_eso_window_rmse_case1.png`).", "",
           "| observer | switch [s] | settling u, q, r [s] | RMSE from switch + 5 s to the next, u, q, r |",
           "|---|---|---|---|"]
    for name, ts, times, steady in table:
        md.append(f"| {name} | {ts:g} | " + ", ".join("not settled" if x is None else f"{x:.2f}" for x in times)
                  + " | " + ", ".join(_f(x) for x in steady) + " |")
    by = {}
    for name, _, times, _ in table:
        by.setdefault(name, []).extend(times)
    sto = by.get("STO implicit (Proposed)", [])
    eso = by.get("ESO (BDSC_ESO)", [])
    eso_fin = sorted(x for x in eso if x is not None)
    sto_ok = bool(sto) and all(x is not None and x <= window / 2 + 0.05 for x in sto)
    eso_slow = bool(eso_fin) and float(np.median(eso_fin)) >= 1.0
    md += ["", f"Verdict: {'reproduced' if sto_ok and eso_slow else 'not reproduced'} in substance. "
           f"The implicit STO settles within {_f(max(x for x in sto if x is not None) if any(x is not None for x in sto) else None)} s "
           f"on every channel and switch ({sum(x is None for x in sto)} not settled), which is the "
           f"criterion's resolution (half the {window:g}-s window); the ESO settles after "
           f"{_f(eso_fin[0] if eso_fin else None)}-{_f(eso_fin[-1] if eso_fin else None)} s "
           f"(median {_f(float(np.median(eso_fin)) if eso_fin else None)} s; the paper reads ~3 s from its "
           f"Fig. 3) and {sum(x is None for x in eso)} of {len(eso)} channel/switch pairs never settle: its "
           "phase lag keeps the window RMSE above tolerance while the disturbance varies. "
           + (("The explicit (forward-Euler) STO chatters and settles nowhere under this criterion: "
               "the claim holds for the implicit discretisation this project uses by default, not for "
               "the textbook one.") if by.get("STO explicit (Proposed)") and
              all(x is None for x in by["STO explicit (Proposed)"]) else
              "Explicit STO settling times: " + ", ".join(
                  "n/s" if x is None else f"{x:.2f}" for x in by.get("STO explicit (Proposed)", [])) + " s."),
           ""]
    return md


def study_sections(out="results", fmu_dir="build", jobs=None, T=None, quick=False, progress=True):
    """Run the studies of the report and return their Markdown section (see the module docstring)."""
    out = Path(out)
    sdir, fig = out / "studies", out / "figures" / "studies"
    fig.mkdir(parents=True, exist_ok=True)
    from .study_figures import distributions, study_figures
    t0 = time.perf_counter()
    tuned = _tuned()
    main_runs = {}
    mpath = out / "metrics.json"
    if mpath.exists():
        main_runs = json.loads(mpath.read_text()).get("runs", {})
    c2 = {"paper setting": RunSpec(case=2, T=T),
          "no disturbance (plant.scenario = 0)": RunSpec(case=2, T=T, plant={"scenario": 0}),
          "initial heading along the path (plant.psi0 = pi/2)": RunSpec(case=2, T=T, plant={"psi0": math.pi / 2}),
          "start on the path (x0 = 40, y0 = 0, z0 = -2, psi0 = pi/2, u0 = 2, v0 = w0 = 0)":
              RunSpec(case=2, T=T, plant={"x0": 40.0, "y0": 0.0, "z0": -2.0, "psi0": math.pi / 2,
                                          "u0": 2.0, "v0": 0.0, "w0": 0.0}),
          "stiffer sway damping (plant.d2 = 300, controller model 100)": RunSpec(case=2, T=T, plant={"d2": 300.0}),
          "actuator limits X 1000 N, M = N 500 N.m": RunSpec(case=2, T=T, controller=dict(LIMITS["benchmark"]))}
    c1 = {"paper setting": RunSpec(case=1, T=T),
          "k_psi = 6": RunSpec(case=1, T=T, controller={"k_psi": 6.0}),
          "k_theta = 2": RunSpec(case=1, T=T, controller={"k_theta": 2.0}),
          "plant d2 = d3 = 1000": RunSpec(case=1, T=T, plant={"d2": 1000.0, "d3": 1000.0})}
    sto = {"ESO (BDSC_ESO)": RunSpec(case=1, method="BDSC_ESO", T=T),
           "STO implicit (Proposed)": RunSpec(case=1, T=T),
           "STO explicit (Proposed)": RunSpec(case=1, T=T, controller={"sto_discretization": 1})}
    _say(progress, f"studies: {len(c2) + len(c1) + len(sto)} single runs (case 2 mechanism, "
                   "case 1 residual, STO discretisation)")
    with connect(jobs) as client:
        series = _series(client, fmu_dir, {**{("c2", k): v for k, v in c2.items()},
                                           **{("c1", k): v for k, v in c1.items()},
                                           **{("sto", k): v for k, v in sto.items()}})
        maps = [_study(STUDIES / f"{n}.toml", sdir, fmu_dir, client, T, quick_grid=quick,
                       progress=progress)[:2]
                for n in ("case2_gain_map", "case2_o_map")]
        res1 = _study(STUDIES / "case1_residual.toml", sdir, fmu_dir, client, T, quick_grid=quick,
                      progress=progress)[1]
        lim = {p: _study(STUDIES / f"limits_realistic_{p}.toml", sdir, fmu_dir, client, T,
                         progress=progress)[:2]
               for p in PRESETS}
        comp = {}
        for preset in PRESETS:
            base = {"cases": [1, 2], "methods": list(METHODS), "presets": [preset]}
            comp[(preset, "paper")] = _study({**base, "fixed": dict(LIMITS[preset])}, sdir, fmu_dir,
                                             client, T, name=f"comparison_paper_{preset}",
                                             progress=progress)[1]
            if tuned:
                comp[(preset, "tuned")] = _study({**base, "fixed": _fixed_for(tuned, preset, LIMITS[preset])},
                                                 sdir, fmu_dir, client, T, name=f"comparison_tuned_{preset}",
                                                 progress=progress)[1]
        mc = None
        if tuned:
            mc = _study({"cases": [1, 2], "methods": list(METHODS),
                         "fixed": _fixed_for(tuned, "benchmark", LIMITS["benchmark"]),
                         "monte_carlo": {"samples": 2 if quick else 4, "seed": 2026, "parameters": {
                             f"plant.{n}": {"relative": 0.2} for n in
                             ("m1", "m2", "m3", "m4", "m5", "d1", "d2", "d3", "d4", "d5")}}},
                        sdir, fmu_dir, client, T, name="robustness_mc", progress=progress)[1]
    wall = time.perf_counter() - t0
    _say(progress, f"studies: {wall:.0f} s; drawing the study figures and writing the report")
    # figures
    for study, rows in maps:
        study_figures(sdir / study.name / "store", fig, study.name)
    study_figures(sdir / "case1_residual" / "store", fig, "case1_residual", "final_mae_20s")
    _plot_case2({k[1]: v for k, v in series.items() if k[0] == "c2" and k[1] != "no disturbance (plant.scenario = 0)"},
                fig / "case2_mechanism.png")
    md = ["", "## Studies: what the parameter studies reveal", "",
          f"Run by `make paper` through the study engine (`harness/study.py`, `harness/execute.py`; "
          f"Parquet stores in `studies/` next to this report, figures in `figures/studies/`) in "
          f"{wall:.0f} s. Bigger studies are study files under `studies/` "
          "(`python -m harness study studies/NAME.toml`).", ""]
    md += _case2_section({k[1]: v for k, v in series.items() if k[0] == "c2"}, fig, maps)
    md += _case1_section(res1, {k[1]: v for k, v in series.items() if k[0] == "c1"})
    md += _limits_section(lim, main_runs)
    md += _comparison_section(comp, tuned)
    if mc:
        p = distributions(mc, fig / "robustness_mc_paper.png",
                          "Tuned gains, +-20 % plant masses and damping (make paper's small Monte Carlo)")
        md += _mc_summary(mc, f"Monte Carlo in `make paper` (small): tuned gains, comparison limits, "
                              f"{len({r['sample'] for r in mc})} draws of +-20 % (uniform) on every plant "
                              f"mass and damping m1..m5, d1..d5 (the controller keeps its nominal model), "
                              f"both cases, {len(mc)} runs; figure `figures/studies/{p.name}`.")
    # the full study (studies/robustness_mc.toml) shares this store: its first draws are
    # the small study's runs (same seed, same run ids), so they are summarised when present
    full_study = load_study(STUDIES / "robustness_mc.toml", fmu_dir) if (STUDIES / "robustness_mc.toml").exists() else None
    for cand in ([sdir / "robustness_mc" / "store"] if full_study and T is None else []):
        from .study import plan_runs
        wanted = {r.run_id for r in plan_runs(full_study, fmu_dir)}
        rows = [r for r in (read_store(cand).to_pylist() if read_store(cand) is not None else [])
                if r["run_id"] in wanted]
        if len(rows) == len(wanted):
            p = distributions(rows, fig / "robustness_mc.png",
                              f"Tuned gains under +-20 % model uncertainty ({len(rows)} runs, "
                              "studies/robustness_mc.toml)")
            md += _mc_summary(rows, f"Full Monte Carlo (`studies/robustness_mc.toml`, {len(rows)} runs, "
                                    f"{full_study.samples} draws, from the store `{cand}`); figure "
                                    f"`figures/studies/{p.name}`.")
            break
    else:
        md += ["The full Monte Carlo study is not complete in `results/studies/robustness_mc/` "
               "(`python -m harness study studies/robustness_mc.toml --out results/studies/robustness_mc`, "
               "200 runs; it reuses the runs above); run it to add its summary here.", ""]
    md += _sto_section({k[1]: v for k, v in series.items() if k[0] == "sto"}, fig)
    return "\n".join(md)
