"""Command line: ``auv-harness {run,paper,plot,bench,feasibility}`` (or ``python -m harness ...``).

    auv-harness run --case 1 --method Proposed [--set NAME=VALUE ...] [--h 0.01] [--T 150]
    auv-harness run --scenario {current,noise,delay,survey} [--case 2] [...]
    auv-harness run --field ...               (the controller's field configuration, SPEC 6.4)
    auv-harness run --master libcosim ...      (OSP's libcosim, Jacobi; harness/cosim/osp.py)
    auv-harness paper [--jobs N] [--quick]
    auv-harness plot RUN.csv [--out DIR]
    auv-harness bench
    auv-harness feasibility --preset benchmark --case 2 [--current V_c,beta_c,alpha_c]
                            [--limits X_max,M_max,N_max] [--shape N] [--T 150]

``--set`` takes FMU parameter names: controller parameters as they are
(``Proposed_k1_u=4``, ``method=NTSMC``, ``sto_discretization=explicit``), the
plant's and the trajectory's with a prefix (``plant.m1=230``,
``trajectory.shape=2``). Selectors take a name or its number. The navigation
sensors' (``sensors.sigma_position=0.2``, ``sensors.delay=0.05``, ``sensors.seed=3``)
put ``NavigationSensors.fmu`` between plant and controller; ``--sensors`` does so
with its defaults (a pass-through).

``run`` writes into ``results/cli/`` by default (never into ``results/runs/``,
which belongs to ``paper``), under a name that encodes the case, method,
preset, the ``--set`` values and a non-default ``h``/``T``; when that file
exists it adds ``_2``, ``_3``, ... and never replaces a file. Next to the CSV it
writes the run's metrics as ``<name>.json`` (``plot`` reads it).

The FMUs: ``--fmus DIR`` (before or after the subcommand), else ``$AUV_FMUS``,
``./build`` or ``build/`` of the installed source tree (:func:`harness.cosim.master.find_fmus`),
found before anything else happens. Bad input ends with one line on stderr and exit
status 2, checked before the run starts (output folders included; ``--json``'s folder
must exist); a run that diverges exits with status 1, and so does ``feasibility`` when
the path needs more than a limit.

Subcommands are registered by the ``add_*`` functions listed in
:data:`SUBCOMMANDS`; each adds its parser and sets ``func``.
"""
import argparse
import json
import math
import os
import re
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from auvmodel.vehicle import REALISTIC_LIMITS as LIMIT_PRESETS
from auvplant.interface import SHAPE_CHOICES

from .facts import FMU_NAMES, H
from .cases import (CASES, METHODS, PRESETS, SCENARIOS, SELECTORS, method_name,
                    parameter_problem, run_name, selector_value)

__all__ = ["main", "parse_set", "build_parser", "SUBCOMMANDS", "CLIError"]

PREFIXES = dict(FMU_NAMES)
#: Default folder of ``run``'s CSVs (``paper`` writes ``results/runs``).
RUN_OUT = "results/cli"
#: Runs with more steps than this show a progress bar (on a terminal).
PROGRESS_STEPS = 20_000


class CLIError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise CLIError(message)


# -- --set -------------------------------------------------------------------
def parse_set(items, fmu_dir):
    """``["NAME=VALUE", ...]`` -> ``{"controller": {...}, "plant": {...}, "trajectory": {...},
    "sensors": {...}}``,
    checked against the FMUs' model descriptions. Selectors (``method``, ``shape``, ...)
    take a name from :data:`harness.cases.SELECTORS` or its number (they are FMI Integers)."""
    from fmpy import read_model_description
    out = {k: {} for k in PREFIXES}
    mds = {}
    for item in items:
        if "=" not in item:
            raise CLIError(f"--set expects NAME=VALUE, got {item!r}")
        name, text = (s.strip() for s in item.split("=", 1))
        fmu, _, short = name.rpartition(".")
        fmu = fmu or "controller"
        if fmu not in PREFIXES:
            raise CLIError(f"unknown prefix {fmu!r} in {name!r}; use controller., plant., trajectory. "
                           "or sensors.")
        path = Path(fmu_dir) / f"{PREFIXES[fmu]}.fmu"
        md = mds.get(fmu) or mds.setdefault(fmu, read_model_description(str(path)))
        var = next((v for v in md.modelVariables if v.name == short), None)
        if var is None or var.causality != "parameter":
            kind = ("no variable" if var is None else
                    f"{'an' if var.causality[0] in 'aeiou' else 'a'} {var.causality}, not a parameter,")
            raise CLIError(f"unknown parameter {short!r}: {PREFIXES[fmu]} has {kind} named {short!r}"
                           + (" (plant, trajectory and sensor parameters take the prefix plant., "
                              "trajectory. or sensors.)"
                              if fmu == "controller" else ""))
        out[fmu][short] = _parse_value(fmu, var, text)
    return out


def _parse_value(fmu, var, text):
    if var.name in SELECTORS[fmu]:
        try:
            return selector_value(fmu, var.name, text)
        except ValueError as e:
            raise CLIError(str(e)) from None
    if var.type == "String":
        return text       # checked by the FMU at initialisation (its message names the value)
    try:
        value = int(text) if var.type == "Integer" else float(text)
    except ValueError:
        raise CLIError(f"bad value {text!r} for {var.name}: "
                       f"{'an integer' if var.type == 'Integer' else 'a number'} expected") from None
    lo, hi = (None if x is None else float(x) for x in (var.min, var.max))
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        problem = parameter_problem(fmu, var.name, value)    # the FMU's own words first
        if problem:
            raise CLIError(f"{PREFIXES[fmu]}: invalid parameter(s): {problem}")
        raise CLIError(f"bad value {text!r} for {var.name}: must lie in "
                       f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]")
    return value


def _fmu_rejection(err):
    """The FMU's own message from an initialisation failure, on one line."""
    text = " ".join(m for _, _, m in err.messages) or str(err)
    found = re.search(r"(\w+: invalid parameter\(s\): .*?)['\"]\)", text, re.S)
    return (found.group(1) if found else text).replace("\n", " ")


# -- output paths ------------------------------------------------------------
def writable_dir(folder, option="--out", create=True):
    """Check that a file can be written in ``folder``, creating it (with parents) when
    ``create``; a :class:`CLIError` naming the option and the path otherwise. With
    ``create=False`` nothing is created: the nearest existing folder on the way is probed
    (so an error or a refused run leaves no empty folder behind; :func:`make_dir` creates
    it when there is something to write)."""
    folder = Path(folder)
    probe = folder
    if not create:
        while not probe.exists() and probe.parent != probe:
            probe = probe.parent
    try:
        if create:
            folder.mkdir(parents=True, exist_ok=True)
        elif not probe.is_dir():
            raise NotADirectoryError(20, f"{str(probe)!r} is not a folder")
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as e:
        raise CLIError(f"{option} {str(folder)!r}: cannot write there ({e.strerror or e})") from None
    return folder


def make_dir(folder, option="--out"):
    """Create ``folder`` (checked before by :func:`writable_dir` with ``create=False``)."""
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise CLIError(f"{option} {str(folder)!r}: cannot write there ({e.strerror or e})") from None
    return Path(folder)


def writable_file(path, option="--json"):
    """Check, before a run, that ``path`` can be written; its folder must exist (a
    missing folder is most often a typo, so it is refused, not created)."""
    path = Path(path)
    if path.is_dir():
        raise CLIError(f"{option} {str(path)!r} is a folder, not a file name")
    if not path.parent.exists():
        raise CLIError(f"{option} {str(path)!r}: folder {str(path.parent)!r} does not exist "
                       f"(create it first)")
    writable_dir(path.parent, option=f"{option} {str(path)!r}: folder")
    if path.exists() and not os.access(path, os.W_OK):
        raise CLIError(f"{option} {str(path)!r}: file is not writable")
    return path


def _slug(value):
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return re.sub(r"[^A-Za-z0-9.+-]", "-", text)


#: Longest file stem of a CLI run (before ``_2``, ``_3``, ...); a longer one keeps its
#: first :data:`STEM_KEEP` characters and a hash of the whole, then the ``--tag``.
STEM_MAX, STEM_KEEP = 180, 150
#: Longest ``--tag``.
TAG_MAX = 64


def run_stem(spec, tag="", master="fmpy", fmi=2, limits=None, field=False):
    """The file stem of a CLI run: ``run_name`` plus the ``--limits`` preset, every
    ``--set`` value, a non-default ``h`` or ``T``, a non-default scheme, a master other
    than fmpy and FMI 3.0 FMUs (``fmi3``), then the ``--tag``, e.g.
    ``case2_NTSMC_remus100_o=2_plant.m1=230_T30`` or ``case1_Proposed_benchmark_libcosim``
    (libcosim always steps Jacobi, so its name carries the master only). A stem longer
    than :data:`STEM_MAX` characters (many ``--set`` values) is cut to its first
    :data:`STEM_KEEP` and a hash of the whole, and the tag kept at its end. ``field``: the
    field configuration (``--field``) is one part, ``field``, and its own values are not
    listed."""
    parts = [run_name(spec.case, spec.method, spec.preset)]
    own = {}
    if field:
        from auvctl.field import FIELD
        parts.append("field")
        own = FIELD
    if limits:
        parts.append(f"limits={limits}")
    for fmu, prefix in (("controller", ""), ("plant", "plant."), ("trajectory", "trajectory."),
                        ("sensors", "sensors.")):
        values = getattr(spec, fmu)
        if fmu == "controller":
            values = {k: v for k, v in values.items() if k not in own or own[k] != v}
        if fmu == "sensors" and values is not None and not values:
            parts.append("sensors")
        for k, v in sorted((values or {}).items()):
            if k in SELECTORS[fmu]:
                names = {number: name for name, number in SELECTORS[fmu][k].items()}
                v = names.get(v, v)
            parts.append(f"{prefix}{k}={_slug(v)}")
    if spec.h != H:
        parts.append(f"h{_slug(spec.h)}")
    if spec.T is not None and spec.T != CASES[spec.case].T:
        parts.append(f"T{_slug(spec.T)}")
    if master != "fmpy":
        parts.append(master)
    elif spec.scheme != "gauss-seidel":
        parts.append(spec.scheme)
    if fmi != 2:
        parts.append(f"fmi{fmi}")
    tail = f"_{_slug(tag)}" if tag else ""
    stem = "_".join(parts)
    if len(stem + tail) > STEM_MAX:           # many --set values: keep the name short
        import hashlib
        stem = stem[:STEM_KEEP] + "_" + hashlib.sha1((stem + tail).encode()).hexdigest()[:10]
    return stem + tail


def claim_path(folder, stem, suffix=".csv"):
    """A new file ``folder/stem[_N]suffix``, created empty (exclusive), so that no
    existing file is ever replaced; returns its path."""
    for i in range(1, 10_000):
        path = Path(folder) / (f"{stem}{suffix}" if i == 1 else f"{stem}_{i}{suffix}")
        try:
            with open(path, "x"):
                pass
            if not path.with_suffix(".json").exists():
                return path
            path.unlink()
        except FileExistsError:
            continue
    raise CLIError(f"--out {str(folder)!r}: no free file name for {stem}")


# -- run ---------------------------------------------------------------------
def cmd_run(args):
    from .cosim.fmu import FMUError
    from .cosim.master import CoSimulation, RunSpec, scenario_spec
    from .metrics import outcome, run_metrics
    sets = parse_set(args.set, args.fmus)
    if len(args.tag) > TAG_MAX:
        raise CLIError(f"--tag {args.tag[:20]!r}...: {len(args.tag)} characters, at most {TAG_MAX}")
    method = args.method
    if "method" in sets["controller"]:
        by_set = method_name(sets["controller"]["method"])
        if method is not None and method != by_set:
            raise CLIError(f"--method {method} and --set method={by_set} disagree; give one of them")
        method = by_set
    controller = sets["controller"]
    if args.field:
        from auvctl.field import FIELD
        controller = {**FIELD, **controller}     # the user's --set values override the field's
    try:
        fields = dict(method=method or "Proposed", preset=args.preset, h=args.h, T=args.T,
                      controller=controller, plant=sets["plant"],
                      trajectory=sets["trajectory"],
                      sensors=sets["sensors"] if sets["sensors"] or args.sensors else None,
                      scheme=args.scheme or ("jacobi" if args.master == "libcosim"
                                             else "gauss-seidel"))
        # the file name carries the scenario's name, the limits preset and the user's own values
        named = RunSpec(case=args.case or 1, **fields)
        if args.limits != "none":    # plant and controller alike; a --set value wins
            limits = LIMIT_PRESETS[args.limits]
            fields["controller"] = {**limits, **controller}     # the field's values kept
            fields["plant"] = {**limits, **sets["plant"]}
        spec = (RunSpec(case=args.case or 1, **fields) if args.scenario is None
                else scenario_spec(args.scenario, args.case, **fields))
    except ValueError as e:
        msg = re.sub(r"^communication step h", "--h", str(e))
        raise CLIError(re.sub(r"^end time T", "--T", msg)) from None
    out = writable_dir(args.out, create=False)      # created when the CSV is written
    if args.json:
        writable_file(args.json)
    bar = None
    if spec.steps > PROGRESS_STEPS:
        from tqdm import tqdm
        bar = tqdm(total=spec.steps, unit="step", unit_scale=True, desc="run", disable=None,
                   dynamic_ncols=True, file=sys.stderr)
    try:
        if args.master == "libcosim":
            if args.fmi == 3:
                raise CLIError("--master libcosim runs FMI 2.0 FMUs only (libcosim reads FMI 1.0 "
                               "and 2.0); use --fmi 2, or the fmpy master for --fmi 3")
            from .cosim.osp import run_libcosim
            res = run_libcosim(spec, args.fmus)
        else:
            with CoSimulation(args.fmus, fmi=args.fmi) as sim:
                res = sim.run(spec, progress=None if bar is None else (lambda k, n: bar.update(k - bar.n)))
    except FMUError as e:
        raise CLIError(_fmu_rejection(e)) from None
    finally:
        if bar is not None:
            bar.close()
    m = run_metrics(res)
    stem = run_stem(named, args.tag, args.master, args.fmi,
                    limits=None if args.limits == "none" else args.limits, field=args.field)
    csv = claim_path(make_dir(out), stem if args.scenario is None else f"{args.scenario}_{stem}")
    res.write_csv(csv)
    m["csv"] = str(csv)
    doc = json.dumps(m, indent=1, default=str)
    csv.with_suffix(".json").write_text(doc, encoding="utf-8")
    tr = m.get("tracking", {})
    where = f"case {spec.case}" if args.scenario is None else f"scenario {args.scenario} (case {spec.case})"
    print(f"{where}, {spec.method}, {spec.preset}, h = {spec.h:g} s, T = {spec.end_time:g} s: "
          f"{outcome(m)}{': ' + res.message if res.message else ''}")
    if tr:
        print(f"  RMSE |e| = {tr['rmse']:.4f} m, MAE |e| = {tr['mae']:.4f} m, "
              f"MAE over the final {tr['final_window_s']:g} s = {tr['final_mae_20s']:.4f} m")
    conv = m.get("estimation", {}).get("convergence", [])
    for c in conv:
        when = "the start" if c["t_switch"] == 0 else f"the switch at t = {c['t_switch']:g} s"
        within = f"error within {c['tol']:g} {'N' if c['channel'] == 'u' else 'N.m'}"
        if c["time"] is None:
            t_next = min((d["t_switch"] for d in conv if d["t_switch"] > c["t_switch"]),
                         default=spec.end_time)
            why = ("the run stopped first" if c.get("truncated")
                   else f"still outside at t = {t_next:g} s")
            print(f"  estimate {c['channel']} not converged after {when} ({within}: {why})")
        else:
            print(f"  estimate {c['channel']} converged {c['time']:.2f} s after {when} ({within})")
    for who, status, _, msg in res.messages[:5]:
        # whole messages, wrapped at word boundaries (never cut)
        print(textwrap.fill(f"{who} {status}: {' '.join(msg.split())}", width=100,
                            initial_indent="  ", subsequent_indent="    ",
                            break_long_words=False, break_on_hyphens=False))
    print(f"  wrote {csv} and {csv.with_suffix('.json').name} ({res.wall_time:.1f} s)")
    if args.json:
        Path(args.json).write_text(doc, encoding="utf-8")
    return 0 if res.status == "ok" else 1


def add_run(sub):
    r = sub.add_parser("run", help="one co-simulation")
    r.add_argument("--case", type=int, default=None, choices=sorted(CASES),
                   help="; ".join(c.title.replace("%", "%%") for c in CASES.values())
                        + " (default 1); with --scenario, the scenario's case")
    r.add_argument("--scenario", default=None, choices=list(SCENARIOS),
                   help="a named scenario beyond the paper, on top of the case: "
                        + "; ".join(f"{s.name}: {s.title}" for s in SCENARIOS.values()).replace("%", "%%")
                        + " (--set values override its own)")
    r.add_argument("--method", default=None, choices=list(METHODS),
                   help="control method (default Proposed, or what --set method= says)")
    r.add_argument("--preset", default="benchmark", choices=list(PRESETS),
                   help="vehicle model of the controller and the plant (default benchmark)")
    r.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="FMU parameter (controller by default; plant.NAME, trajectory.NAME, "
                        "sensors.NAME); "
                        "selectors by name or number")
    r.add_argument("--field", action="store_true",
                   help="the controller's field configuration (SPEC 6.4, auvctl.field.FIELD; "
                        "--set values override it)")
    r.add_argument("--limits", default="none", choices=["none", *LIMIT_PRESETS],
                   help="actuator limits X_max, M_max, N_max of the plant and the controller "
                        "together: a vehicle preset's realistic limits ("
                        + "; ".join(f"{k}: {v['X_max']:g} N, {v['M_max']:g} / {v['N_max']:g} N.m"
                                    for k, v in LIMIT_PRESETS.items())
                        + "; default none); --set X_max=... or plant.X_max=... overrides one")
    r.add_argument("--sensors", action="store_true",
                   help="connect NavigationSensors.fmu between plant and controller (implied by "
                        "--set sensors.NAME=VALUE; its defaults pass the state through)")
    r.add_argument("--h", type=float, default=H, help="communication step [s], 0 < h <= 1")
    r.add_argument("--T", type=float, default=None,
                   help="end time [s], a multiple of h (default 150)")
    r.add_argument("--scheme", default=None, choices=["gauss-seidel", "jacobi", "jacobi-zero-start"],
                   help="default: gauss-seidel (fmpy master), jacobi (libcosim)")
    r.add_argument("--master", default="fmpy", choices=["fmpy", "libcosim"],
                   help="fmpy: the harness's own master; libcosim: OSP's (harness/cosim/osp.py)")
    r.add_argument("--fmi", type=int, default=2, choices=[2, 3],
                   help="FMI version of the FMUs: 2 (the FMUs' folder) or 3 (its fmi3/ sub-folder, "
                        "which make fmus writes); the results are the same bit for bit (default 2)")
    r.add_argument("--out", default=RUN_OUT,
                   help=f"folder of the CSV (default {RUN_OUT}; an existing file is never replaced)")
    r.add_argument("--tag", default="", help=f"suffix of the CSV name (at most {TAG_MAX} characters; "
                                             "kept when a long name is shortened)")
    r.add_argument("--json", default=None, help="also write the metrics to this JSON file")
    r.set_defaults(func=cmd_run)


# -- paper -------------------------------------------------------------------
def cmd_paper(args):
    writable_dir(args.out, create=False)
    from .paper.pipeline import paper
    t0 = time.perf_counter()
    path = paper(out=args.out, fmu_dir=args.fmus, jobs=args.jobs, T=args.T, quick=args.quick)
    print(f"wrote {path} and {Path(args.out) / 'figures'} in {time.perf_counter() - t0:.0f} s")
    return 0


def add_paper(sub):
    pp = sub.add_parser("paper", help="reproduce the paper: both cases x 4 methods, studies, report")
    pp.add_argument("--out", default="results", help="output folder (default results)")
    pp.add_argument("--jobs", type=int, default=None, help="worker processes (default: all CPUs)")
    pp.add_argument("--T", type=float, default=None, help="end time [s] (default 150)")
    pp.add_argument("--quick", action="store_true", help="fewer study values (for smoke tests)")
    pp.set_defaults(func=cmd_paper)


# -- plot --------------------------------------------------------------------
def cmd_plot(args):
    from .paper import figures
    from .cosim.master import read_csv
    for csv in args.csv:
        if not Path(csv).is_file():
            raise CLIError(f"RUN.csv {csv!r}: no such file")
    folders = [writable_dir(args.out if args.out else Path(csv).with_name(Path(csv).stem + "_figures"),
                            create=False) for csv in args.csv]
    runs = []
    for csv in args.csv:             # every CSV read before any folder is created
        try:
            runs.append(read_csv(csv))
        except ValueError as e:
            raise CLIError(str(e)) from None
    for csv, out, res in zip(args.csv, folders, runs):
        paths = figures.run_figures(res, make_dir(out), prefix=Path(csv).stem + "_" if args.out else "")
        print(f"{csv}: {res.spec.method}, case {res.spec.case}, {res.status}; wrote "
              + ", ".join(str(p) for p in paths))
    return 0


def add_plot(sub):
    pl = sub.add_parser("plot", help="the standard figures of run CSVs (from run or paper)")
    pl.add_argument("csv", nargs="+", metavar="RUN.csv")
    pl.add_argument("--out", default=None,
                    help="folder of the PNGs (default: RUN_figures/ next to each CSV)")
    pl.set_defaults(func=cmd_plot)


# -- build -------------------------------------------------------------------
def cmd_build(args):
    import fmubuild
    from .cosim.postbuild import postbuild
    out = args.out or args.fmus or "build"
    try:
        fmubuild.build(out)
    except fmubuild.BuildError as e:
        raise CLIError(f"building the FMUs failed: {e}") from None
    postbuild(out)
    return 0


def add_build(sub):
    bd = sub.add_parser("build", help="build the three FMUs (from this source tree or the installed "
                                      "package), their reference results and the OSP/SSP packages")
    bd.add_argument("--out", default=None, help="output folder (default: the --fmus folder, build)")
    bd.set_defaults(func=cmd_build)


# -- bench -------------------------------------------------------------------
def cmd_bench(args):
    from .bench import bench
    from .cosim.master import CoSimulation, RunSpec
    bench(args.fmus, n=args.steps, repeats=args.repeats)
    with CoSimulation(args.fmus) as sim:
        spec = RunSpec(case=1, method="Proposed", T=args.steps * 0.01)
        sim.run(spec)                       # warm-up
        # the fastest of 3 of each loop: one preempted loop (a loaded machine) cannot make
        # the difference, the FMUs' share, meaningless
        loops, owns, cpus = [], [], []
        for _ in range(3):
            loop, own, n = sim.overhead(spec)
            loops.append(loop)
            owns.append(own)
            cpus.append(sim.overhead_cpu)
        loop, own, own_cpu = min(loops), min(owns), min(cpus)
        print(f"  stepping loop {1e6 * loop / n:.1f} us per step (wall), of which the master's own "
              f"work (the loop with null FMI functions, ctypes calls included) {1e6 * own / n:.2f} us "
              f"(CPU time {1e6 * own_cpu / n:.2f} us) and the three FMUs "
              f"{1e6 * (loop - own) / n:.1f} us (fastest of 3 each)")
    return 0


def add_bench(sub):
    b = sub.add_parser("bench", help="time the FMUs and the master (prints figures; not a test)")
    b.add_argument("--steps", type=int, default=2000, help="steps per repeat")
    b.add_argument("--repeats", type=int, default=7)
    b.set_defaults(func=cmd_bench)


# -- feasibility -------------------------------------------------------------
def _triple(text, option, names):
    """``"a,b,c"`` -> three floats, each checked by the plant's rule of ``names``
    (:func:`auvplant.interface.plant_parameter_problem`)."""
    from auvplant.interface import plant_parameter_problem
    parts = [x.strip() for x in text.split(",")]
    if len(parts) != 3:
        raise CLIError(f"{option} expects {','.join(names)}, got {text!r}")
    values = []
    for name, part in zip(names, parts):
        try:
            value = float(part)
        except ValueError:
            raise CLIError(f"{option}: {name} = {part!r} is not a number") from None
        problem = plant_parameter_problem(name, value)
        if problem:
            raise CLIError(f"{option}: {problem}")
        values.append(value)
    return tuple(values)


def _feasibility_path(args):
    """``(ref, T, scenario, current or None)`` of ``feasibility``'s path options: a named
    scenario's path, length, disturbance and current, or ``--shape`` with ``--path`` values
    (the trajectory FMU's parameters, checked by its own rules), or the case's."""
    from dataclasses import replace
    from auvplant.interface import TrajectoryParams, validate_trajectory_params
    from auvplant.trajectories import reference_of
    traj, T, scenario, current = {}, args.T, None, None
    if args.scenario is not None:
        sc = SCENARIOS[args.scenario]
        traj = dict(sc.trajectory)
        T = T if T is not None else sc.T
        scenario = sc.plant.get("scenario")
        if "V_c" in sc.plant:
            current = tuple(float(sc.plant.get(k, 0.0)) for k in ("V_c", "beta_c", "alpha_c"))
    if args.shape is not None:
        traj["shape"] = args.shape
    for item in args.path:
        name, _, text = item.partition("=")
        name = name.strip().removeprefix("trajectory.")
        if not _ or name not in TrajectoryParams.__dataclass_fields__ or name == "shape":
            raise CLIError(f"--path expects NAME=VALUE with a path parameter of the trajectory "
                           f"FMU (R_path, U_path, vz_path, z0_path, waypoints, R_turn), got {item!r}")
        if name == "waypoints":
            traj[name] = text
        else:
            try:
                traj[name] = float(text)
            except ValueError:
                raise CLIError(f"--path {name}: a number expected, got {text!r}") from None
    if not traj:
        return None, T, scenario, current
    params = replace(TrajectoryParams(), **{k: v for k, v in traj.items()})
    problems = validate_trajectory_params(params)
    if problems:
        raise CLIError("; ".join(problems))
    ref = reference_of(params)
    if T is None:
        T = getattr(ref, "duration", None)
        T = CASES[args.case].T if T is None else 10.0 * math.ceil(T / 10.0 + 1.0)
    return ref, T, scenario, current


def cmd_feasibility(args):
    from auvmodel.vehicle import REALISTIC_LIMITS
    from .studies.extensions import feasibility
    ref, T, scenario, sc_current = _feasibility_path(args)
    if args.current is not None:
        current = _triple(args.current, "--current", ("V_c", "beta_c", "alpha_c"))
    else:
        current = sc_current or (0.0, 0.0, 0.0)
    if args.limits is None:
        limits = dict(REALISTIC_LIMITS[args.preset])
    else:
        limits = dict(zip(("X_max", "M_max", "N_max"),
                          _triple(args.limits, "--limits", ("X_max", "M_max", "N_max"))))
    if args.T is not None and not (args.T > 0.0 and args.T < float("inf")):
        raise CLIError(f"--T {args.T!r} must be a finite length > 0 [s]")
    if args.n < 2:
        raise CLIError(f"--n {args.n!r} must be >= 2")
    f = feasibility(args.preset, args.case, n=args.n, ref=ref, T=T, scenario=scenario,
                    limits=limits, current=current)
    units = {"X": "N", "M": "N.m", "N": "N.m"}
    print(f"preset {args.preset}, "
          + (f"scenario {args.scenario}" if args.scenario else f"case {args.case}")
          + (f", shape {args.shape}" if args.shape is not None else "")
          + (f", {' '.join(args.path)}" if args.path else "")
          + f", current V_c = {current[0]:g} m/s, beta_c = {current[1]:g} rad, "
            f"alpha_c = {current[2]:g} rad; peak speed through the water {f['U_max']:.3f} m/s")
    print(f"{'':3}{'path':>10}{'need':>10}{'limit':>10}")
    for k in ("X", "M", "N"):
        lim = f[f"{k}_max"]
        print(f"{k:3}{f['path_' + k]:10.2f}{f['need_' + k]:10.2f}"
              f"{(f'{lim:g}' if lim > 0 else 'none'):>10} {units[k]:4}"
              f"{'exceeded' if k in f['exceeded'] else 'ok'}")
    if f["feasible"]:
        print("feasible: the steady need stays below every limit")
        return 0
    print("not feasible: " + ", ".join(f"{k} needs {f['need_' + k]:.2f} {units[k]} >= {k}_max = "
                                       f"{f[k + '_max']:g}" for k in f["exceeded"]))
    return 1


def add_feasibility(sub):
    fe = sub.add_parser("feasibility", help="the steady force and moments a path needs (model (3), "
                                            "in a current) against actuator limits; exit 1 if "
                                            "a limit is exceeded")
    fe.add_argument("--preset", default="benchmark", choices=list(PRESETS),
                    help="vehicle model and its realistic limits (default benchmark)")
    fe.add_argument("--case", type=int, default=1, choices=sorted(CASES),
                    help="path, length and disturbance scenario of the case (default 1)")
    fe.add_argument("--shape", type=int, default=None, choices=[v for v, _, _ in SHAPE_CHOICES],
                    help="trajectory shape instead of the case's: "
                         + ", ".join(f"{v} = {n}" for v, n, _ in SHAPE_CHOICES))
    fe.add_argument("--path", action="append", default=[], metavar="NAME=VALUE",
                    help="a path parameter of the trajectory FMU for shapes 3 and 4 (R_path, "
                         "U_path, vz_path, z0_path, waypoints, R_turn; its start value "
                         "otherwise)")
    fe.add_argument("--scenario", default=None, choices=list(SCENARIOS),
                    help="a named scenario's path, length, disturbance and current")
    fe.add_argument("--T", type=float, default=None, help="length [s] (default: the case's)")
    fe.add_argument("--current", default=None, metavar="V_c,beta_c,alpha_c",
                    help="ocean current [m/s, rad, rad] (default: the scenario's, else none)")
    fe.add_argument("--limits", default=None, metavar="X_max,M_max,N_max",
                    help="actuator limits [N, N.m, N.m], 0 = none (default: the preset's "
                         "realistic limits)")
    fe.add_argument("--n", type=int, default=3001, help="samples of the path (default 3001)")
    fe.set_defaults(func=cmd_feasibility)


#: One registration function per subcommand; append to add one.
SUBCOMMANDS = [add_run, add_paper, add_plot, add_build, add_bench, add_feasibility]


FMUS_HELP = ("folder with the built FMUs (default: $AUV_FMUS, else ./build, else build/ of the "
             "source tree the harness was installed from)")
#: Subcommands that run the FMUs: their FMU folder is found (and checked) before
#: anything else happens (output folders included).
NEEDS_FMUS = ("run", "paper", "bench", "study", "tune")


def build_parser():
    p = _Parser(prog="auv-harness", description="fmpy harness for the AUV controller FMUs")
    p.add_argument("--fmus", default=None, metavar="DIR", help=FMUS_HELP)
    sub = p.add_subparsers(dest="cmd", required=True)
    for add in SUBCOMMANDS:
        add(sub)
    from .studies.cli import register
    register(sub)                     # study, tune (harness/studies/cli.py)
    for sp in sub.choices.values():   # --fmus also after the subcommand
        sp.add_argument("--fmus", default=argparse.SUPPRESS, metavar="DIR", help=FMUS_HELP)
    return p


#: Threads of numpy's OpenBLAS in a process of the command line (and the study workers it
#: starts, which inherit it), unless the environment says otherwise: the harness does no
#: BLAS work (its arrays are series, reduced element-wise), and starting OpenBLAS's thread
#: pool costs about 60 ms of each process's start (measured with ``import numpy``).
BLAS_THREADS = "1"


def main(argv=None):
    if "numpy" not in sys.modules:      # read by OpenBLAS when numpy is first imported
        os.environ.setdefault("OPENBLAS_NUM_THREADS", BLAS_THREADS)
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if getattr(args, "jobs", None) is not None and args.jobs < 1:
            raise CLIError(f"--jobs must be >= 1, got {args.jobs!r}")
        if getattr(args, "steps", None) is not None and args.steps < 1:
            raise CLIError(f"--steps must be >= 1, got {args.steps!r}")
        if args.cmd in NEEDS_FMUS:
            from .cosim.master import find_fmus
            try:
                args.fmus = str(find_fmus(args.fmus))
            except FileNotFoundError as e:
                raise CLIError(str(e)) from None
        return args.func(args)
    except CLIError as e:
        print(f"harness: error: {e}", file=sys.stderr)
        return 2
    except (ValueError, OSError) as e:
        print(f"harness: error: {e}", file=sys.stderr)
        return 2
