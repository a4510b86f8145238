"""Worker of tests/test_python_versions.py: the closed loop of the three FMUs
through fmpy alone (no numpy, no project code), runnable by any CPython with
fmpy installed; the FMUs may be FMI 2.0 or FMI 3.0 (``fmpy.fmi3.FMU3Slave``, the
same calls in FMI 3.0 terms).

    python fmpy_loop.py < {"fmus": {...}, "params": {...}, "steps": N, "h": h}

``fmus`` and ``params`` are keyed ``controller``, ``plant``, ``trajectory``;
``params`` holds ``{"real": {name: value}, "integer": {name: value}}`` per FMU.
The loop is the harness's Gauss-Seidel scheme (harness/cosim/master.py): in
initialization mode the controller gets the plant's state and the reference,
the plant the controller's initial command; then per step ``t_k = k h``:
controller inputs from plant and trajectory outputs at ``t_k``, controller
step, its ``X, M, N`` to the plant, plant step, trajectory step. Prints a
JSON object: ``rows`` (per step: the plant outputs and reference at ``t_k``
and the controller outputs of its step from ``t_k``, as floats, which JSON
keeps exactly), ``python`` (the version).
"""
import json
import shutil
import sys
import tempfile

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

STATE = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")
TRUE = ("tau_du", "tau_dv", "tau_dw", "tau_dq", "tau_dr")
APPLIED = ("X_applied", "M_applied", "N_applied")     # plant outputs -> controller inputs
REF = ("x_r", "y_r", "z_r", "xd_r", "yd_r", "zd_r", "xdd_r", "ydd_r", "zdd_r")
CTL = ("X", "M", "N", "tau_du_hat", "tau_dq_hat", "tau_dr_hat", "u_d", "q_d", "r_d",
       "u_df", "q_df", "r_df", "x_e", "y_e", "z_e", "theta_e", "psi_e", "s_u", "s_q", "s_r")


class Instance:
    def __init__(self, path, name):
        self.md = read_model_description(path)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.dir = extract(path, tempfile.mkdtemp(prefix="fmpy_loop_"))
        self.fmi3 = self.md.fmiVersion.startswith("3")
        # older fmpy (0.3.21, the last for CPython 3.9) reads the instantiation token into guid
        token = getattr(self.md, "instantiationToken", None) or self.md.guid
        cls, guid = ((FMU3Slave, token) if self.fmi3 else
                     (FMU2Slave, self.md.guid))
        self.fmu = cls(guid=guid, unzipDirectory=self.dir,
                       modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        f = self.fmu
        self.get_real, self.set_real, self.set_int = (
            (f.getFloat64, f.setFloat64, f.setInt32) if self.fmi3 else
            (f.getReal, f.setReal, f.setInteger))

    def refs(self, names):
        return [self.vr[n] for n in names]

    def setup(self, params):
        if self.fmi3:
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        if params.get("real"):
            self.set_real(self.refs(params["real"]), list(params["real"].values()))
        if params.get("integer"):
            self.set_int(self.refs(params["integer"]), list(params["integer"].values()))

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def main():
    job = json.load(sys.stdin)
    n, h = job["steps"], job["h"]
    ctl = Instance(job["fmus"]["controller"], "controller")
    plant = Instance(job["fmus"]["plant"], "plant")
    traj = Instance(job["fmus"]["trajectory"], "trajectory")
    applied = [n for n in APPLIED if n in plant.vr]
    meas_vr, ref_vr = plant.refs(STATE + TRUE + tuple(applied)), traj.refs(REF)
    cin_vr, cout_vr, tau_vr = ctl.refs(STATE + REF), ctl.refs(CTL), plant.refs(("X", "M", "N"))
    # the applied force plant -> controller when both have it (as the harness connects it)
    capp_vr = ctl.refs(APPLIED) if len(applied) == 3 and all(n in ctl.vr for n in APPLIED) else []
    n0 = len(STATE + TRUE)
    for inst, key in ((ctl, "controller"), (plant, "plant"), (traj, "trajectory")):
        inst.setup(job["params"][key])
    meas, ref = plant.get_real(meas_vr), traj.get_real(ref_vr)
    ctl.set_real(cin_vr, meas[:10] + ref)
    plant.set_real(tau_vr, ctl.get_real(cout_vr)[:3])
    if capp_vr:
        ctl.set_real(capp_vr, plant.get_real(meas_vr)[n0:])
    for inst in (traj, plant, ctl):
        inst.fmu.exitInitializationMode()
    rows = []
    for k in range(n):
        t = k * h
        meas, ref = plant.get_real(meas_vr), traj.get_real(ref_vr)
        ctl.set_real(cin_vr, meas[:10] + ref)
        if capp_vr:
            ctl.set_real(capp_vr, meas[n0:])
        ctl.fmu.doStep(t, h)
        out = ctl.get_real(cout_vr)
        plant.set_real(tau_vr, out[:3])
        plant.fmu.doStep(t, h)
        traj.fmu.doStep(t, h)
        rows.append([t] + list(meas) + list(ref) + list(out))
    for inst in (ctl, plant, traj):
        inst.close()
    print(json.dumps({"python": sys.version.split()[0], "rows": rows}))


if __name__ == "__main__":
    main()
