"""PNG counterparts of the paper's Figures 3-13 (matplotlib, headless).

Each function takes run results (:class:`harness.master.RunResult`) or
metrics and writes one PNG; :func:`paper_figures` writes the whole set of a
case. File names carry the paper's figure number.
"""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .cases import METHOD_LABELS  # noqa: E402

__all__ = ["disturbance_estimates", "filter_performance", "trajectories_3d",
           "position_errors", "metric_bars", "control_inputs", "paper_figures",
           "sensitivity", "sto_comparison"]

COLORS = {"BSMC": "tab:orange", "BDSC_ESO": "tab:green", "NTSMC": "tab:purple",
          "Proposed": "tab:red"}
CH = (("u", "tau_du", "N"), ("q", "tau_dq", "N.m"), ("r", "tau_dr", "N.m"))


def _save(fig, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _longest(results):
    """The result that ran furthest (a diverged run stops early)."""
    return max(results.values(), key=lambda r: len(r.data))


def _title(res, what):
    s = res.spec
    return f"Case {s.case}, {s.preset}: {what}"


def _estimate_panels(curves, path, what):
    """True lumped disturbance and estimates, one panel per actuated channel.
    ``curves`` is a list of ``(result, label, matplotlib kwargs)``."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    ref = max((r for r, _, _ in curves), key=lambda r: len(r.data))
    for ax, (c, true, unit) in zip(axes, CH):
        ax.plot(ref.time, ref.column(true), "k-", lw=2.2, label="true")
        for r, label, style in curves:
            ax.plot(r.time, r.column(true + "_hat"), label=label, **style)
        ax.set_ylabel(f"{true} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(_title(ref, what))
    axes[-1].set_xlabel("t [s]")
    return _save(fig, path)


def disturbance_estimates(results, path):
    """Figs. 3 and 9: lumped disturbance estimates (ESO of Method 2, STO of
    Method 4) against the truth, per actuated channel."""
    curves = [(results[m], f"{kind}, {METHOD_LABELS[m]}", dict(ls=ls, color=COLORS[m], lw=1))
              for m, kind, ls in (("BDSC_ESO", "ESO", "--"), ("Proposed", "STO", "-"))
              if m in results]
    return _estimate_panels(curves, path, "disturbance estimation")


def filter_performance(res, path):
    """Figs. 4 and 10: virtual commands of (7) and their DSC-filtered values,
    and the filtering error ``v_df - v_d``."""
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    t = res.time
    for ax, (c, unit) in zip(axes, (("u", "m/s"), ("q", "rad/s"), ("r", "rad/s"))):
        ax.plot(t, res.column(c + "_d"), "k-", lw=2, label=f"{c}_d (filter input)")
        ax.plot(t, res.column(c + "_df"), "r--", lw=1, label=f"{c}_df (filter output)")
        ax.set_ylabel(f"[{unit}]")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    for c in ("u", "q", "r"):
        axes[3].plot(t, res.column(c + "_df") - res.column(c + "_d"), lw=1, label=f"e_f,{c}")
    axes[3].set_ylabel("filter error")
    axes[3].legend(loc="upper right", fontsize=8)
    axes[3].grid(alpha=0.3)
    axes[0].set_title(_title(res, f"DSC filters ({METHOD_LABELS[res.spec.method]})"))
    axes[-1].set_xlabel("t [s]")
    return _save(fig, path)


def trajectories_3d(results, path):
    """Figs. 5 and 11: the reference and the four vehicle paths in 3-D (z down)."""
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    any_res = _longest(results)
    ax.plot(any_res.column("x_r"), any_res.column("y_r"), any_res.column("z_r"), "k-", lw=2.5,
            label="reference")
    for m, r in results.items():
        ax.plot(r.column("x"), r.column("y"), r.column("z"), color=COLORS[m], lw=1,
                label=METHOD_LABELS[m] + (" (diverged)" if r.status != "ok" else ""))
    ax.invert_zaxis()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m] (down)")
    ax.legend(fontsize=8)
    ax.set_title(_title(any_res, "trajectory tracking"))
    return _save(fig, path)


def position_errors(results, path):
    """Figs. 6 and 12: earth-frame position errors per axis."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for m, r in results.items():
        for ax, a in zip(axes, "xyz"):
            ax.plot(r.time, r.column(a) - r.column(a + "_r"), color=COLORS[m], lw=1,
                    label=METHOD_LABELS[m])
    for ax, a in zip(axes, "xyz"):
        ax.set_ylabel(f"{a} - {a}_r [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(_title(_longest(results), "position errors"))
    axes[-1].set_xlabel("t [s]")
    return _save(fig, path)


def metric_bars(metrics, path, title=""):
    """Figs. 7 and 13: RMSE and MAE per axis and of |e| for the four methods."""
    keys = ("x", "y", "z", "")
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    methods = [m for m in METHOD_LABELS if m in metrics]
    width = 0.8 / max(1, len(methods))
    for ax, kind in zip(axes, ("rmse", "mae")):
        for j, m in enumerate(methods):
            tr = metrics[m].get("tracking", {})
            vals = [tr.get(f"{kind}_{k}" if k else kind, np.nan) for k in keys]
            bars = ax.bar(np.arange(4) + j * width, vals, width, color=COLORS[m],
                          label=METHOD_LABELS[m])
            if metrics[m]["status"] != "ok":
                for b in bars:
                    b.set_hatch("//")
        ax.set_xticks(np.arange(4) + 0.4 - width / 2, ["x", "y", "z", "|e|"])
        ax.set_ylabel(f"{kind.upper()} [m]")
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=8)
    fig.suptitle(title + " (hatched: diverged)" if any(metrics[m]["status"] != "ok"
                                                        for m in methods) else title)
    return _save(fig, path)


def control_inputs(results, path):
    """Fig. 8: control inputs X, M, N of the four methods."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for m, r in results.items():
        for ax, n in zip(axes, ("X", "M", "N")):
            ax.plot(r.time, r.column(n), color=COLORS[m], lw=0.8, label=METHOD_LABELS[m])
    for ax, (n, unit) in zip(axes, (("X", "N"), ("M", "N.m"), ("N", "N.m"))):
        ax.set_ylabel(f"{n} [{unit}]")
        ax.set_yscale("symlog", linthresh=100.0)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(_title(_longest(results), "control inputs (symlog scale)"))
    axes[-1].set_xlabel("t [s]")
    return _save(fig, path)


def paper_figures(case, results, metrics, folder, prefix=""):
    """The paper's figure set of one case; returns the written paths."""
    folder = Path(folder)
    n = {1: (3, 4, 5, 6, 7, 8), 2: (9, 10, 11, 12, 13, 14)}[case]
    out = [
        disturbance_estimates(results, folder / f"{prefix}fig{n[0]:02d}_case{case}_disturbance.png"),
        filter_performance(results["Proposed"], folder / f"{prefix}fig{n[1]:02d}_case{case}_filter.png"),
        trajectories_3d(results, folder / f"{prefix}fig{n[2]:02d}_case{case}_trajectory3d.png"),
        position_errors(results, folder / f"{prefix}fig{n[3]:02d}_case{case}_position_errors.png"),
        metric_bars(metrics, folder / f"{prefix}fig{n[4]:02d}_case{case}_metrics.png",
                    f"Case {case}: tracking errors"),
        control_inputs(results, folder / f"{prefix}fig{n[5]:02d}_case{case}_control.png"),
    ]
    return out


def sensitivity(table, xlabel, path, title):
    """RMSE of |e| against a swept value (``table[method] = [(x, rmse, ok), ...]``)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for m, rows in table.items():
        xs = [x for x, _, _ in rows]
        ys = [y for _, y, _ in rows]
        ax.plot(xs, ys, "o-", color=COLORS[m], label=METHOD_LABELS[m])
        for x, y, ok in rows:
            if not ok:
                ax.plot(x, y, "kx", ms=10)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("RMSE |e| [m]  (x: diverged)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(title)
    return _save(fig, path)


def sto_comparison(results, path):
    """Explicit versus implicit super-twisting observer (``results[disc]``)."""
    curves = [(r, f"STO {disc}", dict(lw=0.8)) for disc, r in results.items()]
    return _estimate_panels(curves, path, "super-twisting observer: explicit vs implicit")
