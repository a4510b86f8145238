"""Markdown tables and the reproduction report, written from run metrics.

Nothing here is typed in by hand: every number comes from the metrics of
the runs, and every verdict from a stated criterion. REPORT.md (at most 250
lines) opens with a summary of at most 8 bullets, then the claims table (the
paper's words quoted, short cells, the reasons as numbered notes), the runs
stepped Gauss-Seidel against Jacobi, one short section per finding and "Beyond
the paper" (the field configuration against its targets,
:mod:`harness.paper.field_report`, then counts); each links its page under ``report/`` (:data:`PAGES`), where
the studies, the detailed tables and the appendices sit.
"""
import math
import statistics

from ..cases import CHANNELS, METHOD_LABELS, PRESETS
from ..facts import LOST_WINDOW, METHOD_ORDER, OBSERVER_LABELS, OBSERVER_METHODS, REPORT_ORDER
from ..metrics import LOST_MAE, classify, outcome, reduction

__all__ = ["metrics_table", "claims", "report", "report_pages", "summary", "order_dependence",
           "fmt", "VERDICTS", "PAGES"]

ORDER = REPORT_ORDER
PAPER_RMSE, PAPER_MAE, PAPER_REDUCTION = 0.6788, 0.1468, 30.6
#: The verdicts of the claims table. ``not comparable``: the runs the claim compares
#: have different durations (one stopped early), so the measure cannot be compared.
VERDICTS = ("reproduced", "partly", "not reproduced", "not comparable")


def fmt(x, nd=4):
    """``x`` to ``nd`` significant digits; ``n/c`` for None; never ``-0``."""
    if x is None:
        return "n/c"
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    s = f"{x:.{nd}g}"
    return "0" if float(s) == 0 else s


_f = fmt


def _s(x, nd=3):
    """A time in seconds with its unit, or ``n/c`` (not converged / not reached)."""
    return "n/c" if x is None else f"{_f(x, nd)} s"


def _ok(m):
    return outcome(m) == "ok"


def _short_status(m):
    """``ok``, ``lost (final 20 s MAE x m)`` or ``diverged at t s``: short table cells."""
    out = outcome(m)
    if out == "diverged":
        return f"diverged at {m.get('t_reached', 0):.1f} s"
    if out == "lost":
        tr = m["tracking"]
        return f"lost (final {tr.get('final_window_s') or LOST_WINDOW:g} s MAE {_f(tr['final_mae_20s'], 3)} m)"
    return "ok"


_status = _short_status


def metrics_table(runs):
    """Markdown tables of every metric of SPEC section 7 for ``runs[(case, method)]``."""
    key = lambda kv: (kv[0][0], ORDER[::-1].index(kv[0][1]))     # noqa: E731
    lines = ["| case | method | status | RMSE x | RMSE y | RMSE z | RMSE abs(e) | MAE x | MAE y "
             "| MAE z | MAE abs(e) |", "|---" * 11 + "|"]
    stops = []
    for (case, method), m in sorted(runs.items(), key=key):
        tr = m.get("tracking", {})
        lines.append(f"| {case} | {method} | {_short_status(m)} | " + " | ".join(
            _f(tr.get(k)) for k in ("rmse_x", "rmse_y", "rmse_z", "rmse", "mae_x", "mae_y",
                                    "mae_z", "mae")) + " |")
        if outcome(m) == "diverged":
            stops.append(f"case {case} {method}: {classify(m)[1]}")
    lines += ["", "Errors in m. A diverged run's errors cover only the time until it stopped: they "
              "are not comparable with those of a finished run."
              + (" Where they stopped: " + "; ".join(stops) + "." if stops else "")]
    lines += ["", "Disturbance estimation (methods with an observer): RMSE of tau_d_hat - tau_d "
              "[N, N.m, N.m] and convergence time [s] after each switch (n/c: not converged "
              "within the segment; pointwise tolerance max(0.5, 5 % of the jump)).", "",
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
              "integral tau^2 dt (X in N, M and N in N.m), each over the run's own duration "
              "(column `until`): totals of runs of different durations are not comparable.", "",
              "| case | method | until [s] | max X | max M | max N | TV X | TV M | TV N | energy X | "
              "energy M | energy N |", "|---" * 12 + "|"]
    for (case, method), m in sorted(runs.items(), key=key):
        c = m.get("control", {})
        lines.append(f"| {case} | {method} | {_f(m.get('t_reached'), 4)} | " + " | ".join(
            _f(c.get(k)) for k in ("max_abs_X", "max_abs_M", "max_abs_N", "tv_X", "tv_M", "tv_N",
                                   "energy_X", "energy_M", "energy_N")) + " |")
    return "\n".join(lines)


def _rank_key(m, metric):
    # diverged or lost runs rank last, in order of their error
    return (0 if _ok(m) else 1, m.get("tracking", {}).get(metric, math.inf))


def _conv_times(m):
    return [c["time"] for c in m.get("estimation", {}).get("convergence", []) if c["t_switch"] > 0]


def _stopped(runs, case, methods):
    """``[(method, t_reached)]`` of the runs of ``methods`` that stopped early."""
    return [(m, runs[(case, m)].get("t_reached", 0.0)) for m in methods
            if outcome(runs[(case, m)]) == "diverged"]


def claims(runs, tv_common=None):
    """Rows ``(claim, paper, measured, verdict, note)`` for the benchmark runs
    ``runs[(case, method)]`` at the default settings. Cells are short; ``note``
    holds the criterion and the reasons. ``tv_common[case] = {"t": t_c, method:
    [TV X, TV M, TV N]}`` is the total variation of each run over the common
    duration ``[0, t_c]`` of the four runs (from :func:`common_tv`); without it the
    smoothness claim of a case whose runs differ in length is ``not comparable``."""
    rows = []
    cases = sorted({c for c, _ in runs})

    # 1. STO near-instant vs ESO ~3 s
    for case in cases:
        sto, eso = _conv_times(runs[(case, "Proposed")]), _conv_times(runs[(case, "BDSC_ESO")])
        sto_fin = [x for x in sto if x is not None]
        eso_fin = [x for x in eso if x is not None]
        sto_ok = bool(sto) and len(sto_fin) == len(sto) and max(sto_fin) <= 0.1
        eso_med = statistics.median(eso_fin) if eso_fin else None
        if case == 1:      # the paper gives the ESO's time for case 1 only
            eso_ok = eso_med is not None and 1.5 <= eso_med <= 4.5
        else:              # case 2: "phase lag", no time: slower than the STO
            eso_ok = eso_med is not None and (not sto_fin or eso_med > max(sto_fin))
        sto_cell = (f"STO max {_s(max(sto_fin))} ({len(sto_fin)} of {len(sto)} converged)"
                    if sto_fin and len(sto_fin) == len(sto) else
                    f"STO: {len(sto_fin)} of {len(sto)} converged")
        eso_cell = (f"ESO median {_s(eso_med)} ({len(eso_fin)} of {len(eso)} converged)"
                    if eso_fin else f"ESO: 0 of {len(eso)} converged")
        note = ("pointwise criterion (SPEC 7): the error stays within max(0.5, 5 % of the jump) "
                "until the next switch, after the switches at 50 s and 100 s; reproduced if every "
                "STO time <= 0.1 s and the ESO median is "
                + ("1.5-4.5 s" if case == 1 else "longer than the STO's (the paper gives no time "
                                                 "for case 2)")
                + ". The criterion is strict for a disturbance that keeps varying: the observers "
                "page judges it also with a 1-s sliding-window RMSE")
        if not _ok(runs[(case, "Proposed")]):
            note += f"; the Proposed run {_short_status(runs[(case, 'Proposed')])}"
        rows.append(((f'Case 1 (Fig. 3): ESO "with a convergence time of approximately 3 s"; STO '
                      '"precisely tracks the actual disturbance value immediately after disturbance jumps"')
                     if case == 1 else
                     (f'Case {case} (Fig. 9): ESO "exhibits noticeable phase lag and amplitude '
                      'fluctuations"; STO "achieves precise estimation of complex disturbances"'),
                     "STO ~0 s, ESO ~3 s" if case == 1 else "STO precise, ESO lags (no time)",
                     f"{sto_cell}; {eso_cell}",
                     "reproduced" if sto_ok and eso_ok else ("partly" if sto_ok or eso_ok else "not reproduced"),
                     note))

    # 1b. the STO estimates more accurately than the ESO
    for case in cases:
        p, e = runs[(case, "Proposed")], runs[(case, "BDSC_ESO")]
        if "estimation" not in p or "rmse_u" not in p["estimation"] or "estimation" not in e:
            continue
        rs = [p["estimation"][f"rmse_{c}"] for c in CHANNELS]
        re = [e["estimation"][f"rmse_{c}"] for c in CHANNELS]
        better = [c for c, a, b in zip(CHANNELS, rs, re) if a < b]
        stop = _stopped(runs, case, [m for m in ORDER if m in OBSERVER_METHODS])
        verdict = ("not comparable" if stop else "reproduced" if len(better) == 3
                   else "partly" if better else "not reproduced")
        rows.append(((f'Case {case} (4.1): STO "fast, jitter-free, and accurate estimation"; ESO '
                      '"exhibits significant estimation fluctuations and phase lag"' if case == 1 else
                      f'Case {case} (4.2): the STO "achieves the highest disturbance estimation accuracy"'),
                     "STO < ESO", "RMSE u/q/r: STO " + "/".join(_f(x, 3) for x in rs) + ", ESO "
                     + "/".join(_f(x, 3) for x in re),
                     verdict, "criterion: RMSE of tau_d_hat - tau_d over the whole run below the ESO's "
                     "on every channel [N, N.m, N.m]"
                     + ("; " + ", ".join(f"{m} stopped at {t:.1f} s" for m, t in stop)
                        + ": errors over different durations" if stop else "")))

    # 2. ranking of RMSE and MAE
    for case in cases:
        got = {metric: sorted(ORDER, key=lambda m: _rank_key(runs[(case, m)], metric))
               for metric in ("rmse", "mae")}
        exact = all(got[k] == list(ORDER) for k in got)
        first = [k for k in got if got[k][0] == "Proposed"]
        stop = _stopped(runs, case, ORDER)
        if case == 1:      # the paper: Proposed best on both, no order of the others
            note = ("criterion: Proposed first in RMSE and in MAE of abs(e) (partly: in one of them); "
                    "diverged or lost runs rank last")
            verdict = ("reproduced" if len(first) == 2 else "partly" if first else "not reproduced")
            claim = ('Case 1 (Fig. 7): "The proposed method demonstrates comprehensive superiority '
                     'in both Mean Absolute Error (MAE) and Root Mean Square Error (RMSE) metrics"')
            paper = "Proposed best"
        else:
            note = ("criterion: the paper's order for both RMSE and MAE of abs(e) (partly: Proposed "
                    "first in both); diverged or lost runs rank last")
            verdict = "reproduced" if exact else ("partly" if len(first) == 2 else "not reproduced")
            claim = (f'Case {case} (Fig. 13): "The proposed method achieves the best MAE and RMSE metrics, '
                     'followed by Method 3, then Method 2, with Method 1 performing the worst"')
            paper = "Proposed < NTSMC < BDSC-ESO < BSMC"
        if stop:
            note += "; " + ", ".join(f"{m} diverged at {t:.1f} s" for m, t in stop)
        rows.append((claim, paper,
                     "RMSE: " + " < ".join(got["rmse"]) + ("" if got["mae"] == got["rmse"] else
                                                          "; MAE: " + " < ".join(got["mae"])),
                     verdict, note))

    # 3. smoother control for methods 3 and 4, over one common duration
    for case in cases:
        t_c = min(runs[(case, m)].get("t_reached", 0.0) for m in ORDER)
        T = max(runs[(case, m)].get("t_reached", 0.0) for m in ORDER)
        if abs(t_c - T) < 1e-9:
            tv = {m: [runs[(case, m)]["control"][f"tv_{n}"] for n in "XMN"] for m in ORDER}
        elif tv_common and case in tv_common:
            tv, t_c = tv_common[case], tv_common[case]["t"]
        else:
            tv = None
        if case == 1:
            claim = ('Case 1 (Fig. 8): Methods 3 and 4, "resulting in smoother control inputs and '
                     'significantly reduced fluctuations"')
            crit = ("criterion: total variation of X, M and N of both terminal-sliding-mode methods "
                    "below both classical ones, per channel, over the same duration [0, t_c] for all four")
            smooth_set, rough_set, what = METHOD_ORDER[2:], METHOD_ORDER[:2], "TV(3,4)/TV(1,2)"
        else:
            claim = f'Case {case} (4.2): "The proposed method provides the smoothest control input"'
            crit = ("criterion: total variation of X, M and N of Proposed below each other method's, "
                    "per channel, over the same duration [0, t_c] for all four")
            smooth_set, rough_set, what = METHOD_ORDER[3:], METHOD_ORDER[2::-1], "TV(4)/min TV(1,2,3)"
        if tv is None:
            rows.append((claim, "smoother (qualitative)", "n/a", "not comparable",
                         crit + "; the runs differ in length"))
            continue
        per = []
        for i, n in enumerate("XMN"):
            smooth = max(tv[m][i] for m in smooth_set)
            rough = min(tv[m][i] for m in rough_set)
            per.append((n, smooth < rough, smooth / rough if rough else math.inf))
        stop = _stopped(runs, case, ORDER)
        rows.append((claim, "smoother (qualitative)" if case == 1 else "smoothest (qualitative)",
                     f"{what} over 0-{t_c:.3g} s: " + ", ".join(f"{n} {_f(r, 2)}" for n, _, r in per),
                     "reproduced" if all(ok for _, ok, _ in per) else
                     ("partly" if any(ok for _, ok, _ in per) else "not reproduced"),
                     crit + ("; t_c = the run's end" if not stop else
                             "; t_c = where the first run stopped (" + ", ".join(
                                 f"{m} at {t:.1f} s" for m, t in stop) + ")")))

    # 4. lowest RMSE / MAE
    fin = [c for c in cases if _ok(runs[(c, "Proposed")])]
    if fin:
        best = min(fin, key=lambda c: runs[(c, "Proposed")]["tracking"]["rmse"])
        t = runs[(best, "Proposed")]["tracking"]
        close = (abs(t["rmse"] - PAPER_RMSE) / PAPER_RMSE <= 0.1
                 and abs(t["mae"] - PAPER_MAE) / PAPER_MAE <= 0.1)
        measured, verdict = f"case {best}: RMSE {_f(t['rmse'])} m, MAE {_f(t['mae'])} m", \
            ("reproduced" if close else "not reproduced")
    else:
        measured, verdict = "no Proposed run finished", "not reproduced"
    skipped = [c for c in cases if c not in fin]
    rows.append(('Abstract: "RMSE as low as 0.6788 m and MAE as low as 0.1468 m"',
                 f"{PAPER_RMSE} m, {PAPER_MAE} m", measured, verdict,
                 "criterion: both within 10 % for the best case of Proposed; the paper's vehicle "
                 "parameters, end time and step are not published (SPEC 1, 5)"
                 + (f"; case {', '.join(map(str, skipped))} left out: the Proposed run did not track"
                    if skipped else "")))

    # 5. reduction up to 30.6 %, against baselines of the same duration only
    red, left = [], []
    for c in cases:
        if outcome(runs[(c, "Proposed")]) == "diverged":
            left.append(f"case {c} (Proposed stopped at {runs[(c, 'Proposed')].get('t_reached', 0):.1f} s)")
            continue
        for b in ORDER[1:]:
            if outcome(runs[(c, b)]) == "diverged":
                left.append(f"case {c} {b} (stopped at {runs[(c, b)].get('t_reached', 0):.1f} s)")
                continue
            for k in ("rmse", "mae"):
                red.append((reduction(runs[(c, "Proposed")]["tracking"][k], runs[(c, b)]["tracking"][k]),
                            c, b, k))
    if red:
        best, worst = max(red), min(red)
        worse = (f"Proposed up to {-worst[0]:.1f} % worse (case {worst[1]}, "
                 f"{worst[3].upper()} vs {worst[2]})")
        if best[0] < 0:
            measured = f"no reduction: {worse}"
        else:
            measured = (f"largest {best[0]:.1f} % (case {best[1]}, {best[3].upper()} vs {best[2]})"
                        + (f"; smallest {worst[0]:.1f} %" if worst[0] >= 0 else f"; {worse}"))
        verdict = "reproduced" if abs(best[0] - PAPER_REDUCTION) <= 5.0 else "not reproduced"
    else:
        measured, verdict = "no pair of finished runs", "not comparable"
    rows.append(('Abstract: "reducing errors by up to 30.6% compared to baseline methods"',
                 f"{PAPER_REDUCTION} %", measured, verdict,
                 "criterion: the largest reduction of RMSE or MAE within 5 percentage points, "
                 "over pairs of runs that both ran to the end"
                 + ("; left out: " + ", ".join(left) if left else "")))

    # 6. faster initial convergence with terminal sliding mode (text of section 4)
    for case in cases:
        t1 = {m: runs[(case, m)]["tracking"].get("t_first_1m") for m in ORDER}
        fast = [t1["NTSMC"], t1["Proposed"]]
        slow = [t1["BSMC"], t1["BDSC_ESO"]]
        ok = None not in fast and all(s is None or max(fast) < s for s in slow)
        rows.append(('Case 1 (Fig. 6): "Method 3 and the proposed method (Method 4) exhibit faster error '
                     'decay in the initial stage"' if case == 1 else
                     f'Case {case} (Fig. 12): "Methods 3 and the proposed method show faster initial '
                     'error decay"',
                     "faster (qualitative)",
                     "first abs(e) < 1 m: " + ", ".join(f"{m} {_s(t1[m])}" for m in ORDER),
                     "reproduced" if ok else "not reproduced",
                     "criterion: both terminal-sliding-mode methods reach abs(e) < 1 m before both "
                     "classical ones (n/c: never)"))
    return rows


def common_tv(results):
    """``{"t": t_c, method: [TV X, TV M, TV N]}``: total variation of each run of
    ``results[method]`` (RunResults) over ``[0, t_c]``, the duration all of them reached."""
    import numpy as np
    t_c = min(float(r.time[-1]) for r in results.values() if len(r.data))
    out = {"t": t_c}
    for m, r in results.items():
        sel = r.time <= t_c + 1e-9
        out[m] = [float(np.abs(np.diff(r.column(n)[sel])).sum()) for n in "XMN"]
    return out


def _table(header, rows):
    return (["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
            + ["| " + " | ".join(str(c).replace("|", "/") for c in r) + " |" for r in rows])


def order_dependence(gauss_seidel, jacobi):
    """The runs whose outcome depends on the stepping order: ``[(case, method, outcome
    under Gauss-Seidel, outcome under Jacobi)]`` (short status cells) for the metrics
    ``gauss_seidel[(case, method)]`` and ``jacobi[(case, method)]`` of the same runs."""
    return [(c, m, _short_status(g), _short_status(jacobi[(c, m)]))
            for (c, m), g in sorted(gauss_seidel.items(), key=lambda kv: (kv[0][0], ORDER.index(kv[0][1])))
            if (c, m) in jacobi and outcome(g) != outcome(jacobi[(c, m)])]


def _jacobi(studies):
    """``{(case, method): metrics}`` of the benchmark runs stepped Jacobi (may be empty)."""
    return {k: d["jacobi"] for k, d in studies.get("jacobi", {}).items() if "jacobi" in d}


def _case_line(bench, case):
    """``ok list (RMSE range); bad runs with their status`` of one case."""
    ok = [m for m in ORDER if _ok(bench[(case, m)])]
    bad = [m for m in ORDER if m not in ok]
    span = [bench[(case, m)]["tracking"]["rmse"] for m in ok]
    rng = (f"{_f(min(span), 3)}-{_f(max(span), 3)}" if len(span) > 1 else _f(span[0], 3)) if ok else ""
    line = (f"{', '.join(ok)} track{'s' if len(ok) == 1 else ''} (RMSE {rng} m)" if ok
            else "no method tracks")
    if bad:
        line += "; " + ", ".join(f"**{m} {_short_status(bench[(case, m)])}**" for m in bad)
    return line


def summary(bench, rows, study=None, remus=None, jacobi=None):
    """The summary: at most 8 short bullets, each fact with its number from the runs
    (``jacobi``: the same benchmark runs stepped Jacobi, from :func:`_jacobi`)."""
    count = {v: [i + 1 for i, r in enumerate(rows) if r[3] == v] for v in VERDICTS}
    ids = lambda v: ", ".join(map(str, count[v])) or "none"   # noqa: E731
    out = [f"- **Claims: {len(count['reproduced'])} of {len(rows)} reproduced** (rows {ids('reproduced')}); "
           f"partly {len(count['partly'])}, not reproduced {len(count['not reproduced'])}, not comparable "
           f"{len(count['not comparable'])} (table below)."]
    jacobi = jacobi or {}
    dep = order_dependence(bench, jacobi)
    for case in sorted({c for c, _ in bench}):
        mine = [d for d in dep if d[0] == case]
        line = f"- **Case {case}**, the paper's gains, Gauss-Seidel: {_case_line(bench, case)}"
        if mine:
            jac = {(c, m): r for (c, m), r in jacobi.items() if c == case}
            line += (f". **Under Jacobi** (one-step-old command): {_case_line(jac, case)}: "
                     "the outcome depends on the stepping order")
        elif jacobi:
            line += "; the same outcomes under Jacobi"
        if "Proposed" in [m for m in ORDER if _ok(bench[(case, m)])] and case == 1:
            t = bench[(case, "Proposed")]["tracking"]
            line += (f". Proposed RMSE {_f(t['rmse'], 3)} m, MAE {_f(t['mae'], 3)} m "
                     f"(paper: {PAPER_RMSE}, {PAPER_MAE} m)")
        out.append(line + ".")
    s = study or {}
    c2 = s.get("case2")
    if c2:
        out.append(f"- **Why case 2 diverges**: the unbounded term -v_p y_e cos(theta_r) of (7) asks "
                   f"{_f(c2['terms'][2], 3)} rad/s at t = 0; the spin becomes sway (m1 u r) that feeds "
                   "y_e back: knife-edge, "
                   + ("also without the disturbance" if c2["outcomes"].get("no disturbance", "ok") != "ok"
                      else "not without the disturbance") + ".")
    res = s.get("residual")
    if res:
        out.append(f"- **The case-1 residual** ({_f(res['lo'], 3)}-{_f(res['hi'], 3)} m, every method) is "
                   f"the steady state of (7) for a vehicle that crabs (sideslip {_f(res['beta'], 2)} rad); "
                   "it falls like 1/d with the plant's sway/heave damping.")
    obs = s.get("observers", {}).get(1)
    if obs:
        out.append(f"- **Observers, case 1**: the STO settles within {_f(obs['sto_settle'], 2)} s, the ESO "
                   f"in a median {_f(obs['eso_median'], 3)} s; the STO's steady surge error is larger "
                   f"({_f(obs['sto_steady_u'], 2)} N against {_f(obs['eso_steady_u'], 2)} N).")
    lim = s.get("limits")
    if lim:
        parts = [f"{p} ({d['limits']['X_max']:g} N, {d['limits']['M_max']:g} N.m) {d['diverged']} of "
                 f"{d['n']} diverge" for p, d in lim.items()]
        line = "- **Under actuator limits near real authority**: " + "; ".join(parts)
        if remus is not None:
            line += (f"; without limits remus100 tracks in {sum(_ok(m) for m in remus.values())} of "
                     f"{len(remus)} runs")
        out.append(line + ".")
    from . import extensions_report, field_report, sea_report
    ext, sea = extensions_report.load(), sea_report.load()
    parts = []
    field = field_report.summary_part(field_report.load())
    if field:
        parts.append(field)
    if ext is not None:
        ok_p, n_p = extensions_report._count(extensions_report._pick(
            ext["rows"], preset="benchmark", law="paper", limits="realistic"))
        ok_e, n_e = extensions_report._count(extensions_report._pick(
            ext["rows"], preset="benchmark", law="extensions", limits="realistic"))
        parts.append(f"with the extensions {ok_e}/{n_e} benchmark runs track under realistic limits "
                     f"({ok_p}/{n_p} with the paper's law)")
    if sea is not None:
        conv = {law: sum(r["status"] == "ok" and r["final_mae"] <= 0.2 for r in sea["rows"] if r["law"] == law)
                for law in sea_report.LAWS}
        n = {law: sum(r["law"] == law for r in sea["rows"]) for law in sea_report.LAWS}
        parts.append("in the sea " + ", ".join(f"{law} {conv[law]}/{n[law]}" for law in sea_report.LAWS)
                     + " scenario runs converge")
    if parts:
        out.append("- **Beyond the paper**: " + "; ".join(parts) + ".")
    return out


#: The figures of ``make paper`` (glob patterns under ``figures/``) and what they show.
FIGURES = [
    (("fig03_case1_disturbance.png", "fig09_case2_disturbance.png"),
     "true lumped disturbance (black) and the ESO and STO estimates per channel, the whole run and "
     "a zoom after each switch the runs reached; a zoom lacking a run that stopped earlier says so"),
    (("fig04_case1_filter.png", "fig10_case2_filter.png"),
     "the DSC filter input and output per channel (u_d, which chatters, and e_f,u as 1-s bands) and "
     "the filtering errors; Fig. 10 shows a converged DSC run when Proposed did not converge (the "
     "title says which)"),
    (("fig05_case1_trajectory3d.png", "fig11_case2_trajectory3d.png"),
     "the reference and the four paths in 3-D (axes fitted to the reference; a run that leaves "
     "them is cut and named; the title gives how close the finished paths stay after 12 s) and "
     "the top view of the first 12 s, where the paths differ; each method a colour, a line style "
     "and markers"),
    (("fig06_case1_position_errors.png", "fig12_case2_position_errors.png"),
     "x, y, z errors and abs(e) (log, with the 1 m line and a tick where each method first comes "
     "below it: the criterion of the claims on initial convergence), the whole run and the first 10 s"),
    (("fig07_case1_metrics.png", "fig13_case2_metrics.png"),
     "RMSE and MAE bars; a diverged run's bars are hollow and hatched"),
    (("fig08_case1_control.png", "case2_control_inputs.png"),
     "control inputs, one column per method and one row per channel on one y-scale (set by the "
     "runs that finished), so magnitudes compare: a 1-s moving average inside its 1-s min-max band "
     "(raw for a run shorter than 10 s); what lies off scale is said with its peak; a run that "
     "stopped within the first quarter has its own time axis"),
    (("sensitivity_o_case1.png", "sensitivity_o_case2.png", "sensitivity_h_case1.png",
      "sensitivity_h_case2.png"),
     "RMSE against o or h; filled circle: ok, hollow square: lost, X in the strip above the axes: "
     "diverged (its RMSE is not drawn)"),
    (("sto_discretization_case1.png", "sto_discretization_case2.png"),
     "explicit against implicit STO, one whole-run panel each, the truth drawn on top"),
    (("studies/case2_mechanism.png",), "every run of the case-2 mechanism table, first 70 s"),
    (("studies/case2_gain_map_map.png", "studies/case2_o_map_map.png"),
     "outcome maps over two gains (cell colour: outcome, text: RMSE)"),
    (("studies/case1_residual_sensitivity.png",),
     "final 20 s MAE against the plant's d2 = d3 with a 1/d reference line; the legend says how "
     "closely the methods' lines coincide"),
    (("studies/sto_eso_window_rmse_case1.png",), "1-s sliding-window RMSE of the estimates, case 1"),
    (("studies/robustness_mc_paper.png", "studies/robustness_mc.png"),
     "Monte Carlo RMSE and final 20 s MAE per case and method (every draw a point when fewer "
     "than 20 draws: filled ok, hollow lost, as in the other figures; diverged runs counted below "
     "the axis), with the 1 m line above which a run is lost"),
]


def _figure_list(names, prefix="../figures/"):
    """The figure list of the report: only figures that exist (``names``: paths under
    ``figures/``; None lists every entry), each a link (``prefix``: from the page to
    ``figures/``)."""
    out = []
    for pats, what in FIGURES:
        have = [p for p in pats if names is None or p in names]
        if have:
            out.append("- " + ", ".join(f"[`{p}`]({prefix}{p})" for p in have) + f": {what}.")
    if names is not None and any(n.startswith("remus100_") for n in names):
        out.append("- `remus100_*.png` (in `figures/`): the same set for the remus100 vehicle.")
    return out


#: The pages REPORT.md links (paths relative to REPORT.md's folder) and their titles.
PAGES = {"case2": ("report/case2_divergence.md", "Why case 2 diverges with the paper's gains"),
         "residual": ("report/case1_residual.md", "The residual of case 1"),
         "observers": ("report/observers.md", "Disturbance observers: convergence time and steady accuracy"),
         "limits": ("report/actuator_limits.md", "Every method under actuator limits near real authority"),
         "tuned": ("report/searched_gains.md", "Gains from a short search (not a tuning)"),
         "mc": ("report/monte_carlo.md", "Monte Carlo over the plant model"),
         "extensions": ("report/extensions.md", "Beyond the paper: the controller extensions"),
         "sea": ("report/in_the_sea.md", "In the sea: current, noise, delay, survey"),
         "field": ("report/field_targets.md", "In the sea: the field configuration against its targets"),
         "metrics": ("report/appendix_metrics.md", "Appendix A: all metrics"),
         "sensitivity": ("report/appendix_sensitivity.md", "Appendix B: sensitivity to o and h"),
         "sto": ("report/appendix_sto.md", "Appendix C: super-twisting observer, explicit against implicit"),
         "figures": ("report/figures.md", "Figures")}


def _link(key, text=None):
    path, title = PAGES[key]
    return f"[{text or title}]({path})"


def _page(key, lines):
    """A linked page: its title, a link back, its lines; figure paths named in code spans
    (`figures/...png`) become links relative to the page."""
    import re
    path, title = PAGES[key]
    up = "../" * path.count("/")
    body = "\n".join(lines)
    body = re.sub(r"`(figures/[\w./-]+\.png)`", lambda m: f"[{m.group(1)}]({up}{m.group(1)})", body)
    return f"# {title}\n\n[Back to the report]({up}REPORT.md)\n\n{body}\n"


def _observers_by_master():
    """The observers' case-1 surge estimation error of the paper's law under Gauss-Seidel
    and Jacobi, from the committed extensions benchmark (``[]`` when it is absent)."""
    from . import extensions_report as ext
    doc = ext.load()
    if doc is None:
        return []
    cells = []
    for m in OBSERVER_METHODS[::-1]:
        name = OBSERVER_LABELS[m]
        v = {}
        for ma in ("gauss-seidel", "jacobi"):
            r = ext._pick(doc["rows"], preset="benchmark", limits="none", law="paper", master=ma,
                          case=1, method=m)
            if r and "est_rms_u" in r[0]:
                v[ma] = r[0]["est_rms_u"]
        if len(v) == 2:
            cells.append(f"{name} {_f(v['gauss-seidel'], 3)} N under Gauss-Seidel, {_f(v['jacobi'], 3)} N "
                         "under Jacobi")
    if not cells:
        return []
    return [f"The stepping order matters here too: the RMS surge estimation error over 60-99 s in "
            f"case 1 (committed extensions benchmark, commit {doc['commit']}) is " + "; ".join(cells)
            + ": the paper's observers integrate the command they computed, which a Jacobi master "
            "applies one step later (`observer_force = 2` removes this, see Beyond the paper). "]


def _findings_md(bench, studies, facts, sec, jacobi, remus):
    """One short section per finding, each with a link to its page."""
    from ..studies.tune import LIMITS
    out = []
    dep = order_dependence(bench, jacobi)
    if jacobi:
        out += ["## The stepping order decides case 2", "",
                "The same benchmark runs stepped Gauss-Seidel (the controller's command of t_k "
                "reaches the plant in the same step) and Jacobi (the plant gets the command of "
                "t_k-1, as libcosim, fmpy.ssp and parallel masters do):", ""]
        out += _table(("case", "method", "Gauss-Seidel", "RMSE [m]", "Jacobi", "RMSE [m]"),
                      [(c, m, _short_status(bench[(c, m)]), _f(bench[(c, m)]["tracking"]["rmse"]),
                        _short_status(jacobi[(c, m)]), _f(jacobi[(c, m)]["tracking"]["rmse"]))
                       for c in sorted({c for c, _ in bench}) for m in ORDER if (c, m) in jacobi])
        out += ["", ("Outcomes that depend on the stepping order: " + "; ".join(
            f"case {c} {m} ({g} under Gauss-Seidel, {j} under Jacobi)" for c, m, g, j in dep) + ". "
            "A one-step delay of 0.01 s decides whether case 2 diverges: it is knife-edge, and "
            "every statement about case 2 in this report holds for the stepping order it names "
            "(Gauss-Seidel unless it says Jacobi)." if dep else
            "No outcome depends on the stepping order."), ""]
    notes = findings({"benchmark": bench}, studies)
    c2 = facts.get("case2")
    if sec.get("case2"):
        out += ["## Why case 2 diverges with the paper's gains (Gauss-Seidel)", ""]
        if c2:
            out += [f"At t = 0 the yaw-rate command of (7) is r_d = {_f(c2['r_d0'], 3)} rad/s, of which "
                    f"{_f(c2['terms'][2], 3)} rad/s come from the unbounded term -v_p y_e cos(theta_r) "
                    f"(v_p = {_f(c2['v_p'], 3)} m/s, y_e = {_f(c2['y_e0'], 3)} m); the spin becomes sway "
                    "through m1 u r, which (7) neglects. Changing one thing: "
                    + ", ".join(f"{k}: {v}" for k, v in c2["outcomes"].items()) + ". "]
        out += [f"Runs, figure and the maps over gains and o: {_link('case2', 'the case-2 page')}.", ""]
    res = facts.get("residual")
    if sec.get("residual"):
        out += ["## The residual of case 1", ""]
        if res:
            out += [f"Every method ends with a final 20 s MAE of {_f(res['lo'], 3)}-{_f(res['hi'], 3)} m: the "
                    f"steady state of (7) for a vehicle that crabs (sideslip {_f(res['beta'], 3)} rad gives "
                    f"y_e = {_f(res['ye'], 3)} m, attack {_f(res['alpha'], 3)} rad gives z_e = {_f(res['ze'], 3)} m). "
                    f"It falls like 1/d with the plant's d2 = d3 ({_f(res['mae_dmax'], 3)} m at "
                    f"{res['dmax']:g} kg/s). "]
        out += [f"Table, steady-state check and figure: {_link('residual', 'the residual page')}.", ""]
    obs = facts.get("observers", {}).get(1)
    if sec.get("observers"):
        out += ["## Disturbance observers", ""]
        if obs:
            out += [f"Case 1 under a 1-s sliding-window criterion: the STO settles within "
                    f"{_f(obs['sto_settle'], 2)} s after the switches, the ESO after a median "
                    f"{_f(obs['eso_median'], 3)} s; between switches the STO's surge estimate is worse "
                    f"(RMSE {_f(obs['sto_steady_u'], 3)} N against {_f(obs['eso_steady_u'], 3)} N). The "
                    f"explicit STO never settles (steady u RMSE {_f(obs['explicit_steady_u'], 3)} N). "]
        out += _observers_by_master()
        out += [f"Both cases: {_link('observers', 'the observers page')}; explicit against implicit: "
                f"{_link('sto', 'Appendix C')}.", ""]
    lim = facts.get("limits")
    if sec.get("limits"):
        out += ["## Actuator limits near real authority", ""]
        if lim:
            b = lim.get("benchmark", {})
            out += ["With the paper's gains: " + "; ".join(
                f"{p} (X_max {d['limits']['X_max']:g} N, M_max = N_max {d['limits']['M_max']:g} N.m): "
                f"{d['diverged']} of {d['n']} diverge" for p, d in lim.items()) + "."
                + (f" Unlimited, case 1 commands peak surge forces of {_f(b['peak_X_lo'] / 1e3, 2)}-"
                   f"{_f(b['peak_X_hi'] / 1e3, 2)} kN on the benchmark vehicle (m1 = "
                   f"{PRESETS['benchmark']['m1']:g} kg)." if b.get("peak_X_hi") else "")
                + (f" Without limits remus100 tracks in {sum(_ok(m) for m in remus.values())} of "
                   f"{len(remus)} runs." if remus is not None else "") + " "]
        out += [f"Per run: {_link('limits', 'the limits page')}.", ""]
    tu = facts.get("tuned")
    if sec.get("tuned"):
        out += ["## Gains from a short search", ""]
        if tu:
            out += ["A short differential-evolution search, not a tuning, under the comparison limits: "
                    + "; ".join(f"{p} (X_max {LIMITS[p]['X_max']:g} N, M_max = N_max {LIMITS[p]['M_max']:g} "
                                f"N.m): {d['evaluations']} candidates per method"
                                + (f", with the searched gains {d['still_diverge']}"
                                   if d.get("still_diverge") else "")
                                for p, d in tu.items()) + ". "]
        out += [f"Gains and every run: {_link('tuned', 'the searched-gains page')}; "
                f"Monte Carlo of the searched gains: {_link('mc', 'the Monte Carlo page')}.", ""]
    if notes:
        frag = [n for n in notes if n.startswith("- Fragile default")]
        out += ["## Other findings", ""] + [n.replace("(Appendix B)", f"({_link('sensitivity', 'Appendix B')})")
                                             for n in notes if not n.startswith("- Fragile default")]
        if frag:
            out.append(f"- {len(frag)} default settings that track are fragile to o or h: "
                       f"{_link('sensitivity', 'Appendix B')}.")
        out.append("")
    return out


def _beyond_md(ext_doc, sea_doc, field_doc=None):
    """The short 'Beyond the paper' section of REPORT.md: the field configuration against
    its targets (:mod:`harness.paper.field_report`) first, then counts and links."""
    from . import extensions_report as ext, field_report, sea_report as sea
    out = field_report.beyond(field_doc, _link("field", "the field targets page"))
    if ext_doc is not None:
        rows = ext_doc["rows"]
        flags = ", ".join(f"`{k} = {v}`" for k, v in ext_doc["extensions"].items())
        out += [f"**Controller extensions** ({flags}; committed benchmark of commit {ext_doc['commit']}): "
                "runs that track, 4 methods x 2 cases x 3 masters (Gauss-Seidel, Jacobi, libcosim):", ""]
        table = []
        for preset in ("benchmark", "remus100"):
            for limits in ("none", "realistic"):
                cells = [preset, limits]
                for law in ("paper", "extensions"):
                    ok, n = ext._count(ext._pick(rows, preset=preset, law=law, limits=limits))
                    cells.append(f"{ok}/{n}")
                table.append(cells)
        out += _table(("preset", "limits", "paper's law", "extensions"), table) + [""]
        dep = ext.master_dependent(rows)
        out += ["- " + ext.verdict(ext_doc)]
        out += ["- Outcomes that depend on the master: " + ("; ".join(
            f"{p} {'no limits' if li == 'none' else li + ' limits'}, {law} law, case {c} {m} ("
            + ", ".join(f"{ma} {st}" for ma, st in d.items()) + ")" for p, li, law, c, m, d in dep)
            if dep else "none") + "."]
        mc = []
        for scheme, path in ext.MC_FILES.items():
            m = ext.load(path)
            if m and "Proposed" in m["counts"]:
                c = m["counts"]["Proposed"]
                mc.append(f"{scheme} " + ", ".join(f"case {k} {c[k]['ok']}/{c[k]['n']}" for k in sorted(c)))
        if mc:
            out += ["- Monte Carlo (+-20 % plant masses and damping, realistic limits): Proposed with the "
                    "extensions tracks in " + "; ".join(mc) + "."]
        out += [f"- Design, feasibility, observers under Jacobi, every run: {_link('extensions', 'the extensions page')}.", ""]
    if sea_doc is not None:
        rows = sea_doc["rows"]
        parts = []
        for law in sea.LAWS:
            for scheme in sorted({r["scheme"] for r in rows}):
                sel = [r for r in rows if r["law"] == law and r["scheme"] == scheme]
                conv = sum(r["status"] == "ok" and r["final_mae"] <= 0.2 for r in sel)
                parts.append(f"{law} law, {scheme} {conv}/{len(sel)}")
        out += [f"**In the sea** ({len(rows)} scenario runs of Proposed: current, navigation noise, delay, "
                "reduced limits, four paths, both presets, realistic limits): runs that converge "
                "(last-window error <= 0.2 m): " + "; ".join(parts) + f". {_link('sea', 'The In the sea page')}.", ""]
    out += [f"**Studies of this run**: {_link('case2', 'case-2 mechanism and maps')}, "
            f"{_link('residual', 'case-1 residual')}, {_link('observers', 'observers')}, "
            f"{_link('limits', 'actuator limits')}, {_link('tuned', 'searched gains')}, "
            f"{_link('mc', 'Monte Carlo robustness')}.", ""]
    return out


def report_pages(main, studies, meta, study=None):
    """REPORT.md and the pages it links: ``{path relative to results/: text}``.

    Parameters
    ----------
    main : dict
        ``main[preset][(case, method)]`` = metrics of the default runs.
    studies : dict
        ``{"o": {...}, "h": {...}, "sto": {...}, "jacobi": {...}}`` with
        ``[(case, method)][value]`` metrics (``"jacobi"``: the benchmark runs stepped Jacobi,
        keyed ``"jacobi"``); optional ``"tv_common"``: ``{case: common_tv(...)}``.
    meta : dict
        Run facts: ``commit``, ``date``, ``wall_time_s``, ``h``, ``T``, ``jobs``.
    study : dict, optional
        What :func:`harness.paper.study_report.study_sections` returns: ``facts`` (for the
        summary) and ``sections`` (Markdown line lists by topic).
    """
    from . import extensions_report, field_report, sea_report
    bench = main["benchmark"]
    rows = claims(bench, studies.get("tv_common"))
    facts = (study or {}).get("facts", {})
    sec = (study or {}).get("sections", {})
    jacobi = _jacobi(studies)
    remus = main.get("remus100")
    out = ["# Reproduction report: Yuan et al., Machines 2026, 14(3), 354", "",
           f"`python -m harness paper`, {meta['date']}, commit {meta['commit']}: {meta['runs']} runs "
           f"in {meta['wall_time_s']:.0f} s with {meta['jobs']} worker(s); h = {meta['h']} s, "
           f"T = {meta['T']} s, the paper's gains, o = 1, implicit STO (SPEC 2-4), stepped "
           f"Gauss-Seidel unless a line says Jacobi. Outcomes (`harness.metrics.classify`): "
           f"`diverged` = stopped early; `lost` = finished with the final 20 s mean error above "
           f"{LOST_MAE:g} m; `ok` otherwise.", "",
           "## Summary", ""]
    out += summary(bench, rows, facts, remus, jacobi) + [""]
    out += ["## Paper claims against this run (benchmark vehicle, Gauss-Seidel)", "",
            "The claim column quotes the paper (section, figure or abstract)."]
    out += [""] + _table(("#", "claim (the paper's words)", "paper", "measured", "verdict"),
                         [(i + 1, r[0], r[1], r[2] + f" [{i + 1}]", r[3]) for i, r in enumerate(rows)])
    out += ["", "Notes (criteria and reasons):", ""]
    out += [f"{i + 1}. {r[4][0].upper() + r[4][1:]}." for i, r in enumerate(rows)] + [""]
    out += _findings_md(bench, studies, facts, sec, jacobi, remus)
    out += ["## Beyond the paper", ""]
    ext_doc, sea_doc, field_doc = extensions_report.load(), sea_report.load(), field_report.load()
    out += _beyond_md(ext_doc, sea_doc, field_doc)
    out += ["## Figures and appendices", "",
            f"- {_link('figures', 'Every figure')} (in `figures/`), among them "
            "[the control inputs](figures/fig08_case1_control.png), "
            "[the position errors](figures/fig06_case1_position_errors.png) and "
            "[the 3-D paths](figures/fig05_case1_trajectory3d.png) of case 1.",
            f"- {_link('metrics')} (both vehicles); {_link('sensitivity')}; {_link('sto')}; "
            f"metrics of every run: `metrics.json`, `metrics.md`.", ""]
    pages = {"REPORT.md": "\n".join(out)}
    for key in ("case2", "residual", "observers", "limits", "tuned", "mc"):
        if sec.get(key):
            extra = sec.get({"case2": "case2_maps", "observers": "observers_tables",
                             "limits": "limits_tables", "tuned": "tuned_tables"}.get(key, ""), [])
            pages[PAGES[key][0]] = _page(key, sec[key] + extra)
    pages[PAGES["extensions"][0]] = _page("extensions", extensions_report.section(ext_doc)
                                          + [""] + extensions_report.appendix(ext_doc))
    pages[PAGES["sea"][0]] = _page("sea", sea_report.section(sea_doc))
    pages[PAGES["field"][0]] = _page("field", field_report.page(field_doc))
    app = ["Benchmark vehicle:", "", metrics_table(bench), ""]
    for preset, runs in main.items():
        if preset != "benchmark":
            app += [f"## {preset} vehicle (the paper's gains, not tuned for it)", "", metrics_table(runs), ""]
    if jacobi:
        app += ["## Benchmark vehicle stepped Jacobi", "", metrics_table(jacobi), ""]
    pages[PAGES["metrics"][0]] = _page("metrics", app)
    sens = _sensitivity_appendix(studies)
    cut = next((i for i, ln in enumerate(sens) if ln.startswith("## Appendix C")), len(sens))
    frag = [n for n in findings({"benchmark": bench}, studies) if n.startswith("- Fragile default")]
    pages[PAGES["sensitivity"][0]] = _page("sensitivity", [ln.replace("## Appendix B: s", "## S")
                                                           for ln in sens[:cut]] + frag)
    pages[PAGES["sto"][0]] = _page("sto", sens[cut + 1:])
    pages[PAGES["figures"][0]] = _page("figures", [
        "In every time-series figure a diverged run ends in an X at its last sample, inside the "
        "axes, and a lost run in a hollow circle; the legend entry says which.", ""]
        + _figure_list(meta.get("figures")))
    return pages


def report(main, studies, meta, study=None):
    """The text of REPORT.md (:func:`report_pages` gives it with the pages it links)."""
    return report_pages(main, studies, meta, study)["REPORT.md"]


def _sensitivity_appendix(studies):
    out = []
    for key, label in (("o", "the constant o of (7)"), ("h", "the communication step h [s]")):
        st = studies.get(key)
        if not st:
            continue
        values = sorted({v for d in st.values() for v in d})
        out += [f"## Appendix B: sensitivity to {label}", "",
                "RMSE of abs(e) [m], benchmark vehicle; *italic*: lost; a diverged run stopped early, "
                "so the cell gives where it stopped, not its RMSE.", "",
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
        out += ["## Appendix C: super-twisting observer, explicit against implicit discretisation", "",
                "Proposed, benchmark vehicle. TV: total variation of the estimate (chattering shows "
                "as a large TV); both over the run's own duration (`until`).", "",
                "| case | discretisation | outcome | until [s] | est. RMSE u / q / r | "
                "est. TV u / q / r | max convergence time [s] |", "|---|---|---|---|---|---|---|"]
        for (case, _), d in sorted(sto.items()):
            for disc, m in sorted(d.items()):
                est = m.get("estimation", {})
                conv = _conv_times(m)
                fin = [c for c in conv if c is not None]
                out.append(f"| {case} | {disc} | {_short_status(m)} | {_f(m.get('t_reached'), 4)} | "
                           + " / ".join(_f(est.get(f'rmse_{c}'), 3) for c in CHANNELS) + " | "
                           + " / ".join(_f(x, 3) for x in est.get("estimate_total_variation", []))
                           + f" | {_f(max(fin) if fin and len(fin) == len(conv) else None, 3)}"
                           + (f" ({len(conv) - len(fin)} of {len(conv)} n/c)" if len(fin) < len(conv) else "")
                           + " |")
        out.append("")
    return out


def findings(main, studies):
    """Data-driven notes: runs that diverged or lost track and what changes it,
    how fragile the defaults are, how close the methods are, and the STO transient."""
    notes = []
    bench = main.get("benchmark", {})
    for (case, method), m in sorted(bench.items()):
        if _ok(m):
            continue
        fix = []
        for key in ("o", "h"):
            for v, sm in sorted(studies.get(key, {}).get((case, method), {}).items()):
                if _ok(sm):
                    fix.append(f"{key} = {v:g}")
        notes.append(f"- Case {case}, {METHOD_LABELS[method]}: {_short_status(m)} ({classify(m)[1]})."
                     + (f" It tracks with {', '.join(fix)} (Appendix B)." if fix else
                        " No studied value of o or h makes it track (Appendix B)."))
    for key, label in (("o", "o"), ("h", "h")):
        for (case, method), d in sorted(studies.get(key, {}).items()):
            if not _ok(bench.get((case, method), {"status": "?"})):
                continue
            bad = [v for v, m in sorted(d.items()) if not _ok(m)]
            if bad:
                notes.append(f"- Fragile default: case {case}, {METHOD_LABELS[method]} tracks at the "
                             f"default but not with {label} = {', '.join(f'{v:g}' for v in bad)}.")
    for case in sorted({c for c, _ in bench}):
        ok = {m: bench[(case, m)]["tracking"]["rmse"] for m in ORDER if _ok(bench[(case, m)])}
        if len(ok) > 1:
            lo, hi = min(ok.values()), max(ok.values())
            notes.append(f"- Case {case}: the RMSE of the methods that track spans {_f(lo, 4)}-{_f(hi, 4)} m "
                         f"({100 * (hi - lo) / lo:.1f} %): the initial transient dominates it and the "
                         "methods differ little.")
        kin = bench.get((case, "Proposed"), {}).get("kinematic")
        if kin and kin["x_e_sign_changes"] > 100:
            notes.append(f"- Case {case}: the virtual command u_d of (7) is discontinuous: its term "
                         "k_y abs(y_e) sign(x_e) / (o + abs(x_e)) jumps whenever x_e changes sign (in the "
                         f"Proposed run {kin['x_e_sign_changes']} times; largest one-step change of u_d "
                         f"{_f(kin['max_step_u_d'], 3)} m/s), and the DSC derivative (13) turns each jump "
                         "into an acceleration: the surge force of Methods 3 and 4 chatters although their "
                         "dynamic-level law is continuous (Fig. 8).")
    return notes
