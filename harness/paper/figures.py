"""PNG counterparts of the paper's Figures 3-13 (matplotlib, headless).

Each function takes run results (:class:`harness.cosim.master.RunResult`, keyed by
method name or any label) or metrics and writes one PNG; :func:`paper_figures`
writes the whole set of a case, :func:`run_figures` the standard figures of a
single run (``auv-harness plot RUN.csv``). File names carry the paper's figure
number; the case-2 control inputs, which the paper does not show, are
``case2_control_inputs.png``.

Conventions in every figure: a run that diverged (stopped early) ends in a
black-edged ``X`` where its curve stops and its legend entry says
``diverged at t = ...``; a run that finished but lost the track (mean error of
the final window above 1 m: the last 20 s, or the last half of a run shorter than
40 s, :func:`harness.metrics.classify`) ends in a hollow circle and says ``lost``. Legends sit
outside the data. Truncated runs are never drawn as if their error were
comparable with finished ones.
"""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import ScalarFormatter  # noqa: E402
from scipy.ndimage import maximum_filter1d, minimum_filter1d, uniform_filter1d  # noqa: E402

from ..cases import CASES, METHOD_LABELS  # noqa: E402
from ..metrics import LOST_MAE, LOST_WINDOW, classify, final_mae, final_window  # noqa: E402

__all__ = ["disturbance_estimates", "filter_performance", "trajectories_3d",
           "position_errors", "metric_bars", "control_inputs", "paper_figures",
           "run_figures", "sensitivity", "sto_comparison", "run_outcome", "filter_run"]

COLORS = {"BSMC": "tab:orange", "BDSC_ESO": "tab:green", "NTSMC": "tab:purple",
          "Proposed": "tab:red"}
STYLES = {"BSMC": ":", "BDSC_ESO": "-.", "NTSMC": "--", "Proposed": "-"}
MARKERS = {"BSMC": "o", "BDSC_ESO": "^", "NTSMC": "s", "Proposed": "."}
#: Length of the raw-command zoom of the control-input figures [s].
ZOOM_WINDOW = 0.25
CH = (("u", "tau_du", "N"), ("q", "tau_dq", "N.m"), ("r", "tau_dr", "N.m"))
#: Window of the moving average and envelope of control inputs [s].
SMOOTH_WINDOW = 1.0
#: Start-up time excluded from the y-range of full-run panels [s] (clipped peaks
#: are annotated with value and time).
STARTUP = 2.0


def _save(fig, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _final(res):
    """``(window [s], MAE [m])`` of the final window of a run with samples
    (:func:`harness.metrics.final_mae`)."""
    e = np.linalg.norm(res.columns(("x", "y", "z")) - res.columns(("x_r", "y_r", "z_r")), axis=1)
    return final_window(res.spec.end_time), final_mae(res.time, e, res.spec.end_time)


def run_outcome(res):
    """``ok``, ``lost`` or ``diverged`` of a :class:`harness.cosim.master.RunResult`
    (the rule of :func:`harness.metrics.classify`)."""
    if not len(res.data):
        return "diverged"
    window, mae = _final(res)
    return classify({"status": res.status, "message": res.message,
                     "tracking": {"final_mae_20s": mae, "final_window_s": window}})[0]


def _tag(res):
    out = run_outcome(res)
    if out == "diverged":
        t_end = res.time[-1] + res.spec.h if len(res.data) else 0.0
        return f" (diverged at t = {t_end:.1f} s)"
    if out == "lost":
        window, mae = _final(res)
        return f" (lost: last {window:g} s error {mae:.3g} m)"
    return ""


def _label(key, res, prefix=""):
    return prefix + METHOD_LABELS.get(key, str(key)) + _tag(res)


def _color(key, i=0):
    return COLORS.get(key, f"C{i % 10}")


def _mark_end(ax, x, y, res, color, z=None):
    """The end marker of a diverged (X) or lost (hollow circle) run."""
    out = run_outcome(res)
    if out == "ok" or not len(x):
        return
    kw = (dict(marker="X", ms=10, mfc=color, mec="k", mew=1.2) if out == "diverged"
          else dict(marker="o", ms=9, mfc="none", mec=color, mew=2))
    if z is None:
        ax.plot([x[-1]], [y[-1]], ls="none", zorder=6, clip_on=False, **kw)
    else:
        ax.plot([x[-1]], [y[-1]], [z[-1]], ls="none", zorder=6, **kw)


def _end_legend(results):
    """Proxy legend entries explaining the end markers that occur."""
    outs = {run_outcome(r) for r in results}
    handles = []
    if "diverged" in outs:
        handles.append(Line2D([], [], ls="none", marker="X", ms=9, mfc="0.6", mec="k",
                              label="X: where a diverged run stopped"))
    if "lost" in outs:
        windows = sorted({_final(r)[0] for r in results if run_outcome(r) == "lost"})
        last = f"last {windows[0]:g} s" if len(windows) == 1 else "final-window"
        handles.append(Line2D([], [], ls="none", marker="o", ms=8, mfc="none", mec="0.3", mew=2,
                              label=f"o: end of a lost run ({last} error > {LOST_MAE:g} m)"))
    return handles


def _legend_below(fig, axes, extra=(), ncol=2, sort=False):
    handles, labels = [], []
    for ax in np.ravel(axes):
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels and not lab.startswith("_"):
                handles.append(h)
                labels.append(lab)
    if sort:
        pairs = sorted(zip(labels, handles), key=lambda p: p[0])
        labels, handles = [p[0] for p in pairs], [p[1] for p in pairs]
    handles += list(extra)
    labels += [h.get_label() for h in extra]
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=ncol,
               fontsize=8, frameon=False)


def _longest(results):
    """The result that ran furthest (a diverged run stops early)."""
    return max(results.values(), key=lambda r: len(r.data))


def _title(res, what):
    s = res.spec
    return f"Case {s.case}, {s.preset}: {what}"


def _robust_ylim(ax, series, t_from=STARTUP, pad=0.1, q=0.0):
    """y-limits over the samples after ``t_from`` (between the quantiles ``q`` and
    ``1 - q``); returns ``(value, time)`` of the largest sample left outside, or None."""
    late = [y[t >= t_from] for t, y in series if len(t)]
    late = np.concatenate(late) if late else np.empty(0)
    late = late[np.isfinite(late)]
    if not late.size:
        return None
    lo, hi = (np.quantile(late, [q, 1 - q]) if q else (late.min(), late.max()))
    span = hi - lo or max(abs(hi), 1e-9)
    lo, hi = lo - pad * span, hi + pad * span
    ax.set_ylim(lo, hi)
    worst = None
    for t, y in series:
        out = (y < lo) | (y > hi)
        if out.any():
            i = np.argmax(np.where(out, np.abs(y), -np.inf))
            if worst is None or abs(y[i]) > abs(worst[0]):
                worst = (float(y[i]), float(t[i]))
    return worst


def _note_peak(ax, peak, unit):
    if peak is not None:
        ax.text(0.01, 0.97, f"clipped: peak {peak[0]:.3g} {unit} at t = {peak[1]:.2f} s",
                transform=ax.transAxes, fontsize=7, va="top", color="0.3",
                bbox=dict(fc="white", ec="none", alpha=0.7, pad=1))


def _zoom_windows(res, switches):
    """Windows after the switching instants that the longest run ``res`` reached."""
    t_end = res.time[-1] if len(res.data) else 0.0
    return [(ts - 1.0, ts + 5.0) for ts in switches if ts < t_end]


def _estimate_panels(curves, path, what, switches):
    """True lumped disturbance and estimates, one row per actuated channel: the whole
    run and a zoom after each switching instant. ``curves`` is a list of
    ``(key, result, label prefix, matplotlib kwargs)``."""
    ref = max((r for _, r, _, _ in curves), key=lambda r: len(r.data))
    windows = _zoom_windows(ref, switches)
    fig, axes = plt.subplots(3, 1 + len(windows), figsize=(12, 8.5), squeeze=False,
                             gridspec_kw=dict(width_ratios=[2.2] + [1] * len(windows)))
    for row, (c, true, unit) in enumerate(CH):
        for col in range(1 + len(windows)):
            ax = axes[row, col]
            lo, hi = (-np.inf, np.inf) if col == 0 else windows[col - 1]

            def part(r, name):     # the samples of the panel (zooms draw only their window)
                sel = (r.time >= lo - 0.5) & (r.time <= hi + 0.5)
                return r.time[sel], r.column(name)[sel]
            ax.plot(*part(ref, true), "k-", lw=2.2, label="true disturbance")
            for i, (key, r, prefix, style) in enumerate(curves):
                ax.plot(*part(r, true + "_hat"), label=_label(key, r, prefix), **style)
                _mark_end(ax, *part(r, true + "_hat"), r, style.get("color", f"C{i}"))
            ax.grid(alpha=0.3)
            if col == 0:
                peak = _robust_ylim(ax, [(ref.time, ref.column(true))]
                                    + [(r.time, r.column(true + "_hat")) for _, r, _, _ in curves])
                _note_peak(ax, peak, unit)
                ax.set_ylabel(f"{true} [{unit}]")
            else:
                t0, t1 = windows[col - 1]
                ax.set_xlim(t0, t1)
                inside = [(r.time, r.column(n)) for r in [ref] + [r for _, r, _, _ in curves]
                          for n in (true, true + "_hat")]
                _robust_ylim(ax, [(t[(t >= t0) & (t <= t1)], y[(t >= t0) & (t <= t1)])
                                  for t, y in inside], t_from=-np.inf)
                if row == 0:
                    ax.set_title(f"zoom: switch at {t0 + 1:g} s", fontsize=9)
        axes[row, 0].set_xlim(0.0, 1.01 * ref.spec.end_time)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].set_title(_title(ref, what))
    _legend_below(fig, axes, _end_legend([r for _, r, _, _ in curves]), ncol=3)
    fig.tight_layout()
    return _save(fig, path)


def disturbance_estimates(results, path):
    """Figs. 3 and 9: lumped disturbance estimates (ESO of Method 2, STO of
    Method 4) against the truth, per actuated channel, with zooms after the
    switching instants."""
    curves = [(m, results[m], f"{kind}, ", dict(ls=ls, color=COLORS[m], lw=1))
              for m, kind, ls in (("BDSC_ESO", "ESO", "--"), ("Proposed", "STO", "-"))
              if m in results]
    case = next(iter(results.values())).spec.case
    return _estimate_panels(curves, path, "disturbance estimation", CASES[case].switches)


def filter_run(results):
    """The run Figs. 4/10 show: the Proposed run if it converged, else the first
    converged DSC method (NTSMC, BDSC-ESO); with a note when it is not Proposed."""
    for m in ("Proposed", "NTSMC", "BDSC_ESO"):
        if m in results and run_outcome(results[m]) == "ok":
            if m == "Proposed":
                return m, ""
            return m, f"Proposed{_tag(results['Proposed'])}; showing a converged run"
    m = "Proposed" if "Proposed" in results else next(iter(results))
    return m, "no DSC run converged; this one" + (_tag(results[m]) or " is shown as is")


def filter_performance(res, path, note=""):
    """Figs. 4 and 10: virtual commands of (7) and their DSC-filtered values,
    and the filtering error ``v_df - v_d`` (surge in m/s, pitch and yaw rate in rad/s)."""
    fig, axes = plt.subplots(5, 1, figsize=(9, 11), sharex=True)
    t = res.time
    for ax, (c, unit) in zip(axes, (("u", "m/s"), ("q", "rad/s"), ("r", "rad/s"))):
        ax.plot(t, res.column(c + "_d"), "k-", lw=2, label="v_d (filter input)")
        ax.plot(t, res.column(c + "_df"), "r--", lw=1, label="v_df (filter output)")
        _mark_end(ax, t, res.column(c + "_df"), res, "r")
        ax.set_ylabel(f"{c}_d, {c}_df [{unit}]")
        ax.grid(alpha=0.3)
    axes[3].plot(t, res.column("u_df") - res.column("u_d"), lw=1, color="C0", label="e_f,u = u_df - u_d")
    axes[3].set_ylabel("e_f,u [m/s]")
    for c, col in (("q", "C1"), ("r", "C2")):
        axes[4].plot(t, res.column(c + "_df") - res.column(c + "_d"), lw=1, color=col,
                     label=f"e_f,{c} = {c}_df - {c}_d")
    axes[4].set_ylabel("e_f,q, e_f,r [rad/s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    title = f"DSC filters, {METHOD_LABELS.get(res.spec.method, res.spec.method)}{_tag(res)}"
    axes[0].set_title(_title(res, title) + (f"\n({note})" if note else ""), fontsize=10)
    axes[-1].set_xlabel("t [s]")
    return _save(fig, path)


def trajectories_3d(results, path):
    """Figs. 5 and 11: the reference and the vehicle paths in 3-D (z down)."""
    fig = plt.figure(figsize=(8, 7.5))
    ax = fig.add_subplot(projection="3d")
    any_res = _longest(results)
    ax.plot(any_res.column("x_r"), any_res.column("y_r"), any_res.column("z_r"), "k-", lw=2.5,
            label="reference")
    for i, (m, r) in enumerate(results.items()):
        ax.plot(r.column("x"), r.column("y"), r.column("z"), color=_color(m, i), lw=1,
                ls=STYLES.get(m, "-"), label=_label(m, r))
        _mark_end(ax, r.column("x"), r.column("y"), r, _color(m, i), z=r.column("z"))
    ax.invert_zaxis()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m] (down)")
    ax.set_title(_title(any_res, "trajectory tracking"))
    _legend_below(fig, [ax], _end_legend(results.values()))
    return _save(fig, path)


def position_errors(results, path):
    """Figs. 6 and 12: earth-frame position errors per axis."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for i, (m, r) in enumerate(results.items()):
        for ax, a in zip(axes, "xyz"):
            e = r.column(a) - r.column(a + "_r")
            ax.plot(r.time, e, color=_color(m, i), ls=STYLES.get(m, "-"), lw=1, label=_label(m, r))
            _mark_end(ax, r.time, e, r, _color(m, i))
    for ax, a in zip(axes, "xyz"):
        ax.set_ylabel(f"{a} - {a}_r [m]")
        ax.grid(alpha=0.3)
    axes[0].set_title(_title(_longest(results), "position errors"))
    axes[-1].set_xlabel("t [s]")
    _legend_below(fig, axes, _end_legend(results.values()))
    fig.tight_layout()
    return _save(fig, path)


def metric_bars(metrics, path, title=""):
    """Figs. 7 and 13: RMSE and MAE per axis and of |e| for the four methods. A
    diverged run's bars are hollow and hatched (its errors cover only the time
    before it stopped, so they are not comparable); a lost run's are hatched."""
    keys = ("x", "y", "z", "")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    methods = [m for m in METHOD_LABELS if m in metrics]
    width = 0.8 / max(1, len(methods))
    from ..metrics import outcome
    for ax, kind in zip(axes, ("rmse", "mae")):
        for j, m in enumerate(methods):
            tr = metrics[m].get("tracking", {})
            vals = [tr.get(f"{kind}_{k}" if k else kind, np.nan) for k in keys]
            out = outcome(metrics[m])
            tag = {"ok": "", "lost": " (lost)",
                   "diverged": f" (diverged at t = {metrics[m].get('t_reached', 0):.1f} s; "
                               "errors until then)"}[out]
            kw = dict(color=COLORS[m])
            if out == "diverged":
                kw = dict(facecolor="none", edgecolor=COLORS[m], hatch="xx", lw=1.2)
            elif out == "lost":
                kw = dict(color=COLORS[m], hatch="//", edgecolor="k", lw=0.5)
            ax.bar(np.arange(4) + j * width, vals, width, label=METHOD_LABELS[m] + tag, **kw)
        ax.set_xticks(np.arange(4) + 0.4 - width / 2, ["x", "y", "z", "|e|"])
        ax.set_ylabel(f"{kind.upper()} [m]")
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(title)
    _legend_below(fig, axes[:1])
    fig.tight_layout()
    return _save(fig, path)


def _smooth(t, y, h):
    w = max(1, int(round(SMOOTH_WINDOW / h)))
    return (uniform_filter1d(y, w, mode="reflect"), minimum_filter1d(y, w, mode="nearest"),
            maximum_filter1d(y, w, mode="nearest"))


def control_inputs(results, path, title="control inputs", zoom=None):
    """Fig. 8 (and the case-2 counterpart the paper does not show): control inputs
    X, M, N. Left: the whole run as a 1 s moving average (line) inside its 1 s
    min-max envelope (band), so chattering reads as the width of the band and no
    method hides another; start-up peaks are clipped and annotated. Right: the raw
    commands at each communication point (one marker per method, so coinciding
    methods stay visible) in a 0.25 s zoom window (default: from 40 % of the run)."""
    ref = _longest(results)
    t_end = ref.time[-1] + ref.spec.h
    if zoom is None:
        t0 = round(0.4 * t_end, 1)
        zoom = (t0, t0 + min(ZOOM_WINDOW, 0.05 * t_end))
    fig, axes = plt.subplots(3, 2, figsize=(13, 8.5), gridspec_kw=dict(width_ratios=[2.2, 1]))
    order = sorted(results.items(), key=lambda kv: -np.std(kv[1].column("X")) if len(kv[1].data) else 0)
    for row, (n, unit) in enumerate((("X", "N"), ("M", "N.m"), ("N", "N.m"))):
        full, zax = axes[row]
        series, ends = [], []
        for i, (m, r) in enumerate(order):
            if not len(r.data):
                continue
            y = r.column(n)
            avg, lo, hi = _smooth(r.time, y, r.spec.h)
            # the envelope and average vary over the 1 s window: 20 points a window suffice
            step = max(1, int(SMOOTH_WINDOW / r.spec.h / 20))
            keep = np.r_[np.arange(0, len(y), step), len(y) - 1]
            tk, avg, lo, hi = r.time[keep], avg[keep], lo[keep], hi[keep]
            color = _color(m, i)
            full.fill_between(tk, lo, hi, color=color, alpha=0.18, lw=0)
            full.plot(tk, avg, color=color, ls=STYLES.get(m, "-"), lw=1.3, label=_label(m, r))
            ends.append((tk, avg, r, color))
            if run_outcome(r) != "diverged" or all(run_outcome(x) == "diverged" for x in results.values()):
                series += [(tk, lo), (tk, hi)]      # a diverging run does not set the scale
            sel = (r.time >= zoom[0]) & (r.time <= zoom[1])
            zax.plot(r.time[sel], y[sel], color=color, ls=STYLES.get(m, "-"), lw=0.9,
                     marker=MARKERS.get(m, "."), ms=5, mfc="none" if m != "Proposed" else color)
        peak = _robust_ylim(full, series, q=0.001)
        _note_peak(full, peak, unit)
        y0, y1 = full.get_ylim()
        for tk, avg, r, color in ends:           # off-scale ends sit on the edge, said so
            y_end = min(max(avg[-1], y0), y1)
            _mark_end(full, tk, np.r_[avg[:-1], y_end], r, color)
            if y_end != avg[-1]:
                full.annotate(f"{avg[-1]:.3g} (off scale)", (tk[-1], y_end), fontsize=7,
                              xytext=(6, -10 if y_end == y1 else 4), textcoords="offset points",
                              color=color)
        full.set_ylabel(f"{n} [{unit}]")
        full.set_xlim(0, 1.01 * ref.spec.end_time)
        zax.set_xlim(*zoom)
        full.axvspan(*zoom, color="0.85", zorder=0)
        for ax in (full, zax):
            ax.grid(alpha=0.3)
        if row == 0:
            full.set_title(_title(ref, f"{title}: {SMOOTH_WINDOW:g} s moving average and "
                                       "min-max envelope"), fontsize=10)
            zax.set_title(f"commands at each step, {zoom[0]:g}-{zoom[1]:g} s (grey band)", fontsize=10)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    _legend_below(fig, axes[:, 0], _end_legend(results.values()), sort=True)
    fig.tight_layout()
    return _save(fig, path)


def paper_figures(case, results, metrics, folder, prefix=""):
    """The paper's figure set of one case; returns the written paths."""
    folder = Path(folder)
    n = {1: (3, 4, 5, 6, 7), 2: (9, 10, 11, 12, 13)}[case]
    fm, note = filter_run(results)
    control = (folder / f"{prefix}fig08_case1_control.png" if case == 1
               else folder / f"{prefix}case2_control_inputs.png")
    return [
        disturbance_estimates(results, folder / f"{prefix}fig{n[0]:02d}_case{case}_disturbance.png"),
        filter_performance(results[fm], folder / f"{prefix}fig{n[1]:02d}_case{case}_filter.png", note),
        trajectories_3d(results, folder / f"{prefix}fig{n[2]:02d}_case{case}_trajectory3d.png"),
        position_errors(results, folder / f"{prefix}fig{n[3]:02d}_case{case}_position_errors.png"),
        metric_bars(metrics, folder / f"{prefix}fig{n[4]:02d}_case{case}_metrics.png",
                    f"Case {case}: tracking errors"),
        control_inputs(results, control, "control inputs" if case == 1 else
                       "control inputs (no counterpart in the paper)"),
    ]


def run_figures(res, folder, prefix=""):
    """The standard figures of one run: disturbance estimate (methods with an
    observer), DSC filters (methods with filters), 3-D path, position errors and
    control inputs; returns the written paths."""
    folder = Path(folder)
    m = res.spec.method
    results = {m: res}
    out = []
    if m in ("BDSC_ESO", "Proposed"):
        out.append(disturbance_estimates(results, folder / f"{prefix}disturbance.png"))
    if m != "BSMC":
        out.append(filter_performance(res, folder / f"{prefix}filter.png"))
    out += [trajectories_3d(results, folder / f"{prefix}trajectory3d.png"),
            position_errors(results, folder / f"{prefix}position_errors.png"),
            control_inputs(results, folder / f"{prefix}control.png")]
    return out


def sensitivity(table, xlabel, path, title):
    """RMSE of |e| against a swept value, ``table[method] = [(x, rmse, outcome), ...]``
    with outcome ``ok``, ``lost`` or ``diverged``. Finished runs are joined by a line
    (filled circle: ok, hollow square: lost); a diverged run stopped early, so its
    RMSE is not comparable and it is drawn as an ``X`` on the top edge at its x only.
    The y-axis is linear unless the finished RMSEs span more than a factor 20."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ys_all = [y for rows in table.values() for _, y, o in rows if o != "diverged"]
    top = ax.get_xaxis_transform()
    for i, (m, rows) in enumerate(table.items()):
        color = _color(m, i)
        fin = [(x, y, o) for x, y, o in rows if o != "diverged"]
        ax.plot([x for x, _, _ in fin], [y for _, y, _ in fin], color=color,
                ls=STYLES.get(m, "-"), lw=1.2, label=METHOD_LABELS.get(m, m))
        for x, y, o in fin:
            if o == "ok":
                ax.plot(x, y, "o", color=color, ms=6)
            else:
                ax.plot(x, y, "s", mfc="none", mec=color, mew=2, ms=8)
        div = [x for x, _, o in rows if o == "diverged"]
        # a strip above the plot area, one row per method: no y value is implied
        ax.plot(div, [1.04 + 0.05 * i] * len(div), "X", transform=top, color=color, mec="k",
                ms=9, clip_on=False, ls="none")
    if any(o == "diverged" for rows in table.values() for _, _, o in rows):
        ax.text(-0.01, 1.04 + 0.025 * (len(table) - 1), "diverged", transform=ax.transAxes,
                ha="right", va="center", fontsize=8)
    ax.set_xscale("log")
    if ys_all and max(ys_all) / max(min(ys_all), 1e-12) > 20:
        ax.set_yscale("log")
    else:
        fmt = ScalarFormatter(useOffset=False)
        fmt.set_scientific(False)
        ax.yaxis.set_major_formatter(fmt)
        if ys_all:
            lo, hi = min(ys_all), max(ys_all)
            span = hi - lo or 0.05 * hi
            ax.set_ylim(lo - 0.15 * span, hi + 0.15 * span)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("RMSE |e| [m] (finished runs)")
    ax.grid(alpha=0.3, which="both")
    extra = [Line2D([], [], ls="none", marker="o", color="0.4", label="ok"),
             Line2D([], [], ls="none", marker="s", mfc="none", mec="0.4", mew=2,
                    label=f"finished but lost (last {LOST_WINDOW:g} s error > {LOST_MAE:g} m)"),
             Line2D([], [], ls="none", marker="X", color="0.6", mec="k",
                    label="diverged (stopped early; RMSE not comparable, not drawn)")]
    any_div = any(o == "diverged" for rows in table.values() for _, _, o in rows)
    ax.set_title(title, pad=8 + (16 * len(table) if any_div else 0))
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator
    xs = sorted({x for rows in table.values() for x, _, _ in rows})
    ax.xaxis.set_major_locator(FixedLocator(xs))      # ticks at the swept values, plain labels
    ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_minor_formatter(NullFormatter())
    _legend_below(fig, [ax], extra)
    return _save(fig, path)


def sto_comparison(results, path):
    """Explicit versus implicit super-twisting observer (``results[disc]``), with
    zooms after the switching instants."""
    styles = {"explicit": dict(lw=0.8, color="tab:blue"), "implicit": dict(lw=1.0, color="tab:red")}
    curves = [(f"STO {disc}", r, "", styles.get(disc, dict(lw=0.8))) for disc, r in results.items()]
    case = next(iter(results.values())).spec.case
    return _estimate_panels(curves, path, "super-twisting observer: explicit vs implicit",
                            CASES[case].switches)
