"""Instructions per call (valgrind/cachegrind), independent of the machine's load.

    .venv/bin/python benchmarks/perf_icount.py

Runs each workload with N and 2N calls under ``valgrind --tool=cachegrind
--cache-sim=no`` and reports (I refs(2N) - I refs(N)) / N.
"""
import os
import re
import subprocess
import sys

WORK = r'''
import sys
sys.path.insert(0, {here!r})
import perf_bench as pb
from auvctl.controller import Controller
from auvctl.params import ControllerParams
from auvplant.plant import Plant
from auvplant.interface import CASE_INITIAL_STATES
n = int(sys.argv[1]); what = sys.argv[2]
seq = pb.record(1, 2 * {n})[:n]
if what.startswith("plant"):
    case = int(what[-1])
    plant = Plant(x0=CASE_INITIAL_STATES[1], scenario=case)
    z = [0.0] * 5
    for _, _, tau in seq:
        plant.step(tau[0], tau[1], tau[2], 0.05, z)
        plant.disturbance()
else:
    kw = dict(BSMC=dict(method=1), BDSC_ESO=dict(method=2), NTSMC=dict(method=3),
              Proposed_implicit=dict(method=4), Proposed_explicit=dict(method=4, sto_discretization=1))[what]
    ctl = Controller(ControllerParams(**kw))
    for meas, ref, _ in seq:
        ctl.step(meas, ref, 0.05)
'''


def irefs(script, n, what):
    r = subprocess.run(["valgrind", "--tool=cachegrind", "--cache-sim=no",
                        "--cachegrind-out-file=/dev/null", sys.executable, "-c", script,
                        str(n), what], capture_output=True, text=True, check=True)
    return int(re.search(r"I\s+refs:\s+([\d,]+)", r.stderr).group(1).replace(",", ""))


def main():
    n = 400
    script = WORK.format(here=os.path.dirname(os.path.abspath(__file__)), n=2 * n)
    for what in ("BSMC", "BDSC_ESO", "NTSMC", "Proposed_implicit", "Proposed_explicit",
                 "plant1", "plant2"):
        a, b = irefs(script, n, what), irefs(script, 2 * n, what)
        print(f"{what:18s} {(b - a) / n:10.0f} instructions/call")


if __name__ == "__main__":
    main()
