"""Build, post-process and validate the project's FMUs.

    python build_fmu.py [--out build] [--only AUVController ...]

For each FMU: PythonFMU builds it from its slave script and bundled packages;
then ``modelDescription.xml`` is completed (units with display units,
enumeration types, ``ModelStructure`` with honest dependencies, capability
flags, default experiment), ``documentation/index.html``, a license and
``model.png`` are added, and ``fmpy.validation.validate_fmu`` must report no
finding, otherwise the build fails.

Dependencies: at communication points no output depends directly on an input
(outputs change only in ``doStep``), so ``ModelStructure/Outputs`` lists
``dependencies=""``. The outputs of initialization mode do depend on inputs
and parameters; ``InitialUnknowns`` lists, per output, every known found to
change it by perturbing each input and parameter of the slave's
``initial_outputs`` function around random points, for every combination
of enumeration values.
"""
import argparse
import contextlib
import html
import importlib
import io
import itertools
import math
import random
import shutil
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

ROOT = Path(__file__).resolve().parent
sys.path[:0] = [str(ROOT / "fmu_src"), str(ROOT / "plant")]

from auvctl import params as ctl_if  # noqa: E402
from auvplant import interface as plant_if  # noqa: E402

#: unit -> (base-unit exponents, display unit or None)
UNITS = {
    "m": ({"m": 1}, None), "m/s": ({"m": 1, "s": -1}, None), "m/s2": ({"m": 1, "s": -2}, None),
    "rad": ({"rad": 1}, "deg"), "rad/s": ({"rad": 1, "s": -1}, "deg/s"),
    "rad/s2": ({"rad": 1, "s": -2}, "deg/s2"),
    "N": ({"kg": 1, "m": 1, "s": -2}, None), "N.m": ({"kg": 1, "m": 2, "s": -2}, None),
    "kg": ({"kg": 1}, None), "kg.m2": ({"kg": 1, "m": 2}, None),
    "N.s/m": ({"kg": 1, "s": -1}, None), "N.m.s": ({"kg": 1, "m": 2, "s": -1}, None),
    "s": ({"s": 1}, None), "1/s": ({"s": -1}, None), "1/s2": ({"s": -2}, None),
}
DEG = 180.0 / math.pi


@dataclass
class FmuSpec:
    name: str
    script: Path
    packages: tuple
    parameters: tuple
    inputs: tuple
    outputs: tuple
    enumerations: dict
    params_cls: type
    doc: Path


FMUS = (
    FmuSpec("AUVController", ROOT / "fmu_src" / "AUVController.py",
            (ROOT / "fmu_src" / "auvctl", ROOT / "plant" / "auvplant"),
            ctl_if.PARAMETERS, ctl_if.INPUTS, ctl_if.OUTPUTS, ctl_if.ENUMERATIONS,
            ctl_if.ControllerParams, ROOT / "fmu_src" / "AUVController.html"),
    FmuSpec("AUVPlant", ROOT / "plant" / "AUVPlant.py", (ROOT / "plant" / "auvplant",),
            plant_if.PLANT_PARAMETERS, plant_if.PLANT_INPUTS, plant_if.PLANT_OUTPUTS,
            plant_if.PLANT_ENUMERATIONS, plant_if.PlantParams, ROOT / "plant" / "AUVPlant.html"),
    FmuSpec("ReferenceTrajectory", ROOT / "plant" / "ReferenceTrajectory.py",
            (ROOT / "plant" / "auvplant",), plant_if.TRAJECTORY_PARAMETERS, (),
            plant_if.TRAJECTORY_OUTPUTS, plant_if.TRAJECTORY_ENUMERATIONS,
            plant_if.TrajectoryParams, ROOT / "plant" / "ReferenceTrajectory.html"),
)


class BuildError(RuntimeError):
    pass


# ---------------------------------------------------------------------------
# dependencies of the initialization-mode outputs
# ---------------------------------------------------------------------------
def initial_dependencies(spec, initial_outputs, params_cls, samples=2, seed=1):
    """For each output, the sorted value references of the knowns (inputs and
    parameters) that change it in initialization mode."""
    rng = random.Random(seed)
    knowns = list(spec.inputs) + list(spec.parameters)
    n_in, n_out = len(spec.inputs), len(spec.outputs)
    enum_items = {v.name: [i for _, i, _ in spec.enumerations[v.kind]]
                  for v in spec.parameters if v.kind in spec.enumerations}
    deps = [set() for _ in range(n_out)]
    combos = list(itertools.product(*enum_items.values())) or [()]
    for combo, _ in itertools.product(combos, range(samples)):
        p = params_cls()
        for v in spec.parameters:
            if v.kind == "real" and v.start != 0.0:
                f = rng.uniform(0.9, 1.1) if 0.0 < v.start < 1.0 else rng.uniform(0.5, 1.5)
                setattr(p, v.name, v.start * f)
        for name, value in zip(enum_items, combo):
            setattr(p, name, value)
        u = [_random_input(v, rng) for v in spec.inputs]
        y0 = initial_outputs(u, p)
        for j, v in enumerate(knowns):
            if j < n_in:
                trials = [(u[:j] + [u[j] + 1e-3 * max(1.0, abs(u[j]))] + u[j + 1:], p)]
            else:
                trials = []
                for alt in (enum_items.get(v.name) or [_bump(getattr(p, v.name))]):
                    if alt == getattr(p, v.name):
                        continue
                    q = params_cls(**vars(p))
                    setattr(q, v.name, alt)
                    trials.append((u, q))
            for uu, pp in trials:
                try:
                    y1 = initial_outputs(uu, pp)
                except (ValueError, KeyError):
                    continue
                for i in range(n_out):
                    if y1[i] != y0[i]:
                        deps[i].add(j if j < n_in else j + n_out)
    return [sorted(d) for d in deps]


def _random_input(v, rng):
    scale = {"m": 20.0, "rad": 0.4, "m/s": 1.0, "rad/s": 0.3, "m/s2": 0.1,
             "N": 50.0, "N.m": 20.0}.get(v.unit, 1.0)
    return (v.start or 0.0) + rng.uniform(-scale, scale)


def _bump(x):
    if isinstance(x, int):
        return x + 1
    return x + 1e-3 * max(1.0, abs(x))


# ---------------------------------------------------------------------------
# modelDescription.xml
# ---------------------------------------------------------------------------
def postprocess_xml(xml_bytes, spec, deps):
    root = ET.fromstring(xml_bytes)
    cs = root.find("CoSimulation")
    for k, v in {"needsExecutionTool": "false", "canHandleVariableCommunicationStepSize": "true",
                 "canInterpolateInputs": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
                 "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true"}.items():
        cs.set(k, v)
    table = {v.name: v for v in (*spec.inputs, *spec.outputs, *spec.parameters)}
    used = sorted({v.unit for v in table.values() if v.unit})
    unknown = [u for u in used if u not in UNITS]
    if unknown:
        raise BuildError(f"{spec.name}: no definition for unit(s) {unknown}")
    pos = list(root).index(cs) + 1
    units = ET.Element("UnitDefinitions")
    for u in used:
        base, display = UNITS[u]
        el = ET.SubElement(units, "Unit", name=u)
        ET.SubElement(el, "BaseUnit", {k: str(e) for k, e in base.items()})
        if display:
            ET.SubElement(el, "DisplayUnit", name=display, factor=repr(DEG))
    types = ET.Element("TypeDefinitions")
    for tname, items in spec.enumerations.items():
        st = ET.SubElement(types, "SimpleType", name=tname)
        en = ET.SubElement(st, "Enumeration")
        for item, value, desc in items:
            ET.SubElement(en, "Item", name=item, value=str(value), description=desc)
    root.insert(pos, units)
    root.insert(pos + 1, types)
    if root.find("DefaultExperiment") is None:
        root.insert(list(root).index(root.find("ModelVariables")),
                    ET.Element("DefaultExperiment", startTime="0.0", stopTime="150.0",
                               stepSize="0.01"))
    variables = root.find("ModelVariables")
    for sv in variables:
        v = table[sv.get("name")]
        child = sv[0]
        if v.kind in spec.enumerations:
            start = child.get("start")
            sv.remove(child)
            ET.SubElement(sv, "Enumeration", declaredType=v.kind, start=start)
        elif child.tag == "Real" and v.unit:
            child.set("unit", v.unit)
            if UNITS[v.unit][1]:
                child.set("displayUnit", UNITS[v.unit][1])
    names = [sv.get("name") for sv in variables]
    expected = [v.name for v in (*spec.inputs, *spec.outputs, *spec.parameters)]
    if names != expected:
        raise BuildError(f"{spec.name}: variable order {names} differs from the table {expected}")
    ms = root.find("ModelStructure")
    for child in list(ms):
        ms.remove(child)
    first_out = len(spec.inputs) + 1
    if spec.outputs:
        outs = ET.SubElement(ms, "Outputs")
        init = ET.Element("InitialUnknowns")
        for i, _ in enumerate(spec.outputs):
            ET.SubElement(outs, "Unknown", index=str(first_out + i), dependencies="")
            ET.SubElement(init, "Unknown", index=str(first_out + i),
                          dependencies=" ".join(str(d + 1) for d in deps[i]))
        ms.append(init)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


# ---------------------------------------------------------------------------
# documentation, icon, license
# ---------------------------------------------------------------------------
HOST_HTML = """
<h2>Running this FMU</h2>
<p>The FMU runs Python code through PythonFMU 0.7: its binary embeds a CPython 3
interpreter. Its Python code imports only the standard library (<code>math</code>,
<code>hashlib</code>, <code>os</code>, <code>sys</code>, <code>json</code>,
<code>dataclasses</code>, <code>collections</code>) and the packages bundled in
<code>resources/</code> (<code>pythonfmu</code>, <code>auvplant</code>{extra}); nothing
needs to be installed with pip, and no numpy is loaded (a numpy-importing FMU aborts
C hosts at process exit).</p>
<ul>
<li><b>Python hosts</b> (fmpy, libcosimpy): nothing to do. All FMUs loaded in one
process share one interpreter and one <code>sys.modules</code>: load FMUs of one build
together; each FMU checks that the bundled packages it imports are byte-identical to its
own copy and refuses to instantiate otherwise.</li>
<li><b>Other hosts</b> (OpenModelica, OMSimulator, Dymola, MWORKS, libcosim, C programs)
must make libpython visible before loading the FMU.
Linux: <code>LD_PRELOAD=/path/to/libpython3.X.so</code>, the shared library of a CPython 3
(the path is printed by <code>python3 -c "import sysconfig, os;
print(os.path.join(sysconfig.get_config_var('LIBDIR'), sysconfig.get_config_var('LDLIBRARY')))"</code>).
Windows: the folder holding <code>python3.dll</code> and <code>python3X.dll</code> on
<code>PATH</code>. If that interpreter cannot find its standard library, set
<code>PYTHONHOME</code> to its prefix. Tested here with CPython {pyver} and a C host
compiled against the FMI 2.0 headers.</li>
<li><b>Known PythonFMU 0.7 defect at process exit</b> (all hosts): the binary's static
handle on its interpreter state is destroyed by the C++ exit handlers and then used again by
the library's destructor (a use-after-free; depending on the heap layout the process ends with
"corrupted double-linked list" or exit status 134). A host avoids it by calling the binary's
exported <code>void finalizePythonInterpreter(void)</code> after its last
<code>fmi2FreeInstance</code> and before unloading; the project's fmpy harness and its C test
host do so (checked clean with valgrind).</li>
</ul>
<h2>Error handling</h2>
<p>PythonFMU turns a Python exception into <code>fmi2Fatal</code>; the FMU therefore never
raises during stepping. A step it cannot take (a NaN or infinite input, a non-finite result,
an invalid tunable parameter) returns <code>fmi2Discard</code> from <code>fmi2DoStep</code>
with a message at category <code>logStatusError</code> naming the variable and value; state
and outputs keep their last valid values, so the master can correct the input and retry.
Invalid parameters fail <code>fmi2ExitInitializationMode</code> with a message naming each
parameter and value. Setting a <code>fixed</code> parameter after initialisation is logged
as an error and ignored. PythonFMU passes log messages to the host only when the instance
is created with <code>loggingOn = fmi2True</code>: turn logging on to read them (the status
codes are returned either way; warnings come with status <code>fmi2OK</code>).
<code>fmi2GetFMUstate</code>/<code>fmi2SetFMUstate</code> and
serialisation cover every internal state; <code>fmi2Reset</code> returns to the state after
instantiation (parameters back to their start values).</p>
"""


def interface_table(spec):
    rows = []
    for causality, table in (("input", spec.inputs), ("output", spec.outputs),
                             ("parameter", spec.parameters)):
        for v in table:
            start = "" if v.start is None else v.start
            if v.kind in spec.enumerations:
                start = f"{start} ({[n for n, i, _ in spec.enumerations[v.kind] if i == v.start][0]})"
                kind = f"enumeration {v.kind}"
            else:
                kind = "Integer" if v.kind == "integer" else "Real"
            var = v.variability if causality == "parameter" else "continuous"
            disp = UNITS.get(v.unit, (None, None))[1] if v.unit else None
            unit = v.unit + (f" (display {disp})" if disp else "")
            rows.append(f"<tr><td><code>{v.name}</code></td><td>{causality}</td><td>{kind}</td>"
                        f"<td>{var}</td><td>{html.escape(unit)}</td><td>{start}</td>"
                        f"<td>{html.escape(v.description)}</td></tr>")
    enums = "".join(
        f"<li><code>{t}</code>: " + ", ".join(f"{n} = {i} ({html.escape(d)})" for n, i, d in items)
        + "</li>" for t, items in spec.enumerations.items())
    counts = (f"{len(spec.inputs)} inputs, {len(spec.outputs)} outputs, "
              f"{len(spec.parameters)} parameters")
    return (f"<h2>Interface</h2><p>{counts}.</p><table border='1' cellspacing='0' cellpadding='3'>"
            "<tr><th>name</th><th>causality</th><th>type</th><th>variability</th><th>unit</th>"
            f"<th>start</th><th>description</th></tr>{''.join(rows)}</table>"
            f"<h3>Enumerations</h3><ul>{enums}</ul>")


def documentation(spec):
    extra = ", <code>auvctl</code>" if any(p.name == "auvctl" for p in spec.packages) else ""
    body = spec.doc.read_text(encoding="utf-8")
    pyver = ".".join(map(str, sys.version_info[:3]))
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'>"
            f"<title>{spec.name}</title></head><body>"
            f"{body}{interface_table(spec)}{HOST_HTML.format(extra=extra, pyver=pyver)}"
            "</body></html>")


def icon_png(spec):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig = plt.figure(figsize=(2.56, 2.56), dpi=100)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_axis_off()
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.add_patch(plt.Rectangle((0.08, 0.08), 0.84, 0.84, fc="#e8f0fa", ec="#1f4e79", lw=3))
    ax.text(0.5, 0.56, spec.name.replace("Reference", "Reference\n"), ha="center",
            va="center", fontsize=13, weight="bold", color="#1f4e79")
    ax.text(0.5, 0.3, f"{len(spec.inputs)} in / {len(spec.outputs)} out", ha="center",
            fontsize=10, color="#1f4e79")
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


# ---------------------------------------------------------------------------
def build_one(spec, out_dir):
    from pythonfmu import FmuBuilder
    from fmpy.validation import validate_fmu

    slave = importlib.import_module(spec.script.stem)
    deps = initial_dependencies(spec, slave.initial_outputs, spec.params_cls)
    with tempfile.TemporaryDirectory() as tmp:
        with contextlib.redirect_stdout(io.StringIO()):
            raw = FmuBuilder.build_FMU(spec.script, dest=tmp, project_files=spec.packages,
                                       needsExecutionTool="false",
                                       canGetAndSetFMUstate="true", canSerializeFMUstate="true")
        target = out_dir / f"{spec.name}.fmu"
        with zipfile.ZipFile(raw) as zin, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                data = zin.read(item)
                if item.filename == "modelDescription.xml":
                    data = postprocess_xml(data, spec, deps)
                zout.writestr(item, data)
            zout.writestr("documentation/index.html", documentation(spec))
            zout.writestr("documentation/licenses/LICENSE.txt",
                          (ROOT / "LICENSE").read_text(encoding="utf-8"))
            zout.writestr("model.png", icon_png(spec))
    problems = validate_fmu(str(target))
    if problems:
        raise BuildError(f"{target.name} failed fmpy validation:\n  " + "\n  ".join(problems))
    return target


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "build"), help="output folder (default build/)")
    ap.add_argument("--only", nargs="*", help="build only these FMUs")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for spec in FMUS:
        if args.only and spec.name not in args.only:
            continue
        try:
            target = build_one(spec, out)
        except BuildError as e:
            print(f"build_fmu: {e}", file=sys.stderr)
            return 1
        n = len(spec.inputs) + len(spec.outputs) + len(spec.parameters)
        print(f"built {target.relative_to(ROOT) if target.is_relative_to(ROOT) else target}: "
              f"{n} variables ({len(spec.inputs)} in, {len(spec.outputs)} out, "
              f"{len(spec.parameters)} parameters), fmpy validation: no findings")
    return 0


if __name__ == "__main__":
    sys.exit(main())
