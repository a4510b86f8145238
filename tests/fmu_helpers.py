"""Helpers for the FMU tests: run a job in a fresh subprocess."""
import json
import subprocess
import sys
from pathlib import Path

WORKER = Path(__file__).with_name("fmu_worker.py")


def run_job(**job):
    """Run ``job`` in a fresh interpreter; return its JSON result. The worker
    must exit with status 0 (the host never crashes)."""
    proc = subprocess.run([sys.executable, str(WORKER)], input=json.dumps(job), text=True,
                          capture_output=True, timeout=300)
    assert proc.returncode == 0, f"worker exit {proc.returncode}:\n{proc.stderr[-3000:]}"
    return json.loads(proc.stdout)
