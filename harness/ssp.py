"""The closed loop as an SSP 1.0 package (``AUVClosedLoop.ssp``) and its runs in
fmpy (``fmpy.ssp.simulation.simulate_ssp``) and libcosim
(``CosimExecution.from_ssp_file``).

The package holds ``SystemStructure.ssd`` (three components, the connections
of :data:`harness.osp.CONNECTIONS`, every output and every connected input as a
connector),
the three FMUs under ``resources/`` and one parameter set
``resources/case<N>_<method>.ssv`` per case and method (names relative to the
system: ``controller.method``, ``plant.x0``, ...). The system binds
``case1_Proposed.ssv``, and each component carries the same values inline
(libcosim reads component bindings only); the other sets are alternatives a
tool selects.

What each importer does (read from their sources, confirmed by the tests):

* fmpy's ``simulate_ssp`` steps all components from the connector values of
  the previous step (Jacobi), and starts every connector at 0: in the first
  step the controller sees a zero state and reference and the plant a zero
  command. This is the harness scheme ``jacobi-zero-start``. It applies only
  the parameter set it is given (``parameter_set=``), and advances time by
  ``time += step_size`` (at h = 0.01 s: 501 steps for ``stop_time=5``).
* libcosim steps Jacobi-style and initialises by iterating in initialization
  mode (harness scheme ``jacobi``); it applies each component's own
  parameter bindings (here: case1_Proposed) and ignores the system-level one,
  so :func:`run_ssp_libcosim` sets the chosen ``.ssv``'s values as initial
  values (libcosimpy cannot select a parameter set by name).
"""
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from .cases import CASES, METHODS
from .osp import CONNECTIONS, LOOP, _ns_step, _quiet, _types, case_parameters, record

__all__ = ["SSP_NAME", "ssd", "ssv", "write_ssp", "run_ssp_fmpy", "run_ssp_libcosim",
           "parameter_set_names"]

SSP_NAME = "AUVClosedLoop.ssp"
NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
DEFAULT_SET = "case1_Proposed"


def _q(prefix, tag):
    return f"{{{NS[prefix]}}}{tag}"


def parameter_set_names():
    return [f"case{c}_{m}" for c in CASES for m in METHODS]


def _parameter_set(parent, name, values, types, prefix=""):
    root = ET.SubElement(parent, _q("ssv", "ParameterSet"), version="1.0", name=name) \
        if parent is not None else ET.Element(_q("ssv", "ParameterSet"), version="1.0", name=name)
    ps = ET.SubElement(root, _q("ssv", "Parameters"))
    for var, value in values.items():
        p = ET.SubElement(ps, _q("ssv", "Parameter"), name=prefix + var)
        if types[var] == "Real":
            ET.SubElement(p, _q("ssv", "Real"), value=repr(float(value)))
        else:
            ET.SubElement(p, _q("ssv", "Integer"), value=str(int(value)))
    return root


def ssv(name, params, types):
    """One ``.ssv`` parameter set (bytes): ``params`` = ``{instance: {variable: value}}``,
    written with names relative to the system (``controller.method``)."""
    for p, uri in NS.items():
        ET.register_namespace(p, uri)
    flat = {f"{inst}.{var}": v for inst, values in params.items() for var, v in values.items()}
    kinds = {f"{inst}.{var}": types[inst][var] for inst, values in params.items() for var in values}
    root = _parameter_set(None, name, flat, kinds)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def ssd(mds, default_params=None, types=None, default_set=DEFAULT_SET, stop_time=150.0,
        step=0.01):
    """``SystemStructure.ssd`` (bytes); ``mds`` = ``{instance: fmpy ModelDescription}``.

    The system binds ``resources/<default_set>.ssv``; with ``default_params``
    (``{instance: {variable: value}}``, the same values) each component also
    carries them inline, unprefixed: libcosim applies component bindings only."""
    for p, uri in NS.items():
        ET.register_namespace(p, uri)
    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0",
                      name="AUVClosedLoop",
                      description="Trajectory, controller and plant FMUs of the AUV STO-NTSMC project "
                                  "in a closed loop")
    system = ET.SubElement(root, _q("ssd", "System"), name="closed_loop")
    binds = ET.SubElement(system, _q("ssd", "ParameterBindings"))
    ET.SubElement(binds, _q("ssd", "ParameterBinding"), source=f"resources/{default_set}.ssv")
    elements = ET.SubElement(system, _q("ssd", "Elements"))
    for inst, model in LOOP.items():
        comp = ET.SubElement(elements, _q("ssd", "Component"), name=inst,
                             type="application/x-fmu-sharedlibrary",
                             source=f"resources/{model}.fmu")
        conns = ET.SubElement(comp, _q("ssd", "Connectors"))
        connected = {inp for _, _, b, inp in CONNECTIONS if b == inst}
        for v in mds[inst].modelVariables:
            # only connected inputs: fmpy 0.3.32's simulate_ssp feeds an unconnected
            # input connector a value of some other connection, not its start value
            if v.causality == "output" or (v.causality == "input" and v.name in connected):
                c = ET.SubElement(conns, _q("ssd", "Connector"), name=v.name, kind=v.causality)
                ET.SubElement(c, _q("ssc", "Real"))
        if default_params:
            b = ET.SubElement(ET.SubElement(comp, _q("ssd", "ParameterBindings")),
                              _q("ssd", "ParameterBinding"))
            _parameter_set(ET.SubElement(b, _q("ssd", "ParameterValues")), default_set,
                           default_params[inst], types[inst])
    connections = ET.SubElement(system, _q("ssd", "Connections"))
    for a, out, b, inp in CONNECTIONS:
        ET.SubElement(connections, _q("ssd", "Connection"), startElement=a, startConnector=out,
                      endElement=b, endConnector=inp)
    exp = ET.SubElement(root, _q("ssd", "DefaultExperiment"), startTime="0.0",
                        stopTime=repr(stop_time))
    # libcosim takes its algorithm from this annotation (and crashes without one
    # when no step size is passed); libcosim reads the prefixes literally
    note = ET.SubElement(ET.SubElement(exp, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                         type="com.opensimulationplatform")
    ET.SubElement(ET.SubElement(note, _q("osp", "Algorithm")), _q("osp", "FixedStepAlgorithm"),
                  baseStepSize=repr(step))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def write_ssp(fmu_dir, target=None):
    """Write ``<fmu_dir>/AUVClosedLoop.ssp`` (or ``target``) from the built FMUs."""
    from fmpy import read_model_description
    fmu_dir = Path(fmu_dir)
    target = Path(target) if target else fmu_dir / SSP_NAME
    mds = {i: read_model_description(str(fmu_dir / f"{m}.fmu")) for i, m in LOOP.items()}
    types = _types(fmu_dir)
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd(mds, case_parameters(1, "Proposed"), types))
        for model in LOOP.values():
            z.write(fmu_dir / f"{model}.fmu", f"resources/{model}.fmu")
        for case in CASES:
            for method in METHODS:
                name = f"case{case}_{method}"
                z.writestr(f"resources/{name}.ssv", ssv(name, case_parameters(case, method), types))
    return target


def _set_from_ssp(ssp_path, name):
    from fmpy.ssp.ssd import read_ssv
    return read_ssv(str(ssp_path), resource=f"resources/{name}.ssv")


def run_ssp_fmpy(ssp_path, name, stop_time, h):
    """``fmpy.ssp.simulation.simulate_ssp`` with parameter set ``name``; returns
    fmpy's structured array (row ``k``: time ``t_k`` and the connector values
    after the step from ``t_k``)."""
    from fmpy.ssp.simulation import simulate_ssp
    return simulate_ssp(str(ssp_path), stop_time=stop_time, step_size=h,
                        parameter_set=_set_from_ssp(ssp_path, name))


def run_ssp_libcosim(ssp_path, name, stop_time, h):
    """The ``.ssp`` in libcosim (``CosimExecution.from_ssp_file``, fixed step
    ``h``) with the values of parameter set ``name`` as initial values;
    returns rows of :data:`harness.master.COLUMNS`."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    ns = _ns_step(h)
    _quiet()
    execution = CosimExecution.from_ssp_file(str(ssp_path), step_size=ns)
    infos = execution.slave_infos()
    index = {infos[i].name.decode(): infos[i].index for i in range(execution.num_slaves())}
    refs = {inst: {v.name.decode(): (v.reference, CosimVariableType(v.type).name)
                   for v in execution.slave_variables(index[inst])} for inst in LOOP}
    for p in _set_from_ssp(ssp_path, name).parameters:
        inst, var = p.name.split(".", 1)
        vr, kind = refs[inst][var]
        if kind == "REAL":
            execution.real_initial_value(index[inst], vr, float(p.value))
        else:
            execution.integer_initial_value(index[inst], vr, int(p.value))
    return record(execution, int(round(stop_time / h)), h)
