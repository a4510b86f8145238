"""Build, document and validate the project's FMUs.

    python build_fmu.py [--out build] [--only AUVController ...]

For each FMU, from its interface tables (:data:`fmislave.variables.Variable`),
its model adapter script and the packages it bundles:

1. ``modelDescription.xml`` is written: units with display units, variables
   with start, min/max and selector values, log categories, default
   experiment, capability flags and a ``ModelStructure`` with honest
   dependencies;
2. the Python code is bundled in ``resources/python/``, its imports of the
   project's own packages made relative, so that the C layer can import the
   bundle under a package name unique to the build (never through
   ``sys.path``; builds and FMUs never clash);
3. the GUID is a hash of everything the FMU carries;
4. the project's FMI layer (``fmu_src/fmi2/``) is compiled with the system C
   compiler against the FMI 2.0 headers that fmpy ships and the headers of the
   Python running this script: ``binaries/linux64/<id>.so`` (the FMI API,
   which references no Python symbol) and ``fmi2_python_bridge.so``;
5. documentation (with ``documentation/externalDependencies.txt``, the
   CPython / libpython requirement), license and icon are added, and
   ``fmpy.validation`` must report no finding, otherwise the build fails;
6. ``<Model>_OspModelDescription.xml`` (OSP-IS variable groups,
   :data:`OSP_GROUPS`) is written next to the FMU and into its ``extra/``.

After all three FMUs are built: each FMU's reference result
(``extra/org.fmi-standard.fmi-ls-ref/``) is recorded by running the fresh
FMUs in a subprocess (``harness/refresults.py``, a few seconds), and the
closed loop is packaged as ``osp/case<N>_<method>/OspSystemStructure.xml``
and ``AUVClosedLoop.ssp`` (``harness/osp.py``, ``harness/ssp.py``).

Dependencies: outputs change only in ``doStep``, so ``ModelStructure/Outputs``
lists ``dependencies=""``. The outputs of initialization mode do depend on
inputs and parameters; ``InitialUnknowns`` lists, per output, every known
found to change it by perturbing each input and parameter of the adapter's
``initial_outputs`` function around random points, for every combination of
selector values.
"""
import argparse
import ast
import hashlib
import html
import importlib
import io
import itertools
import math
import os
import random
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

_HERE = Path(__file__).resolve().parent
#: The sources: this source tree, or, for an installed package (``auv-harness build``),
#: the data files the wheel installs under ``<prefix>/share/auv-sto-ntsmc``.
ROOT = _HERE if (_HERE / "fmu_src" / "fmi2").is_dir() else Path(sys.prefix) / "share" / "auv-sto-ntsmc"
SOURCE_DIRS = (ROOT / "fmu_src", ROOT / "plant")
sys.path[:0] = [str(d) for d in SOURCE_DIRS]

import auvctl  # noqa: E402
import auvmodel  # noqa: E402
import auvplant  # noqa: E402
import fmislave  # noqa: E402
from fmislave.variables import choices_text  # noqa: E402
from auvctl import params as ctl_if  # noqa: E402
from auvplant import interface as plant_if  # noqa: E402

LAYER = ROOT / "fmu_src" / "fmi2"
PKG = {m.__name__: Path(m.__file__).parent for m in (auvctl, auvmodel, auvplant, fmislave)}
PLATFORM = "linux64"
BRIDGE_FILE = "fmi2_python_bridge.so"
#: The process-wide lock every FMU binary links by this SONAME (fmu_src/fmi2/process_lock.c).
LOCK_FILE = "libauvfmu_process_lock.so.1"
#: CPython versions the FMUs run in: the layer refuses others (passed to fmu_src/fmi2/runtime.c
#: as PY_MINOR_MIN, PY_MINOR_MAX; tests/test_python_versions.py runs every one).
PYTHON_RANGE = ((3, 9), (3, 13))
PYTHON_RANGE_TEXT = "{}.{} to {}.{}".format(*PYTHON_RANGE[0], *PYTHON_RANGE[1])
VERSION = "0.2.0"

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
LOG_CATEGORIES = (("logStatusError", "errors (always reported)"),
                  ("logStatusWarning", "warnings, e.g. Levant's condition (24)"),
                  ("logStatusDiscard", "steps the model rejected"),
                  ("logAll", "everything"))


@dataclass
class FmuSpec:
    name: str
    description: str
    script: Path
    packages: tuple
    parameters: tuple
    inputs: tuple
    outputs: tuple
    params_cls: type
    doc: Path


FMUS = (
    FmuSpec("AUVController",
            "3-D trajectory-tracking controller for underactuated AUVs: backstepping kinematic law, "
            "DSC filters, non-singular terminal sliding mode and super-twisting disturbance observer "
            "(Yuan et al., Machines 2026, 14(3), 354), with the BSMC, BDSC-ESO and NTSMC baselines",
            ROOT / "fmu_src" / "AUVController.py",
            (PKG["fmislave"], PKG["auvmodel"], PKG["auvctl"]),
            ctl_if.PARAMETERS, ctl_if.INPUTS, ctl_if.OUTPUTS,
            ctl_if.ControllerParams, ROOT / "fmu_src" / "AUVController.html"),
    FmuSpec("AUVPlant",
            "5-DOF underactuated AUV, eqs. (2)-(3) of Yuan et al. (Machines 2026), with the "
            "disturbance scenarios (45) and (47)",
            ROOT / "plant" / "AUVPlant.py", (PKG["fmislave"], PKG["auvmodel"], PKG["auvplant"]),
            plant_if.PLANT_PARAMETERS, plant_if.PLANT_INPUTS, plant_if.PLANT_OUTPUTS,
            plant_if.PlantParams, ROOT / "plant" / "AUVPlant.html"),
    FmuSpec("ReferenceTrajectory",
            "Reference trajectories (44) and (46) of Yuan et al. (Machines 2026)",
            ROOT / "plant" / "ReferenceTrajectory.py", (PKG["fmislave"], PKG["auvmodel"], PKG["auvplant"]),
            plant_if.TRAJECTORY_PARAMETERS, (), plant_if.TRAJECTORY_OUTPUTS,
            plant_if.TrajectoryParams, ROOT / "plant" / "ReferenceTrajectory.html"),
)


class BuildError(RuntimeError):
    pass


FLOOR_SCRIPT = '''"""Floor{name}: the interface of {name} with a model that does nothing (constant
outputs), built by ``build_fmu.py --floor`` so that ``harness bench`` can
measure the cost of the FMI boundary alone."""
from fmislave import Model, TableSlave
from {module} import {inputs} as INPUTS, {outputs} as OUTPUTS, {parameters} as PARAMETERS, {cls} as PARAMS

ZERO = (0.0,) * len(OUTPUTS)


def initial_outputs(inputs, params, t0=0.0):
    return ZERO


class _Stepper:
    def step(self, u, t, h):
        return ZERO

    def reconfigure(self, params):
        pass

    def state(self):
        return {{}}


MODEL = Model("Floor{name}", INPUTS, OUTPUTS, PARAMETERS, PARAMS, lambda p: [], initial_outputs,
              lambda p, t0: _Stepper(), lambda state, t0: _Stepper())


def create_slave(instance_name, resource_dir, guid):
    return TableSlave(MODEL, instance_name, resource_dir, guid)
'''

_FLOOR_TABLES = {
    "AUVController": ("auvctl.params", "INPUTS", "OUTPUTS", "PARAMETERS", "ControllerParams"),
    "AUVPlant": ("auvplant.interface", "PLANT_INPUTS", "PLANT_OUTPUTS", "PLANT_PARAMETERS",
                 "PlantParams"),
    "ReferenceTrajectory": ("auvplant.interface", "()", "TRAJECTORY_OUTPUTS",
                            "TRAJECTORY_PARAMETERS", "TrajectoryParams"),
}


def floor_specs(folder):
    """Specs of the trivial ``Floor<Name>`` FMUs (same interface, no model)."""
    folder = Path(folder)
    sys.path.insert(0, str(folder))
    out = []
    for spec in FMUS:
        module, inputs, outputs, parameters, cls = _FLOOR_TABLES[spec.name]
        script = folder / f"Floor{spec.name}.py"
        text = FLOOR_SCRIPT.format(name=spec.name, module=module, inputs=inputs, outputs=outputs,
                                   parameters=parameters, cls=cls)
        if inputs == "()":
            text = text.replace("import () as INPUTS, ", "import ").replace(
                "\nZERO", "\nINPUTS = ()\nZERO", 1)
        script.write_text(text, encoding="utf-8")
        out.append(FmuSpec(f"Floor{spec.name}", f"{spec.name} interface, trivial model (bench floor)",
                           script, spec.packages, spec.parameters, spec.inputs, spec.outputs,
                           spec.params_cls, spec.doc))
    return out


# ---------------------------------------------------------------------------
# dependencies of the initialization-mode outputs
# ---------------------------------------------------------------------------
def initial_dependencies(spec, initial_outputs, params_cls, samples=2, seed=1):
    """For each output, the sorted 0-based positions (inputs, outputs,
    parameters) of the knowns that change it in initialization mode."""
    rng = random.Random(seed)
    knowns = list(spec.inputs) + list(spec.parameters)
    n_in, n_out = len(spec.inputs), len(spec.outputs)
    selectors = {v.name: [value for value, _, _ in v.choices]
                 for v in spec.parameters if v.choices}
    deps = [set() for _ in range(n_out)]
    combos = list(itertools.product(*selectors.values())) or [()]
    for combo, _ in itertools.product(combos, range(samples)):
        p = params_cls()
        for v in spec.parameters:
            if v.kind == "real" and v.start != 0.0:
                f = rng.uniform(0.9, 1.1) if 0.0 < v.start < 1.0 else rng.uniform(0.5, 1.5)
                setattr(p, v.name, v.start * f)
        for name, value in zip(selectors, combo):
            setattr(p, name, value)
        u = [_random_input(v, rng) for v in spec.inputs]
        y0 = initial_outputs(u, p)
        for j, v in enumerate(knowns):
            if j < n_in:
                trials = [(u[:j] + [u[j] + 1e-3 * max(1.0, abs(u[j]))] + u[j + 1:], p)]
            else:
                trials = []
                for alt in (selectors.get(v.name) or [_bump(getattr(p, v.name))]):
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
def _num(x):
    return repr(float(x)) if isinstance(x, float) else str(x)


def model_description(spec, deps, guid):
    """``modelDescription.xml`` of ``spec`` as bytes."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": spec.name, "guid": guid,
        "description": spec.description, "author": "AUV STO-NTSMC project", "version": VERSION,
        "license": "MIT", "generationTool": f"auv-sto-ntsmc build_fmu.py {VERSION}",
        "variableNamingConvention": "flat", "numberOfEventIndicators": "0"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": spec.name, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false"})
    table = (*spec.inputs, *spec.outputs, *spec.parameters)
    used = sorted({v.unit for v in table if v.unit})
    unknown = [u for u in used if u not in UNITS]
    if unknown:
        raise BuildError(f"{spec.name}: no definition for unit(s) {unknown}")
    units = ET.SubElement(root, "UnitDefinitions")
    for u in used:
        base, display = UNITS[u]
        el = ET.SubElement(units, "Unit", name=u)
        ET.SubElement(el, "BaseUnit", {k: str(e) for k, e in base.items()})
        if display:
            ET.SubElement(el, "DisplayUnit", name=display, factor=repr(DEG))
    cats = ET.SubElement(root, "LogCategories")
    for name, what in LOG_CATEGORIES:
        ET.SubElement(cats, "Category", name=name, description=what)
    ET.SubElement(root, "DefaultExperiment", startTime="0.0", stopTime="150.0", stepSize="0.01")
    variables = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(table):
        causality = ("input" if vr < len(spec.inputs) else
                     "output" if vr < len(spec.inputs) + len(spec.outputs) else "parameter")
        attrs = {"name": v.name, "valueReference": str(vr), "description": v.description,
                 "causality": causality}
        if causality == "parameter":
            attrs.update(variability=v.variability, initial="exact")
        else:
            attrs["variability"] = "continuous"
            if causality == "output":
                attrs["initial"] = "calculated"
        sv = ET.SubElement(variables, "ScalarVariable", attrs)
        child = {}
        if causality != "output":
            child["start"] = _num(float(v.start) if v.kind == "real" else int(v.start))
        if v.min is not None:
            child["min"] = _num(v.min)
        if v.max is not None:
            child["max"] = _num(v.max)
        if v.kind == "real" and v.unit:
            child["unit"] = v.unit
            if UNITS[v.unit][1]:
                child["displayUnit"] = UNITS[v.unit][1]
        ET.SubElement(sv, "Real" if v.kind == "real" else "Integer", child)
    ms = ET.SubElement(root, "ModelStructure")
    first_out = len(spec.inputs) + 1
    if spec.outputs:
        outs = ET.SubElement(ms, "Outputs")
        init = ET.SubElement(ms, "InitialUnknowns")
        for i, _ in enumerate(spec.outputs):
            ET.SubElement(outs, "Unknown", index=str(first_out + i), dependencies="")
            ET.SubElement(init, "Unknown", index=str(first_out + i),
                          dependencies=" ".join(str(d + 1) for d in deps[i]))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


# ---------------------------------------------------------------------------
# the Python bundle
# ---------------------------------------------------------------------------
def _relative_imports(source, depth, bundled, where):
    """``source`` with every ``from <bundled package>... import`` made relative
    (``depth`` = folders below the bundle root). ``import <bundled>`` is refused:
    it has no relative form."""
    tree = ast.parse(source)
    lines = source.splitlines(keepends=True)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] in bundled:
                    raise BuildError(f"{where}:{node.lineno}: 'import {alias.name}' of a bundled "
                                     f"package: write 'from {alias.name.split('.')[0]} import ...'")
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                and node.module.split(".")[0] in bundled:
            i = node.lineno - 1
            old = f"from {node.module}"
            if old not in lines[i]:
                raise BuildError(f"{where}:{node.lineno}: cannot rewrite the import of {node.module}")
            lines[i] = lines[i].replace(old, "from " + "." * (depth + 1) + node.module, 1)
    out = "".join(lines)
    for node in ast.walk(ast.parse(out)):   # nothing absolute to a bundled package is left
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                and node.module.split(".")[0] in bundled:
            raise BuildError(f"{where}: import of {node.module} left absolute")
    return out


def bundle_files(spec):
    """``{path in the FMU: bytes}`` of ``resources/python/``."""
    bundled = {p.name for p in spec.packages} | {spec.script.stem}
    files = {}
    for pkg in spec.packages:
        for path in sorted(pkg.rglob("*.py")):
            rel = path.relative_to(pkg.parent)
            text = _relative_imports(path.read_text(encoding="utf-8"), len(rel.parts) - 1,
                                     bundled, rel)
            files[f"resources/python/{rel.as_posix()}"] = text.encode()
    files[f"resources/python/{spec.script.name}"] = _relative_imports(
        spec.script.read_text(encoding="utf-8"), 0, bundled, spec.script.name).encode()
    files["resources/python/__init__.py"] = (
        f'"""Python code of {spec.name}.fmu, imported by the FMU\'s C layer under a package\n'
        f'name unique to this build (see fmu_src/fmi2/ of the project)."""\n'
        f"from .{spec.script.stem} import create_slave  # noqa: F401\n").encode()
    return files


# ---------------------------------------------------------------------------
# compiling the FMI layer
# ---------------------------------------------------------------------------
def _fmi_headers():
    import fmpy
    d = Path(fmpy.__file__).parent / "c-code"
    if not (d / "fmi2Functions.h").is_file():
        raise BuildError(f"fmpy ships no FMI 2.0 headers in {d}")
    return d


def _cc():
    cc = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if not cc:
        raise BuildError("no C compiler found (install gcc, or set CC)")
    return cc


def _libpython():
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    for name in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")):
        if name and os.path.isfile(os.path.join(libdir, name)) and ".so" in name:
            return os.path.join(libdir, name)
    return f"libpython{sys.version_info[0]}.{sys.version_info[1]}.so.1.0"


def _run(cmd, what):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise BuildError(f"compiling {what} failed:\n{' '.join(cmd)}\n{r.stderr}")


def layer_digest():
    h = hashlib.sha256()
    for p in sorted(LAYER.glob("*.[ch]")):
        h.update(p.name.encode() + p.read_bytes())
    return h.hexdigest()


def bridge_symbol():
    return f"auvfmu_bridge_{layer_digest()[:16]}"


_WARN = ["-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter", "-Wno-format-truncation"]


def compile_bridge(tmp):
    """Stage 2 (the CPython bridge, on the stable ABI of CPython 3.9), shared by all
    FMUs of the build; together with the process lock (both go into every FMU)."""
    out = Path(tmp) / BRIDGE_FILE
    include = sysconfig.get_paths()["include"]
    _run([_cc(), "-shared", "-fPIC", "-O2", "-fvisibility=hidden", *_WARN,
          "-Werror=implicit-function-declaration", f"-I{include}", f"-I{LAYER}",
          f"-DBRIDGE_SYMBOL={bridge_symbol()}", str(LAYER / "fmi2_bridge.c"), "-o", str(out),
          "-ldl"], BRIDGE_FILE)
    lock = Path(tmp) / LOCK_FILE
    _run([_cc(), "-shared", "-fPIC", "-O2", "-fvisibility=hidden", *_WARN,
          f"-Wl,-soname,{LOCK_FILE}", "-Wl,-z,nodelete", str(LAYER / "process_lock.c"),
          "-o", str(lock), "-lpthread"], LOCK_FILE)
    return out


def compile_layer(spec, guid, package, tmp):
    """Stage 1 (the FMI API and the runtime loader) of ``spec``; it must reference no
    Python symbol and export nothing but the ``fmi2`` functions."""
    out = Path(tmp) / f"{spec.name}.so"

    def s(x):
        return '"' + str(x).replace("\\", "\\\\").replace('"', '\\"') + '"'
    _run([_cc(), "-shared", "-fPIC", "-O2", "-fvisibility=hidden", *_WARN,
          f"-I{_fmi_headers()}", f"-I{LAYER}", f"-DMODEL_IDENTIFIER={spec.name}",
          f"-DFMU_GUID={s(guid)}", f"-DBUNDLE_PACKAGE={s(package)}",
          f"-DBRIDGE_FILE={s(BRIDGE_FILE)}", f"-DBRIDGE_SYMBOL={bridge_symbol()}",
          f"-DLIBPYTHON_BUILD={s(_libpython())}", f"-DPYTHONHOME_BUILD={s(sys.base_prefix)}",
          f"-DPY_MINOR_MIN={PYTHON_RANGE[0][1]}", f"-DPY_MINOR_MAX={PYTHON_RANGE[1][1]}",
          str(LAYER / "fmi2_layer.c"), str(LAYER / "runtime.c"), "-o", str(out),
          "-Wl,-Bsymbolic", f"-L{tmp}", f"-l:{LOCK_FILE}", "-Wl,-rpath,$ORIGIN",
          "-ldl", "-lpthread", "-lm"], out.name)
    nm = shutil.which("nm")
    if nm:
        r = subprocess.run([nm, "-D", "--undefined-only", str(out)], capture_output=True, text=True)
        py_syms = [ln.split()[-1] for ln in r.stdout.splitlines() if ln.split()[-1].startswith(("Py", "_Py"))]
        if py_syms:
            raise BuildError(f"{out.name} references Python symbols {py_syms}: hosts without "
                             "Python could not load it")
        r = subprocess.run([nm, "-D", "--defined-only", str(out)], capture_output=True, text=True)
        exported = [ln.split()[-1] for ln in r.stdout.splitlines()
                    if ln.split()[1] in "TDBR" and not ln.split()[-1].startswith("fmi2")]
        if exported:
            raise BuildError(f"{out.name} exports {exported}: only the fmi2 functions may be "
                             "visible to other FMU binaries")
    return out


# ---------------------------------------------------------------------------
# documentation, icon, license
# ---------------------------------------------------------------------------
HOST_HTML = """
<h2>Running this FMU</h2>
<p>The binary <code>binaries/linux64/{name}.so</code> is the project's own FMI 2.0 layer,
written in C: it implements the FMI state machine, the argument checks, the value buffer
and the FMU states, and runs the model's Python code (<code>resources/python/</code>,
standard library only, no numpy) in CPython {pyrange} through
<code>fmi2_python_bridge.so</code>, which is written against CPython's stable ABI: one
binary for every supported version. Nothing needs to be installed with pip.</p>
<ul>
<li><b>Python hosts</b> (fmpy, PyFMI, libcosimpy) running CPython {pyrange}: the FMU joins
the host's interpreter (it takes the GIL for each call, from any thread) and never loads a
second one. Another Python version is refused at <code>fmi2Instantiate</code> with a message
naming the supported range. Each build imports its code under a package name of its own
(derived from the GUID), never through <code>sys.path</code>, under an import lock of the
process: FMUs of different builds can be loaded side by side, and the same FMU any number of
times, from any threads.</li>
<li><b>Other hosts</b> (OpenModelica, OMSimulator, Dymola, MWORKS, libcosim, C programs) need
nothing: when the process has no Python, the FMU loads a CPython {pyrange} shared library
itself (no <code>LD_PRELOAD</code>) and starts an isolated interpreter without signal
handlers, once per process, which it never finalises. It takes the first that loads of:
<code>$AUVFMU_LIBPYTHON</code> (when set, only that one); the build's library
<code>{libpython}</code>; then <code>libpython3.13.so.1.0</code> down to
<code>libpython3.9.so.1.0</code> on the library search path (<code>LD_LIBRARY_PATH</code>,
<code>ld.so.cache</code>). The interpreter's prefix (the folder holding
<code>lib/python3.x</code>) is <code>$AUVFMU_PYTHONHOME</code> when set, <code>{home}</code>
for the build's library, else found next to the library; without one the FMU refuses to
start the interpreter. Without a usable libpython, <code>fmi2Instantiate</code> returns NULL
and logs why.</li>
<li><b>Threads</b> (FMI 2.0): one instance must not be called from two threads at the same
time; different instances, of this FMU or any other, may be called from different threads
at once, <code>fmi2Instantiate</code> and <code>fmi2FreeInstance</code> included. The first
instantiation in a process starts the interpreter under a lock that every FMU of the project
shares (<code>binaries/linux64/libauvfmu_process_lock.so.1</code>); each FMU binary binds only
its own bridge (loaded <code>RTLD_LOCAL</code>) and exports nothing but the
<code>fmi2</code> functions. Python runs one thread at a time (the GIL): instances in
different threads are correct together, not faster.</li>
<li><b>Platforms:</b> linux64 only. There is no win64 binary: Windows users build the FMU on
Linux and run it there, or in WSL.</li>
</ul>
<h2>Error handling</h2>
<ul>
<li>A call the FMI 2.0 state machine does not allow in the current state, a NULL pointer, a
value reference that does not exist, of the wrong type, an output, or a fixed parameter after
initialisation: <code>fmi2Error</code> with a log line; the call has no effect.</li>
<li><code>fmi2DoStep</code> with a non-finite or non-positive step, a communication point
other than the FMU's current time, or past the stop time: <code>fmi2Error</code>, no effect.</li>
<li>A step the model cannot take (a NaN or infinite input, a non-finite result, a step above
the model's limit, an invalid tunable parameter): <code>fmi2Discard</code>, with a message
naming the variable and value logged at status error (category <code>logStatusError</code>,
so that it reaches the host even with logging off).
State and outputs keep their last valid values and the FMU does not ask to terminate
(<code>fmi2GetBooleanStatus(fmi2Terminated)</code> is false). The instance is then in state
StepFailed, as FMI 2.0 prescribes: restore a state saved before the step with
<code>fmi2SetFMUstate</code> (or call <code>fmi2Reset</code>) and step again.</li>
<li>Invalid parameters: <code>fmi2ExitInitializationMode</code> returns <code>fmi2Error</code>
with a message naming each parameter and value. A Python exception anywhere becomes
<code>fmi2Error</code> with its traceback in the log. After either, the instance is in the
Error state and stays usable for <code>fmi2Reset</code>, <code>fmi2SetFMUstate</code>,
<code>fmi2GetXXX</code> and <code>fmi2FreeInstance</code>. <code>fmi2Fatal</code> is never
returned.</li>
<li>Errors are always passed to the logger; warnings and other messages when the instance was
created with <code>loggingOn</code> (categories: <code>logStatusError</code>,
<code>logStatusWarning</code>, <code>logStatusDiscard</code>, <code>logAll</code>).</li>
<li>FMU states cover every internal state. <code>fmi2GetFMUstate</code> into an existing state
reuses it; a serialised state carries a format version and this FMU's GUID, and a state of
another FMU or build, or a corrupted one, is refused with <code>fmi2Error</code>.
<code>fmi2Reset</code> returns to the state after instantiation (parameters back to their
start values).</li>
</ul>
"""


def interface_table(spec):
    rows = []
    for causality, table in (("input", spec.inputs), ("output", spec.outputs),
                             ("parameter", spec.parameters)):
        for v in table:
            start = "" if v.start is None else v.start
            kind = "Integer" if v.kind == "integer" else "Real"
            var = v.variability if causality == "parameter" else "continuous"
            disp = UNITS.get(v.unit, (None, None))[1] if v.unit else None
            unit = v.unit + (f" (display {disp})" if disp else "")
            bounds = "" if v.min is None and v.max is None else f" [{v.min}, {v.max}]"
            desc = v.description + (f"; values: {choices_text(v)}" if v.choices else "")
            rows.append(f"<tr><td><code>{v.name}</code></td><td>{causality}</td><td>{kind}</td>"
                        f"<td>{var}</td><td>{html.escape(unit)}</td><td>{start}{bounds}</td>"
                        f"<td>{html.escape(desc)}</td></tr>")
    selectors = "".join(f"<li><code>{v.name}</code> (FMI Integer): {html.escape(choices_text(v))}</li>"
                        for v in spec.parameters if v.choices)
    counts = (f"{len(spec.inputs)} inputs, {len(spec.outputs)} outputs, "
              f"{len(spec.parameters)} parameters")
    return (f"<h2>Interface</h2><p>{counts}.</p><table border='1' cellspacing='0' cellpadding='3'>"
            "<tr><th>name</th><th>causality</th><th>type</th><th>variability</th><th>unit</th>"
            f"<th>start [min, max]</th><th>description</th></tr>{''.join(rows)}</table>"
            "<h3>Selectors</h3><p>Selectors are FMI Integer parameters, not Enumerations "
            "(libcosim and ecos drop Enumeration variables):</p>"
            f"<ul>{selectors}</ul>")


def presets_table(spec):
    """The vehicle presets (:data:`auvmodel.vehicle.PRESETS`) as an HTML table, for an
    FMU with vehicle parameters ('' otherwise)."""
    from auvmodel.vehicle import PRESETS, VEHICLE_DOC
    names = [n for n in VEHICLE_DOC if n in {v.name for v in spec.parameters}]
    if not names:
        return ""
    head = "".join(f"<th>{n} [{html.escape(VEHICLE_DOC[n][0])}]</th>" for n in names)
    rows = "".join(f"<tr><td><code>{preset}</code></td>"
                   + "".join(f"<td>{getattr(p, n)!r}</td>" for n in names) + "</tr>"
                   for preset, p in PRESETS.items())
    return (f"<h3>Vehicle presets</h3><p>The start values are <code>benchmark</code>; the harness "
            f"sets a preset by these parameters.</p><table border='1' cellspacing='0' cellpadding='3'>"
            f"<tr><th>preset</th>{head}</tr>{rows}</table>")


def documentation(spec):
    body = spec.doc.read_text(encoding="utf-8")
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'>"
            f"<title>{spec.name}</title></head><body>"
            f"{body}{interface_table(spec)}{presets_table(spec)}"
            + HOST_HTML.format(name=spec.name, pyrange=PYTHON_RANGE_TEXT,
                               libpython=html.escape(_libpython()),
                               home=html.escape(sys.base_prefix))
            + "</body></html>")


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
    fig.savefig(buf, format="png", metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


# ---------------------------------------------------------------------------
# OSP (Open Simulation Platform) interface description
# ---------------------------------------------------------------------------
#: OSP-IS variable groups per FMU: (OSP type, group name, variables). Every
#: input and output belongs to exactly one group; plant and controller share
#: group names, so that OspSystemStructure.xml connects them group by group.
OSP_GROUPS = {
    "AUVController": (
        ("LinearDisplacement", "position", ("x", "y", "z")),
        ("AngularDisplacement", "attitude", ("theta", "psi")),
        ("LinearVelocity", "linear_velocity", ("u", "v", "w")),
        ("AngularVelocity", "angular_velocity", ("q", "r")),
        ("LinearDisplacement", "reference_position", ("x_r", "y_r", "z_r")),
        ("LinearVelocity", "reference_velocity", ("xd_r", "yd_r", "zd_r")),
        ("LinearAcceleration", "reference_acceleration", ("xdd_r", "ydd_r", "zdd_r")),
        ("Force", "force", ("X",)),
        ("Torque", "torque", ("M", "N")),
        ("Force", "disturbance_force_estimate", ("tau_du_hat",)),
        ("Torque", "disturbance_torque_estimate", ("tau_dq_hat", "tau_dr_hat")),
        ("LinearVelocity", "virtual_surge_velocity", ("u_d",)),
        ("AngularVelocity", "virtual_angular_velocity", ("q_d", "r_d")),
        ("LinearVelocity", "filtered_surge_velocity", ("u_df",)),
        ("AngularVelocity", "filtered_angular_velocity", ("q_df", "r_df")),
        ("LinearDisplacement", "position_error", ("x_e", "y_e", "z_e")),
        ("AngularDisplacement", "attitude_error", ("theta_e", "psi_e")),
        ("Generic", "sliding_surfaces", ("s_u", "s_q", "s_r")),
    ),
    "AUVPlant": (
        ("Force", "force", ("X",)),
        ("Torque", "torque", ("M", "N")),
        ("Force", "external_disturbance_force", ("tau_du_ext", "tau_dv_ext", "tau_dw_ext")),
        ("Torque", "external_disturbance_torque", ("tau_dq_ext", "tau_dr_ext")),
        ("LinearDisplacement", "position", ("x", "y", "z")),
        ("AngularDisplacement", "attitude", ("theta", "psi")),
        ("LinearVelocity", "linear_velocity", ("u", "v", "w")),
        ("AngularVelocity", "angular_velocity", ("q", "r")),
        ("Force", "disturbance_force", ("tau_du", "tau_dv", "tau_dw")),
        ("Torque", "disturbance_torque", ("tau_dq", "tau_dr")),
    ),
    "ReferenceTrajectory": (
        ("LinearDisplacement", "reference_position", ("x_r", "y_r", "z_r")),
        ("LinearVelocity", "reference_velocity", ("xd_r", "yd_r", "zd_r")),
        ("LinearAcceleration", "reference_acceleration", ("xdd_r", "ydd_r", "zdd_r")),
    ),
}
OSP_MD_NS = "https://open-simulation-platform.com/OspModelDescription/1.0.0"
#: Where the OSP description goes inside the FMU (libcosim reads the copy next
#: to the FMU, ``<ModelName>_OspModelDescription.xml``).
OSP_EXTRA = "extra/com.opensimulationplatform"


def osp_model_description(spec):
    """``<ModelName>_OspModelDescription.xml`` (OSP-IS 1.0) of ``spec`` as bytes:
    units and the variable groups of :data:`OSP_GROUPS`."""
    groups = OSP_GROUPS.get(spec.name.removeprefix("Floor"))
    if groups is None:
        raise BuildError(f"{spec.name}: no OSP variable groups defined")
    table = {v.name: v for v in (*spec.inputs, *spec.outputs)}
    grouped = [n for _, _, names in groups for n in names]
    stray = sorted(set(grouped) - set(table))
    missing = [n for n in table if n not in grouped]
    doubled = sorted({n for n in grouped if grouped.count(n) > 1})
    if stray or missing or doubled:
        raise BuildError(f"{spec.name}: OSP groups name unknown variables {stray}, miss "
                         f"{missing} or repeat {doubled}")
    ET.register_namespace("", OSP_MD_NS)
    q = lambda tag: f"{{{OSP_MD_NS}}}{tag}"  # noqa: E731
    root = ET.Element(q("OspModelDescription"), version="1.0")
    units = ET.SubElement(root, q("UnitDefinitions"))
    for u in sorted({table[n].unit for n in grouped if table[n].unit}):
        base = {k: "0" for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")}
        base.update({k: str(e) for k, e in UNITS[u][0].items()})
        ET.SubElement(ET.SubElement(units, q("Unit"), name=u), q("BaseUnit"),
                      {**base, "factor": "1.0", "offset": "0.0"})
    vg = ET.SubElement(root, q("VariableGroups"))
    for kind, name, names in groups:
        g = ET.SubElement(vg, q(kind), name=name)
        for n in names:
            attrs = {"ref": n}
            if table[n].unit:
                attrs["unit"] = table[n].unit
            ET.SubElement(g, q("Variable"), attrs)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def write_osp_model_description(spec, target):
    """Ship the OSP description next to the FMU ``target`` (where libcosim looks)
    and inside it under ``extra/``; returns the outside path."""
    data = osp_model_description(spec)
    outside = target.with_name(f"{spec.name}_OspModelDescription.xml")
    outside.write_bytes(data)
    with zipfile.ZipFile(target, "a", zipfile.ZIP_DEFLATED) as z:
        z.writestr(f"{OSP_EXTRA}/{spec.name}_OspModelDescription.xml", data)
    return outside


# ---------------------------------------------------------------------------
def _guid(spec, deps, files):
    h = hashlib.sha256()
    h.update(model_description(spec, deps, "{}"))
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name])
    h.update(layer_digest().encode())
    d = h.hexdigest()
    return f"{{{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}}}"


def build_one(spec, out_dir, bridge_so, tmp):
    from fmpy.validation import validate_fmu

    slave = importlib.import_module(spec.script.stem)
    deps = initial_dependencies(spec, slave.initial_outputs, spec.params_cls)
    files = bundle_files(spec)
    guid = _guid(spec, deps, files)
    package = "_auvfmu_" + guid.strip("{}").replace("-", "")[:20]
    layer_so = compile_layer(spec, guid, package, tmp)
    target = out_dir / f"{spec.name}.fmu"
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", model_description(spec, deps, guid))
        z.write(layer_so, f"binaries/{PLATFORM}/{spec.name}.so")
        z.write(bridge_so, f"binaries/{PLATFORM}/{BRIDGE_FILE}")
        z.write(bridge_so.with_name(LOCK_FILE), f"binaries/{PLATFORM}/{LOCK_FILE}")
        for name, data in files.items():
            z.writestr(name, data)
        z.writestr("documentation/index.html", documentation(spec))
        z.writestr("documentation/licenses/LICENSE.txt",
                   (ROOT / "LICENSE").read_text(encoding="utf-8"))
        z.writestr("model.png", icon_png(spec))
        z.writestr("documentation/externalDependencies.txt", external_dependencies(spec))
    problems = validate_fmu(str(target))
    if problems:
        raise BuildError(f"{target.name} failed fmpy validation:\n  " + "\n  ".join(problems))
    write_osp_model_description(spec, target)
    return target


EXTERNAL_DEPENDENCIES = """{name}.fmu: external dependencies
=================================

The model's code is Python (resources/python/, standard library only, no
numpy, nothing to install with pip). The FMI layer in
binaries/linux64/{name}.so runs it in CPython {pyrange} (one binary for all:
the bridge binaries/linux64/fmi2_python_bridge.so uses CPython's stable ABI):

* in a Python host (fmpy, PyFMI, libcosimpy), the host's interpreter, which
  must be CPython {pyrange}; another version is refused at fmi2Instantiate
  with a message naming that range;
* in any other host (C programs, libcosim, OMSimulator, ...), the FMU loads a
  CPython {pyrange} shared library itself (no LD_PRELOAD needed), the first
  that loads of: $AUVFMU_LIBPYTHON (when set, only that one); the build's
      {libpython}
  (prefix {home}); libpython3.13.so.1.0 down to libpython3.9.so.1.0 on the
  library search path. Its prefix (the folder holding lib/python3.x) is
  $AUVFMU_PYTHONHOME when set, else found next to the library.
  Without a usable libpython, fmi2Instantiate returns NULL and logs why.

Threads: one instance is never called from two threads at once (FMI 2.0);
different instances may be, from any threads, instantiation included.

Platform: linux64 only (x86_64 Linux with glibc, libdl, libpthread, libm).
See documentation/index.html, "Running this FMU".
"""


def external_dependencies(spec):
    """``documentation/externalDependencies.txt``: the interpreter / libpython
    requirement (the facts of :data:`HOST_HTML`)."""
    return EXTERNAL_DEPENDENCIES.format(name=spec.name, pyrange=PYTHON_RANGE_TEXT,
                                        libpython=_libpython(),
                                        home=sys.base_prefix)


def add_reference_results(out):
    """Record each FMU's reference result (``org.fmi-standard.fmi-ls-ref``, see
    harness/refresults.py) by running the freshly built FMUs of ``out`` in a
    subprocess, and add it to the FMUs."""
    out = Path(out).resolve()
    cwd = ROOT if (ROOT / "harness").is_dir() else None
    r = subprocess.run([sys.executable, "-m", "harness.refresults", str(out)], capture_output=True,
                       text=True, cwd=cwd)
    if r.returncode != 0:
        raise BuildError(f"recording the reference results failed:\n{r.stderr[-3000:]}")
    return r.stdout


def write_loop_packages(out):
    """The closed loop of the three FMUs in ``out``: ``osp/case<N>_<method>/OspSystemStructure.xml``
    and ``AUVClosedLoop.ssp`` (see harness/osp.py and harness/ssp.py)."""
    from harness.osp import write_system_structures
    from harness.ssp import write_ssp
    return [*write_system_structures(out), write_ssp(out)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="build", help="output folder (default: build)")
    ap.add_argument("--only", nargs="*", help="build only these FMUs")
    ap.add_argument("--floor", action="store_true",
                    help="build the trivial Floor<Name> FMUs of 'harness bench' instead")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        try:
            bridge_so = compile_bridge(tmp)
        except BuildError as e:
            print(f"build_fmu: {e}", file=sys.stderr)
            return 1
        for spec in (floor_specs(tmp) if args.floor else FMUS):
            if args.only and spec.name not in args.only:
                continue
            try:
                target = build_one(spec, out, bridge_so, tmp)
            except BuildError as e:
                print(f"build_fmu: {e}", file=sys.stderr)
                return 1
            n = len(spec.inputs) + len(spec.outputs) + len(spec.parameters)
            shown = target.resolve().relative_to(Path.cwd()) if target.resolve().is_relative_to(Path.cwd()) else target
            print(f"built {shown}: {n} variables ({len(spec.inputs)} in, {len(spec.outputs)} out, "
                  f"{len(spec.parameters)} parameters), fmpy validation: no findings")
        if not args.floor and all((out / f"{s.name}.fmu").exists() for s in FMUS):
            try:
                add_reference_results(out)
            except BuildError as e:
                print(f"build_fmu: {e}", file=sys.stderr)
                return 1
            print("recorded the reference results (extra/org.fmi-standard.fmi-ls-ref/)")
            paths = write_loop_packages(out)
            print(f"wrote {len(paths) - 1} OspSystemStructure.xml under {out / 'osp'} and {paths[-1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
