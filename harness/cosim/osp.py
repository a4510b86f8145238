"""The closed loop as an OSP system (``OspSystemStructure.xml``) and its run in
libcosim (the Open Simulation Platform's co-simulation library, through
libcosimpy).

Typical use::

    res = run_libcosim(RunSpec(case=1, method="NTSMC", T=5), "build")
    # or:  python -m harness run --master libcosim --case 1 --method NTSMC --T 5

The loop is the one of :mod:`harness.cosim.master`: trajectory and plant outputs to
the controller inputs, the controller's ``X, M, N`` to the plant
(:data:`CONNECTIONS`). In ``OspSystemStructure.xml`` the connections are OSP
variable-group connections (``position``, ``attitude``, ``linear_velocity``,
``angular_velocity``, ``reference_*``, ``force``, ``torque``), resolved by
libcosim through the ``<Model>_OspModelDescription.xml`` files that
the build (:mod:`fmubuild.docs`) writes next to the FMUs; the case's and method's parameters
are ``InitialValues``.

libcosim's fixed-step algorithm steps every FMU from the values of the
previous communication point and transfers outputs after the step: Jacobi.
Its initialization iterates set/get in initialization mode, so the plant
starts with ``tau_0`` of the controller's initialization mode, as the
harness's ``jacobi`` scheme does. Times are integer nanoseconds in libcosim:
the communication step must be a whole number of nanoseconds.
"""
import math
import tempfile
import time
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from ..cases import CASES, METHODS, STATE_NAMES

__all__ = ["LOOP", "CONNECTIONS", "GROUP_CONNECTIONS", "APPLIED_CONNECTIONS",
           "APPLIED_GROUP_CONNECTIONS", "applied_connections", "system_structure",
           "write_system_structures", "run_libcosim"]

#: Instance name -> model name, in the Gauss-Seidel order of :mod:`harness.cosim.master`.
LOOP = {"trajectory": "ReferenceTrajectory", "controller": "AUVController", "plant": "AUVPlant"}

_REF = ("x_r", "y_r", "z_r", "xd_r", "yd_r", "zd_r", "xdd_r", "ydd_r", "zdd_r")
_TRUE = ("tau_du", "tau_dv", "tau_dw", "tau_dq", "tau_dr")

#: The closed loop, one (from instance, output, to instance, input) per signal.
CONNECTIONS = tuple([("plant", n, "controller", n) for n in STATE_NAMES]
                    + [("trajectory", n, "controller", n) for n in _REF]
                    + [("controller", n, "plant", n) for n in ("X", "M", "N")])

_APPLIED = ("X_applied", "M_applied", "N_applied")
#: The plant's applied force -> the controller's inputs of the same names (SPEC 6.1),
#: added when both FMUs have them (:func:`applied_connections`).
APPLIED_CONNECTIONS = tuple(("plant", n, "controller", n) for n in _APPLIED)
#: The same as OSP variable-group connections (plant groups of ``fmubuild.docs.OSP_GROUPS``).
APPLIED_GROUP_CONNECTIONS = (("plant", "applied_force", "controller"),
                             ("plant", "applied_torque", "controller"))

#: The same loop as OSP variable-group connections (groups of the
#: ``OspModelDescription.xml`` files, same name on both sides).
GROUP_CONNECTIONS = (
    ("plant", "position", "controller"), ("plant", "attitude", "controller"),
    ("plant", "linear_velocity", "controller"), ("plant", "angular_velocity", "controller"),
    ("trajectory", "reference_position", "controller"),
    ("trajectory", "reference_velocity", "controller"),
    ("trajectory", "reference_acceleration", "controller"),
    ("controller", "force", "plant"), ("controller", "torque", "plant"),
)

OSP_NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"


def _types(fmu_dir):
    from fmpy import read_model_description
    return {inst: {v.name: v.type for v in read_model_description(
        str(Path(fmu_dir) / f"{model}.fmu")).modelVariables} for inst, model in LOOP.items()}


def applied_connections(types):
    """Whether the loop connects the applied force (``types`` as for
    :func:`system_structure`): when the plant and the controller both have
    ``X_applied M_applied N_applied``."""
    return all(n in types.get("plant", {}) and n in types.get("controller", {}) for n in _APPLIED)


def _ns_step(h):
    ns = round(h * 1e9)
    if ns <= 0 or abs(ns - h * 1e9) > 1e-6:
        raise ValueError(f"communication step h = {h!r} s is not a whole number of nanoseconds "
                         "(libcosim counts time in integer nanoseconds)")
    return ns


def system_structure(params, sources, types, h=0.01, start_time=0.0, end_time=None):
    """``OspSystemStructure.xml`` of the closed loop as bytes.

    Parameters
    ----------
    params : dict
        ``{instance: {variable: value}}``, the initial values.
    sources : dict
        ``{instance: FMU path or URI}`` as written to ``source``.
    types : dict
        ``{instance: {variable: FMI type}}`` (Real, Integer, String or Enumeration).
    h : float
        Base step [s].
    """
    ET.register_namespace("", OSP_NS)
    q = lambda tag: f"{{{OSP_NS}}}{tag}"  # noqa: E731
    root = ET.Element(q("OspSystemStructure"), version="0.1")
    ET.SubElement(root, q("StartTime")).text = repr(float(start_time))
    if end_time is not None:
        ET.SubElement(root, q("EndTime")).text = repr(float(end_time))
    ET.SubElement(root, q("BaseStepSize")).text = repr(float(h))
    ET.SubElement(root, q("Algorithm")).text = "fixedStep"
    sims = ET.SubElement(root, q("Simulators"))
    for inst in LOOP:
        sim = ET.SubElement(sims, q("Simulator"), name=inst, source=str(sources[inst]))
        values = params.get(inst, {})
        if values:
            init = ET.SubElement(sim, q("InitialValues"))
            for name, value in values.items():
                kind = types[inst].get(name)
                if kind is None:
                    raise KeyError(f"{LOOP[inst]} has no variable named {name!r}")
                iv = ET.SubElement(init, q("InitialValue"), variable=name)
                if kind == "Real":
                    ET.SubElement(iv, q("Real"), value=repr(float(value)))
                elif kind == "String":
                    ET.SubElement(iv, q("String"), value=str(value))
                else:
                    ET.SubElement(iv, q("Integer"), value=str(int(value)))
    conns = ET.SubElement(root, q("Connections"))
    for a, group, b in GROUP_CONNECTIONS:
        c = ET.SubElement(conns, q("VariableGroupConnection"))
        ET.SubElement(c, q("VariableGroup"), simulator=a, name=group)
        ET.SubElement(c, q("VariableGroup"), simulator=b, name=group)
    if applied_connections(types):
        # variable connections: they need no variable group in the controller's OSP file
        for a, out, b, inp in APPLIED_CONNECTIONS:
            c = ET.SubElement(conns, q("VariableConnection"))
            ET.SubElement(c, q("Variable"), simulator=a, name=out)
            ET.SubElement(c, q("Variable"), simulator=b, name=inp)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def case_parameters(case, method, preset="benchmark"):
    """``{instance: {variable: value}}`` of a paper case (as :class:`harness.cosim.master.CoSimulation`)."""
    from ..cases import PRESETS
    c, vehicle = CASES[case], PRESETS[preset]
    return {"controller": {**vehicle, "method": METHODS[method]},
            "plant": {**vehicle, **c.plant_params()},
            "trajectory": {"shape": c.shape}}


def write_system_structures(fmu_dir, out_dir=None, h=0.01):
    """One ``<out_dir>/case<N>_<method>/OspSystemStructure.xml`` per case and
    method, FMUs referenced relative to it (default ``out_dir``: ``<fmu_dir>/osp``).
    Returns the written paths."""
    fmu_dir = Path(fmu_dir)
    out_dir = Path(out_dir) if out_dir else fmu_dir / "osp"
    types = _types(fmu_dir)
    paths = []
    for case in CASES:
        for method in METHODS:
            folder = out_dir / f"case{case}_{method}"
            folder.mkdir(parents=True, exist_ok=True)
            rel = Path(*[".."] * len(folder.relative_to(fmu_dir).parts)) if folder.is_relative_to(fmu_dir) \
                else fmu_dir.resolve()
            sources = {i: (rel / f"{m}.fmu").as_posix() for i, m in LOOP.items()}
            path = folder / "OspSystemStructure.xml"
            path.write_bytes(system_structure(case_parameters(case, method), sources, types, h,
                                              end_time=CASES[case].T))
            paths.append(path)
    return paths


# ---------------------------------------------------------------------------
# running in libcosim
# ---------------------------------------------------------------------------
def _quiet():
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)


def _slave_refs(execution, index):
    return {v.name.decode(): v.reference for v in execution.slave_variables(index)}


def record(execution, n, h):
    """Run ``execution`` for ``n`` steps and return the rows of
    :data:`harness.cosim.master.COLUMNS` (trajectory and plant outputs at ``t_k``,
    controller outputs of its step from ``t_k``)."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimObserver import CosimObserver
    from .master import CTL_NAMES, PLANT_NAMES, REF_NAMES
    index = {execution.slave_infos()[i].name.decode(): execution.slave_infos()[i].index
             for i in range(execution.num_slaves())}
    wanted = (("plant", PLANT_NAMES), ("trajectory", REF_NAMES),
              ("controller", CTL_NAMES))
    observer = CosimObserver.create_time_series(buffer_size=n + 2)
    execution.add_observer(observer)
    refs = {}
    for inst, names in wanted:
        vr = _slave_refs(execution, index[inst])
        refs[inst] = [vr[name] for name in names]
        for r in refs[inst]:
            observer.start_time_series(index[inst], r, CosimVariableType.REAL)
    ok = execution.simulate_until(target_time=round(n * h * 1e9))
    if not ok:
        from libcosimpy._internal import get_last_error_message
        raise RuntimeError(f"libcosim stopped: {get_last_error_message()}")
    cols = {}
    for inst, _ in wanted:
        series = []
        for r in refs[inst]:
            # libcosimpy 0.0.6 trims a sample list by counting step numbers equal
            # to 0, which drops one real sample when step 0 is asked for: fetch
            # step 0 and steps 1..n separately and check the step numbers.
            t0, s0, v0 = observer.time_series_real_samples(index[inst], r, from_step=0,
                                                           sample_count=2)
            ts, steps, values = observer.time_series_real_samples(index[inst], r, from_step=1,
                                                                  sample_count=n)
            first = [i for i, s in enumerate(s0) if s == 0]
            if not first or list(steps) != list(range(1, n + 1)):
                raise RuntimeError(f"libcosim recorded steps {list(s0)} + {list(steps)[:3]}... "
                                   f"of {inst}, expected 0..{n}")
            series.append([v0[first[0]], *values])
            times = [t0[first[0]], *ts]
        cols[inst] = np.array(series, dtype=float).T
        if inst == "plant":
            t_ns = np.asarray(times, dtype=np.int64)
    # rows: plant/trajectory at step k (t_k), controller at step k + 1 (its doStep(t_k))
    t = t_ns[:n] / 1e9
    return np.column_stack([t, cols["plant"][:n], cols["trajectory"][:n], cols["controller"][1:]])


def run_libcosim(spec, fmu_dir="build"):
    """Simulate ``spec`` (a :class:`harness.cosim.master.RunSpec`) in libcosim from a
    generated ``OspSystemStructure.xml`` (Jacobi stepping; ``spec.scheme`` must be
    ``jacobi``, the scheme libcosim implements). Returns a
    :class:`harness.cosim.master.RunResult`; a run is marked diverged at the first
    point the harness's master would have stopped it (libcosim itself runs to
    the end). Parameters an FMU rejects raise :class:`harness.cosim.fmu.FMUError`:
    the harness's master initialises the system first, because libcosim ends
    the process when an FMU fails its initialization."""
    from libcosimpy.CosimExecution import CosimExecution
    from .master import COLUMNS, MAX_PITCH, MAX_POSITION_ERROR, PLANT_NAMES, CoSimulation, RunResult
    if spec.scheme != "jacobi":
        raise ValueError(f"libcosim steps Jacobi-style: scheme = {spec.scheme!r} is not available "
                         "there; use --scheme jacobi")
    fmu_dir = Path(fmu_dir).resolve()
    missing = [m for m in LOOP.values() if not (fmu_dir / f"{m}.fmu").exists()]
    if missing:
        raise FileNotFoundError(f"FMU(s) {', '.join(missing)} not found in {fmu_dir}; "
                                "build them with 'make fmus'")
    _ns_step(spec.h)
    # libcosim ends the process (std::terminate) when an FMU fails its
    # initialization: let the harness's own master initialise the same system
    # first, so that rejected parameters raise harness.cosim.fmu.FMUError instead.
    with CoSimulation(fmu_dir) as sim:
        sim.run(spec.with_(T=spec.h))
        ctl, plant, traj = sim.parameters(spec)
    params = {"controller": ctl, "plant": plant, "trajectory": traj}
    n = int(round(spec.end_time / spec.h))
    _quiet()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="osp_") as tmp:
        cfg = Path(tmp) / "OspSystemStructure.xml"
        cfg.write_bytes(system_structure(params, {i: (fmu_dir / f"{m}.fmu").as_posix()
                                                  for i, m in LOOP.items()},
                                         _types(fmu_dir), spec.h, end_time=spec.end_time))
        execution = CosimExecution.from_osp_config_file(str(cfg))
        data = record(execution, n, spec.h)
        del execution
    status, message = "ok", ""
    for k, row in enumerate(data):      # the harness master's stopping rules
        err = math.dist(row[1:4], row[1 + len(PLANT_NAMES):][:3])
        if not abs(row[4]) < MAX_PITCH:
            message = (f"pitch reached the singularity abs(theta) = pi/2 of (2) at "
                       f"t = {row[0]:.2f} s (position error {err:.3g} m)")
        elif not err < MAX_POSITION_ERROR:
            message = f"position error {err:.3g} m above {MAX_POSITION_ERROR:g} m at t = {row[0]:.2f} s"
        else:
            continue
        status, data = "diverged", data[:k]
        break
    assert data.shape[1] == len(COLUMNS)
    return RunResult(spec, data, status, message, time.perf_counter() - t0, [])
