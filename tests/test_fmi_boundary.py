"""Explicit tests of the FMI boundary (the failure modes found in the PythonFMU build), each
in a fresh interpreter through fmpy: unusual unzip folders, wrong GUID and
interface type, the same FMU simulated several times in one process, bad
step sizes, a poisoning step, a parameter that would hang, and the memory of
fmi2GetFMUstate into an existing state."""
import pytest

from fmi_scripts import run_script

FMI_ERROR, FMI_DISCARD = 3, 2


def test_instantiate_in_folder_with_special_characters(fmus, tmp_path):
    """'+', '#', spaces and non-ASCII characters in the unzip folder: fmpy
    percent-encodes them in the resource URI; the FMU decodes them, finds its
    bundle and gives the same outputs as from a plain folder."""
    weird = tmp_path / "a+b #c d é ü 漢字"
    r = run_script(r'''
    out = {}
    for label, unzip in (("weird", ARGS["weird"]), ("plain", None)):
        path = ARGS["fmu"]
        if unzip:
            extract(path, unzip)
        fmu, md, vr = load(path, unzip)
        fmu.instantiate(callbacks=CALLBACKS, loggingOn=True)
        uri = Path(fmu.unzipDirectory, "resources").as_uri()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([vr["X"]], [40.0])
        fmu.exitInitializationMode()
        ys = []
        for k in range(5):
            fmu.doStep(0.1 * k, 0.1)
            ys.append(fmu.getReal([vr[n] for n in names(md, "output")]))
        fmu.terminate()
        fmu.fmi2FreeInstance(fmu.component)
        out[label] = {"uri": uri, "ys": ys}
    done(out)
    ''', {"fmu": str(fmus["AUVPlant"]), "weird": str(weird)})
    uri = r["weird"]["uri"]
    for ch in ("%2B", "%23", "%20", "%C3%A9"):
        assert ch in uri, uri
    assert r["weird"]["ys"] == r["plain"]["ys"]
    assert r["weird"]["ys"][-1] != r["weird"]["ys"][0]


@pytest.mark.parametrize("name", ["AUVController", "AUVPlant", "ReferenceTrajectory",
                                  "NavigationSensors"])
def test_wrong_guid_and_model_exchange_return_null_with_message(fmus, name):
    r = run_script(r'''
    fmu, md, vr = load(ARGS["fmu"])
    uri = Path(fmu.unzipDirectory, "resources").as_uri().encode()
    inst = fmu.dll.fmi2Instantiate
    inst.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                     ctypes.c_void_p, ctypes.c_int, ctypes.c_int]
    inst.restype = ctypes.c_void_p
    out = {}
    for label, kind, guid in (("guid", 1, b"{12345678-0000-0000-0000-000000000000}"),
                              ("me", 0, md.guid.encode()), ("ok", 1, md.guid.encode())):
        LOG.clear()
        c = inst(b"x", kind, guid, uri, ctypes.addressof(CALLBACKS), 0, 0)
        out[label] = {"null": not c, "log": list(LOG)}
        if c:
            fmu.dll.fmi2FreeInstance.argtypes = [ctypes.c_void_p]
            fmu.dll.fmi2FreeInstance(c)
    done(out)
    ''', {"fmu": str(fmus[name])})
    for label in ("guid", "me"):
        assert r[label]["null"], (label, r[label])
        msgs = [m for s, _, m in r[label]["log"] if s == FMI_ERROR]
        assert msgs, f"{label}: NULL without an error message: {r[label]['log']}"
    assert "GUID" in " ".join(m for _, _, m in r["guid"]["log"])
    assert "co-simulation" in " ".join(m for _, _, m in r["me"]["log"])
    assert not r["ok"]["null"]


def test_simulate_fmu_repeatedly_in_one_process(fmus):
    """fmpy.simulate_fmu of each FMU 5 times in one process: every run
    works and gives identical results."""
    r = run_script(r'''
    import numpy as np
    from fmpy import simulate_fmu
    out = {}
    for name, path in ARGS["fmus"].items():
        # the sensors' inputs stay 0: noise makes their outputs vary
        kw = {"start_values": {"sigma_position": 0.5, "seed": 1}} \
            if name == "NavigationSensors" else {}
        runs = [simulate_fmu(path, start_time=0.0, stop_time=3.0, output_interval=0.05, **kw)
                for _ in range(5)]
        first = runs[0]
        out[name] = {"n": len(first), "names": list(first.dtype.names),
                     "identical": [bool(np.array_equal(first, r)) and
                                   first.tobytes() == r.tobytes() for r in runs[1:]],
                     "varies": bool(any(np.ptp(first[n]) > 0 for n in first.dtype.names[1:]))}
    done(out)
    ''', {"fmus": {n: str(p) for n, p in fmus.items()}})
    for name, res in r.items():
        assert res["n"] == 61, (name, res["n"])
        assert res["identical"] == [True] * 4, name
        assert res["varies"], f"{name}: all outputs constant: the comparison would be vacuous"


def test_trajectory_rejects_bad_step_sizes(fmus):
    r = run_script(r'''
    fmu, md, vr = load(ARGS["fmu"])
    fmu.instantiate(callbacks=CALLBACKS, loggingOn=True)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    do = fmu.dll.fmi2DoStep
    out = {}
    for h in (float("nan"), 0.0, -5.0):
        LOG.clear()
        out[repr(h)] = [do(fmu.component, 0.0, h, 1), len(LOG)]
    out["valid"] = do(fmu.component, 0.0, 0.1, 1)
    out["x_r"] = fmu.getReal([vr["x_r"]])[0]
    fmu.terminate()
    fmu.fmi2FreeInstance(fmu.component)
    done(out)
    ''', {"fmu": str(fmus["ReferenceTrajectory"])})
    for h in ("nan", "0.0", "-5.0"):
        assert r[h][0] == FMI_ERROR, (h, r[h])
        assert r[h][1] >= 1, f"h = {h}: fmi2Error without a log message"
    assert r["valid"] == 0
    assert r["x_r"] == pytest.approx(40.0 * __import__("math").sin(0.05 * 0.1), abs=1e-12)


def test_controller_huge_step_leaves_state_unchanged(fmus):
    """doStep(h = 1e308) is refused (not OK); outputs and the observer/filter
    state are as before the call, and continuing from the state saved before it
    gives exactly the run without the bad call."""
    r = run_script(r'''
    fmu, md, vr = load(ARGS["fmu"])
    ins, outs = names(md, "input"), names(md, "output")
    u0 = {"x": -5.0, "y": 45.0, "z": 3.0, "u": 0.15, "y_r": 40.0, "xd_r": 2.0, "zd_r": 1.0,
          "ydd_r": -0.1}

    def inputs(k):
        return [u0.get(n, 0.0) + 0.01 * math.sin(0.3 * k + j) for j, n in enumerate(ins)]

    def start():
        fmu.instantiate(callbacks=CALLBACKS, loggingOn=True)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([vr[n] for n in ins], inputs(0))
        fmu.exitInitializationMode()

    def step(k):
        fmu.setReal([vr[n] for n in ins], inputs(k))
        fmu.doStep(0.01 * k, 0.01)
        return fmu.getReal([vr[n] for n in outs])

    def python_part(state):
        blob = bytes(fmu.serializeFMUstate(state))
        n = int.from_bytes(blob[80:88], "little")
        return blob[136 + 8 * n:], blob[136:136 + 8 * n]

    start()
    ref = [step(k) for k in range(20)]
    fmu.fmi2FreeInstance(fmu.component)

    start()
    got = [step(k) for k in range(10)]
    fmu.setReal([vr[n] for n in ins], inputs(10))
    before = fmu.getFMUstate()
    y_before = fmu.getReal([vr[n] for n in outs])
    LOG.clear()
    status = fmu.dll.fmi2DoStep(fmu.component, 0.1, 1e308, 1)
    n_log = len(LOG)
    y_after = fmu.getReal([vr[n] for n in outs])
    after = fmu.getFMUstate()
    same_state = python_part(before) == python_part(after)
    fmu.setFMUstate(before)
    got += [step(k) for k in range(10, 20)]
    fmu.freeFMUstate(before)
    fmu.freeFMUstate(after)
    fmu.fmi2FreeInstance(fmu.component)
    done({"status": status, "n_log": n_log, "same_outputs": y_before == y_after,
          "same_state": same_state, "equal": got == ref, "varies": ref[0] != ref[-1]})
    ''', {"fmu": str(fmus["AUVController"])})
    assert r["status"] not in (0, 1), r
    assert r["status"] == FMI_DISCARD and r["n_log"] >= 1, r
    assert r["same_outputs"] and r["same_state"], r
    assert r["equal"] and r["varies"], r


def test_plant_huge_n_substeps_refused_at_initialization(fmus):
    r = run_script(r'''
    fmu, md, vr = load(ARGS["fmu"])
    fmu.instantiate(callbacks=CALLBACKS, loggingOn=True)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setInteger([vr["n_substeps"]], [2 ** 31 - 1])
    LOG.clear()
    status = fmu.dll.fmi2ExitInitializationMode(fmu.component)
    log = list(LOG)
    # the instance stays usable: reset, valid value, step
    fmu.reset()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setInteger([vr["n_substeps"]], [4])
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.1)
    fmu.terminate()
    fmu.fmi2FreeInstance(fmu.component)
    done({"status": status, "log": log})
    ''', {"fmu": str(fmus["AUVPlant"])}, timeout=120)
    assert r["status"] == FMI_ERROR, r
    text = " ".join(m for _, _, m in r["log"])
    assert "n_substeps" in text and "2147483647" in text, text


@pytest.mark.parametrize("name", ["AUVController", "AUVPlant", "ReferenceTrajectory",
                                  "NavigationSensors"])
def test_get_fmu_state_into_existing_state_does_not_leak(fmus, name):
    """2000 fmi2GetFMUstate calls into the same state object: RSS grows by
    less than 1 MiB after a warm-up of 200 (the old layer leaked 3.4 KB a
    call, 6.8 MB here). The same measurement with a new state per call (not
    freed, as a leaking layer would do) must grow clearly: the test can fail."""
    r = run_script(r'''
    fmu, md, vr = load(ARGS["fmu"])
    fmu.instantiate(callbacks=CALLBACKS, loggingOn=True)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.01)
    get = fmu.dll.fmi2GetFMUstate
    get.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_void_p)]
    state = ctypes.c_void_p()
    for _ in range(200):
        assert get(fmu.component, ctypes.byref(state)) == 0
    r0 = rss_kb()
    for _ in range(2000):
        assert get(fmu.component, ctypes.byref(state)) == 0
    r1 = rss_kb()
    size = len(fmu.serializeFMUstate(state))
    fmu.freeFMUstate(state)
    kept = []
    for _ in range(2000):           # control: a fresh state each call, never freed
        s = ctypes.c_void_p()
        assert get(fmu.component, ctypes.byref(s)) == 0
        kept.append(s)
    r2 = rss_kb()
    for s in kept:
        fmu.freeFMUstate(s)
    fmu.fmi2FreeInstance(fmu.component)
    done({"reuse_kb": r1 - r0, "fresh_kb": r2 - r1, "state_bytes": size})
    ''', {"fmu": str(fmus[name])})
    print(f"{name}: state {r['state_bytes']} B; RSS growth over 2000 calls: into the same "
          f"state {r['reuse_kb']} KiB, into new states {r['fresh_kb']} KiB")
    assert r["reuse_kb"] < 1024, r
    assert r["fresh_kb"] > 2000 * r["state_bytes"] / 1024 * 0.5, r


@pytest.mark.parametrize("method", [1, 2, 3, 4])
def test_controller_refuses_tiny_step(fmus, method):
    """A step of 1e-300 s used to be accepted with OK and then poisoned the
    instance: the next step divided by it (BSMC: X = 4.9e302 N with OK; the
    Proposed law's implicit STO correction: ZeroDivisionError, every later step
    discarded). It is refused (fmi2Discard, state kept) and the run continues
    exactly as without it."""
    r = run_script(r'''
    fmu, md, vr = load(ARGS["fmu"])
    outs = names(md, "output")

    def start():
        fmu.instantiate(callbacks=CALLBACKS, loggingOn=True)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setInteger([vr["method"]], [ARGS["method"]])
        fmu.exitInitializationMode()

    def run(bad):
        start()
        ys, statuses = [], []
        t = 0.0
        for k in range(6):
            fmu.setReal([vr["x_r"], vr["y_r"]], [0.5 * k, 40.0 - 0.3 * k])
            if bad and k == 0:      # at t = 0, where t + 1e-300 > t
                s = fmu.getFMUstate()
                LOG.clear()
                statuses.append([fmu.dll.fmi2DoStep(fmu.component, t, 1e-300, 1), len(LOG)])
                fmu.setFMUstate(s)
                fmu.freeFMUstate(s)
            statuses.append([fmu.dll.fmi2DoStep(fmu.component, t, 0.01, 1), 0])
            t += 0.01
            ys.append(fmu.getReal([vr[n] for n in outs]))
        fmu.fmi2FreeInstance(fmu.component)
        return ys, statuses

    ref, ref_st = run(False)
    got, got_st = run(True)
    done({"ref": ref, "got": got, "ref_st": ref_st, "got_st": got_st,
          "max_X": max(abs(y[outs.index("X")]) for y in got)})
    ''', {"fmu": str(fmus["AUVController"]), "method": method})
    assert r["got_st"][0][0] == FMI_DISCARD and r["got_st"][0][1] >= 1, r["got_st"]
    assert [s for s, _ in r["got_st"]] == [2, 0, 0, 0, 0, 0, 0], r["got_st"]
    assert r["got"] == r["ref"]
    assert r["max_X"] < 1e6, r["max_X"]


def test_discarded_step_leaves_no_stale_warning(fmus):
    """A tunable change that warns (delta_bar = 1 violates Levant's condition
    (24)) followed by a rejected step: after restoring the state saved before
    the change, the next step is fmi2OK. It used to return fmi2Warning with no
    message (the slave's warning flag survived the discard)."""
    r = run_script(r'''
    fmu, md, vr = load(ARGS["fmu"])
    fmu.instantiate(callbacks=CALLBACKS, loggingOn=True)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    do = fmu.dll.fmi2DoStep
    out = {"first": do(fmu.component, 0.0, 0.01, 1)}
    s = fmu.getFMUstate()
    fmu.setReal([vr["delta_bar"]], [1.0])
    LOG.clear()
    out["rejected"] = [do(fmu.component, 0.01, 1.5, 1), sorted({m[0] for m in LOG})]
    fmu.setFMUstate(s)
    LOG.clear()
    out["next"] = [do(fmu.component, 0.01, 0.01, 1), len(LOG)]
    fmu.setReal([vr["delta_bar"]], [1.0])
    LOG.clear()
    out["warns"] = [do(fmu.component, 0.02, 0.01, 1), len(LOG)]
    fmu.freeFMUstate(s)
    fmu.fmi2FreeInstance(fmu.component)
    done(out)
    ''', {"fmu": str(fmus["AUVController"])})
    assert r["first"] == 0
    assert r["rejected"] == [FMI_DISCARD, [1, 3]], r     # warnings, then the rejection
    assert r["next"] == [0, 0], r
    assert r["warns"][0] == 1 and r["warns"][1] >= 1, r  # a real warning still is one
