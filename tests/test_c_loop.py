"""The whole closed loop (trajectory -> controller -> plant) in a plain C host, and
with the navigation sensors (trajectory -> sensors -> controller -> plant).

``tests/c_host/loop_host.c`` is compiled against fmpy's FMI 2 headers and run
without ``LD_PRELOAD`` and without PYTHONPATH: each FMU's FMI layer loads
libpython itself. It drives the three FMUs for 10 s of a paper case with
Gauss-Seidel stepping and must exit 0, print every step and equal
:class:`harness.cosim.master.CoSimulation` (``gauss-seidel``) to 1e-12. Value
references, GUIDs and the parameter values come from the model descriptions
and from the harness (:meth:`CoSimulation.parameters`). With sensors the host steps
sensors, controller, plant, trajectory: at t_k the sensors read the plant's state at
t_k and the controller their measurement of t_k, as the harness's master.
"""
import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description

from harness.cosim.master import (CTL_NAMES, MEASURED_NAMES, PLANT_NAMES, REF_NAMES, CoSimulation,
                                  RunSpec)
from harness.cases import STATE_NAMES
from harness.cosim.osp import APPLIED_CONNECTIONS, CONNECTIONS, LOOP, SENSOR_CONNECTIONS, SENSORS

HERE = Path(__file__).resolve().parent
C_SOURCE = HERE / "c_host" / "loop_host.c"
FMI_HEADERS = os.path.join(os.path.dirname(fmpy.__file__), "c-code")
TOL = 1e-12
T = 10.0
#: Stepping order of the C host: the controller reads the plant and the trajectory at t_k.
ORDER = ("controller", "plant", "trajectory")
#: ... with the sensors, which read the plant at t_k before the controller reads them.
SENSED_ORDER = ("sensors",) + ORDER
RECORD = {"controller": CTL_NAMES, "plant": PLANT_NAMES, "trajectory": REF_NAMES,
          "sensors": MEASURED_NAMES}


@pytest.fixture(scope="module")
def loop_exe(tmp_path_factory):
    gcc = shutil.which("gcc")
    assert gcc, "gcc not found on PATH: the C host cannot be compiled"
    exe = tmp_path_factory.mktemp("c_loop") / "loop_host"
    cmd = [gcc, "-std=c99", "-D_DEFAULT_SOURCE", "-O1", "-Wall", "-Wextra", "-Werror",
           "-I", FMI_HEADERS, str(C_SOURCE), "-o", str(exe), "-ldl"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, f"compiling {C_SOURCE.name} failed:\n{r.stderr}"
    return exe


@pytest.fixture(scope="module")
def unzipped(fmus, tmp_path_factory):
    out = {}
    for inst, model in {**LOOP, **SENSORS}.items():
        d = tmp_path_factory.mktemp(model)
        with zipfile.ZipFile(fmus[model]) as z:
            z.extractall(d)
        out[inst] = (d, read_model_description(str(fmus[model])))
    return out


def config(unzipped, spec, params, order=ORDER):
    number = {inst: i for i, inst in enumerate(order)}
    vr = {inst: {v.name: v for v in md.modelVariables} for inst, (_, md) in unzipped.items()}
    lines = []
    for inst in order:
        d, md = unzipped[inst]
        lib = d / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
        lines.append(f"fmu {lib} {md.guid} {(d / 'resources').resolve().as_uri()} {inst}")
    lines += [f"steps {int(round(spec.end_time / spec.h))}", f"step {spec.h!r}"]
    for inst, values in params.items():
        for name, value in values.items():
            v = vr[inst][name]
            kind = "real" if v.type == "Real" else "integer"
            lines.append(f"{kind} {number[inst]} {v.valueReference} "
                         f"{float(value)!r}" if kind == "real" else
                         f"{kind} {number[inst]} {v.valueReference} {int(value)}")
    applied = all(inp in vr[b] and vr[b][inp].causality == "input"
                  for _, _, b, inp in APPLIED_CONNECTIONS)    # as the harness connects them
    connections = CONNECTIONS
    if "sensors" in order:      # plant -> sensors -> controller, as the harness connects them
        connections = tuple(("plant", n, "sensors", n) if (a, b) == ("plant", "controller") else
                            (a, n, b, m) for a, n, b, m in CONNECTIONS) + SENSOR_CONNECTIONS
    for a, out, b, inp in connections + (APPLIED_CONNECTIONS if applied else ()):
        lines.append(f"connect {number[a]} {vr[a][out].valueReference} "
                     f"{number[b]} {vr[b][inp].valueReference}")
    for inst in order:
        lines.append(f"record {number[inst]} {len(RECORD[inst])} "
                     + " ".join(str(vr[inst][n].valueReference) for n in RECORD[inst]))
    return "\n".join(lines) + "\n"


def clean_env():
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "LD_PRELOAD")}


@pytest.mark.parametrize("case,method,plant", [
    (1, "Proposed", {}), (2, "NTSMC", {}),
    (1, "Proposed", {"X_max": 500.0, "M_max": 100.0, "N_max": 100.0, "T_thruster": 0.2})])
def test_c_loop_equals_gauss_seidel_master(loop_exe, unzipped, fmus, tmp_path, case, method, plant):
    spec = RunSpec(case=case, method=method, T=T, plant=plant)
    with CoSimulation(Path(fmus["AUVPlant"]).parent) as sim:
        p_ctl, p_plant, p_traj = sim.parameters(spec)
        ref = sim.run(spec)
    assert ref.status == "ok"
    cfg = tmp_path / "loop.cfg"
    cfg.write_text(config(unzipped, spec, {"controller": p_ctl, "plant": p_plant,
                                           "trajectory": p_traj}))
    r = subprocess.run([str(loop_exe), str(cfg)], capture_output=True, text=True, timeout=120,
                       cwd=tmp_path, env=clean_env())
    assert r.returncode == 0, f"loop_host exit {r.returncode}:\n{r.stderr[-3000:]}"
    assert "error" not in r.stderr.lower(), r.stderr[-3000:]
    lines = r.stdout.splitlines()
    assert lines[-1] == "done" and lines[0].startswith("init ")
    n = int(round(T / spec.h))
    steps = [ln.split() for ln in lines[1:-1]]
    assert len(steps) == n and all(s[0] == "step" and int(s[1]) == k for k, s in enumerate(steps))
    init = np.array(lines[0].split()[1:], dtype=float)
    body = np.array([s[2:] for s in steps], dtype=float)
    t, body = body[:, 0], body[:, 1:]
    n_ctl, n_plant = len(CTL_NAMES), len(PLANT_NAMES)
    ctl = body[:, :n_ctl]
    plant = np.vstack([init[n_ctl:n_ctl + n_plant], body[:-1, n_ctl:n_ctl + n_plant]])
    traj = np.vstack([init[n_ctl + n_plant:], body[:-1, n_ctl + n_plant:]])
    assert np.max(np.abs(t - ref.time)) == 0.0
    for name, got, want in (("controller", ctl, ref.columns(CTL_NAMES)),
                            ("plant", plant, ref.columns(PLANT_NAMES)),
                            ("trajectory", traj, ref.columns(REF_NAMES))):
        diff = np.max(np.abs(got - want))
        print(f"case {case} {method} {name}: max |C loop - master| = {diff:.3g}")
        assert diff <= TOL, f"{name}: C loop differs from the Gauss-Seidel master by {diff:.3g}"
    # the loop really closed: the vehicle moved from x0 under the controller's command
    assert np.max(np.abs(plant[-1, :3] - plant[0, :3])) > 1.0 and np.any(ctl[:, 0] != 0.0)


@pytest.mark.parametrize("sensors", [{}, {"sigma_position": 0.3, "sigma_attitude": 0.01,
                                          "sigma_velocity": 0.02, "sigma_rate": 0.003,
                                          "delay": 0.05, "seed": 9}])
def test_c_loop_with_sensors_equals_gauss_seidel_master(loop_exe, unzipped, fmus, tmp_path,
                                                        sensors):
    """The C host stepping sensors, controller, plant, trajectory equals the harness's
    Gauss-Seidel master with the same sensors: the same measurement (noise of the same
    seed and step, the same delay) and the same loop; zero sensors: the loop without."""
    spec = RunSpec(case=1, method="Proposed", T=T, sensors=sensors)
    with CoSimulation(Path(fmus["AUVPlant"]).parent) as sim:
        p_ctl, p_plant, p_traj = sim.parameters(spec)
        ref = sim.run(spec)
        bare = sim.run(spec.with_(sensors=None))
    assert ref.status == "ok"
    cfg = tmp_path / "loop.cfg"
    cfg.write_text(config(unzipped, spec, {"controller": p_ctl, "plant": p_plant,
                                           "trajectory": p_traj, "sensors": sensors},
                          SENSED_ORDER))
    r = subprocess.run([str(loop_exe), str(cfg)], capture_output=True, text=True, timeout=120,
                       cwd=tmp_path, env=clean_env())
    assert r.returncode == 0, f"loop_host exit {r.returncode}:\n{r.stderr[-3000:]}"
    lines = r.stdout.splitlines()
    assert lines[-1] == "done" and lines[0].startswith("init ")
    body = np.array([ln.split()[2:] for ln in lines[1:-1]], dtype=float)[:, 1:]
    n_s, n_ctl, n_plant = len(MEASURED_NAMES), len(CTL_NAMES), len(PLANT_NAMES)
    meas, ctl = body[:, :n_s], body[:, n_s:n_s + n_ctl]
    plant = body[:-1, n_s + n_ctl:n_s + n_ctl + n_plant]
    assert np.array_equal(meas, ref.columns(MEASURED_NAMES))
    assert np.max(np.abs(ctl - ref.columns(CTL_NAMES))) <= TOL
    assert np.max(np.abs(plant - ref.columns(PLANT_NAMES)[1:])) <= TOL
    if not sensors:
        assert np.array_equal(ref.data[:, :bare.data.shape[1]], bare.data)
    else:
        assert np.max(np.abs(meas - ref.columns(STATE_NAMES))) > 0.1     # noisy, delayed
