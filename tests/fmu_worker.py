"""Runs FMU jobs in a fresh Python process (so the FMU runs the code it
carries, not cached source modules). Reads a JSON job on stdin, writes a JSON
result on stdout. Used by the FMU tests; never imports auvctl or auvplant
before the FMU does.

Job keys: fmu (path), op ("run" or "state"), params ({name: value}),
inputs (list of names), steps (list of input-value lists), h, t0.

A step the FMU rejects (fmi2Discard) leaves the instance in StepFailed, as
FMI 2.0 prescribes; like a master that retries, the worker saves the FMU
state before every step (into the same state object) and restores it after
a discard, then retries the same communication point with the next inputs.
"""
import ctypes
import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from harness.cosim.fmu import FMUError, Slave  # noqa: E402  (imports fmpy only)


def outputs_of(s):
    return [v.name for v in s.md.modelVariables if v.causality == "output"]


def bundled_origins(packages=("auvctl", "auvmodel", "auvplant", "fmislave")):
    """Where the FMU's packages were imported from: the modules named
    ``_auvfmu_<build>.<package>``; and whether a top-level package of that
    name was imported at all."""
    out = {}
    for name, mod in list(sys.modules.items()):
        head, _, tail = name.partition(".")
        if head.startswith("_auvfmu_") and tail in packages:
            out[tail] = getattr(mod, "__file__", None)
    top = {p: p in sys.modules for p in packages}
    return out, top


def start(job):
    if job.get("preimport"):            # simulate a foreign copy imported first
        sys.path.insert(0, job["preimport"])
        __import__("auvmodel.vehicle")
        sys.path.pop(0)
    s = Slave(job["fmu"])
    s.setup(job.get("t0", 0.0), job.get("params"))
    if job["steps"]:
        s.set(dict(zip(job["inputs"], job["steps"][0])))
    result = {"init_error": None}
    try:
        result["init_outputs"] = s.get(outputs_of(s))   # in initialization mode
        s.initialize()
    except FMUError as e:
        result["init_error"] = str(e)
    return s, result


def steps(s, job, first, last):
    outs, status = [], []
    names = outputs_of(s)
    h, t0 = job["h"], job.get("t0", 0.0)
    saved = ctypes.c_void_p()
    rejected = 0               # time advances only with accepted steps
    for k in range(first, last):
        s.set(dict(zip(job["inputs"], job["steps"][k])))
        s.set(job.get("set_at", {}).get(str(k), {}))     # parameters tuned during the run
        assert s.fmu.fmi2GetFMUstate(s.fmu.component, ctypes.byref(saved)) == 0
        try:
            s.do_step(t0 + (k - rejected) * h, h)
            status.append("ok")
        except FMUError as e:
            status.append(str(e))
            outs.append(s.get(names))
            assert s.fmu.fmi2SetFMUstate(s.fmu.component, saved) == 0   # retry from the saved state
            rejected += 1
            continue
        outs.append(s.get(names))
    s.fmu.fmi2FreeFMUstate(s.fmu.component, ctypes.byref(saved))
    return outs, status


def op_run(job):
    s, res = start(job)
    if res["init_error"] is None:
        res["after_init"] = s.get(outputs_of(s))
        res["outputs"], res["status"] = steps(s, job, 0, len(job["steps"]))
    res["messages"] = s.messages
    res["origin"], res["top_level_imported"] = bundled_origins()
    res["unzip"] = str(s.unzip_directory)
    if job.get("set_after_init"):
        res["set_status"] = {}
        for name, value in job["set_after_init"].items():
            try:
                s.set({name: value})
                res["set_status"][name] = "ok"
            except FMUError as e:
                res["set_status"][name] = str(e)
        res["after_set"] = s.get(list(job["set_after_init"]))
        res["messages"] = s.messages
    s.free()
    return res


def op_state(job):
    """Save the state at step k, continue; restore and continue again; restore a
    serialised copy in a second instance and continue; reset and rerun."""
    n, k = len(job["steps"]), job["k"]
    s, _ = start(job)
    full, _ = steps(s, job, 0, n)
    s.reset()
    s.setup(job.get("t0", 0.0), job.get("params"))
    s.set(dict(zip(job["inputs"], job["steps"][0])))
    s.initialize()
    rerun_head, _ = steps(s, job, 0, k)
    state = s.fmu.getFMUstate()
    blob = s.fmu.serializeFMUstate(state)
    cont1, _ = steps(s, job, k, n)
    s.fmu.setFMUstate(state)
    cont2, _ = steps(s, job, k, n)
    s.fmu.freeFMUstate(state)
    other, _ = start(job)
    st2 = other.fmu.deSerializeFMUstate(blob)
    other.fmu.setFMUstate(st2)
    cont3, _ = steps(other, job, k, n)
    other.fmu.freeFMUstate(st2)
    s.free()
    other.free()
    return {"full": full, "rerun": rerun_head + cont1, "restored": cont2,
            "deserialized": cont3, "state_bytes": len(blob)}


def op_multi(job):
    """Several input sequences on one instance, with fmi2Reset between them."""
    s = Slave(job["fmu"])
    runs = []
    for i, seq in enumerate(job["sequences"]):
        if i:
            s.reset()
        sub = dict(job, steps=seq)
        s.setup(job.get("t0", 0.0), job.get("params"))
        s.set(dict(zip(job["inputs"], seq[0])))
        init = s.get(outputs_of(s))
        s.initialize()
        outs, status = steps(s, sub, 0, len(seq))
        runs.append({"init_outputs": init, "outputs": outs, "status": status})
    origin, top = bundled_origins()
    unzip = str(s.unzip_directory)
    s.free()
    return {"runs": runs, "origin": origin, "top_level_imported": top, "unzip": unzip}


def op_instantiate(job):
    try:
        s, res = start(job)
    except Exception as e:  # fmpy: "Failed to instantiate model"
        return {"ok": False, "error": str(e)}
    origin, _ = bundled_origins()
    foreign = sys.modules.get("auvmodel")
    return {"ok": res["init_error"] is None, "origin": origin, "unzip": str(s.unzip_directory),
            "foreign": getattr(foreign, "__file__", None),
            "foreign_marker": getattr(sys.modules.get("auvmodel.vehicle"), "FOREIGN", None)}


if __name__ == "__main__":
    job = json.load(sys.stdin)
    ops = {"run": op_run, "state": op_state, "instantiate": op_instantiate, "multi": op_multi}
    print(json.dumps(ops[job["op"]](job)))
