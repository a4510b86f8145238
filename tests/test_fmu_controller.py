"""AUVController.fmu, loaded from the built file in fresh subprocesses."""
import math
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from auvctl.controller import Controller
from auvctl.params import INPUT_NAMES, OUTPUT_NAMES, PARAMETERS, ControllerParams
from auvplant.trajectories import helix_46, spiral_44
from fmu_helpers import run_job

N_STEPS = 300


def input_sequence(seed, n=N_STEPS):
    """Random but plausible inputs: a pose wandering around the reference."""
    rng = np.random.default_rng(seed)
    traj = spiral_44 if seed % 2 else helix_46
    t0 = rng.uniform(0, 100)
    pose = np.array([0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0]) + rng.normal(0, [3, 3, 1, .2, 1, .3, .1, .1, .1, .1])
    seq = []
    for k in range(n):
        pose += rng.normal(0, [.02, .02, .01, .005, .01, .01, .005, .005, .01, .01])
        ref = traj(t0 + 0.01 * k)
        meas = pose.copy()
        meas[:3] += ref[:3]
        seq.append([float(a) for a in meas] + list(ref))
    return seq


def library_outputs(params, seq, h=0.01):
    ctl = Controller(ControllerParams(**params))
    init = list(ctl.evaluate(seq[0][:10], seq[0][10:]))
    return init, [list(ctl.step(u[:10], u[10:], h)) for u in seq]


def test_validate_fmu_has_no_findings(fmus):
    assert validate_fmu(str(fmus["AUVController"])) == []


def test_units_selectors_and_structure_in_xml(fmus):
    with zipfile.ZipFile(fmus["AUVController"]) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
        names = set(z.namelist())
    assert {"documentation/index.html", "model.png", "documentation/licenses/LICENSE.txt",
            "binaries/linux64/AUVController.so", "resources/python/__init__.py"} <= names
    cs = root.find("CoSimulation").attrib
    assert cs["needsExecutionTool"] == "false" and cs["canGetAndSetFMUstate"] == "true"
    assert cs["canSerializeFMUstate"] == "true"
    units = {u.get("name"): u for u in root.iter("Unit")}
    assert units["rad"].find("DisplayUnit").get("name") == "deg"
    assert {"m", "m/s", "rad/s", "N", "N.m", "kg", "s"} <= set(units)
    # selectors are FMI Integer with bounds and named values, never Enumerations (SPEC 6)
    assert root.find("TypeDefinitions") is None and not list(root.iter("Enumeration"))
    sv = {v.get("name"): v for v in root.iter("ScalarVariable")}
    method = sv["method"].find("Integer")
    assert (method.get("start"), method.get("min"), method.get("max")) == ("4", "1", "4")
    assert "1 = BSMC, 2 = BDSC_ESO, 3 = NTSMC, 4 = Proposed" in sv["method"].get("description")
    sto = sv["sto_discretization"].find("Integer")
    assert (sto.get("start"), sto.get("min"), sto.get("max")) == ("2", "1", "2")
    assert sv["method"].get("variability") == "fixed" and sv["m1"].get("variability") == "fixed"
    assert sv["Proposed_k1_u"].get("variability") == "tunable"
    assert sv["psi"].find("Real").get("unit") == "rad" and sv["X"].find("Real").get("unit") == "N"
    assert sv["M"].find("Real").get("unit") == "N.m" and sv["q_d"].find("Real").get("unit") == "rad/s"
    # counts: the interface of SPEC section 6
    causality = [v.get("causality") for v in sv.values()]
    assert (causality.count("input"), causality.count("output"), causality.count("parameter")) == \
        (22, 20, len(PARAMETERS))
    # outputs change only in doStep: no direct feedthrough at communication points
    outs = root.find("ModelStructure/Outputs")
    assert all(u.get("dependencies") == "" for u in outs)
    init = {int(u.get("index")): u.get("dependencies").split()
            for u in root.find("ModelStructure/InitialUnknowns")}
    index = {v.get("name"): str(i + 1) for i, v in enumerate(root.iter("ScalarVariable"))}
    assert index["zdd_r"] in init[int(index["q_d"])]       # theta_r' needs the acceleration
    assert index["zdd_r"] not in init[int(index["u_d"])]   # u_d of (7) does not
    assert init[int(index["tau_du_hat"])] == []             # D_0 = 0


@pytest.mark.parametrize("params", [
    {"method": 1}, {"method": 2}, {"method": 3}, {"method": 4},
    {"method": 4, "sto_discretization": 1},
    {"method": 4, "yaw_reference_term": 2, "X_max": 300.0, "o": 0.5},
], ids=["BSMC", "BDSC_ESO", "NTSMC", "Proposed", "Proposed-explicit", "Proposed-options"])
def test_fmu_matches_library(fmus, params):
    """200 random input sequences of 20 steps (reset between them) and one of
    300 steps: FMU outputs equal the library's to 1e-12 (relative, floor 1)."""
    seed = sum(map(ord, str(params)))
    sequences = [input_sequence(seed * 1000 + i, 20) for i in range(200)] + [input_sequence(seed)]
    res = run_job(op="multi", fmu=str(fmus["AUVController"]), params=params,
                  inputs=list(INPUT_NAMES), sequences=sequences, h=0.01)
    # the FMU ran the code it carries, imported under its build's own package name
    assert set(res["origin"]) == {"auvctl", "auvmodel", "fmislave"}   # no plant code
    for pkg, origin in res["origin"].items():
        assert origin is not None and Path(origin).is_relative_to(res["unzip"]), (pkg, origin)
    assert not any(res["top_level_imported"].values()), res["top_level_imported"]
    worst = 0.0
    for seq, run in zip(sequences, res["runs"]):
        assert run["status"] == ["ok"] * len(seq)
        init, lib = library_outputs(params, seq)
        got = np.array([run["init_outputs"]] + run["outputs"])
        want = np.array([init] + lib)
        assert got.shape == (len(seq) + 1, len(OUTPUT_NAMES))
        worst = max(worst, float(np.max(np.abs(got - want) / np.maximum(1.0, np.abs(want)))))
    assert worst <= 1e-12, f"max relative deviation {worst:g}"


@pytest.mark.parametrize("method", [2, 4])
def test_state_save_restore_and_reset(fmus, method):
    seq = input_sequence(11, 120)
    res = run_job(op="state", fmu=str(fmus["AUVController"]), params={"method": method},
                  inputs=list(INPUT_NAMES), steps=seq, h=0.01, k=50)
    assert res["rerun"] == res["full"]                    # fmi2Reset then rerun: identical
    assert res["restored"] == res["full"][50:]            # get/set state: bit for bit
    assert res["deserialized"] == res["full"][50:]        # serialise into a new instance
    assert res["state_bytes"] > 100


@pytest.mark.parametrize("bad_index,value", [(8, math.nan), (13, math.inf), (0, -math.inf)])
def test_non_finite_input_gives_discard_and_keeps_outputs(fmus, bad_index, value):
    seq = input_sequence(3, 30)
    seq[10] = list(seq[10])
    seq[10][bad_index] = value
    res = run_job(op="run", fmu=str(fmus["AUVController"]), params={"method": 4},
                  inputs=list(INPUT_NAMES), steps=seq, h=0.01)
    status = res["status"]
    assert status[:10] == ["ok"] * 10 and status[11:] == ["ok"] * 19
    assert "discard" in status[10]
    name = INPUT_NAMES[bad_index]
    errors = [m for s, _, m in res["messages"] if s == "error"]
    assert any(f"input {name} = {value!r}" in m for m in errors), errors
    assert res["outputs"][10] == res["outputs"][9]        # last valid outputs kept
    # the rejected step left no trace: later steps equal a run without it
    _, lib = library_outputs({"method": 4}, seq[:10] + seq[11:])
    np.testing.assert_allclose(res["outputs"][11:], lib[10:], rtol=0, atol=1e-12)


@pytest.mark.parametrize("params,fragment", [
    ({"Proposed_p": 1.2}, "Proposed_p = 1.2 must lie in the open interval (0, 1)"),
    ({"NTSMC_q": 0.0}, "NTSMC_q = 0.0 must lie in the open interval (0, 1)"),
    ({"BDSC_ESO_lambda2_q": -12.0}, "BDSC_ESO_lambda2_q = -12.0 must be > 0"),
    ({"T_q": 0.0}, "T_q = 0.0 must be > 0"),
    ({"m5": 0.0}, "m5 = 0.0 must be > 0"),
    ({"method": 9}, "method = 9 is not one of 1=BSMC"),
    ({"sto_discretization": 3}, "sto_discretization = 3 is not one of 1=explicit, 2=implicit"),
])
def test_invalid_parameter_fails_initialization_with_message(fmus, params, fragment):
    res = run_job(op="run", fmu=str(fmus["AUVController"]), params=params,
                  inputs=list(INPUT_NAMES), steps=input_sequence(1, 3), h=0.01)
    assert res["init_error"] is not None and "fmi2ExitInitializationMode" in res["init_error"]
    log = " ".join(m for _, _, m in res["messages"])
    assert fragment in log, log


def test_levant_violation_is_a_warning(fmus):
    res = run_job(op="run", fmu=str(fmus["AUVController"]),
                  params={"Proposed_lambda2_r": 0.05, "delta_bar": 0.1},
                  inputs=list(INPUT_NAMES), steps=input_sequence(2, 3), h=0.01)
    assert res["init_error"] is None and res["status"] == ["ok"] * 3
    warnings = [m for s, _, m in res["messages"] if s == "warning"]
    assert any("Proposed_lambda2_r = 0.05" in m and "(24)" in m for m in warnings), res["messages"]


def test_fixed_parameter_cannot_change_after_initialization(fmus):
    res = run_job(op="run", fmu=str(fmus["AUVController"]), params={"method": 3},
                  inputs=list(INPUT_NAMES), steps=input_sequence(2, 3), h=0.01,
                  set_after_init={"method": 1, "NTSMC_k1_u": 25.0})
    assert res["after_set"] == [3, 25.0]       # fixed kept, tunable taken
    assert "status 3" in res["set_status"]["method"] and res["set_status"]["NTSMC_k1_u"] == "ok"
    assert any("is a fixed parameter" in m for s, _, m in res["messages"] if s == "error")


def test_a_foreign_copy_of_a_bundled_package_is_never_run(fmus, tmp_path):
    """In one interpreter, a different auvmodel imported first (a source tree, an
    older build) neither blocks the FMU nor gets run by it."""
    import shutil
    src = Path(__file__).resolve().parents[1] / "fmu_src" / "model" / "auvmodel"
    other = tmp_path / "other"
    shutil.copytree(src, other / "auvmodel")
    with open(other / "auvmodel" / "vehicle.py", "a") as f:
        f.write("\nFOREIGN = 'a different build'\n")
    res = run_job(op="instantiate", fmu=str(fmus["AUVController"]), preimport=str(other),
                  steps=[[0.0] * 19], inputs=list(INPUT_NAMES), params={})
    assert res["ok"] is True, res
    assert res["foreign"].startswith(str(other)) and res["foreign_marker"] == "a different build"
    assert Path(res["origin"]["auvmodel"]).is_relative_to(res["unzip"]), res


def test_tunable_gain_changes_take_effect_and_bad_values_are_rejected(fmus):
    seq = input_sequence(4, 60)
    set_at = {"20": {"Proposed_k1_q": 8.0, "T_r": 0.2}, "40": {"k_x": math.nan}}
    res = run_job(op="run", fmu=str(fmus["AUVController"]), params={"method": 4},
                  inputs=list(INPUT_NAMES), steps=seq, h=0.01, set_at=set_at)
    # library reference: the same change at step 20; step 40 onwards is rejected
    ctl = Controller(ControllerParams(method=4))
    want = []
    for k, u in enumerate(seq[:40]):
        if k == 20:
            ctl.params.Proposed_k1_q, ctl.params.T_r = 8.0, 0.2
            ctl.configure()
        want.append(list(ctl.step(u[:10], u[10:], 0.01)))
    np.testing.assert_allclose(res["outputs"][:40], want, rtol=0, atol=1e-12)
    assert res["status"][:40] == ["ok"] * 40
    assert all("discard" in st for st in res["status"][40:])          # until k_x is valid again
    assert all(out == res["outputs"][39] for out in res["outputs"][40:])
    assert any("k_x = nan is not a finite number" in m for s, _, m in res["messages"] if s == "error")


def test_wrong_fmi_type_is_refused(fmus):
    """fmi2SetReal on an Integer selector, fmi2SetInteger on a Real, a value
    reference that does not exist: fmi2Error with a log line, nothing changed."""
    code = r"""
import json, sys
sys.path.insert(0, sys.argv[2])
from harness.cosim.fmu import Slave
from fmpy.fmi2 import fmi2Real, fmi2Integer, fmi2ValueReference
s = Slave(sys.argv[1])
s.setup(0.0)
f = s.fmu
def call(fn, vr, value, ctype):
    return fn(f.component, (fmi2ValueReference * 1)(vr), 1, (ctype * 1)(value))
st = [call(f.dll.fmi2SetReal, s.vr['method'], 3.9, fmi2Real),
      call(f.dll.fmi2SetInteger, s.vr['k_x'], 2, fmi2Integer),
      call(f.dll.fmi2SetInteger, s.vr['x'], 1, fmi2Integer),
      call(f.dll.fmi2SetReal, 0xFFFFFFFF, 123.5, fmi2Real),
      call(f.dll.fmi2SetReal, s.vr['X'], 1.0, fmi2Real)]
print(json.dumps({'status': st, 'method': s.get(['method'])[0], 'k_x': s.get(['k_x'])[0],
                  'x': s.get(['x'])[0], 'zdd_r': s.get(['zdd_r'])[0],
                  'errors': [m for st, _, m in s.messages if st == 'error']}))
"""
    import subprocess, sys, json
    root = Path(__file__).resolve().parents[1]
    p = subprocess.run([sys.executable, "-c", code, str(fmus["AUVController"]), str(root)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert r["status"] == [3, 3, 3, 3, 3]
    assert (r["method"], r["k_x"], r["x"], r["zdd_r"]) == (4, 0.6, 0.0, 0.0)
    errors = " | ".join(r["errors"])
    assert "is an Integer, not Real" in errors and "is a Real, not Integer" in errors
    assert "value reference 4294967295 does not exist" in errors
    assert "is an output and cannot be set" in errors
