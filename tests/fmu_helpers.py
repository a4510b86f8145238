"""Helpers for the FMU tests: run a job in a fresh subprocess; read ecos's CSV."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

WORKER = Path(__file__).with_name("fmu_worker.py")


def run_job(**job):
    """Run ``job`` in a fresh interpreter; return its JSON result. The worker
    must exit with status 0 (the host never crashes)."""
    proc = subprocess.run([sys.executable, str(WORKER)], input=json.dumps(job), text=True,
                          capture_output=True, timeout=300)
    assert proc.returncode == 0, f"worker exit {proc.returncode}:\n{proc.stderr[-3000:]}"
    return json.loads(proc.stdout)


def read_ecos_csv(path):
    """ecos's CSV: the header and the numeric columns (the String parameter ``waypoints``,
    the last column, is written unquoted by ecos, its commas splitting it, or quoted by
    ``python -m harness.cosim.ssp``: left out)."""
    with open(path) as f:
        header = [h.strip() for h in f.readline().split(",")]
        n = sum(1 for h in header if not h.endswith("[STR]"))
        assert all(h.endswith("[STR]") for h in header[n:]), "String columns not last"
        rows = [[float(x) for x in line.split(",", n)[:n]] for line in f if line.strip()]
    return header[:n], np.array(rows)
