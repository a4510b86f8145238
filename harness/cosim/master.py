"""Co-simulation master over the three FMUs (fmpy low-level ``FMU2Slave``).

Typical use::

    sim = CoSimulation()                        # loads the FMUs (find_fmus) once
    res = sim.run(RunSpec(case=1, method="Proposed"))
    res.column("x"), res.column("X")            # numpy arrays over time

Scheme ``gauss-seidel`` (default) steps trajectory -> controller -> plant: the
plant integrates ``[t_k, t_k + h]`` with the ``tau_k`` the controller computed
from the state at ``t_k`` (SPEC section 4). When the controller has the inputs
``X_applied M_applied N_applied`` (SPEC 6.1), the plant's outputs of those names
at ``t_k`` (the mean force it applied over ``[t_{k-1}, t_k]``) are connected to them
under every scheme, with the state, before the controller's ``doStep(t_k)``: under
Gauss-Seidel that is the controller's own command of ``t_{k-1}`` after the actuator,
under Jacobi the command of ``t_{k-2}``. With the controller's defaults the
connection is inert. ``jacobi`` steps all three from
the outputs at ``t_k``, so the plant applies ``tau_{k-1}`` (``tau_0`` from
initialization mode on the first step): one communication step of delay.
``jacobi-zero-start`` is ``jacobi`` with every connected input 0 in the first
step, as ``fmpy.ssp.simulation.simulate_ssp`` runs an SSP (harness/cosim/ssp.py).
Instances are reset and reused across runs.

With ``RunSpec(sensors={...})`` (a dict, even empty) the navigation sensors
(``NavigationSensors.fmu``, SPEC section 6) sit between plant and controller: at each
``t_k``, under every scheme, the plant's state at ``t_k`` is set on the sensors,
``doStep(t_k)`` of the sensors gives the measurement of ``t_k`` (sampled data, like
the controller), and the controller gets it in place of the state, before its own
``doStep(t_k)``. Gauss-Seidel is then trajectory -> sensors -> controller -> plant;
under Jacobi the controller and the plant still step in parallel from the values at
``t_k`` (``jacobi-zero-start``: the sensors' inputs too are 0 in the first step).
With the sensors' defaults (every parameter 0) a run equals the run without
them bit for bit, under every scheme. ``sensors=None`` (default): no sensor FMU, the
loop as it was.

Each row of a result is one communication point ``t_k``: the plant outputs
(state and true disturbance at ``t_k``), the reference at ``t_k``, and the
controller outputs of ``doStep(t_k)`` (the command held over the step).
"""
import ctypes
import math
import os
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from auvplant.interface import PITCH_LIMIT
from auvsensors.sensors import delay_steps

from ..cases import (CASES, METHODS, PRESETS, SELECTORS, SENSOR_PARAMETER_NAMES, STATE_NAMES,
                     method_name, parameter_problem, selector_value)
from ..facts import FMU_NAMES as _ROLES, H, LOOP_ROLES
from .fmu import FMUError, Slave

__all__ = ["RunSpec", "scenario_spec", "RunResult", "CoSimulation", "fmu_folder", "FMI_VERSIONS", "COLUMNS",
           "APPLIED_NAMES", "PLANT_NAMES", "applied_connected", "FMU_NAMES", "MAX_H",
           "MAX_STEPS", "MEMORY_LIMIT_BYTES", "read_csv", "find_fmus", "FMUS_ENV", "SENSORS_FMU",
           "MEASURED_NAMES"]

FMU_NAMES = tuple(_ROLES[role] for role in LOOP_ROLES)
#: The navigation-sensor FMU: built with the others, loaded only for a run with sensors.
SENSORS_FMU = _ROLES["sensors"]
#: The sensors' outputs (the measured state), appended to a run's columns when present.
MEASURED_NAMES = tuple(n + "_m" for n in STATE_NAMES)
#: The FMI versions the harness runs (``make fmus`` builds both; FMI 3.0 in ``build/fmi3``).
FMI_VERSIONS = (2, 3)
#: Environment variable naming the folder of the built FMUs (see :func:`find_fmus`).
FMUS_ENV = "AUV_FMUS"
REF_NAMES = ("x_r", "y_r", "z_r", "xd_r", "yd_r", "zd_r", "xdd_r", "ydd_r", "zdd_r")
TRUE_NAMES = ("tau_du", "tau_dv", "tau_dw", "tau_dq", "tau_dr")
#: The plant's applied force (mean over its last step, after its actuator model; SPEC 6).
APPLIED_NAMES = ("X_applied", "M_applied", "N_applied")
#: The plant outputs of a row, in order.
PLANT_NAMES = STATE_NAMES + TRUE_NAMES + APPLIED_NAMES
CTL_NAMES = ("X", "M", "N", "tau_du_hat", "tau_dq_hat", "tau_dr_hat", "u_d", "q_d", "r_d",
             "u_df", "q_df", "r_df", "x_e", "y_e", "z_e", "theta_e", "psi_e", "s_u", "s_q", "s_r")
COLUMNS = ("time",) + PLANT_NAMES + REF_NAMES + CTL_NAMES

#: Stepping schemes of :class:`RunSpec` (see the module docstring).
SCHEMES = ("gauss-seidel", "jacobi", "jacobi-zero-start")

#: A run stops as diverged when the position error exceeds this [m] ...
MAX_POSITION_ERROR = 1000.0
#: ... or the pitch reaches the singularity of (2), |theta| = pi/2 (less 1e-3 rad: the
#: plant's own limit, :data:`auvplant.interface.PITCH_LIMIT`, at which its doStep
#: rejects the step and asks to terminate: the run then stops at the same step).
MAX_PITCH = PITCH_LIMIT

#: Largest communication step accepted [s]: the filter constants are 0.1 s and the
#: plant's RK4 step is h; beyond 1 s a run is meaningless (and fails inside the FMUs).
MAX_H = 1.0
#: Largest number of communication steps of one run (T / h): 10 million rows are
#: 3.6 GB of results and about an hour of wall time.
MAX_STEPS = 10_000_000
#: Series up to this size [bytes] are kept in a preallocated in-memory array; larger
#: ones go to a preallocated disk-backed array (a deleted temporary file, mapped),
#: so the resident memory of a run never grows with T / h beyond this bound.
MEMORY_LIMIT_BYTES = 256 * 2 ** 20

@dataclass(frozen=True)
class RunSpec:
    """What to simulate.

    Attributes
    ----------
    case : int
        1 or 2 (SPEC section 5).
    method : str
        ``BSMC``, ``BDSC_ESO``, ``NTSMC`` or ``Proposed``.
    preset : str
        Vehicle preset for plant and controller model.
    h : float
        Communication step [s], ``0 < h <=`` :data:`MAX_H`.
    T : float or None
        End time [s], a multiple of ``h`` and at least ``h``; None = the case's (150 s).
        ``T / h`` is at most :data:`MAX_STEPS`.
    controller, plant, trajectory : dict
        Extra parameter values by FMU variable name (override the above). Selectors
        (:data:`harness.cases.SELECTORS`) take a name or its number and are stored as
        numbers; a ``method`` here replaces ``method`` above (and is removed from
        ``controller``), so the run is labelled and scored as what it runs.
    scheme : str
        ``gauss-seidel``, ``jacobi`` or ``jacobi-zero-start`` (:data:`SCHEMES`).
    sensors : dict or None
        None (default): no sensors, the plant's state goes to the controller. A dict
        (``{}`` for the defaults): ``NavigationSensors.fmu`` is connected between plant
        and controller with these parameter values (``sigma_position``, ...,
        ``delay``, ``seed``); ``delay`` must be a multiple of ``h``.
    """
    case: int = 1
    method: str = "Proposed"
    preset: str = "benchmark"
    h: float = H
    T: float = None
    controller: dict = field(default_factory=dict)
    plant: dict = field(default_factory=dict)
    trajectory: dict = field(default_factory=dict)
    scheme: str = "gauss-seidel"
    sensors: dict = None

    def __post_init__(self):
        if self.case not in CASES:
            raise ValueError(f"unknown case {self.case!r}; choose 1 or 2")
        # selectors by name or number (SPEC 6: FMI Integers; names are harness tables)
        for fmu in ("controller", "plant", "trajectory"):
            values = dict(getattr(self, fmu))
            for name in SELECTORS[fmu]:
                if name in values:
                    values[name] = selector_value(fmu, name, values[name])
            object.__setattr__(self, fmu, values)
        if "method" in self.controller:
            # the controller's method parameter decides what runs, and so the label
            controller = dict(self.controller)
            object.__setattr__(self, "method", method_name(controller.pop("method")))
            object.__setattr__(self, "controller", controller)
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; choose one of {', '.join(METHODS)}")
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; choose one of {', '.join(PRESETS)}")
        if not (isinstance(self.h, (int, float)) and 0 < self.h <= MAX_H):
            raise ValueError(f"communication step h = {self.h!r} s must be > 0 and <= {MAX_H:g} s")
        if self.T is not None and not (isinstance(self.T, (int, float)) and math.isfinite(self.T)
                                       and self.T > 0):
            raise ValueError(f"end time T = {self.T!r} s must be finite and > 0")
        T = self.end_time
        if T < self.h * (1 - 1e-9):
            raise ValueError(f"end time T = {T!r} s is shorter than the communication step "
                             f"h = {self.h!r} s")
        n = round(T / self.h)
        if abs(n * self.h - T) > 1e-9 * T:
            lo, hi = max(1, math.floor(T / self.h)) * self.h, math.ceil(T / self.h) * self.h
            raise ValueError(f"end time T = {T!r} s is not a multiple of the communication step "
                             f"h = {self.h!r} s; use T = {lo:.12g} or {hi:.12g}")
        if n > MAX_STEPS:
            raise ValueError(f"T / h = {T!r} / {self.h!r} = {n:.3g} communication steps, more than "
                             f"the limit {MAX_STEPS:.0e} (harness.cosim.master.MAX_STEPS); use a larger h "
                             "or a shorter T")
        if self.scheme not in SCHEMES:
            raise ValueError(f"unknown scheme {self.scheme!r}; choose {', '.join(SCHEMES)}")
        if self.sensors is not None:
            values = dict(self.sensors)
            for name, value in values.items():
                problem = (f"unknown sensor parameter {name!r}; the sensors have "
                           + ", ".join(SENSOR_PARAMETER_NAMES) if name not in SENSOR_PARAMETER_NAMES
                           else parameter_problem("sensors", name, value))
                if problem:
                    raise ValueError(problem)
            delay_steps(float(values.get("delay", 0.0)), self.h)   # a multiple of h
            object.__setattr__(self, "sensors", values)

    @property
    def steps(self):
        """Number of communication steps, ``T / h``."""
        return round(self.end_time / self.h)

    @property
    def end_time(self):
        return CASES[self.case].T if self.T is None else self.T

    def with_(self, **changes):
        return replace(self, **changes)


def scenario_spec(name, case=None, controller=None, plant=None, trajectory=None, sensors=None,
                  **spec):
    """The :class:`RunSpec` of the named scenario ``name``
    (:data:`harness.cases.SCENARIOS`): its parameters, then ``controller``, ``plant``,
    ``trajectory``, ``sensors`` (a user's values, which override the scenario's) and
    the other :class:`RunSpec` fields in ``spec``. ``case`` None is the scenario's
    paper case; ``T`` not given is the scenario's end time.

    Raises
    ------
    ValueError
        An unknown scenario (naming the choices) or what :class:`RunSpec` refuses.
    """
    from ..cases import SCENARIOS
    sc = SCENARIOS.get(name)
    if sc is None:
        raise ValueError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    sens = None
    if sc.sensors is not None or sensors is not None:
        sens = {**(sc.sensors or {}), **(sensors or {})}
    if spec.get("T") is None:
        spec["T"] = sc.T
    return RunSpec(case=sc.case if case is None else case,
                   controller={**sc.controller, **(controller or {})},
                   plant={**sc.plant, **(plant or {})},
                   trajectory={**sc.trajectory, **(trajectory or {})}, sensors=sens, **spec)


#: Rows per block of :meth:`RunResult.write_csv` (8 MB of doubles at 48 columns).
CSV_BLOCK_ROWS = 20_000


@dataclass
class RunResult:
    """Time series and outcome of one run.

    Attributes
    ----------
    spec : RunSpec
    data : numpy.ndarray
        One row per communication point, columns :data:`COLUMNS`.
    status : str
        ``ok`` or ``diverged``.
    message : str
        Why a run diverged ('' if it did not).
    wall_time : float
        Seconds of wall-clock time for the run.
    messages : list
        Warnings and errors the FMUs logged.
    names : tuple
        The column names of ``data``: :data:`COLUMNS`, and with sensors
        :data:`MEASURED_NAMES` after them (the measurement the controller got at ``t_k``).
    """
    spec: RunSpec
    data: np.ndarray
    status: str = "ok"
    message: str = ""
    wall_time: float = 0.0
    messages: list = field(default_factory=list)
    names: tuple = COLUMNS

    def column(self, name):
        return self.data[:, self.names.index(name)]

    def columns(self, names):
        return self.data[:, [self.names.index(n) for n in names]]

    @property
    def time(self):
        return self.data[:, 0]

    def write_csv(self, path):
        """CSV with quoted headers, time first (the FMI cross-check format).

        Each number is written in the shortest form that reads back to the same double
        (``0.01``, ``-1.2e-7``, ``nan``, ``-0``), by pyarrow's C++ writer, a block of
        :data:`CSV_BLOCK_ROWS` rows at a time (a mapped ``data`` is never read whole into
        memory). The values read back are those of ``%.17g`` (``numpy.savetxt``), bit for
        bit, at a third of its cost; ``tests/test_harness.py`` compares the two.
        """
        import pyarrow as pa
        import pyarrow.csv as pa_csv
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        names = list(self.names)
        schema = pa.schema([(n, pa.float64()) for n in names])
        data = self.data
        with pa_csv.CSVWriter(str(path), schema) as writer:
            for start in range(0, max(len(data), 1), CSV_BLOCK_ROWS):
                block = np.asarray(data[start:start + CSV_BLOCK_ROWS], dtype=np.float64)
                # each column handed over as its buffer (pa.array would import numpy.ma to
                # look for a mask: 15 ms of a CLI run)
                writer.write_table(pa.Table.from_arrays(
                    [pa.Array.from_buffers(pa.float64(), len(block),
                                           [None, pa.py_buffer(np.ascontiguousarray(block[:, i]))])
                     for i in range(len(names))], schema=schema))
        return path


def read_csv(path, spec=None):
    """A :class:`RunResult` from a CSV written by :meth:`RunResult.write_csv`.

    Case, method, preset, ``h``, ``T``, the controller parameters, status and
    message come from ``spec`` or from the metrics JSON next to the CSV
    (``<name>.json``, written by ``run`` and ``paper``); without it, from a file
    name of the form of :func:`harness.cases.run_name` (``case1_BSMC_benchmark...``)
    and the time column, and the status is ``ok`` (then say ``spec`` if it was not).
    A run with sensors keeps its measured columns (:data:`MEASURED_NAMES`).
    """
    import json
    import re
    path = Path(path)
    with open(path, encoding="utf-8") as f:
        header = [c.strip().strip('"') for c in f.readline().strip().split(",")]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise ValueError(f"{path}: not a run CSV of this harness (columns {', '.join(missing[:5])}"
                         f"{' ...' if len(missing) > 5 else ''} missing)")
    raw = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    names = COLUMNS + (MEASURED_NAMES if all(c in header for c in MEASURED_NAMES) else ())
    data = raw[:, [header.index(c) for c in names]]
    status, message = "ok", ""
    side = path.with_suffix(".json")
    if spec is None and side.is_file():
        m = json.loads(side.read_text(encoding="utf-8"))
        spec = RunSpec(case=m["case"], method=m["method"], preset=m["preset"], h=m["h"], T=m["T"],
                       controller=m.get("controller", {}), sensors=m.get("sensors"))
        status, message = m.get("status", "ok"), m.get("message", "")
    if spec is None:
        kw = {}
        found = re.match(r"case(\d)_(" + "|".join(map(re.escape, METHODS)) + r")_([A-Za-z0-9]+)",
                         path.stem)
        if found and int(found.group(1)) in CASES and found.group(3) in PRESETS:
            kw = dict(case=int(found.group(1)), method=found.group(2), preset=found.group(3))
        t = data[:, 0]
        h = float(np.round(t[1] - t[0], 12)) if len(t) > 1 else H
        try:
            spec = RunSpec(h=h, T=float(np.round(t[-1] + h, 9)), **kw)
        except ValueError:
            spec = RunSpec(**kw)
    return RunResult(spec, data, status, message, names=names)


def _complete(folder):
    return all((Path(folder) / f"{n}.fmu").is_file() for n in FMU_NAMES)


def find_fmus(fmu_dir=None):
    """The folder of the three built FMUs.

    ``fmu_dir`` when given (it must hold them); otherwise the first folder that
    holds all three of: ``$AUV_FMUS``, ``./build``, and ``build/`` of the source
    tree this package was installed from (``make fmus`` writes there), so that
    scripts and the CLI work from any working directory.

    Raises
    ------
    FileNotFoundError
        One line naming the folders looked at, and how to point at the FMUs.
    """
    env = os.environ.get(FMUS_ENV)
    if fmu_dir is not None or env:     # an explicit choice: no fallback behind the user's back
        folder = Path(fmu_dir if fmu_dir is not None else env)
        missing = [n for n in FMU_NAMES if not (folder / f"{n}.fmu").is_file()]
        if missing:
            raise FileNotFoundError(f"FMU(s) {', '.join(missing)} not found in {folder}"
                                    f"{'' if fmu_dir is not None else f' (from {FMUS_ENV})'}; build "
                                    f"them with 'make fmus' (or 'auv-harness build --out {folder}')")
        return folder
    tried = []
    for folder in (Path("build"), Path(__file__).resolve().parents[2] / "build"):
        if _complete(folder):
            return folder
        if folder.resolve() not in tried:
            tried.append(folder.resolve())
    raise FileNotFoundError(f"the FMUs {', '.join(n + '.fmu' for n in FMU_NAMES)} are not in "
                            f"{' nor '.join(str(f) for f in tried)}; build them with 'make fmus' "
                            f"(or 'auv-harness build'), or point at their folder with --fmus DIR "
                            f"or {FMUS_ENV}=DIR")


def fmu_folder(fmu_dir=None, fmi=2):
    """The folder of the three FMUs of FMI version ``fmi`` (2 or 3): :func:`find_fmus`,
    and for FMI 3.0 its ``fmi3/`` sub-folder when that holds all three (``make fmus``
    writes the FMI 3.0 FMUs there), else the folder itself (which must then hold FMI
    3.0 FMUs)."""
    if fmi not in FMI_VERSIONS:
        raise ValueError(f"unknown FMI version {fmi!r}; choose 2 or 3")
    folder = find_fmus(fmu_dir)
    if fmi == 3 and _complete(folder / "fmi3"):
        return folder / "fmi3"
    if fmi == 3:
        from fmpy import read_model_description
        if not read_model_description(str(folder / f"{_ROLES['controller']}.fmu")).fmiVersion.startswith("3"):
            raise FileNotFoundError(f"no FMI 3.0 FMUs in {folder / 'fmi3'} (and those in {folder} "
                                    "are FMI 2.0); build them with 'make fmus'")
    return folder


class CoSimulation:
    """The three FMUs of ``fmu_dir`` (default: :func:`find_fmus`), loaded once and
    reused across runs; ``fmi = 3`` runs the FMI 3.0 FMUs (:func:`fmu_folder`) with the
    same master, the FMI 3.0 functions in place of the FMI 2.0 ones. The sensors
    (``NavigationSensors.fmu`` of the same folder) are loaded by the first run with
    ``RunSpec(sensors=...)`` (:meth:`sensors`)."""

    def __init__(self, fmu_dir=None, fmi=2):
        fmu_dir = fmu_folder(fmu_dir, fmi)
        self.fmi = fmi
        self.fmu_dir = fmu_dir
        self.ctl = Slave(fmu_dir / f"{_ROLES['controller']}.fmu", "controller", fmi)
        try:
            self.plant = Slave(fmu_dir / f"{_ROLES['plant']}.fmu", "plant", fmi)
            try:
                self.traj = Slave(fmu_dir / f"{_ROLES['trajectory']}.fmu", "trajectory", fmi)
            except Exception:
                self.plant.free()
                raise
        except Exception:
            self.ctl.free()
            raise
        self._used = False
        self._meas_vr = self.plant.refs(PLANT_NAMES)
        self._ref_vr = self.traj.refs(REF_NAMES)
        self._ctl_in_vr = self.ctl.refs(STATE_NAMES + REF_NAMES)
        self._ctl_out_vr = self.ctl.refs(CTL_NAMES)
        self._plant_in_vr = self.plant.refs(("X", "M", "N"))
        #: whether the plant's applied force is connected to the controller
        self.applied_connected = applied_connected(self.ctl.vars, self.plant.vars)
        self._ctl_app_vr = self.ctl.refs(APPLIED_NAMES) if self.applied_connected else []
        # the fast path of :meth:`_loop`: raw FMI functions, value-reference arrays
        self._raw = tuple(_Raw(s) for s in (self.ctl, self.plant, self.traj))
        self._vr_c = [(ctypes.c_uint * max(1, len(v)))(*v) for v in (
            self._meas_vr, self._ref_vr, self._ctl_in_vr[:len(STATE_NAMES)],
            self._ctl_in_vr[len(STATE_NAMES):], self._ctl_out_vr, self._plant_in_vr,
            self._ctl_app_vr)]
        self._vr_arrays = [(ctypes.addressof(a), len(v)) for a, v in zip(self._vr_c, (
            self._meas_vr, self._ref_vr, self._ctl_in_vr[:len(STATE_NAMES)],
            self._ctl_in_vr[len(STATE_NAMES):], self._ctl_out_vr, self._plant_in_vr,
            self._ctl_app_vr))]
        self._tau0 = (ctypes.c_double * len(CTL_NAMES))()
        self.sens = None       # NavigationSensors.fmu, loaded by the first run with sensors
        self._sens_used = False

    def sensors(self):
        """The sensors' :class:`harness.cosim.fmu.Slave` (``NavigationSensors.fmu`` of
        the FMU folder), loaded on first use."""
        if self.sens is None:
            path = self.fmu_dir / f"{SENSORS_FMU}.fmu"
            if not path.is_file():
                raise FileNotFoundError(f"{SENSORS_FMU}.fmu not found in {self.fmu_dir}, needed "
                                        "by a run with sensors; build it with 'make fmus'")
            self.sens = Slave(path, "sensors", self.fmi)
            vin, vout = self.sens.refs(STATE_NAMES), self.sens.refs(MEASURED_NAMES)
            self._sens_vr = (vin, vout)
            self._sens_raw = _Raw(self.sens)
            self._sens_c = [(ctypes.c_uint * len(v))(*v) for v in (vin, vout)]
            self._sens_arrays = [(ctypes.addressof(a), len(v))
                                 for a, v in zip(self._sens_c, (vin, vout))]
        return self.sens

    def close(self):
        for s in (self.ctl, self.plant, self.traj, self.sens):
            if s is not None:
                s.free()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def parameters(self, spec):
        """The parameter values a run sets, per FMU (preset, case, then overrides)."""
        case = CASES[spec.case]
        vehicle = PRESETS[spec.preset]
        return ({**vehicle, "method": METHODS[spec.method], **spec.controller},
                {**vehicle, **case.plant_params(), **spec.plant},
                {"shape": case.shape, **spec.trajectory})

    @staticmethod
    def sensor_parameters(spec):
        """The sensors' parameter values of a run (None: no sensors)."""
        return None if spec.sensors is None else dict(spec.sensors)

    def run(self, spec, progress=None):
        """Simulate ``spec``; returns a :class:`RunResult` (a diverging run is a
        result with ``status='diverged'``, not an exception). Raises
        :class:`harness.cosim.fmu.FMUError` if an FMU rejects its parameters.

        ``progress(k, n)`` is called every 500 steps when given. The series is
        written into a preallocated array as the run goes (see :func:`_series`
        for the memory bound)."""
        t0 = time.perf_counter()
        data, n, h = self._start(spec)
        sensed = spec.sensors is not None
        status, message, k = self._loop(data, n, h, spec.scheme != "gauss-seidel", progress,
                                        spec.scheme == "jacobi-zero-start", sensed)
        slaves = (self.ctl, self.plant, self.traj) + ((self.sens,) if sensed else ())
        logged = [(s.name, *m) for s in slaves for m in s.messages
                  if m[0] in ("warning", "error", "fatal")]
        return RunResult(spec, data[:k], status, message, time.perf_counter() - t0, logged,
                         COLUMNS + MEASURED_NAMES if sensed else COLUMNS)

    def _start(self, spec):
        """Reset, set the parameters, initialise; returns ``(series array, n, h)``."""
        ctl, plant, traj = self.ctl, self.plant, self.traj
        if self._used:
            for s in (ctl, plant, traj):
                s.reset()
        self._used = True
        for s in (ctl, plant, traj):
            s.messages.clear()
        p_ctl, p_plant, p_traj = self.parameters(spec)
        sens = None
        if spec.sensors is not None:
            sens = self.sensors()
            if self._sens_used:
                sens.reset()
            self._sens_used = True
            sens.messages.clear()
        data = _series(spec.steps, len(MEASURED_NAMES) if sens else 0)
        ctl.setup(0.0, p_ctl)
        plant.setup(0.0, p_plant)
        traj.setup(0.0, p_traj)
        meas, ref = plant.get_real(self._meas_vr), traj.get_real(self._ref_vr)
        state = meas[:10]
        if sens is not None:       # plant -> sensors -> controller (initialization mode)
            sens.setup(0.0, self.sensor_parameters(spec))
            sens.set_real(self._sens_vr[0], state)
            state = sens.get_real(self._sens_vr[1])
        ctl.set_real(self._ctl_in_vr, state + ref)
        plant.set_real(self._plant_in_vr, ctl.get_real(self._ctl_out_vr)[:3])
        if self.applied_connected:
            ctl.set_real(self._ctl_app_vr, plant.get_real(self._meas_vr)[-len(APPLIED_NAMES):])
        for s in (traj, plant) + ((sens,) if sens is not None else ()) + (ctl,):
            s.initialize()
        return data, spec.steps, spec.h

    def overhead(self, spec):
        """Wall time [s] of the stepping loop of ``spec`` (Gauss-Seidel) with the real
        FMUs, and of the same loop with every FMI function replaced by a C function that
        does nothing (libc ``abs`` on a null instance, returning ``fmi2OK``): the latter
        is the master's own overhead, ctypes calls included. Returns
        ``(loop, overhead, n)`` (wall times; the CPU time of the null loop is left in
        ``self.overhead_cpu``). For ``python -m harness bench``; never a test criterion."""
        data, n, h = self._start(spec)
        t0 = time.perf_counter()
        status, _, k = self._loop(data, n, h, False, None)
        loop = time.perf_counter() - t0
        if status != "ok":
            raise ValueError(f"the benchmark run diverged after {k} steps; use a shorter T")
        real = self._raw
        null = ctypes.cast(ctypes.CDLL(None).abs, ctypes.c_void_p).value
        self._raw = tuple(_Null(_GET_SET(null), _DO_STEP(null)) for _ in real)
        try:
            data[:] = 0.0
            t0, c0 = time.perf_counter(), time.process_time()
            status, _, k = self._loop(data, n, h, False, None)
            own, own_cpu = time.perf_counter() - t0, time.process_time() - c0
        finally:
            self._raw = real
        assert status == "ok" and k == n
        self.overhead_cpu = own_cpu      # CPU time of the null loop (less sensitive to load)
        return loop, own, n

    def _loop(self, data, n, h, jacobi, progress, zero_start=False, sensed=False):
        """The stepping loop: raw fmpy function pointers on preallocated value-reference
        arrays; every FMI call reads from or writes into the row of ``data`` in place,
        so a step allocates nothing but the floats of the divergence checks. With
        ``sensed``, the sensors step first at each ``t_k`` and their measurement (the
        row's columns after :data:`COLUMNS`) goes to the controller in place of the
        state. Returns ``(status, message, rows done)``."""
        ncol = data.shape[1]
        i_ref = 1 + len(PLANT_NAMES)
        i_app = 1 + len(STATE_NAMES + TRUE_NAMES)
        f8 = data.itemsize
        base, row_bytes = data.ctypes.data, ncol * f8
        flat = memoryview(data.reshape(-1))
        c, p, r = self._raw
        (vr_meas, n_meas), (vr_ref, n_ref), (vr_cx, n_cx), (vr_cr, n_cr), (vr_out, n_out), \
            (vr_tau, n_tau), (vr_ca, n_ca) = self._vr_arrays
        prev = ctypes.addressof(self._tau0)         # Jacobi: tau_0 of initialization mode
        zero_buf = (ctypes.c_double * max(n_cx, n_cr, n_tau, n_ca, len(STATE_NAMES)))()
        zeros = ctypes.addressof(zero_buf)          # jacobi-zero-start: inputs of the first step
        GET, SET, STEP = (f"fmi{self.fmi}{f}" for f in (("GetReal", "SetReal", "DoStep")
                                                        if self.fmi == 2 else
                                                        ("GetFloat64", "SetFloat64", "DoStep")))
        if jacobi:
            st = c.get(c.comp, vr_out, n_out, prev)
            if st > 1:
                c.fail(GET, st)
        c_get, c_set, c_step, cc = c.get, c.set, c.step, c.comp
        p_get, p_set, p_step, pc = p.get, p.set, p.step, p.comp
        r_get, r_step, rc = r.get, r.step, r.comp
        o_meas, o_ref, o_out = f8, i_ref * f8, (len(COLUMNS) - len(CTL_NAMES)) * f8
        o_app = i_app * f8
        o_x = o_meas      # the controller's state inputs: the plant's, or the sensors' outputs
        if sensed:
            s_raw = self._sens_raw
            s_get, s_set, s_step, sc = s_raw.get, s_raw.set, s_raw.step, s_raw.comp
            (vr_sin, n_sin), (vr_sout, n_sout) = self._sens_arrays
            o_x = len(COLUMNS) * f8
        dist, pitch, emax = math.dist, MAX_PITCH, MAX_POSITION_ERROR
        k, t = 0, 0.0
        try:
            for k in range(n):
                t = k * h
                a = base + k * row_bytes
                j = k * ncol
                st = p_get(pc, vr_meas, n_meas, a + o_meas)
                if st > 1:
                    p.fail(GET, st)
                st = r_get(rc, vr_ref, n_ref, a + o_ref)
                if st > 1:
                    r.fail(GET, st)
                flat[j] = t
                err = dist((flat[j + 1], flat[j + 2], flat[j + 3]),
                           (flat[j + i_ref], flat[j + i_ref + 1], flat[j + i_ref + 2]))
                if not abs(flat[j + 4]) < pitch:
                    return ("diverged", f"pitch reached the singularity abs(theta) = pi/2 of (2) at "
                            f"t = {t:.2f} s (position error {err:.3g} m)", k)
                if not err < emax:
                    return "diverged", f"position error {err:.3g} m above {emax:g} m at t = {t:.2f} s", k
                if jacobi:
                    st = p_set(pc, vr_tau, n_tau, zeros if zero_start and k == 0 else prev)
                    if st > 1:
                        p.fail(SET, st)
                if sensed:                    # the measurement of t_k (sampled data)
                    st = s_set(sc, vr_sin, n_sin, zeros if zero_start and k == 0 else a + o_meas)
                    if st > 1:
                        s_raw.fail(SET, st)
                    st = s_step(sc, t, h, 1)
                    if st > 1:
                        s_raw.fail(f"{STEP}(t={t!r}, h={h!r})", st)
                    st = s_get(sc, vr_sout, n_sout, a + o_x)
                    if st > 1:
                        s_raw.fail(GET, st)
                if zero_start and k == 0:     # fmpy.ssp: every connector starts at 0
                    st = c_set(cc, vr_cx, n_cx, zeros) or c_set(cc, vr_cr, n_cr, zeros)
                else:
                    st = c_set(cc, vr_cx, n_cx, a + o_x) or c_set(cc, vr_cr, n_cr, a + o_ref)
                if n_ca and not st:    # the applied force, plant -> controller (SPEC 6.1)
                    st = c_set(cc, vr_ca, n_ca, zeros if zero_start and k == 0 else a + o_app)
                if st > 1:
                    c.fail(SET, st)
                st = c_step(cc, t, h, 1)
                if st > 1:
                    c.fail(f"{STEP}(t={t!r}, h={h!r})", st)
                st = c_get(cc, vr_out, n_out, a + o_out)
                if st > 1:
                    c.fail(GET, st)
                if jacobi:
                    prev = a + o_out
                else:
                    st = p_set(pc, vr_tau, n_tau, a + o_out)
                    if st > 1:
                        p.fail(SET, st)
                st = p_step(pc, t, h, 1)
                if st > 1:
                    if st == 2 and p.terminated():   # row k is complete: k + 1 rows
                        return "diverged", p.stop_reason(t), k + 1
                    p.fail(f"{STEP}(t={t!r}, h={h!r})", st)
                st = r_step(rc, t, h, 1)
                if st > 1:
                    r.fail(f"{STEP}(t={t!r}, h={h!r})", st)
                if progress is not None and k % 500 == 0:
                    progress(k, n)
        except FMUError as e:
            return "diverged", f"at t = {t:.2f} s: {e}", k
        return "ok", "", n


def stop_reason(log_text, name, t):
    """A run's message when FMU ``name`` rejected the step from ``t`` [s] and asked to
    terminate: the reason in its log line ``log_text`` (fmislave's "... cannot continue:
    REASON; details"), e.g. the plant's "pitch reached the singularity ...", and who
    stopped the run."""
    reason = log_text.split("cannot continue: ", 1)[-1].split(";", 1)[0].strip()
    return f"{reason or 'the FMU cannot continue'} ({name} rejected the step from t = {t:.2f} s and stopped)"


def applied_connected(ctl_vars, plant_vars):
    """Whether the harness connects ``X_applied M_applied N_applied`` plant -> controller:
    when both FMUs have them (plant outputs, controller inputs)."""
    return all(n in plant_vars and n in ctl_vars
               and getattr(plant_vars[n], "causality", "output") == "output"
               and getattr(ctl_vars[n], "causality", "input") == "input"
               for n in APPLIED_NAMES)


# PYFUNCTYPE: the call keeps the GIL (cheaper than releasing it for a call of tens of
# microseconds; an FMU's own callbacks re-enter Python as they would anyway).
_GET_SET = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t,
                            ctypes.c_void_p)
_DO_STEP = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                            ctypes.c_int)
# FMI 3.0: fmi3GetFloat64 / fmi3SetFloat64 take nValues, fmi3DoStep four outputs
_GET_SET3 = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t,
                             ctypes.c_void_p, ctypes.c_size_t)
_DO_STEP3 = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                             ctypes.c_bool, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                             ctypes.c_void_p)
_BOOL_STATUS = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p)
_FMI2_TERMINATED = 3        # fmi2StatusKind fmi2Terminated
_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")


class _Raw:
    """fmi2GetReal / fmi2SetReal / fmi2DoStep (FMI 3.0: fmi3GetFloat64 / fmi3SetFloat64 /
    fmi3DoStep) of one :class:`harness.cosim.fmu.Slave` as raw C function pointers taking
    plain addresses (no per-call allocation), failing with the messages of
    :meth:`harness.cosim.fmu.Slave._call`. The FMI 3.0 functions are called with the
    FMI 2.0 calls' arguments (nValues = nValueReferences; fmi3DoStep's outputs into
    preallocated flags; the master reads terminateSimulation only after a discard)."""

    def __init__(self, slave):
        self.slave = slave
        dll = slave.fmu.dll

        def fn(name, proto):
            return proto(ctypes.cast(getattr(dll, name), ctypes.c_void_p).value)
        if slave.fmi == 2:
            self.get = fn("fmi2GetReal", _GET_SET)
            self.set = fn("fmi2SetReal", _GET_SET)
            self.step = fn("fmi2DoStep", _DO_STEP)
        else:
            get, set_, step = (fn("fmi3GetFloat64", _GET_SET3), fn("fmi3SetFloat64", _GET_SET3),
                               fn("fmi3DoStep", _DO_STEP3))
            self._flags = (ctypes.c_bool * 3)()
            self._last = ctypes.c_double()
            e, ts, er = (ctypes.addressof(self._flags) + i for i in range(3))
            last = ctypes.addressof(self._last)
            self.get = lambda comp, vr, n, values: get(comp, vr, n, values, n)
            self.set = lambda comp, vr, n, values: set_(comp, vr, n, values, n)
            self.step = lambda comp, t, h, no_set: step(comp, t, h, no_set, e, ts, er, last)
        comp = slave.fmu.component
        self.comp = comp.value if isinstance(comp, ctypes.c_void_p) else comp

    def terminated(self):
        """Whether the FMU asked to terminate with its last discarded step
        (fmi2GetBooleanStatus(fmi2Terminated); FMI 3.0: fmi3DoStep's terminateSimulation)."""
        if self.slave.fmi == 3:
            return bool(self._flags[1])
        value = ctypes.c_int(0)
        fn = _BOOL_STATUS(ctypes.cast(self.slave.fmu.dll.fmi2GetBooleanStatus, ctypes.c_void_p).value)
        return fn(self.comp, _FMI2_TERMINATED, ctypes.addressof(value)) == 0 and bool(value.value)

    def stop_reason(self, t):
        """:func:`stop_reason` of this FMU's last error line, for the step from ``t``."""
        text = next((m for st, _, m in reversed(self.slave.messages) if st in ("error", "fatal")), "")
        return stop_reason(text, self.slave.name, t)

    def fail(self, what, status):
        label = _STATUS[status] if 0 <= status < len(_STATUS) else "illegal return code"
        s = self.slave
        raise FMUError(f"{s.name}: {what} failed ({what.split('(')[0]} failed with status {status} "
                       f"({label}).); FMU log: " + " | ".join(m for _, _, m in s.messages[-3:]),
                       s.messages)


@dataclass
class _Null:
    """FMI functions that do nothing, for :meth:`CoSimulation.overhead`."""
    get: object
    step: object
    comp: int = 0

    def __post_init__(self):
        self.set = self.get

    def fail(self, what, status):
        raise AssertionError(f"null FMU failed in {what} with status {status}")


def _series(n, extra=0):
    """A preallocated ``(n, len(COLUMNS) + extra)`` float array for a run of ``n`` steps:
    in memory up to :data:`MEMORY_LIMIT_BYTES`, else disk-backed (a mapped,
    already-deleted temporary file in ``$TMPDIR`` whose space is reserved up front,
    so a full disk is an ``OSError`` here, not a crash later)."""
    shape = (n, len(COLUMNS) + extra)
    nbytes = n * shape[1] * 8
    if nbytes <= MEMORY_LIMIT_BYTES:
        return np.empty(shape)
    f = tempfile.TemporaryFile(prefix="auv_run_")
    try:
        os.posix_fallocate(f.fileno(), 0, nbytes)
    except OSError as e:
        f.close()
        raise OSError(f"no room for the {nbytes / 2 ** 30:.1f} GB series of a {n}-step run in "
                      f"{tempfile.gettempdir()} ({e.strerror}); set TMPDIR or use a larger h") from None
    return np.memmap(f, dtype=float, mode="r+", shape=shape)
