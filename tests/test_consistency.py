"""One source for every model fact: the FMU-side tables, and everything that repeats them.

The source is the FMU packages: :data:`auvctl.params.PARAMETERS`, ``INPUTS``, ``OUTPUTS`` and
``SELECTORS``; :mod:`auvplant.interface` (plant and trajectory tables, ``SCENARIO_CHOICES``,
``SHAPE_CHOICES``, ``CASE_INITIAL_STATES``, the plant's and trajectory's rules);
:data:`auvmodel.vehicle.PRESETS`. Each test below fails when one of the places that shows
or uses a fact disagrees with it: the built FMUs' ``modelDescription.xml`` and
``documentation/index.html``, the README, ``plant/REMUS100.md`` (the derivation of the
``remus100`` preset), the harness tables, the CLI's choices, what a study file accepts and
the study's parameter check (against the message the built FMU itself gives).
"""
import re
import subprocess
import sys
import zipfile
from dataclasses import asdict
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest
from lxml import html as lxml_html

from auvctl import params as ctl
from auvmodel import vehicle
from auvplant import interface as plant_if
from auvplant.disturbances import SCENARIOS
from auvplant.trajectories import PATH_SHAPES, SHAPES
from auvsensors import interface as sensor_if
from fmislave.variables import choices_text

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "build"

#: FMU -> (harness name, inputs, outputs, parameters) of the source tables.
TABLES = {
    "AUVController": ("controller", ctl.INPUTS, ctl.OUTPUTS, ctl.PARAMETERS),
    "AUVPlant": ("plant", plant_if.PLANT_INPUTS, plant_if.PLANT_OUTPUTS, plant_if.PLANT_PARAMETERS),
    "ReferenceTrajectory": ("trajectory", (), plant_if.TRAJECTORY_OUTPUTS,
                            plant_if.TRAJECTORY_PARAMETERS),
    "NavigationSensors": ("sensors", sensor_if.SENSOR_INPUTS, sensor_if.SENSOR_OUTPUTS,
                          sensor_if.SENSOR_PARAMETERS),
}
SELECTOR_TABLES = {("controller", n): c for n, c in ctl.SELECTORS.items()}
SELECTOR_TABLES[("plant", "scenario")] = plant_if.SCENARIO_CHOICES
SELECTOR_TABLES[("trajectory", "shape")] = plant_if.SHAPE_CHOICES


def _num(text):
    return float(text) if text is not None else None


def _pairs(text):
    """``[(value, name), ...]`` of every ``N = name`` in ``text``."""
    return [(int(v), n) for v, n in re.findall(r"(-?\d+) = (\w+)", text)]


def _selectors():
    for fmu, (who, _, _, params) in TABLES.items():
        for v in params:
            if v.choices:
                yield fmu, who, v


# -- the source is consistent in itself ------------------------------------------------------
def test_selector_tables_match_what_the_models_implement():
    """The named values of the plant's and trajectory's selectors are the scenarios and
    shapes the models have; every selector's start is one of its values."""
    assert sorted(v for v, _, _ in plant_if.SCENARIO_CHOICES) == sorted(SCENARIOS)
    assert sorted(v for v, _, _ in plant_if.SHAPE_CHOICES) == sorted([*SHAPES, *PATH_SHAPES])
    assert set(plant_if.CASE_INITIAL_STATES) == {v for v, n, _ in plant_if.SCENARIO_CHOICES
                                                 if n.startswith("case")}
    for _, _, v in _selectors():
        assert v.kind == "integer" and v.start in [x for x, _, _ in v.choices], v
        assert (v.min, v.max) == (min(x for x, _, _ in v.choices), max(x for x, _, _ in v.choices))


# -- the harness reads the source ------------------------------------------------------------
def test_harness_tables_are_the_fmu_tables():
    from harness import cases
    from harness.studies import study
    for (who, name), choices in SELECTOR_TABLES.items():
        expected = {n: v for v, n, _ in choices}
        assert cases.SELECTORS[who][name] == expected, (who, name)
        assert study.SELECTOR_NAMES[(who, name)] == expected, (who, name)
    assert set(study.SELECTOR_NAMES) == set(SELECTOR_TABLES)
    assert {w: set(t) for w, t in cases.SELECTORS.items()} == {
        w: {n for (w2, n) in SELECTOR_TABLES if w2 == w}
        for w in ("controller", "plant", "trajectory", "sensors")}
    assert cases.METHODS == {n: v for v, n, _ in ctl.SELECTORS["method"]} == ctl.METHODS
    assert set(cases.METHOD_LABELS) == set(cases.METHODS)
    assert cases.PRESETS == {k: asdict(p) for k, p in vehicle.PRESETS.items()}
    assert cases.STATE_NAMES == vehicle.STATE_NAMES and cases.CHANNELS == ctl.CHANNELS
    assert set(cases.CASES) == set(plant_if.CASE_INITIAL_STATES)
    for n, c in cases.CASES.items():
        assert tuple(c.x0) == plant_if.CASE_INITIAL_STATES[n]
        assert c.switches == SCENARIOS[c.scenario].breakpoints
        assert c.scenario == n and c.shape in SHAPES


# -- the built FMUs ------------------------------------------------------------------------
@pytest.mark.parametrize("fmu", list(TABLES))
def test_model_description_is_the_tables(fmus, fmu):
    """Names, order (value references), causality, type, variability, start, min, max and
    unit of every variable, and the selector values named in each selector's description."""
    _, inputs, outputs, params = TABLES[fmu]
    root = ET.fromstring(zipfile.ZipFile(fmus[fmu]).read("modelDescription.xml"))
    svs = root.find("ModelVariables").findall("ScalarVariable")
    rows = [(v, "input") for v in inputs] + [(v, "output") for v in outputs] + \
        [(v, "parameter") for v in params]
    assert [sv.get("name") for sv in svs] == [v.name for v, _ in rows]
    for vr, (sv, (v, causality)) in enumerate(zip(svs, rows)):
        where = f"{fmu}.{v.name}"
        assert sv.get("valueReference") == str(vr) and sv.get("causality") == causality, where
        (typ,) = list(sv)
        assert typ.tag == {"integer": "Integer", "string": "String"}.get(v.kind, "Real"), where
        if causality == "parameter":
            assert sv.get("variability") == v.variability, where
        if v.kind == "string":
            assert typ.get("start") == v.start, where
        elif causality != "output":
            assert _num(typ.get("start")) == float(v.start), where
        assert _num(typ.get("min")) == (None if v.min is None else float(v.min)), where
        assert _num(typ.get("max")) == (None if v.max is None else float(v.max)), where
        assert (typ.get("unit") or "") == v.unit, where
        assert sv.get("description") == v.description, where
        if v.choices:
            assert _pairs(v.description) == [(x, n) for x, n, _ in v.choices], where
    # the start values are the benchmark preset and case 1
    starts = {sv.get("name"): _num(list(sv)[0].get("start")) for sv in svs
              if list(sv)[0].tag != "String"}
    if fmu in ("AUVController", "AUVPlant"):
        for name, value in asdict(vehicle.PRESETS["benchmark"]).items():
            assert starts[name] == value, (fmu, name)
    if fmu == "AUVPlant":
        assert [starts[n + "0"] for n in vehicle.STATE_NAMES] == list(plant_if.CASE_INITIAL_STATES[1])


@pytest.mark.parametrize("fmu", list(TABLES))
def test_fmu_documentation_is_the_tables(fmus, fmu):
    """documentation/index.html: one interface row per variable with its start and bounds,
    the selector list with every value, and the vehicle presets."""
    _, inputs, outputs, params = TABLES[fmu]
    doc = lxml_html.fromstring(zipfile.ZipFile(fmus[fmu]).read("documentation/index.html"))
    tables = doc.findall(".//table")
    interface = [[td.text_content() for td in tr.findall("td")] for tr in tables[0].findall("tr")][1:]
    expected = ([(v, "input") for v in inputs] + [(v, "output") for v in outputs]
                + [(v, "parameter") for v in params])
    assert [r[0] for r in interface] == [v.name for v, _ in expected]
    for row, (v, causality) in zip(interface, expected):
        assert row[1] == causality and row[2] == {"integer": "Integer", "string": "String"}.get(
            v.kind, "Real")
        start = "" if v.start is None else str(v.start)
        bounds = "" if v.min is None and v.max is None else f" [{v.min}, {v.max}]"
        assert row[5] == start + bounds, (fmu, v.name, row)
    items = {li.find("code").text: li.text_content() for li in doc.findall(".//ul/li")
             if li.find("code") is not None and "(FMI Integer)" in li.text_content()}
    assert set(items) == {v.name for v in params if v.choices}
    for v in params:
        if v.choices:
            assert items[v.name].endswith(choices_text(v)), (fmu, v.name)
            assert _pairs(items[v.name]) == [(x, n) for x, n, _ in v.choices]
    names = [v.name for v in params]
    if "m1" in names:
        head, *rows = [[c.text_content() for c in tr] for tr in tables[1].findall("tr")]
        cols = [h.split(" [")[0] for h in head[1:]]
        assert cols == list(asdict(vehicle.VehicleParams()))
        assert {r[0]: [float(x) for x in r[1:]] for r in rows} == {
            k: list(asdict(p).values()) for k, p in vehicle.PRESETS.items()}
    else:
        assert len(tables) == 1


# -- README and the preset's derivation ------------------------------------------------------
def _parenthesis_after(text, start):
    """The text inside the balanced parentheses that open at ``text[start]``."""
    assert text[start] == "(", text[start:start + 40]
    depth = 0
    for i in range(start, len(text)):
        depth += {"(": 1, ")": -1}.get(text[i], 0)
        if depth == 0:
            return text[start + 1:i]
    raise AssertionError("unbalanced parentheses")


def _readme_section(readme, title, end):
    return readme[readme.index(title):readme.index(end, readme.index(title))]


def _names_in(text, table):
    """The variable names the backticked tokens of ``text`` stand for: names, ranges
    (``m1..m5``, ``x0 ... r0``, in table order) and patterns (``<method>_<gain>_<channel>``);
    a token that names nothing in ``table`` fails."""
    names = [v.name for v in table]
    out = []
    for token in re.findall(r"`([^`]+)`", text):
        for piece in re.sub(r"\s*\.\.\.?\s*", "..", token).split():
            if ".." in piece:
                a, b = piece.split("..")
                assert a in names and b in names, (piece, names)
                found = names[names.index(a):names.index(b) + 1]
            elif "<" in piece:
                pattern = (piece.replace("<method>", "(?:" + "|".join(ctl.METHODS) + ")")
                           .replace("<gain>", r"\w+")
                           .replace("<channel>", "(?:" + "|".join(ctl.CHANNELS) + ")"))
                found = [n for n in names if re.fullmatch(pattern, n)]
            else:
                found = [piece] if piece in names else []
            assert found, (piece, "names nothing in", names)
            out += found
    return out


def _block(text, label):
    """The README bullet that starts with ``label`` and its indented continuation lines."""
    lines = text[text.index(label):].splitlines()
    block = [lines[0]]
    for line in lines[1:]:
        if not line.startswith("  "):
            break
        block.append(line)
    return "\n".join(block)


def test_readme_lists_the_tables():
    """The README's selector values, presets and its lists of inputs, outputs and parameters
    are the FMUs' tables (every variable named, nothing else)."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    sections = {"controller": _readme_section(readme, "### AUVController.fmu", "### AUVPlant.fmu"),
                "plant": _readme_section(readme, "### AUVPlant.fmu", "The trajectory FMU"),
                "trajectory": _readme_section(readme, "The trajectory FMU", "Vehicle presets"),
                "sensors": _readme_section(readme, "### NavigationSensors.fmu", "\n## ")}
    for (who, name), choices in SELECTOR_TABLES.items():
        text = " ".join(sections[who].split())
        at = text.index(f"`{name}` (") + len(f"`{name}` ")
        assert _pairs(_parenthesis_after(text, at)) == [(v, n) for v, n, _ in choices], name
    for fmu, (who, inputs, outputs, params) in TABLES.items():
        text = sections[who]
        if who == "trajectory":
            blocks = {"parameter": text[:text.index("and outputs")],
                      "output": text[text.index("and outputs"):]}
        else:
            blocks = {"input": _block(text, "- Inputs:"), "output": _block(text, "- Outputs:"),
                      "parameter": _block(text, "- Parameters:")}
        for kind, table in (("input", inputs), ("output", outputs), ("parameter", params)):
            if kind in blocks:
                listed = _names_in(blocks[kind], table)
                assert sorted(set(listed)) == sorted(v.name for v in table), (fmu, kind)
    presets = _readme_section(readme, "Vehicle presets", "## ")
    assert re.findall(r"^- `(\w+)`", presets, re.M) == list(vehicle.PRESETS)
    assert set(re.findall(r"--preset (\w+)", readme)) <= set(vehicle.PRESETS)
    assert set(re.findall(r"--method (\w+)", readme)) <= set(ctl.METHODS)


def test_remus100_preset_is_its_derivation():
    """plant/REMUS100.md derives the remus100 preset (option (b)); its results are the preset's
    values to the digits it gives."""
    text = (ROOT / "plant" / "REMUS100.md").read_text(encoding="utf-8")
    results = text[text.index("## Results"):text.index("## Notes")]
    p = vehicle.PRESETS["remus100"]
    found = {}
    for names, value in re.findall(r"((?:m\d = )+)(\d+\.\d+)", results):
        for n in re.findall(r"(\w+) = ", names):
            found[n] = float(value)
    found["W_GML"] = float(re.search(r"W_GML:\*\* z_g·W = (\d+\.\d+)", results).group(1))
    for d in ("d1", "d2", "d3", "d4", "d5"):
        row = re.search(rf"^\| {d} \[[^]]*\] \| [^|]+ \| (\d+\.\d+) \|", results, re.M)
        found[d] = float(row.group(1))
    assert found == asdict(p)


# -- the harness's users: CLI choices, study files, the study's parameter check ----------------
def _subparser(parser, name):
    import argparse
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return sub.choices[name]


def _choices(parser, option):
    (action,) = [a for a in parser._actions if option in a.option_strings]
    return list(action.choices)


def test_cli_choices_are_the_tables():
    from harness.cli import build_parser
    parser = build_parser()
    run = _subparser(parser, "run")
    assert _choices(run, "--method") == list(ctl.METHODS)
    assert _choices(run, "--preset") == list(vehicle.PRESETS)
    assert _choices(run, "--case") == sorted(plant_if.CASE_INITIAL_STATES)
    tune = _subparser(parser, "tune")
    assert _choices(tune, "--method") == list(ctl.METHODS)
    assert _choices(tune, "--preset") == list(vehicle.PRESETS)


def test_study_files_accept_the_tables_names(fmus):
    from harness.studies.study import StudyError, parse_study
    for (who, name), choices in SELECTOR_TABLES.items():
        if name == "method":
            continue                      # methods go in the top-level key
        key = name if who == "controller" else f"{who}.{name}"
        for value, item, _ in choices:
            assert parse_study({"fixed": {key: item}}, BUILD).fixed == {key: value}
            assert parse_study({"fixed": {key: value}}, BUILD).fixed == {key: value}
        with pytest.raises(StudyError) as e:
            parse_study({"fixed": {key: "no_such_value"}}, BUILD)
        assert str(e.value).endswith(", ".join(f"{n} ({v})" for v, n, _ in choices))
    s = parse_study({"methods": list(ctl.METHODS), "presets": list(vehicle.PRESETS),
                     "cases": sorted(plant_if.CASE_INITIAL_STATES)}, BUILD)
    assert s.methods == tuple(ctl.METHODS) and s.presets == tuple(vehicle.PRESETS)
    # every parameter of every FMU in a study's loop is a study key (studies do not run
    # the navigation sensors)
    for fmu, (who, _, _, params) in TABLES.items():
        if who == "sensors":
            continue
        for v in params:
            if v.name == "method":
                continue
            key = v.name if who == "controller" else f"{who}.{v.name}"
            value = v.start if v.kind in ("integer", "string") else float(v.start)
            assert parse_study({"fixed": {key: value}}, BUILD).fixed == {key: value}, key
    # the plant's additive disturbance inputs may be held constant; other inputs and outputs not
    for v in plant_if.PLANT_INPUTS:
        doc = {"fixed": {f"plant.{v.name}": 1.0}}
        if v.name.endswith("_ext"):
            assert parse_study(doc, BUILD).fixed == {f"plant.{v.name}": 1.0}
        else:
            with pytest.raises(StudyError, match="input, not a parameter"):
                parse_study(doc, BUILD)
    for v in ctl.OUTPUTS[:3] + ctl.INPUTS[:3]:
        with pytest.raises(StudyError, match="not a parameter"):
            parse_study({"fixed": {v.name: 1.0}}, BUILD)


@pytest.mark.parametrize("name,value", [("k_x", "-1"), ("Proposed_p", "1.5"), ("X_max", "-2"),
                                        ("plant.m1", "0"), ("plant.theta0", "2"),
                                        ("plant.d3", "-1")])
def test_study_refuses_what_the_built_fmu_refuses_in_its_words(fmus, tmp_path, name, value):
    """The study's check of a parameter value is the FMU's own rule: its message is the one
    the built FMU logs when it rejects the value at initialisation."""
    from harness.studies.study import StudyError, parse_study
    p = subprocess.run([sys.executable, "-m", "harness", "run", "--T", "0.01", "--set",
                        f"{name}={value}", "--out", str(tmp_path)], cwd=ROOT, text=True,
                       capture_output=True, timeout=120)
    assert p.returncode == 2, p.stdout + p.stderr
    fmu_says = re.search(r"invalid parameter\(s\): (.*)$", p.stderr.strip()).group(1)
    with pytest.raises(StudyError) as e:
        parse_study({"fixed": {name: float(value)}}, BUILD)
    assert str(e.value) == f"fixed.{name}: {fmu_says}"
