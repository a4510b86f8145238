"""The generated tables of ``docs/SPEC.md``: every FMU variable, the vehicle presets
and the cases, written from the interface tables the FMUs are built from.

    python -m harness.spec_tables --write    # refresh the tables in docs/SPEC.md
    python -m harness.spec_tables --check    # exit 1 if docs/SPEC.md is out of date

Each table sits between ``<!-- BEGIN GENERATED <key> -->`` and
``<!-- END GENERATED <key> -->``; the text around them is written by hand.
``tests/test_spec_doc.py`` checks the tables row by row against the tables
(:data:`auvctl.params.PARAMETERS`, :data:`auvplant.interface.PLANT_PARAMETERS`, ...)
and against the built FMUs' ``modelDescription.xml``.
"""
import re
import sys
from pathlib import Path

__all__ = ["SPEC_PATH", "interfaces", "tables", "variable_table", "render", "update", "main"]

SPEC_PATH = Path(__file__).resolve().parents[1] / "docs/SPEC.md"
BEGIN, END = "<!-- BEGIN GENERATED {} -->", "<!-- END GENERATED {} -->"
HEADER = ("name", "causality", "variability", "type", "unit", "start", "range", "description")


def interfaces():
    """``{table key: (causality, variables)}`` of the FMUs, in FMU order."""
    from auvctl import params
    from auvplant import interface as pi
    from auvsensors import interface as si
    return {
        "AUVController inputs": ("input", params.INPUTS),
        "AUVController outputs": ("output", params.OUTPUTS),
        "AUVController parameters": ("parameter", params.PARAMETERS),
        "AUVPlant inputs": ("input", pi.PLANT_INPUTS),
        "AUVPlant outputs": ("output", pi.PLANT_OUTPUTS),
        "AUVPlant parameters": ("parameter", pi.PLANT_PARAMETERS),
        "ReferenceTrajectory outputs": ("output", pi.TRAJECTORY_OUTPUTS),
        "ReferenceTrajectory parameters": ("parameter", pi.TRAJECTORY_PARAMETERS),
        "NavigationSensors inputs": ("input", si.SENSOR_INPUTS),
        "NavigationSensors outputs": ("output", si.SENSOR_OUTPUTS),
        "NavigationSensors parameters": ("parameter", si.SENSOR_PARAMETERS),
    }


def _start(v):
    if v.start is None:
        return "(calculated)"
    if isinstance(v.start, str):
        return f'"{v.start}"'
    return repr(v.start) if isinstance(v.start, float) else str(v.start)


def _cell(text):
    return str(text).replace("|", "\\|")


def variable_row(causality, v):
    """The cells of one variable: name, causality, variability, type, unit, start,
    range, description."""
    variability = v.variability if causality == "parameter" else "continuous"
    kind = {"integer": "Integer", "string": "String"}.get(v.kind, "Real")
    rng = ("" if v.min is None and v.max is None
           else f"{'' if v.min is None else v.min}..{'' if v.max is None else v.max}")
    return (f"`{v.name}`", causality, variability, kind, v.unit or "1", _start(v), rng,
            _cell(v.description))


def variable_table(causality, variables):
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    lines += ["| " + " | ".join(variable_row(causality, v)) + " |" for v in variables]
    return "\n".join(lines)


def preset_table():
    from auvmodel.vehicle import PRESETS, VEHICLE_DOC, VEHICLE_PARAMETER_NAMES
    names = VEHICLE_PARAMETER_NAMES
    lines = ["| preset | " + " | ".join(f"{n} [{VEHICLE_DOC[n][0]}]" for n in names) + " |",
             "|" + "---|" * (len(names) + 1)]
    for key, p in PRESETS.items():
        lines.append(f"| `{key}` | " + " | ".join(repr(getattr(p, n)) for n in names) + " |")
    return "\n".join(lines)


def case_table():
    from auvplant.interface import SCENARIO_CHOICES, SHAPE_CHOICES
    from .cases import CASES
    shapes = {v: (name, what) for v, name, what in SHAPE_CHOICES}
    scen = {v: (name, what) for v, name, what in SCENARIO_CHOICES}
    lines = ["| case | `shape` (trajectory) | `scenario` (disturbance) | initial state "
             "[x, y, z, theta, psi, u, v, w, q, r] | T [s] |", "|---|---|---|---|---|"]
    for n, c in CASES.items():
        lines.append(f"| {n} | {c.shape} = `{shapes[c.shape][0]}`: {shapes[c.shape][1]} | "
                     f"{c.scenario} = `{scen[c.scenario][0]}`: {scen[c.scenario][1]} | "
                     f"[{', '.join(repr(x) for x in c.x0)}] | {c.T!r} |")
    return "\n".join(lines)


def scenario_table():
    """The named scenarios (:data:`harness.cases.SCENARIOS`): what each sets on its case."""
    from .cases import SCENARIOS
    lines = ["| scenario | case | sets | T [s] | what |", "|---|---|---|---|---|"]
    for s in SCENARIOS.values():
        sets = [f"`{k}={v!r}`" for k, v in s.controller.items()]
        for fmu in ("plant", "trajectory"):
            sets += [f"`{fmu}.{k}={v!r}`" for k, v in getattr(s, fmu).items()]
        if s.sensors is not None:
            sets += [f"`sensors.{k}={v!r}`" for k, v in s.sensors.items()] or ["the sensors"]
        lines.append(f"| `{s.name}` | {s.case} | {', '.join(sets)} | "
                     f"{'(case)' if s.T is None else repr(s.T)} | {_cell(s.title)} |")
    return "\n".join(lines)


def tables():
    """``{key: markdown table}`` of every generated table of docs/SPEC.md."""
    out = {"vehicle presets": preset_table(), "cases": case_table(),
           "named scenarios": scenario_table()}
    out.update({k: variable_table(*v) for k, v in interfaces().items()})
    return out


def render(text, generated=None):
    """``text`` with every generated block replaced by the current table; raises
    ``ValueError`` naming a block that is missing."""
    generated = tables() if generated is None else generated
    for key, table in generated.items():
        pat = re.compile(re.escape(BEGIN.format(key)) + r"\n.*?" + re.escape(END.format(key)), re.S)
        if not pat.search(text):
            raise ValueError(f"{SPEC_PATH.name}: the block {BEGIN.format(key)} ... "
                             f"{END.format(key)} is missing")
        text = pat.sub(lambda _: f"{BEGIN.format(key)}\n{table}\n{END.format(key)}", text)
    return text


def update(path=SPEC_PATH):
    """Rewrite the generated tables of ``path``; returns True if it changed."""
    old = Path(path).read_text(encoding="utf-8")
    new = render(old)
    if new != old:
        Path(path).write_text(new, encoding="utf-8")
    return new != old


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if argv not in (["--write"], ["--check"]):
        print("usage: python -m harness.spec_tables --write | --check", file=sys.stderr)
        return 2
    try:
        if argv == ["--write"]:
            print(f"{SPEC_PATH}: " + ("tables updated" if update() else "up to date"))
            return 0
        text = SPEC_PATH.read_text(encoding="utf-8")
        if render(text) != text:
            print(f"{SPEC_PATH}: generated tables are out of date; run "
                  "python -m harness.spec_tables --write", file=sys.stderr)
            return 1
    except (OSError, ValueError) as e:
        print(f"spec_tables: {e}", file=sys.stderr)
        return 2
    print(f"{SPEC_PATH}: up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
