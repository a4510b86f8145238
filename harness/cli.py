"""Command line: ``python -m harness {run,paper,bench}``.

    python -m harness run --case 1 --method Proposed [--set NAME=VALUE ...] [--h 0.01] [--T 150]
    python -m harness paper [--jobs N] [--quick]
    python -m harness bench

``--set`` takes FMU parameter names: controller parameters as they are
(``Proposed_k1_u=4``, ``method=NTSMC``, ``sto_discretization=explicit``), the
plant's and the trajectory's with a prefix (``plant.m1=230``,
``plant.tau_du_ext``-style inputs are not parameters). Bad input ends with
one line on stderr and exit status 2.
"""
import argparse
import json
import re
import sys
import time
from pathlib import Path

from .cases import CASES, METHODS, PRESETS, run_name

__all__ = ["main", "parse_set"]

PREFIXES = {"controller": "AUVController", "plant": "AUVPlant", "trajectory": "ReferenceTrajectory"}


class CLIError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise CLIError(message)


def parse_set(items, fmu_dir):
    """``["NAME=VALUE", ...]`` -> ``{"controller": {...}, "plant": {...}, "trajectory": {...}}``,
    checked against the FMUs' model descriptions."""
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
            raise CLIError(f"unknown prefix {fmu!r} in {name!r}; use controller., plant. or trajectory.")
        path = Path(fmu_dir) / f"{PREFIXES[fmu]}.fmu"
        if not path.exists():
            raise CLIError(f"{path} not found; build the FMUs with 'make fmus'")
        md = mds.get(fmu) or mds.setdefault(fmu, read_model_description(str(path)))
        var = next((v for v in md.modelVariables if v.name == short), None)
        if var is None or var.causality != "parameter":
            kind = "no variable" if var is None else f"a {var.causality}, not a parameter,"
            raise CLIError(f"unknown parameter {short!r}: {PREFIXES[fmu]} has {kind} named {short!r}"
                           + (" (plant and trajectory parameters take the prefix plant. or trajectory.)"
                              if fmu == "controller" else ""))
        out[fmu][short] = _parse_value(var, text)
    return out


def _parse_value(var, text):
    if var.type == "Enumeration":
        items = {i.name: i.value for i in var.declaredType.items}
        if text in items:
            return items[text]
        try:
            value = int(text)
        except ValueError:
            value = None
        if value not in items.values():
            raise CLIError(f"bad value {text!r} for {var.name}: choose one of "
                           + ", ".join(f"{n} ({v})" for n, v in items.items()))
        return value
    try:
        return int(text) if var.type == "Integer" else float(text)
    except ValueError:
        raise CLIError(f"bad value {text!r} for {var.name}: "
                       f"{'an integer' if var.type == 'Integer' else 'a number'} expected") from None


def _fmu_rejection(err):
    """The FMU's own message from an initialisation failure, on one line."""
    text = " ".join(m for _, _, m in err.messages) or str(err)
    found = re.search(r"(\w+: invalid parameter\(s\): .*?)['\"]\)", text, re.S)
    return (found.group(1) if found else text).replace("\n", " ")


def cmd_run(args):
    from .fmu import FMUError
    from .master import CoSimulation, RunSpec
    from .metrics import run_metrics
    sets = parse_set(args.set, args.fmus)
    spec = RunSpec(case=args.case, method=args.method, preset=args.preset, h=args.h, T=args.T,
                   controller=sets["controller"], plant=sets["plant"],
                   trajectory=sets["trajectory"], scheme=args.scheme)
    with CoSimulation(args.fmus) as sim:
        try:
            res = sim.run(spec)
        except FMUError as e:
            raise CLIError(_fmu_rejection(e)) from None
    m = run_metrics(res)
    out = Path(args.out)
    csv = res.write_csv(out / f"{run_name(spec.case, spec.method, spec.preset, args.tag)}.csv")
    tr = m.get("tracking", {})
    print(f"case {spec.case}, {spec.method}, {spec.preset}, h = {spec.h} s, T = {spec.end_time} s: "
          f"{res.status}{' ' + res.message if res.message else ''}")
    if tr:
        print(f"  RMSE |e| = {tr['rmse']:.4f} m, MAE |e| = {tr['mae']:.4f} m, "
              f"final 20 s MAE = {tr['final_mae_20s']:.4f} m")
    for c in m.get("estimation", {}).get("convergence", []):
        t = "not converged" if c["time"] is None else f"{c['time']:.2f} s"
        print(f"  estimate {c['channel']} after t = {c['t_switch']:g} s: {t}")
    for who, status, _, msg in res.messages[:5]:
        print(f"  {who} {status}: {msg[:200]}")
    print(f"  wrote {csv} ({res.wall_time:.1f} s)")
    if args.json:
        Path(args.json).write_text(json.dumps(m, indent=1, default=str))
    return 0 if res.status == "ok" else 1


def cmd_paper(args):
    from .paper import paper
    t0 = time.perf_counter()
    path = paper(out=args.out, fmu_dir=args.fmus, jobs=args.jobs, T=args.T, quick=args.quick)
    print(f"wrote {path} and {Path(args.out) / 'figures'} in {time.perf_counter() - t0:.0f} s")
    return 0


def cmd_bench(args):
    from .cases import STATE_NAMES
    from .master import REF_NAMES, CoSimulation, RunSpec
    with CoSimulation(args.fmus) as sim:
        spec = RunSpec(case=1, method="Proposed", T=args.steps * 0.01)
        sim.run(spec)                       # warm-up
        res = sim.run(spec)
        n = len(res.data)
        print(f"closed loop (3 FMUs, Gauss-Seidel): {n} steps in {res.wall_time:.3f} s = "
              f"{1e6 * res.wall_time / n:.1f} us per communication step, "
              f"{res.wall_time / (n * 0.01):.4f} s per simulated second")
        u = [0.0] * 19
        for name, slave, nin, nout in (("AUVController", sim.ctl, 19, 20),
                                       ("AUVPlant", sim.plant, 8, 15),
                                       ("ReferenceTrajectory", sim.traj, 0, 9)):
            f = slave.fmu
            vin = list(range(nin))
            vout = list(range(nin, nin + nout))
            values = res.columns(STATE_NAMES + REF_NAMES)[-1].tolist() if nin == 19 else u[:nin]
            t0 = time.perf_counter()
            for k in range(args.steps):
                if nin:
                    f.setReal(vin, values)
                f.doStep(res.time[-1] + 0.01 * k, 0.01)
                f.getReal(vout)
            dt = time.perf_counter() - t0
            print(f"{name}: set {nin} + doStep + get {nout}: {1e6 * dt / args.steps:.1f} us per step")
    return 0


def build_parser():
    p = _Parser(prog="python -m harness", description="fmpy harness for the AUV controller FMUs")
    p.add_argument("--fmus", default="build", help="folder with the built FMUs (default: build)")
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="one co-simulation")
    r.add_argument("--case", type=int, default=1, choices=sorted(CASES))
    r.add_argument("--method", default="Proposed", choices=list(METHODS))
    r.add_argument("--preset", default="benchmark", choices=list(PRESETS))
    r.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="FMU parameter (controller by default; plant.NAME, trajectory.NAME)")
    r.add_argument("--h", type=float, default=0.01, help="communication step [s]")
    r.add_argument("--T", type=float, default=None, help="end time [s] (default 150)")
    r.add_argument("--scheme", default="gauss-seidel", choices=["gauss-seidel", "jacobi"])
    r.add_argument("--out", default="results/runs", help="folder of the CSV")
    r.add_argument("--tag", default="", help="suffix of the CSV name")
    r.add_argument("--json", default=None, help="also write the metrics to this JSON file")
    r.set_defaults(func=cmd_run)
    pp = sub.add_parser("paper", help="reproduce the paper: both cases x 4 methods, studies, report")
    pp.add_argument("--out", default="results")
    pp.add_argument("--jobs", type=int, default=None, help="worker processes (default: all CPUs)")
    pp.add_argument("--T", type=float, default=None, help="end time [s] (default 150)")
    pp.add_argument("--quick", action="store_true", help="fewer study values (for smoke tests)")
    pp.set_defaults(func=cmd_paper)
    b = sub.add_parser("bench", help="time the FMUs (prints figures; not a test)")
    b.add_argument("--steps", type=int, default=2000)
    b.set_defaults(func=cmd_bench)
    from .study_cli import register
    register(sub)                     # study, tune (harness/study_cli.py)
    return p


def main(argv=None):
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if getattr(args, "h", 1.0) is not None and not getattr(args, "h", 1.0) > 0:
            raise CLIError(f"--h must be > 0, got {args.h!r}")
        if getattr(args, "T", None) is not None and not args.T > 0:
            raise CLIError(f"--T must be > 0, got {args.T!r}")
        if getattr(args, "jobs", None) is not None and args.jobs < 1:
            raise CLIError(f"--jobs must be >= 1, got {args.jobs!r}")
        return args.func(args)
    except CLIError as e:
        print(f"harness: error: {e}", file=sys.stderr)
        return 2
    except (ValueError, FileNotFoundError) as e:
        print(f"harness: error: {e}", file=sys.stderr)
        return 2
