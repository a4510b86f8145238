"""Worker of tests/test_threads.py: FMUs stepped from Python threads through fmpy.

    python thread_worker.py parallel|serial  < ["path/to/A.fmu", "path/to/B.fmu", ...]

One thread per FMU path (a path may repeat). Each thread extracts its FMU into
a folder of its own (as ``fmpy.simulate_fmu`` does), creates an
``FMU2Slave``, waits at a barrier shared by all threads (parallel) and
instantiates, then takes 1000 steps of 0.01 s with the inputs
``start + a sin(0.37 (k + 1) (j + 1))`` (as tests/c_host/thread_host.c),
frees the instance and unloads the library. In serial mode the threads run
one after another. The model descriptions are read before the threads start:
fmpy's ``read_model_description`` validates with lxml's XML Schema, whose parsing
is not thread-safe (parallel runs failed now and then with ``XMLSchemaParseError``
before any FMU call); the race under test is the FMUs' instantiation. Prints a JSON list: per thread, the SHA-256 of every
output after every step. Exits non-zero on any FMI error.
"""
import hashlib
import json
import math
import shutil
import struct
import sys
import tempfile
import threading

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

STEPS = 1000


def work(path, md, index, barrier, results):
    ins = [v for v in md.modelVariables if v.causality == "input"]
    in_vr = [v.valueReference for v in ins]
    start = [float(v.start) for v in ins]
    amp = [0.01 * max(1.0, abs(x)) for x in start]
    out_vr = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    folder = extract(path, tempfile.mkdtemp(prefix="thread_worker_"))
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"t{index}")
    if barrier is not None:
        barrier.wait()
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    if in_vr:
        s.setReal(in_vr, start)
    s.exitInitializationMode()
    h = hashlib.sha256()
    pack = struct.Struct(f"{len(out_vr)}d").pack
    for k in range(STEPS):
        if in_vr:
            s.setReal(in_vr, [x + a * math.sin(0.37 * (k + 1) * (j + 1))
                              for j, (x, a) in enumerate(zip(start, amp))])
        s.doStep(k * 0.01, 0.01)
        h.update(pack(*s.getReal(out_vr)))
    s.terminate()
    s.freeInstance()             # also unloads the library
    shutil.rmtree(folder, ignore_errors=True)
    results[index] = h.hexdigest()


def main():
    mode = sys.argv[1]
    paths = json.load(sys.stdin)
    results = [None] * len(paths)
    errors = []

    def guarded(*args):
        try:
            work(*args)
        except BaseException as e:  # report, and make the process fail
            errors.append(f"{type(e).__name__}: {e}")

    mds = {p: read_model_description(p) for p in set(paths)}   # in this thread (see above)
    barrier = threading.Barrier(len(paths), timeout=60) if mode == "parallel" else None
    threads = [threading.Thread(target=guarded, args=(p, mds[p], i, barrier, results))
               for i, p in enumerate(paths)]
    for t in threads:
        t.start()
        if barrier is None:
            t.join()
    for t in threads:
        t.join()
    if errors or None in results:
        print("\n".join(errors) or "a thread did not finish", file=sys.stderr)
        return 1
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
