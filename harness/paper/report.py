"""Markdown tables and the reproduction report, written from run metrics.

Nothing here is typed in by hand: every number comes from the metrics of
the runs, and every verdict from a stated criterion.
"""
import math
import statistics

from ..cases import CHANNELS, METHOD_LABELS
from ..metrics import outcome, reduction

__all__ = ["metrics_table", "claims", "report"]

ORDER = ("Proposed", "NTSMC", "BDSC_ESO", "BSMC")
PAPER_RMSE, PAPER_MAE, PAPER_REDUCTION = 0.6788, 0.1468, 30.6


def _f(x, nd=4):
    if x is None:
        return "n/c"
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return f"{x:.{nd}g}"


def _s(x, nd=3):
    """A time in seconds with its unit, or ``n/c`` (not converged / not reached)."""
    return "n/c" if x is None else f"{_f(x, nd)} s"


def _ok(m):
    return outcome(m) == "ok"


def _status(m):
    if m["status"] != "ok":
        return f"diverged: {m['message']}"
    tr = m["tracking"]
    return "ok" if _ok(m) else (f"lost (final {tr.get('final_window_s', 20):g} s MAE "
                                f"{_f(tr['final_mae_20s'], 3)} m)")


def metrics_table(runs):
    """Markdown tables of every metric of SPEC section 7 for ``runs[(case, method)]``."""
    lines = ["| case | method | status | RMSE x | RMSE y | RMSE z | RMSE abs(e) | MAE x | MAE y "
             "| MAE z | MAE abs(e) |", "|---" * 11 + "|"]
    for (case, method), m in sorted(runs.items(), key=lambda kv: (kv[0][0], ORDER[::-1].index(kv[0][1]))):
        tr = m.get("tracking", {})
        lines.append(f"| {case} | {method} | {_status(m)} | " + " | ".join(
            _f(tr.get(k)) for k in ("rmse_x", "rmse_y", "rmse_z", "rmse", "mae_x", "mae_y",
                                    "mae_z", "mae")) + " |")
    lines += ["", "Disturbance estimation (methods with an observer): RMSE of tau_d_hat - tau_d "
              "[N, N.m, N.m] and convergence time [s] after each switch (n/c: not converged "
              "within the segment; tolerance max(0.5, 5 % of the jump)).", "",
              "| case | method | RMSE u | RMSE q | RMSE r | convergence times (t_switch: u, q, r) |",
              "|---|---|---|---|---|---|"]
    for (case, method), m in sorted(runs.items()):
        est = m.get("estimation")
        if not est:
            continue
        by = {}
        for c in est["convergence"]:
            by.setdefault(c["t_switch"], {})[c["channel"]] = c["time"]
        conv = "; ".join(f"{ts:g} s: " + ", ".join(_f(d.get(ch), 3) for ch in CHANNELS)
                         for ts, d in sorted(by.items()))
        lines.append(f"| {case} | {method} | {_f(est['rmse_u'])} | {_f(est['rmse_q'])} | "
                     f"{_f(est['rmse_r'])} | {conv} |")
    lines += ["", "Control effort: max |tau|, total variation sum |tau_k+1 - tau_k|, energy "
              "integral tau^2 dt (X in N, M and N in N.m).", "",
              "| case | method | max X | max M | max N | TV X | TV M | TV N | energy X | "
              "energy M | energy N |", "|---" * 11 + "|"]
    for (case, method), m in sorted(runs.items(), key=lambda kv: (kv[0][0], ORDER[::-1].index(kv[0][1]))):
        c = m.get("control", {})
        lines.append(f"| {case} | {method} | " + " | ".join(
            _f(c.get(k)) for k in ("max_abs_X", "max_abs_M", "max_abs_N", "tv_X", "tv_M", "tv_N",
                                   "energy_X", "energy_M", "energy_N")) + " |")
    return "\n".join(lines)


def _rank_key(m, metric):
    # diverged or lost runs rank last, in order of their error
    return (0 if _ok(m) else 1, m.get("tracking", {}).get(metric, math.inf))


def claims(runs):
    """Rows ``(claim, paper, measured, verdict, note)`` for the benchmark runs
    ``runs[(case, method)]`` at the default settings."""
    rows = []
    cases = sorted({c for c, _ in runs})

    # 1. STO near-instant vs ESO ~3 s
    for case in cases:
        sto = [c["time"] for c in runs[(case, "Proposed")].get("estimation", {}).get("convergence", [])
               if c["t_switch"] > 0]
        eso = [c["time"] for c in runs[(case, "BDSC_ESO")].get("estimation", {}).get("convergence", [])
               if c["t_switch"] > 0]
        sto_fin = [x for x in sto if x is not None]
        eso_fin = [x for x in eso if x is not None]
        sto_ok = bool(sto) and len(sto_fin) == len(sto) and max(sto_fin) <= 0.1
        eso_med = statistics.median(eso_fin) if eso_fin else None
        eso_ok = eso_med is not None and 1.5 <= eso_med <= 4.5
        rows.append((f"Case {case}: disturbance estimate converges near-instantly with the STO, "
                     f"~3 s with the ESO (Fig. {3 if case == 1 else 9}; abstract)",
                     "STO ~0 s, ESO ~3 s",
                     f"STO max {_s(max(sto_fin) if sto_fin else None)} over {len(sto)} switch/"
                     f"channel pairs ({len(sto) - len(sto_fin)} not converged); ESO median "
                     f"{_s(eso_med)}, range "
                     + (f"{_f(min(eso_fin), 3)}-{_f(max(eso_fin), 3)} s" if eso_fin else "n/c")
                     + f" ({len(eso) - len(eso_fin)} n/c)",
                     "reproduced" if sto_ok and eso_ok else ("partly" if sto_ok or eso_ok else "not reproduced"),
                     "criterion: every STO time <= 0.1 s and ESO median in 1.5-4.5 s over the switches "
                     "at 50 s and 100 s, tolerance max(0.5, 5 % of the jump)"
                     + ("" if _ok(runs[(case, "Proposed")]) else
                        "; the Proposed run " + _status(runs[(case, "Proposed")]))))

    # 2. ranking of RMSE and MAE
    for case in cases:
        got = {}
        for metric in ("rmse", "mae"):
            got[metric] = sorted(ORDER, key=lambda m: _rank_key(runs[(case, m)], metric))
        exact = all(got[k] == list(ORDER) for k in got)
        best = all(got[k][0] == "Proposed" for k in got)
        note = "; ".join(f"{m}: RMSE {_f(runs[(case, m)]['tracking']['rmse'], 4)}, MAE "
                         f"{_f(runs[(case, m)]['tracking']['mae'], 4)}" + ("" if _ok(runs[(case, m)])
                                                                           else " (" + _status(runs[(case, m)]) + ")")
                         for m in ORDER)
        rows.append((f"Case {case}: best RMSE and MAE for Proposed, then NTSMC, BDSC-ESO, BSMC "
                     f"(Fig. {7 if case == 1 else 13}; section 4)",
                     "Proposed < NTSMC < BDSC-ESO < BSMC",
                     "RMSE: " + " < ".join(got["rmse"]) + "; MAE: " + " < ".join(got["mae"]),
                     "reproduced" if exact else ("partly" if best else "not reproduced"),
                     note + ". Diverged/lost runs rank last."))

    # 3. smoother control for methods 3 and 4
    for case in cases:
        tv = {m: runs[(case, m)]["control"] for m in ORDER}
        per = []
        for n in ("X", "M", "N"):
            smooth = max(tv["NTSMC"][f"tv_{n}"], tv["Proposed"][f"tv_{n}"])
            rough = min(tv["BSMC"][f"tv_{n}"], tv["BDSC_ESO"][f"tv_{n}"])
            per.append((n, smooth < rough, smooth / rough if rough else math.inf))
        allok = all(ok for _, ok, _ in per)
        rows.append((f"Case {case}: Methods 3 and 4 have smoother control inputs than 1 and 2 "
                     f"({'Fig. 8; ' if case == 1 else ''}section 4)", "smoother (qualitative)",
                     "max TV(3,4) / min TV(1,2): " + ", ".join(f"{n} {_f(r, 3)}" for n, _, r in per),
                     "reproduced" if allok else ("partly" if any(ok for _, ok, _ in per) else "not reproduced"),
                     "criterion: total variation of X, M and N of both terminal-sliding-mode "
                     "methods below both classical ones, per channel"))

    # 4. lowest RMSE / MAE
    prop = [runs[(c, "Proposed")]["tracking"] for c in cases]
    rmse, mae = min(t["rmse"] for t in prop), min(t["mae"] for t in prop)
    close = abs(rmse - PAPER_RMSE) / PAPER_RMSE <= 0.1 and abs(mae - PAPER_MAE) / PAPER_MAE <= 0.1
    rows.append(("RMSE as low as 0.6788 m and MAE as low as 0.1468 m (abstract)",
                 f"{PAPER_RMSE} m, {PAPER_MAE} m",
                 f"Proposed, best case: RMSE {_f(rmse)} m, MAE {_f(mae)} m "
                 + "(" + ", ".join(f"case {c}: {_f(t['rmse'])} / {_f(t['mae'])}" for c, t in zip(cases, prop)) + ")",
                 "reproduced" if close else "not reproduced",
                 "criterion: both within 10 %; the paper's vehicle parameters, end time and "
                 "step are not published (SPEC 1, 5)"))

    # 5. reduction up to 30.6 %
    red = []
    for c in cases:
        for b in ("NTSMC", "BDSC_ESO", "BSMC"):
            for k in ("rmse", "mae"):
                red.append((reduction(runs[(c, "Proposed")]["tracking"][k], runs[(c, b)]["tracking"][k]), c, b, k))
    best, worst = max(red), min(red)
    tail = (f"smallest {worst[0]:.1f} % (case {worst[1]}, {worst[3].upper()} vs {worst[2]})"
            if worst[0] >= 0 else
            f"where Proposed is worse, its error is up to {-worst[0]:.1f} % larger (case {worst[1]}, "
            f"{worst[3].upper()} vs {worst[2]})")
    rows.append(("Errors reduced by up to 30.6 % compared to the baselines (abstract)",
                 f"{PAPER_REDUCTION} %", f"largest reduction {best[0]:.1f} % (case {best[1]}, "
                 f"{best[3].upper()} vs {best[2]}); {tail}",
                 "reproduced" if abs(best[0] - PAPER_REDUCTION) <= 5.0 else "not reproduced",
                 "criterion: within 5 percentage points; reductions against diverged baselines "
                 "count as measured"))

    # 6. faster initial convergence with terminal sliding mode (text of section 4)
    for case in cases:
        t1 = {m: runs[(case, m)]["tracking"].get("t_first_1m") for m in ORDER}
        fast = [t1["NTSMC"], t1["Proposed"]]
        slow = [t1["BSMC"], t1["BDSC_ESO"]]
        ok = None not in fast and all(s is None or max(fast) < s for s in slow)
        rows.append((f"Case {case}: Methods 3 and 4 converge faster initially than 1 and 2 (section 4)",
                     "faster (qualitative)",
                     "first time abs(e) < 1 m: " + ", ".join(f"{m} {_s(t1[m])}" for m in ORDER),
                     "reproduced" if ok else "not reproduced",
                     "criterion: both terminal-sliding-mode methods reach abs(e) < 1 m before both "
                     "classical ones"))
    return rows


def report(main, studies, meta):
    """The text of REPORT.md.

    Parameters
    ----------
    main : dict
        ``main[preset][(case, method)]`` = metrics of the default runs.
    studies : dict
        ``{"o": {...}, "h": {...}, "sto": {...}}`` with ``[(case, method)][value]`` metrics.
    meta : dict
        Run facts: ``commit``, ``date``, ``wall_time_s``, ``h``, ``T``, ``jobs``.
    """
    bench = main["benchmark"]
    out = [f"# Reproduction report: Yuan et al., Machines 2026, 14(3), 354", "",
           f"Written by `python -m harness paper` on {meta['date']} (commit {meta['commit']}), "
           f"{meta['runs']} runs in {meta['wall_time_s']:.0f} s wall time with {meta['jobs']} worker(s). "
           f"Default settings: h = {meta['h']} s, T = {meta['T']} s, Gauss-Seidel coupling "
           "trajectory -> controller -> plant, the paper's gains, o = 1, implicit STO, "
           "`psi_r'/cos(theta_r)` read as `d psi_r/dt` (SPEC 2-4). Status `lost` means the run "
           "finished but the mean position error over the last 20 s exceeds 1 m; `diverged` means "
           "the run stopped (abs(theta) reached pi/2, error above 1000 m, or a non-finite state).", "",
           "## Paper claims against this run (benchmark vehicle)", "",
           "| claim | paper | measured | verdict | notes |", "|---|---|---|---|---|"]
    for row in claims(bench):
        out.append("| " + " | ".join(str(x).replace("|", "/") for x in row) + " |")
    out += ["", "## Metrics, benchmark vehicle", "", metrics_table(bench), ""]
    for preset, runs in main.items():
        if preset != "benchmark":
            out += [f"## Metrics, {preset} vehicle (same gains; not tuned for this vehicle)", "",
                    metrics_table(runs), ""]
    for key, label in (("o", "the constant o of (7)"), ("h", "the communication step h [s]")):
        st = studies.get(key)
        if not st:
            continue
        values = sorted({v for d in st.values() for v in d})
        out += [f"## Sensitivity to {label}", "",
                "RMSE of |e| [m] (benchmark vehicle; *italic*: lost, i.e. finished with the last "
                "20 s error above 1 m; a diverged run stopped early, so its RMSE is not comparable "
                "and the cell gives where it stopped).", "",
                "| case | method | " + " | ".join(f"{key} = {v:g}" for v in values) + " |",
                "|---|---|" + "---|" * len(values)]
        for (case, method) in sorted(st, key=lambda k: (k[0], ORDER[::-1].index(k[1]))):
            cells = []
            for v in values:
                m = st[(case, method)].get(v)
                if m is None or "tracking" not in m:
                    cells.append("-")
                    continue
                x = _f(m["tracking"]["rmse"], 4)
                cells.append(x if _ok(m) else (f"**diverged** at {m.get('t_reached', 0):.1f} s"
                                               if m["status"] != "ok" else f"*{x}*"))
            out.append(f"| {case} | {method} | " + " | ".join(cells) + " |")
        out.append("")
    sto = studies.get("sto")
    if sto:
        out += ["## Super-twisting observer: explicit against implicit discretisation", "",
                "Proposed method, benchmark vehicle. TV: total variation of the estimate "
                "(chattering shows as a large TV).", "",
                "| case | discretisation | status | RMSE abs(e) [m] | est. RMSE u / q / r | "
                "est. TV u / q / r | max convergence time [s] |", "|---|---|---|---|---|---|---|"]
        for (case, _), d in sorted(sto.items()):
            for disc, m in sorted(d.items()):
                est = m.get("estimation", {})
                conv = [c["time"] for c in est.get("convergence", []) if c["t_switch"] > 0]
                fin = [c for c in conv if c is not None]
                out.append(f"| {case} | {disc} | {_status(m)} | {_f(m['tracking']['rmse'])} | "
                           + " / ".join(_f(est.get(f'rmse_{c}'), 3) for c in CHANNELS) + " | "
                           + " / ".join(_f(x, 3) for x in est.get("estimate_total_variation", []))
                           + f" | {_f(max(fin) if fin else None, 3)}"
                           + (f" ({len(conv) - len(fin)} n/c)" if len(fin) < len(conv) else "") + " |")
        out.append("")
    out += ["## Findings", ""] + findings(main, studies) + [""]
    out += ["## Figures", "", "`figures/` holds the counterparts of the paper's Figures 3-13 "
            "(`figNN_caseC_*.png`), the control inputs of case 2, which the paper does not show "
            "(`case2_control_inputs.png`), the same set for the remus100 vehicle "
            "(`remus100_*.png`), the sensitivity plots and the STO comparison. In every figure "
            "a diverged run ends in an X where it stopped and a lost run in a hollow circle, "
            "and its legend entry says so; Figs. 4 and 10 show the Proposed run, or a converged "
            "DSC run when Proposed did not converge (the title says which).", ""]
    return "\n".join(out)


def findings(main, studies):
    """Data-driven notes: runs that diverged or lost track and what changes it,
    how fragile the defaults are, how close the methods are, and the STO transient."""
    notes = []
    for preset, runs in main.items():
        for (case, method), m in sorted(runs.items()):
            if _ok(m):
                continue
            fix = []
            for key in ("o", "h"):
                for v, sm in sorted(studies.get(key, {}).get((case, method), {}).items()):
                    if preset == "benchmark" and _ok(sm):
                        fix.append(f"{key} = {v:g} (RMSE {_f(sm['tracking']['rmse'], 3)} m)")
            notes.append(f"- {preset}, case {case}, {METHOD_LABELS[method]}: {_status(m)} with the "
                         f"paper's gains; RMSE {_f(m.get('tracking', {}).get('rmse'), 3)} m."
                         + (f" It converges with {', '.join(fix)}." if fix else
                            (" No studied value of o or h makes it converge." if preset == "benchmark" else "")))
    bench = main.get("benchmark", {})
    for key, label in (("o", "o"), ("h", "h")):
        for (case, method), d in sorted(studies.get(key, {}).items()):
            if not _ok(bench.get((case, method), {"status": "?"})):
                continue
            bad = [v for v, m in sorted(d.items()) if not _ok(m)]
            if bad:
                notes.append(f"- Fragile default: case {case}, {METHOD_LABELS[method]} converges at the "
                             f"default but not with {label} = {', '.join(f'{v:g}' for v in bad)}.")
    for case in sorted({c for c, _ in bench}):
        ok = {m: bench[(case, m)]["tracking"]["rmse"] for m in ORDER if _ok(bench[(case, m)])}
        if len(ok) > 1:
            lo, hi = min(ok.values()), max(ok.values())
            notes.append(f"- Case {case}: the RMSE of the converged methods spans {_f(lo, 4)}-{_f(hi, 4)} m "
                         f"({100 * (hi - lo) / lo:.1f} %): the initial transient dominates it and the "
                         "methods differ little.")
        est = bench.get((case, "Proposed"), {}).get("estimation")
        if (est and _ok(bench[(case, "Proposed")]) and est.get("peak_error_first_5s")
                and est["peak_error_after_5s"][0] is not None):
            notes.append(f"- Case {case}, STO: peak estimation error (u, q, r) "
                         + ", ".join(_f(x, 3) for x in est["peak_error_first_5s"]) + " in the first 5 s "
                         "against " + ", ".join(_f(x, 3) for x in est["peak_error_after_5s"])
                         + " afterwards. The implicit STO holds the model drift over a step, so during "
                         "the violent initial transient its estimate absorbs the O(h df/dt) mismatch.")
        kin = bench.get((case, "Proposed"), {}).get("kinematic")
        if kin and kin["x_e_sign_changes"] > 100:
            notes.append(f"- Case {case}: the virtual command u_d of (7) is discontinuous: its term "
                         "k_y |y_e| sign(x_e) / (o + |x_e|) jumps whenever x_e changes sign, and the "
                         "DSC derivative (13) turns each jump into an acceleration of jump / T_u. In "
                         f"the Proposed run x_e changed sign {kin['x_e_sign_changes']} times (theta_e "
                         f"{kin['theta_e_sign_changes']} times); the largest one-step change of u_d was "
                         f"{_f(kin['max_step_u_d'], 3)} m/s (q_d: {_f(kin['max_step_q_d'], 3)} rad/s). "
                         "This is why the surge force of Methods 3 and 4 still chatters although their "
                         "dynamic-level law is continuous (Fig. 8).")
    if not notes:
        notes.append("- Every default run converged.")
    return notes
