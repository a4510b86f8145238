"""The report's "In the sea" part for the shipped controller: the field configuration
(:data:`auvctl.field.FIELD`, :data:`auvctl.field.FIELD_BASIS`, SPEC 6.4) and its targets,
read from the committed result ``studies/field_targets.json`` (``python -m
harness.studies.targets``, :mod:`harness.studies.targets`).

The analysis is :func:`harness.paper.analysis.field_targets` (the verdicts, criterion by
criterion, per stepping order), :func:`~harness.paper.analysis.field_target_runs` and
:func:`~harness.paper.analysis.field_configuration`; this module only reads the file, asks
the feasibility of the helices (:func:`harness.studies.targets` rules them out by it) and
renders: :func:`summary_part` (the summary's words), :func:`beyond` (the lines of REPORT.md)
and :func:`page` (the linked page: every run, every criterion, the configuration table).
Nothing is copied from the file: change ``FIELD`` or regenerate the file and the report
follows.
"""
import functools
import json
from pathlib import Path

from auvmodel.vehicle import REALISTIC_LIMITS

from ..facts import LOST_WINDOW
from .analysis import field_configuration, field_target_runs, field_targets

__all__ = ["TARGETS_FILE", "load", "feasibility", "analyse", "summary_part", "beyond", "page"]

ROOT = Path(__file__).resolve().parents[2]
TARGETS_FILE = ROOT / "studies" / "field_targets.json"
RESULT = "studies/field_targets.json"
SCHEME_LABELS = {"gauss-seidel": "Gauss-Seidel", "jacobi": "Jacobi"}
#: What each criterion of :func:`harness.paper.analysis.field_targets` measures.
CRITERIA = {"outcome": "runs that did not finish ok", "error": "final-window error",
            "sat_N": "share of the time N is at N_max", "tv_ratio": "TV / TV without noise (max of X, M, N)",
            "log": "infeasible helices whose log does not name the capped rate"}


def load(path=TARGETS_FILE):
    """The targets' document, or None when the file is absent."""
    path = Path(path)
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else None


def feasibility(doc):
    """``{helix level: feasibility dict}`` of the helices in ``doc``'s rows, by the rule
    the targets use (:func:`harness.studies.targets._helix_feasible`: the steady need of
    the path against the benchmark vehicle's realistic limits)."""
    from ..studies import targets
    levels = []
    for r in doc["rows"]:
        if r["target"] == "helix" and r["level"] not in levels and r["level"] in targets.HELICES:
            levels.append(r["level"])
    return {lv: _helix_feasible(lv) for lv in levels}


@functools.lru_cache(maxsize=None)
def _helix_feasible(level):
    from ..studies import targets
    return targets._helix_feasible(level)


def analyse(doc, field=None):
    """What the renderers print: ``{"verdicts", "runs", "config", "differences",
    "feasibility"}`` of ``doc`` against ``field`` (default :data:`auvctl.field.FIELD`)."""
    from auvctl.field import FIELD
    field = FIELD if field is None else field
    feas = feasibility(doc)
    config, diff = field_configuration(field, doc.get("controller"))
    return {"verdicts": field_targets(doc["rows"], {k: v["feasible"] for k, v in feas.items()}),
            "runs": field_target_runs(doc["rows"]), "config": config, "differences": diff,
            "feasibility": feas}


def _f(x, nd=3):
    if x is None:
        return "-"
    s = f"{float(x):.{nd}g}"
    return "0" if float(s) == 0 else s


def _pct(x):
    return "-" if x is None else f"{_f(100 * x, 2)} %"


def _worst(c):
    """The worst value of criterion ``c`` with its unit."""
    name, w = c["criterion"], c["worst"]
    if name in ("outcome", "log"):
        return f"{w} of {c['of']}"
    if name == "sat_N":
        return _pct(w)
    return f"{_f(w)}x" if name == "tv_ratio" else f"{_f(w)} m"


def _threshold(c):
    name, thr = c["criterion"], c["threshold"]
    if name in ("outcome", "log"):
        return "none"
    if name == "sat_N":
        return f"{'<' if c['strict'] else '<='} {_pct(thr)}"
    return f"<= {_f(thr)}x" if name == "tv_ratio" else f"<= {_f(thr)} m"


def _over(c):
    """By how much a failed criterion misses (empty when it passes)."""
    if c["pass"]:
        return ""
    if c["ratio"] is None:
        return "no value" if c["worst"] is None else f"{c['worst']} run{'s' if c['worst'] > 1 else ''}"
    if c["criterion"] == "sat_N":
        return f"{_f(100 * c['excess'])} points ({_f(c['ratio'])}x)"
    if c["criterion"] == "tv_ratio":
        return f"{_f(c['ratio'])} times the bound"
    return f"{_f(c['excess'])} m ({_f(c['ratio'])}x)"


def _level(target, level):
    """A run's level as a reader reads it (a helix by its radius and speed)."""
    from ..studies.targets import HELICES
    if target == "helix" and level in HELICES:
        R, U = HELICES[level]
        return f"R {R:g} m at {U:g} m/s"
    return level or "-"


def _where(c, target):
    return "" if c["at"] is None else f"case {c['at'][0]}, {_level(target, c['at'][1])}"


def _statuses(runs):
    return ", ".join(sorted({r["status"] for r in runs}))


def _cell(v, target):
    """A target's verdict under one stepping order, with its headline number."""
    h = v["headline"]
    where = _where(h, target)
    if v["pass"]:
        return f"pass: {_worst(h)} ({where})" if h["criterion"] == "error" else "pass"
    if h["ratio"] is None:      # a count of runs, or a criterion without a value
        what = (_statuses(h["runs"]) if h["criterion"] == "outcome" else "silent") if h.get("runs") \
            else "no value"
        return f"**miss**: {CRITERIA[h['criterion']]}: {_worst(h)} ({what}; {where})"
    if h["criterion"] == "error":
        cell = (f"**miss**: {_worst(h)} ({where}), {_f(h['excess'])} m over {_f(h['threshold'])} m "
                f"({_f(h['ratio'])}x)")
    elif h["criterion"] == "tv_ratio":
        cell = (f"**miss**: TV {_worst(h)} the noise-free run's ({where}), bound {_f(h['threshold'])}x")
    else:
        cell = (f"**miss**: N at its limit {_worst(h)} of the time ({where}), bound "
                f"{_threshold(h)}")
    out = next((c for c in v["criteria"] if c["criterion"] == "outcome" and not c["pass"]), None)
    if out is not None and out is not h:
        cell += f"; {out['worst']} of {out['of']} runs {_statuses(out['runs'])}"
    return cell


def _field_items(config):
    return ", ".join(f"`{r['name']} = {r['field']:g}`" + (f" ({r['item']})" if r["item"] else "")
                     + (f" {r['unit']}" if r["unit"] else "") for r in config)


def _passes(verdicts, scheme):
    have = [t for t, v in verdicts.items() if scheme in v["by_scheme"]]
    return sum(verdicts[t]["by_scheme"][scheme]["pass"] for t in have), len(have)


def _counts(verdicts):
    """``a of its n targets under Gauss-Seidel, b of n under Jacobi``."""
    parts = [(label, *_passes(verdicts, scheme)) for scheme, label in SCHEME_LABELS.items()]
    parts = [p for p in parts if p[2]]
    from ..studies.targets import TARGETS
    head, tail = ("its ", " targets") if all(t in verdicts for t in TARGETS) else ("", " measured targets")
    return ", ".join(f"{ok} of {head if i == 0 else ''}{n}{tail if i == 0 else ''} under {label}"
                     for i, (label, ok, n) in enumerate(parts))


def summary_part(doc, field=None):
    """The summary's words on the field configuration (one clause), or None without a file."""
    if doc is None:
        return None
    a = analyse(doc, field)
    missed = []
    for t, v in a["verdicts"].items():
        bad = [SCHEME_LABELS[s] for s, b in v["by_scheme"].items() if not b["pass"]]
        if bad:
            missed.append(t + ("" if len(bad) == len(v["by_scheme"]) else f" under {' and '.join(bad)} only"))
    return ("the field configuration meets " + _counts(a["verdicts"]).replace(" targets", " targets at sea", 1)
            + (f" (misses {', '.join(missed)})" if missed else "")
            + (f"; {len(_absent_targets(a))} not measured" if _absent_targets(a) else "")
            + (" (measured with another configuration)" if a["differences"] else ""))


def _differences(a):
    d = a["differences"]
    if not d:
        return None
    return ("**The targets were measured with another configuration than today's `FIELD`**: "
            + ", ".join(f"`{k}` {'-' if x is None else f'{x:g}'} in `FIELD`, "
                        f"{'-' if y is None else f'{y:g}'} in the file" for k, (x, y) in d.items())
            + f"; regenerate `{RESULT}` (`python -m harness.studies.targets`).")


MC_FILE = ROOT / "studies" / "field_mc.json"


def _mc_note(path=None):
    """One sentence on the Monte Carlo target from ``studies/field_mc.json``
    (:mod:`harness.studies.field_mc`): converged runs per stepping order and case."""
    path = MC_FILE if path is None else Path(path)
    files = "`studies/field_mc_gs.toml`, `studies/field_mc_jacobi.toml`"
    if not path.is_file():
        return f"The Monte Carlo target ({files}) has no committed result: it is not measured here."
    mc = json.loads(path.read_text(encoding="utf-8"))
    parts = []
    for scheme, label in SCHEME_LABELS.items():
        for case, c in sorted(mc["by"].get(scheme, {}).items()):
            parts.append(f"{label} case {case} {c['converged']} of {c['n']} "
                         f"({_f(100 * c['share'], 3)} %, {'pass' if c['pass'] else '**miss**'})")
    return (f"The Monte Carlo target ({files}: plant +-20 %, a current to 0.5 m/s, noise to the "
            f"mid level, a known delay to 0.1 s): runs within {_f(mc['threshold_m'])} m over the "
            f"final window, at least {_f(100 * mc['share'])} % asked: " + "; ".join(parts)
            + " (`studies/field_mc.json`).")


def beyond(doc, link, field=None):
    """The lines of REPORT.md's "Beyond the paper" on the field configuration; ``link``
    is the Markdown link to :func:`page`."""
    from auvctl.field import FIELD_BASIS
    if doc is None:
        return [f"**The field configuration at sea**: no result file `{RESULT}` (run `python -m "
                "harness.studies.targets`).", ""]
    a = analyse(doc, field)
    lim = REALISTIC_LIMITS["benchmark"]
    out = [f"**The field configuration at sea**: `auvctl.field.FIELD` is {_field_items(a['config'])}, "
           f"the rest at the paper's values; chosen, in `FIELD_BASIS`'s words, \"{FIELD_BASIS}\".", "",
           f"Against the targets of SPEC 6.4 (`{RESULT}`: {len(doc['rows'])} runs of "
           f"{doc.get('method', 'Proposed')}, benchmark vehicle under {lim['X_max']:g} N / "
           f"{lim['N_max']:g} N.m) it meets {_counts(a['verdicts'])}. The worst run of each against its "
           "threshold:", ""]
    diff = _differences(a)
    if diff:
        out[0:0] = [diff, ""]
    out += ["| target (passes when) | " + " | ".join(SCHEME_LABELS.values()) + " |",
            "|---" * (1 + len(SCHEME_LABELS)) + "|"]
    for t, v in a["verdicts"].items():
        out.append(f"| `{t}`: {doc.get('targets', {}).get(t, v['asks'])} | " + " | ".join(
            _cell(v["by_scheme"][s], t) if s in v["by_scheme"] else "-" for s in SCHEME_LABELS) + " |")
    sat = _miss_saturation(a)
    if sat:
        out += ["", "The share of the time the yaw moment sits at N_max in the worst run of each miss: "
                + "; ".join(f"`{t}` " + ", ".join(f"{SCHEME_LABELS[s]} {_pct(x)}" for s, x in by.items())
                            for t, by in sat.items()) + "."]
    dep = [t for t, v in a["verdicts"].items() if v["master_dependent"]]
    out += ["", "Verdicts that depend on the stepping order: "
            + (", ".join(f"`{t}` (" + ", ".join(
                f"{SCHEME_LABELS[s]} {'pass' if b['pass'] else 'miss'}"
                for s, b in a["verdicts"][t]["by_scheme"].items()) + ")" for t in dep) if dep else "none")
            + "." + _absent(a) + f" {_mc_note()} Every run, each criterion and the configuration "
            f"table: {link}.", ""]
    return out


def _absent_targets(a):
    """The targets of :data:`harness.studies.targets.TARGETS` without runs in the file."""
    from ..studies.targets import TARGETS
    return [t for t in TARGETS if t not in a["verdicts"]]


def _absent(a):
    """A sentence naming the targets without runs in the file (empty when none is missing)."""
    absent = _absent_targets(a)
    return (" Targets without runs in the file (not measured): " + ", ".join(f"`{t}`" for t in absent)
            + ".") if absent else ""


def _provenance(doc):
    from ..studies.provenance import COMMITTED, build_guids
    rec = doc.get("fmu_guids") or {}
    try:
        now = build_guids(names=tuple(rec))
    except FileNotFoundError:
        now = None
    if not rec:
        return "The file records no FMU GUIDs."
    if now is None:
        return "No build was found to compare the file's FMU GUIDs with."
    stale = [n for n, g in rec.items() if now.get(n) != g]
    return ("Made by the FMUs of this build (the file's GUIDs equal the build's)." if not stale else
            f"**Made by other FMUs than this build's** ({', '.join(stale)} differ): regenerate it with "
            f"`{COMMITTED.get(RESULT, ('python -m harness.studies.targets',))[0]}`.")


def _miss_saturation(a):
    """``{target: {scheme: sat_N}}`` of the headline's worst run of each missed target."""
    runs = {(r["target"], r["scheme"], r["case"], r["level"]): r for r in a["runs"]}
    out = {}
    for t, v in a["verdicts"].items():
        for s, b in v["by_scheme"].items():
            h = b["headline"]
            r = None if b["pass"] or h["at"] is None else runs.get((t, s, *h["at"]))
            if r is not None and r["sat_N"] is not None:
                out.setdefault(t, {})[s] = r["sat_N"]
    return out


def _misses(a):
    """The worst run of each missed criterion with what else the file says about it: its
    outcome, RMSE and the share of the time its yaw moment sits at N_max."""
    runs = {(r["target"], r["scheme"], r["case"], r["level"]): r for r in a["runs"]}
    lines = []
    for t, v in a["verdicts"].items():
        for s, b in v["by_scheme"].items():
            for c in b["criteria"]:
                r = None if c["pass"] or c["at"] is None else runs.get((t, s, *c["at"]))
                if r is not None and c["criterion"] != "outcome":
                    lines.append(f"| `{t}` | {SCHEME_LABELS[s]} | {CRITERIA[c['criterion']]} | "
                                 f"{_where(c, t)} | {r['status']} | {_f(r['final_mae'])} | "
                                 f"{_f(r['rmse'])} | {_pct(r['sat_N'])} |")
    if not lines:
        return []
    return ["", "## The worst runs of the misses", "",
            "The worst run of each missed criterion, with what else the file says about it:", "",
            "| target | stepping order | criterion | run | outcome | final-window error [m] | "
            "RMSE [m] | N at its limit |", "|---" * 8 + "|"] + lines


def page(doc, field=None):
    """The linked page: the configuration table, every criterion per target and stepping
    order, the helices' feasibility, every run and the controller's log lines."""
    from auvctl.field import FIELD_BASIS
    if doc is None:
        return [f"No result file `{RESULT}`; run `python -m harness.studies.targets`."]
    a = analyse(doc, field)
    lim = REALISTIC_LIMITS["benchmark"]
    md = [f"`{RESULT}` (`python -m harness.studies.targets`; {len(doc['rows'])} runs in "
          f"{_f(doc.get('wall_time_s'))} s): method {doc.get('method', 'Proposed')} with the field "
          f"configuration, the benchmark vehicle with its realistic limits (X_max {lim['X_max']:g} N, "
          f"M_max {lim['M_max']:g} N.m, N_max {lim['N_max']:g} N.m) on plant and controller, both "
          "stepping orders. "
          + _provenance(doc), ""]
    diff = _differences(a)
    md += [diff, ""] if diff else ["The file's configuration is today's `FIELD`.", ""]
    md += ["## The field configuration", "",
           "`auvctl.field.FIELD`: every controller parameter whose field value differs from the "
           "paper's law (its FMI start value); every other parameter keeps its start value, and "
           "the vehicle's model and limits are the vehicle's (SPEC 6.4). It ships as the SSP "
           "parameter set `field`, as `auv-harness run --field` and as a table in the controller "
           "FMU's documentation.", "",
           "| parameter | paper (start value) | field value | unit | what it is |", "|---" * 5 + "|"]
    for r in a["config"]:
        md.append(f"| `{r['name']}` | {r['paper']:g} | {r['field']:g}"
                  + (f" ({r['item']})" if r["item"] else "") + f" | {r['unit'] or '-'} | "
                  + r["description"].replace("|", "/") + " |")
    md += ["", f"How it was chosen (`auvctl.field.FIELD_BASIS`): \"{FIELD_BASIS}\".", "",
           "## The targets, criterion by criterion", "",
           "The rules of `harness.studies.targets.verdicts`, one criterion a line; 'worst' is the "
           "worst run of the target under that stepping order, 'missed by' how far a miss is past "
           f"its threshold. The final window is the last {LOST_WINDOW:g} s of a run (the survey: "
           "the second half of each line).", "",
           "| target | stepping order | criterion | worst | threshold | met | missed by | worst run |",
           "|---" * 8 + "|"]
    for t, v in a["verdicts"].items():
        for s, b in v["by_scheme"].items():
            for c in b["criteria"]:
                label = "worst line error" if t == "survey" and c["criterion"] == "error" else CRITERIA[c["criterion"]]
                md.append(f"| `{t}` | {SCHEME_LABELS[s]} | {label} | {_worst(c)} | {_threshold(c)} | "
                          f"{'yes' if c['pass'] else '**no**'} | {_over(c) or '-'} | {_where(c, t) or '-'} |")
    md += ["", "The target's verdict: " + "; ".join(
        f"`{t}` " + ", ".join(f"{SCHEME_LABELS[s]} {'pass' if b['pass'] else 'miss'}"
                              for s, b in v["by_scheme"].items()) for t, v in a["verdicts"].items()) + "."]
    md += ["", _mc_note() + " The last target, the paper's law unchanged, is the golden-trace "
           "check of the test suite (`python -m harness.cosim.golden --check`)."]
    md += _misses(a) + [""]
    if a["feasibility"]:
        md += ["## The helices' feasibility", "",
               "The steady force and moments the path needs at its speed against the limits "
               "(`harness.studies.extensions.feasibility`); an infeasible helix passes when the "
               "controller's log names the capped rate.", "",
               "| helix | need X [N] | need M [N.m] | need N [N.m] | limits X / M / N | feasible |",
               "|---" * 6 + "|"]
        for lv, f in a["feasibility"].items():
            md.append(f"| {_level('helix', lv)} | {_f(f['need_X'])} | {_f(f['need_M'])} | {_f(f['need_N'])} | "
                      f"{f['X_max']:g} / {f['M_max']:g} / {f['N_max']:g} | "
                      + ("yes" if f["feasible"] else "no: " + ", ".join(f["exceeded"])) + " |")
        md.append("")
    md += ["## Every run", "",
           "`noise_free`: the reference runs of the noise target (the same runs without noise). "
           "Errors in m; 'N at limit': share of the time the yaw moment is at N_max; TV ratio: "
           "total variation of X, M, N over that of the noise-free run.", "",
           "| target | level | case | stepping order | outcome | final-window error [m] | RMSE [m] | "
           "N at limit | TV ratio X / M / N | worst line [m] |", "|---" * 10 + "|"]
    for r in a["runs"]:
        md.append(f"| `{r['target']}` | {_level(r['target'], r['level'])} | {r['case']} | {SCHEME_LABELS[r['scheme']]} | "
                  f"{r['status']} | {_f(r['final_mae'])} | {_f(r['rmse'])} | "
                  + _pct(r["sat_N"]) + " | "
                  + (" / ".join(_f(r["tv_ratio"][n]) for n in "XMN") if r["tv_ratio"] else "-")
                  + f" | {_f(r['line_error'])} |")
    logged = [r for r in a["runs"] if r["messages"]]
    md += ["", "The controller's log lines (the file keeps the first ten of a run): "
           + ("none." if not logged else ""), ""]
    for r in logged:
        md += [f"- `{r['target']}` {_level(r['target'], r['level'])}, case {r['case']}, {SCHEME_LABELS[r['scheme']]}: "
               + "; ".join(f"\"{m}\"" for m in r["messages"])]
    return md
