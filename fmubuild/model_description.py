"""``modelDescription.xml`` of an FMU, and the dependencies of its initialization-mode
outputs (``ModelStructure/InitialUnknowns``), found by perturbation.

Outputs change only in ``doStep``, so ``ModelStructure/Outputs`` lists
``dependencies=""``. The outputs of initialization mode do depend on inputs and
parameters; ``InitialUnknowns`` lists, per output, every known found to change it by
perturbing each input and parameter of the adapter's ``initial_outputs`` function
around random points, for every combination of selector values; a String parameter
(which has no small perturbation) is listed for every output, conservatively.
"""
import itertools
import random
from xml.etree import ElementTree as ET

from .specs import DEG, LOG_CATEGORIES, UNITS, VERSION, BuildError

__all__ = ["initial_dependencies", "model_description"]


def _variable(spec, vr, v):
    """The attributes of variable ``v`` at value reference ``vr`` of ``spec``'s table
    (inputs, outputs, parameters): the common ones (name, value reference, description,
    causality, variability, initial) and the typed ones (start, min, max, unit,
    displayUnit), which FMI 2.0 puts on the type element and FMI 3.0 on the variable."""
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
    typed = {}
    if causality != "output":
        typed["start"] = (str(v.start) if v.kind == "string" else
                          _num(float(v.start) if v.kind == "real" else int(v.start)))
    if v.min is not None:
        typed["min"] = _num(v.min)
    if v.max is not None:
        typed["max"] = _num(v.max)
    if v.kind == "real" and v.unit:
        typed["unit"] = v.unit
        if UNITS[v.unit][1]:
            typed["displayUnit"] = UNITS[v.unit][1]
    return attrs, typed


def _categories_experiment_variables(root):
    """The log categories and the default experiment under ``root``; returns the new
    ``ModelVariables`` element (the same in FMI 2.0 and 3.0)."""
    cats = ET.SubElement(root, "LogCategories")
    for name, what in LOG_CATEGORIES:
        ET.SubElement(cats, "Category", name=name, description=what)
    ET.SubElement(root, "DefaultExperiment", startTime="0.0", stopTime="150.0", stepSize="0.01")
    return ET.SubElement(root, "ModelVariables")

def initial_dependencies(spec, initial_outputs, params_cls, samples=2, seed=1):
    """For each output, the sorted 0-based positions (inputs, outputs,
    parameters) of the knowns that change it in initialization mode: each known bumped
    in turn at random points around the start values and, when ``spec.probe`` gives
    some, around those parameter values too."""
    rng = random.Random(seed)
    knowns = list(spec.inputs) + list(spec.parameters)
    n_in, n_out = len(spec.inputs), len(spec.outputs)
    selectors = {v.name: [value for value, _, _ in v.choices]
                 for v in spec.parameters if v.choices}
    deps = [set() for _ in range(n_out)]
    combos = list(itertools.product(*selectors.values())) or [()]
    bases = [{}] + ([dict(spec.probe)] if spec.probe else [])
    for base, combo, _ in itertools.product(bases, combos, range(samples)):
        p = params_cls(**base)
        for v in spec.parameters:
            if v.kind == "real" and v.start != 0.0:
                f = rng.uniform(0.9, 1.1) if 0.0 < v.start < 1.0 else rng.uniform(0.5, 1.5)
                setattr(p, v.name, v.start * f)
        for name, value in zip(selectors, combo):
            setattr(p, name, value)
        u = [_random_input(v, rng) for v in spec.inputs]
        try:
            y0 = initial_outputs(u, p)
        except (ValueError, KeyError):     # a point the model refuses (e.g. a path too tight)
            continue
        for j, v in enumerate(knowns):
            if v.kind == "string":
                for i in range(n_out):
                    deps[i].add(j + n_out)
                continue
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
_TYPE2 = {"real": "Real", "integer": "Integer", "string": "String"}
_TYPE3 = {"real": "Float64", "integer": "Int32", "string": "String"}


def _num(x):
    return repr(float(x)) if isinstance(x, float) else str(x)


def model_description(spec, deps, guid, fmi=2):
    """``modelDescription.xml`` of ``spec`` for FMI ``fmi`` (2 or 3) as bytes."""
    if fmi == 3:
        return model_description3(spec, deps, guid)
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": spec.name, "guid": guid,
        "description": spec.description, "author": "AUV STO-NTSMC project", "version": VERSION,
        "license": "MIT", "generationTool": f"auv-sto-ntsmc build_fmu.py {VERSION}",
        "variableNamingConvention": "flat", "numberOfEventIndicators": "0"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": spec.name, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": str(spec.variable_step).lower(),
        "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false"})
    table = (*spec.inputs, *spec.outputs, *spec.parameters)
    _units(root, spec)
    variables = _categories_experiment_variables(root)
    for vr, v in enumerate(table):
        attrs, typed = _variable(spec, vr, v)
        sv = ET.SubElement(variables, "ScalarVariable", attrs)
        ET.SubElement(sv, _TYPE2[v.kind], typed)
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


def _units(root, spec, extra=()):
    """The ``UnitDefinitions`` of the units ``spec``'s variables use, and ``extra``."""
    table = (*spec.inputs, *spec.outputs, *spec.parameters)
    used = sorted({v.unit for v in table if v.unit} | set(extra))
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


def model_description3(spec, deps, token):
    """FMI 3.0 ``modelDescription.xml`` of ``spec`` as bytes: the same variables (value
    references, names, descriptions, units, start values, bounds) as the FMI 2.0 one,
    Real as ``Float64``, Integer (the selectors) as ``Int32`` and String as ``String``
    (its start value a ``Start`` element), plus the independent
    variable ``time`` (value reference after the last variable), which FMI 3.0 requires.
    ``ModelStructure`` lists the same dependencies, by value reference.

    Co-simulation without event mode, clocks or intermediate update. The step size
    may change from step to step (every model steps by the communication step ``h``:
    the plant by RK4 substeps of ``h / n_substeps``, the controller and the trajectory
    at the communication points), so ``fixedInternalStepSize`` is not declared."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": spec.name, "instantiationToken": token,
        "description": spec.description, "author": "AUV STO-NTSMC project", "version": VERSION,
        "license": "MIT", "generationTool": f"auv-sto-ntsmc build_fmu.py {VERSION}",
        "variableNamingConvention": "flat"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": spec.name, "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false",
        "canHandleVariableCommunicationStepSize": str(spec.variable_step).lower(),
        "maxOutputDerivativeOrder": "0",
        "providesIntermediateUpdate": "false", "mightReturnEarlyFromDoStep": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false", "hasEventMode": "false",
        "providesEvaluateDiscreteStates": "false"})
    _units(root, spec, extra=("s",))
    variables = _categories_experiment_variables(root)
    table = (*spec.inputs, *spec.outputs, *spec.parameters)
    ET.SubElement(variables, "Float64", {
        "name": "time", "valueReference": str(len(table)), "description": "Simulation time",
        "causality": "independent", "variability": "continuous", "unit": "s"})
    for vr, v in enumerate(table):
        attrs, typed = _variable(spec, vr, v)
        if v.kind == "string":     # FMI 3.0: the start value is a child element
            start = typed.pop("start")
            ET.SubElement(ET.SubElement(variables, "String", {**attrs, **typed}), "Start",
                          value=start)
        else:
            ET.SubElement(variables, _TYPE3[v.kind], {**attrs, **typed})
    ms = ET.SubElement(root, "ModelStructure")
    first_out = len(spec.inputs)
    for i, _ in enumerate(spec.outputs):
        ET.SubElement(ms, "Output", valueReference=str(first_out + i), dependencies="")
    for i, _ in enumerate(spec.outputs):
        ET.SubElement(ms, "InitialUnknown", valueReference=str(first_out + i),
                      dependencies=" ".join(str(d) for d in deps[i]))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
