"""The plain C test host (``tests/c_host/fmu_host.c``, as in test_c_host.py)
driving AUVController.fmu under valgrind's memcheck, without LD_PRELOAD:
instantiate (the FMU's layer loads libpython and starts CPython itself),
initialise, 10 steps, terminate, free, dlclose, exit.

``PYTHONMALLOC=malloc`` makes CPython use the system allocator, which
valgrind tracks (pymalloc's arenas give false "uninitialised value" reports).
No suppression file is needed: the run must end with "ERROR SUMMARY: 0
errors" (valgrind's exit code 99 would mean errors) and no invalid read or
write. Skipped only when valgrind is not installed.
"""
import os
import re
import shutil
import subprocess
import zipfile

import pytest
from fmpy import read_model_description

from test_c_host import C_SOURCE, FMI_HEADERS, clean_env, parse_c_output, sequence

N_STEPS = 10
TIMEOUT = 900        # valgrind runs CPython ~30x slower; the machine is shared

pytestmark = pytest.mark.skipif(shutil.which("valgrind") is None,
                                reason="valgrind is not installed (apt-get install valgrind)")


def test_c_host_under_valgrind(fmus, tmp_path):
    gcc = shutil.which("gcc")
    assert gcc, "gcc not found: the C host cannot be compiled"
    exe = tmp_path / "fmu_host"
    r = subprocess.run([gcc, "-std=c99", "-D_DEFAULT_SOURCE", "-O1", "-g", "-Wall", "-Werror",
                        "-I", FMI_HEADERS, str(C_SOURCE), "-o", str(exe), "-ldl"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    fmu_dir = tmp_path / "fmu"
    with zipfile.ZipFile(fmus["AUVController"]) as z:
        z.extractall(fmu_dir)
    md = read_model_description(str(fmus["AUVController"]))
    ins = sorted((v for v in md.modelVariables if v.causality == "input"),
                 key=lambda v: v.valueReference)
    outs = sorted((v for v in md.modelVariables if v.causality == "output"),
                  key=lambda v: v.valueReference)
    init_u, steps = sequence([v.name for v in ins])
    steps = steps[:N_STEPS]
    cfg = tmp_path / "host.cfg"
    cfg.write_text("\n".join([
        "instance valgrind", "logging_on 1", "start_time 0.0", f"steps {len(steps)}",
        "inputs %d %s" % (len(ins), " ".join(str(v.valueReference) for v in ins)),
        "outputs %d %s" % (len(outs), " ".join(str(v.valueReference) for v in outs))]) + "\n")
    inp = tmp_path / "inputs.txt"
    inp.write_text("\n".join([" ".join(repr(float(x)) for x in init_u)]
                             + [" ".join(repr(float(x)) for x in (t, h, *u))
                                for t, h, u in steps]) + "\n")
    lib = fmu_dir / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    cmd = ["valgrind", "--error-exitcode=99", "--track-origins=no", str(exe), str(lib), md.guid,
           (fmu_dir / "resources").resolve().as_uri(), str(cfg), str(inp)]
    env = clean_env(PYTHONMALLOC="malloc")
    assert "LD_PRELOAD" not in env
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT, env=env,
                       cwd=tmp_path)
    summary = re.findall(r"ERROR SUMMARY: (\d+) errors", r.stderr)
    print(f"valgrind: exit {r.returncode}, "
          + (summary[-1] + " errors" if summary else "no summary")
          + f"; {r.stderr.count('Invalid read')} invalid reads, "
          f"{r.stderr.count('Invalid write')} invalid writes")
    assert "Invalid read" not in r.stderr and "Invalid write" not in r.stderr, r.stderr[-6000:]
    assert summary and summary[-1] == "0", r.stderr[-6000:]
    assert r.returncode == 0, f"exit {r.returncode}\n{r.stderr[-6000:]}"
    init, ys = parse_c_output(r.stdout, len(outs))
    assert len(ys) == N_STEPS
