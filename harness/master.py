"""Co-simulation master over the three FMUs (fmpy low-level ``FMU2Slave``).

Typical use::

    sim = CoSimulation("build")                 # loads the FMUs once
    res = sim.run(RunSpec(case=1, method="Proposed"))
    res.column("x"), res.column("X")            # numpy arrays over time

Scheme ``gauss-seidel`` (default) steps trajectory -> controller -> plant: the
plant integrates ``[t_k, t_k + h]`` with the ``tau_k`` the controller computed
from the state at ``t_k`` (SPEC section 4). ``jacobi`` steps all three from
the outputs at ``t_k``, so the plant applies ``tau_{k-1}`` (``tau_0`` from
initialization mode on the first step): one communication step of delay.
``jacobi-zero-start`` is ``jacobi`` with every connected input 0 in the first
step, as ``fmpy.ssp.simulation.simulate_ssp`` runs an SSP (harness/ssp.py).
Instances are reset and reused across runs.

Each row of a result is one communication point ``t_k``: the plant outputs
(state and true disturbance at ``t_k``), the reference at ``t_k``, and the
controller outputs of ``doStep(t_k)`` (the command held over the step).
"""
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .cases import CASES, METHODS, PRESETS, STATE_NAMES
from .fmu import FMUError, Slave

__all__ = ["RunSpec", "RunResult", "CoSimulation", "COLUMNS", "FMU_NAMES"]

FMU_NAMES = ("AUVController", "AUVPlant", "ReferenceTrajectory")
REF_NAMES = ("x_r", "y_r", "z_r", "xd_r", "yd_r", "zd_r", "xdd_r", "ydd_r", "zdd_r")
TRUE_NAMES = ("tau_du", "tau_dv", "tau_dw", "tau_dq", "tau_dr")
CTL_NAMES = ("X", "M", "N", "tau_du_hat", "tau_dq_hat", "tau_dr_hat", "u_d", "q_d", "r_d",
             "u_df", "q_df", "r_df", "x_e", "y_e", "z_e", "theta_e", "psi_e", "s_u", "s_q", "s_r")
COLUMNS = ("time",) + STATE_NAMES + TRUE_NAMES + REF_NAMES + CTL_NAMES

#: Stepping schemes of :class:`RunSpec` (see the module docstring).
SCHEMES = ("gauss-seidel", "jacobi", "jacobi-zero-start")

#: A run stops as diverged when the position error exceeds this [m] ...
MAX_POSITION_ERROR = 1000.0
#: ... or the pitch reaches the singularity of (2), |theta| = pi/2.
MAX_PITCH = 0.5 * math.pi - 1e-3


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
        Communication step [s].
    T : float or None
        End time [s]; None = the case's (150 s).
    controller, plant, trajectory : dict
        Extra parameter values by FMU variable name (override the above).
    scheme : str
        ``gauss-seidel``, ``jacobi`` or ``jacobi-zero-start`` (:data:`SCHEMES`).
    """
    case: int = 1
    method: str = "Proposed"
    preset: str = "benchmark"
    h: float = 0.01
    T: float = None
    controller: dict = field(default_factory=dict)
    plant: dict = field(default_factory=dict)
    trajectory: dict = field(default_factory=dict)
    scheme: str = "gauss-seidel"

    def __post_init__(self):
        if self.case not in CASES:
            raise ValueError(f"unknown case {self.case!r}; choose 1 or 2")
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; choose one of {', '.join(METHODS)}")
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; choose one of {', '.join(PRESETS)}")
        if not (self.h > 0 and math.isfinite(self.h)):
            raise ValueError(f"communication step h = {self.h!r} must be finite and > 0")
        if self.T is not None and not (self.T > 0 and math.isfinite(self.T)):
            raise ValueError(f"end time T = {self.T!r} must be finite and > 0")
        if self.scheme not in SCHEMES:
            raise ValueError(f"unknown scheme {self.scheme!r}; choose {', '.join(SCHEMES)}")

    @property
    def end_time(self):
        return CASES[self.case].T if self.T is None else self.T

    def with_(self, **changes):
        return replace(self, **changes)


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
    """
    spec: RunSpec
    data: np.ndarray
    status: str = "ok"
    message: str = ""
    wall_time: float = 0.0
    messages: list = field(default_factory=list)

    def column(self, name):
        return self.data[:, COLUMNS.index(name)]

    def columns(self, names):
        return self.data[:, [COLUMNS.index(n) for n in names]]

    @property
    def time(self):
        return self.data[:, 0]

    def write_csv(self, path):
        """CSV with quoted headers, time first (the FMI cross-check format)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        header = ",".join(f'"{c}"' for c in COLUMNS)
        np.savetxt(path, self.data, delimiter=",", header=header, comments="", fmt="%.17g")
        return path


class CoSimulation:
    """The three FMUs of ``fmu_dir``, loaded once and reused across runs."""

    def __init__(self, fmu_dir="build"):
        fmu_dir = Path(fmu_dir)
        missing = [n for n in FMU_NAMES if not (fmu_dir / f"{n}.fmu").exists()]
        if missing:
            raise FileNotFoundError(f"FMU(s) {', '.join(missing)} not found in {fmu_dir}; "
                                    f"build them with 'make fmus'")
        self.ctl = Slave(fmu_dir / "AUVController.fmu", "controller")
        self.plant = Slave(fmu_dir / "AUVPlant.fmu", "plant")
        self.traj = Slave(fmu_dir / "ReferenceTrajectory.fmu", "trajectory")
        self._used = False
        self._meas_vr = self.plant.refs(STATE_NAMES + TRUE_NAMES)
        self._ref_vr = self.traj.refs(REF_NAMES)
        self._ctl_in_vr = self.ctl.refs(STATE_NAMES + REF_NAMES)
        self._ctl_out_vr = self.ctl.refs(CTL_NAMES)
        self._plant_in_vr = self.plant.refs(("X", "M", "N"))

    def close(self):
        for s in (self.ctl, self.plant, self.traj):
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

    def run(self, spec, progress=None):
        """Simulate ``spec``; returns a :class:`RunResult` (a diverging run is a
        result with ``status='diverged'``, not an exception). Raises
        :class:`harness.fmu.FMUError` if an FMU rejects its parameters."""
        ctl, plant, traj = self.ctl, self.plant, self.traj
        if self._used:
            for s in (ctl, plant, traj):
                s.reset()
        self._used = True
        for s in (ctl, plant, traj):
            s.messages.clear()
        p_ctl, p_plant, p_traj = self.parameters(spec)
        t0 = time.perf_counter()
        ctl.setup(0.0, p_ctl)
        plant.setup(0.0, p_plant)
        traj.setup(0.0, p_traj)
        cf, pf, tf = ctl.fmu, plant.fmu, traj.fmu
        meas, ref = pf.getReal(self._meas_vr), tf.getReal(self._ref_vr)
        cf.setReal(self._ctl_in_vr, meas[:10] + ref)
        pf.setReal(self._plant_in_vr, cf.getReal(self._ctl_out_vr)[:3])
        for s in (traj, plant, ctl):
            s.initialize()

        h = spec.h
        n = int(round(spec.end_time / h))
        jacobi = spec.scheme != "gauss-seidel"
        zero_start = spec.scheme == "jacobi-zero-start"
        rows, status, message = [], "ok", ""
        tau_prev = None
        try:
            for k in range(n):
                t = k * h
                meas, ref = pf.getReal(self._meas_vr), tf.getReal(self._ref_vr)
                err = math.dist(meas[:3], ref[:3])
                if not abs(meas[3]) < MAX_PITCH:
                    status = "diverged"
                    message = (f"pitch reached the singularity abs(theta) = pi/2 of (2) at "
                               f"t = {t:.2f} s (position error {err:.3g} m)")
                    break
                if not err < MAX_POSITION_ERROR:
                    status = "diverged"
                    message = f"position error {err:.3g} m above {MAX_POSITION_ERROR:g} m at t = {t:.2f} s"
                    break
                if jacobi:
                    tau_prev = tau_prev or cf.getReal(self._ctl_out_vr)[:3]
                    pf.setReal(self._plant_in_vr, tau_prev)
                if zero_start and k == 0:     # fmpy.ssp: every connector starts at 0
                    pf.setReal(self._plant_in_vr, [0.0] * 3)
                    cf.setReal(self._ctl_in_vr, [0.0] * len(self._ctl_in_vr))
                else:
                    cf.setReal(self._ctl_in_vr, meas[:10] + ref)
                ctl.do_step(t, h)
                out = cf.getReal(self._ctl_out_vr)
                if jacobi:
                    tau_prev = out[:3]
                else:
                    pf.setReal(self._plant_in_vr, out[:3])
                plant.do_step(t, h)
                traj.do_step(t, h)
                rows.append([t] + meas + ref + out)
                if progress is not None and k % 500 == 0:
                    progress(k, n)
        except FMUError as e:
            status, message = "diverged", f"at t = {t:.2f} s: {e}"
        data = np.array(rows, dtype=float).reshape(-1, len(COLUMNS))
        logged = [(s.name, *m) for s in (ctl, plant, traj) for m in s.messages
                  if m[0] in ("warning", "error", "fatal")]
        return RunResult(spec, data, status, message, time.perf_counter() - t0, logged)
