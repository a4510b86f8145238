"""Endurance of the project's FMI layer (fmu_src/runtime/fmi2), each in a fresh
interpreter through the FMUs' raw fmi2* functions:

* a 1-hour simulated closed loop (ReferenceTrajectory -> AUVController ->
  AUVPlant, Gauss-Seidel: the controller's new forces drive the plant in the
  same communication step), in a loop that keeps no history, with flat RSS;
* 20 instances of each FMU interleaved in one process (20 closed loops with
  different start states and methods, stepped round-robin), each loop
  bit-for-bit identical to the same loop run alone in another process;
* 200 instantiate/reset/free cycles per FMU with bounded RSS, ``sys.path``
  and ``sys.modules`` untouched.

Step of the 1-hour loop: ``ENDURANCE_H`` (default 0.05 s, 72 000 steps, so
the default suite stays short; ``ENDURANCE_H=0.01`` runs the paper's step,
360 000 steps).
"""
import os
import textwrap

from fmi_scripts import run_script

H = float(os.environ.get("ENDURANCE_H", "0.05"))
HOUR = 3600.0
#: RSS growth allowed after warm-up [KiB]
LOOP_RSS_BOUND_KB = 4 * 1024
CYCLE_RSS_BOUND_KB = 2 * 1024

LOOP_CODE = r'''
import hashlib, struct
traj, ctl, plant = Raw(ARGS["traj"]), Raw(ARGS["ctl"]), Raw(ARGS["plant"])
REF = names(traj.md, "output")                      # x_r ... zdd_r
STATE = ["x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r"]
FORCES = ["X", "M", "N"]


class Loop:
    """One closed loop: three instances and the ctypes buffers between them."""

    def __init__(self, i, method, x0):
        self.i = i
        self.c_traj, self.c_ctl, self.c_plant = (traj.inst(f"traj{i}"), ctl.inst(f"ctl{i}"),
                                                 plant.inst(f"plant{i}"))
        self.vr_ref, self.vr_ctl_ref = traj.vrs(REF), ctl.vrs(REF)
        self.vr_ctl_meas, self.vr_state = ctl.vrs(STATE), plant.vrs(STATE)
        self.vr_ctl_f, self.vr_plant_f = ctl.vrs(FORCES), plant.vrs(FORCES)
        self.ref, self.state, self.forces = buf(len(REF)), buf(len(STATE)), buf(len(FORCES))
        traj.init(self.c_traj)
        plant.init(self.c_plant, reals={"x0": x0})
        g = plant.dll.fmi2GetReal
        assert g(self.c_plant, self.vr_state, len(STATE), self.state) == 0
        assert traj.dll.fmi2GetReal(self.c_traj, self.vr_ref, len(REF), self.ref) == 0
        d = ctl.dll
        st = [d.fmi2SetupExperiment(self.c_ctl, 0, 0.0, 0.0, 0, 0.0),
              d.fmi2EnterInitializationMode(self.c_ctl),
              d.fmi2SetInteger(self.c_ctl, ctl.vrs(["method"]), 1, (ctypes.c_int * 1)(method)),
              d.fmi2SetReal(self.c_ctl, self.vr_ctl_meas, len(STATE), self.state),
              d.fmi2SetReal(self.c_ctl, self.vr_ctl_ref, len(REF), self.ref),
              d.fmi2ExitInitializationMode(self.c_ctl)]
        assert st == [0] * len(st), (st, LOG)
        self.t = 0.0
        self.bad = 0
        self.first_bad, self.failing = None, set()
        self.digest = hashlib.sha256()

    def step(self, h):
        """One Gauss-Seidel communication step [t, t + h]; returns the number
        of calls that were not fmi2OK."""
        t = self.t
        cd, pd, td = ctl.dll, plant.dll, traj.dll
        calls = (("ctl", cd.fmi2SetReal(self.c_ctl, self.vr_ctl_meas, 10, self.state)),
                 ("ctl", cd.fmi2SetReal(self.c_ctl, self.vr_ctl_ref, 9, self.ref)),
                 ("ctl", cd.fmi2DoStep(self.c_ctl, t, h, 1)),
                 ("ctl", cd.fmi2GetReal(self.c_ctl, self.vr_ctl_f, 3, self.forces)),
                 ("plant", pd.fmi2SetReal(self.c_plant, self.vr_plant_f, 3, self.forces)),
                 ("plant", pd.fmi2DoStep(self.c_plant, t, h, 1)),
                 ("plant", pd.fmi2GetReal(self.c_plant, self.vr_state, 10, self.state)),
                 ("traj", td.fmi2DoStep(self.c_traj, t, h, 1)),
                 ("traj", td.fmi2GetReal(self.c_traj, self.vr_ref, 9, self.ref)))
        bad = [c for c in calls if c[1] != 0]
        if bad and not self.bad:
            self.first_bad = bad[0]
        self.failing.update(who for who, _ in bad)
        self.t = t + h
        self.bad += len(bad)
        return len(bad)

    def record(self):
        self.digest.update(bytes(self.state))
        self.digest.update(bytes(self.forces))

    def free(self):
        traj.dll.fmi2FreeInstance(self.c_traj)
        ctl.dll.fmi2FreeInstance(self.c_ctl)
        plant.dll.fmi2FreeInstance(self.c_plant)
'''


def _paths(fmus):
    return {"traj": str(fmus["ReferenceTrajectory"]), "ctl": str(fmus["AUVController"]),
            "plant": str(fmus["AUVPlant"])}


def test_one_hour_closed_loop_has_flat_memory(fmus):
    n = round(HOUR / H)
    r = run_script(LOOP_CODE + textwrap.dedent(r'''
    import time
    loop = Loop(0, 4, -5.0)
    n, h = ARGS["n"], ARGS["h"]
    samples, worst = [], 0.0
    wall = time.perf_counter()
    for k in range(n):
        loop.step(h)
        if k % (n // 20) == 0 or k == n - 1:
            samples.append([k, rss_kb()])
    wall = time.perf_counter() - wall
    x, y, z = loop.state[0], loop.state[1], loop.state[2]
    err = math.sqrt((x - loop.ref[0]) ** 2 + (y - loop.ref[1]) ** 2 + (z - loop.ref[2]) ** 2)
    finite = all(math.isfinite(v) for v in list(loop.state) + list(loop.forces))
    loop.free()
    done({"t": loop.t, "bad": loop.bad, "samples": samples, "err": err, "finite": finite,
          "us_per_step": 1e6 * wall / n})
    '''), dict(_paths(fmus), n=n, h=H), timeout=1800)
    s = r["samples"]
    warm = [kb for k, kb in s if k >= n // 10]           # after 10 % of the run
    growth = max(warm) - warm[0]
    print(f"1 h closed loop, h = {H} s ({n} steps, {r['us_per_step']:.0f} us/step): RSS "
          f"{s[0][1]} KiB at start, {warm[0]} KiB after warm-up, {s[-1][1]} KiB at the end, "
          f"max growth after warm-up {growth} KiB; position error at 1 h {r['err']:.3g} m")
    assert r["bad"] == 0, f"{r['bad']} FMI calls were not fmi2OK"
    assert abs(r["t"] - HOUR) < 1e-6 * HOUR and r["finite"]
    assert growth < LOOP_RSS_BOUND_KB, s
    assert r["err"] < 5.0, f"the loop does not track: error {r['err']} m after 1 h"


INTERLEAVED = r'''
configs = [(i, 1 + i % 4, -5.0 + 0.25 * i) for i in range(ARGS["n_loops"])]
n, h = ARGS["n_steps"], ARGS["h"]
if ARGS["mode"] == "interleaved":
    loops = [Loop(*c) for c in configs]
    for k in range(n):
        for lp in loops:
            lp.step(h)
            lp.record()
    out = {lp.i: [lp.digest.hexdigest(), lp.bad, lp.first_bad, sorted(lp.failing)]
           for lp in loops}
    for lp in loops:
        lp.free()
else:                        # each loop alone: its own instances, freed before the next
    out = {}
    for c in configs:
        lp = Loop(*c)
        for k in range(n):
            lp.step(h)
            lp.record()
        out[lp.i] = [lp.digest.hexdigest(), lp.bad, lp.first_bad, sorted(lp.failing)]
        lp.free()
done(out)
'''


def test_twenty_interleaved_instances_equal_runs_alone(fmus):
    args = dict(_paths(fmus), n_loops=20, n_steps=200, h=0.05)
    together = run_script(LOOP_CODE + INTERLEAVED, dict(args, mode="interleaved"))
    alone = run_script(LOOP_CODE + INTERLEAVED, dict(args, mode="alone"))
    assert set(together) == set(alone) == {str(i) for i in range(20)}
    # at h = 0.05 s a loop may diverge (NTSMC from x0 = -0.5 m does): its plant stops at the
    # pitch singularity, fmi2Discard (terminated), and refuses the calls after it, in both
    # modes alike; every call of the controller and the trajectory is fmi2OK
    for i in together:
        assert together[i] == alone[i], f"loop {i}: interleaved run differs from alone"
        _, bad, first, failing = together[i]
        if bad:
            assert first == ["plant", 2] and failing == ["plant"], (i, together[i])
    assert len({v[0] for v in together.values()}) == 20, "loops are not distinct"


def test_instantiate_reset_free_cycles(fmus):
    r = run_script(r'''
    out = {}
    for name, path in ARGS["fmus"].items():
        fmu = Raw(path)
        d = fmu.dll
        outs = names(fmu.md, "output")
        vr_out, y = fmu.vrs(outs), buf(len(outs))
        path0, mods0 = list(sys.path), None
        samples = []
        for cycle in range(200):
            c = fmu.inst(f"cycle{cycle}")
            fmu.init(c)
            st = [d.fmi2DoStep(c, 0.01 * k, 0.01, 1) for k in range(3)]
            st.append(d.fmi2Reset(c))
            fmu.init(c)
            st.append(d.fmi2DoStep(c, 0.0, 0.01, 1))
            st.append(d.fmi2GetReal(c, vr_out, len(outs), y))
            d.fmi2FreeInstance(c)
            assert st == [0] * len(st), (cycle, st, LOG)
            if cycle == 19:
                mods0 = len(sys.modules)
            if cycle in (19, 199):
                samples.append(rss_kb())
        out[name] = {"rss": samples, "path_same": sys.path == path0,
                     "modules": [mods0, len(sys.modules)]}
    done(out)
    ''', {"fmus": {n: str(p) for n, p in fmus.items()}})
    for name, res in r.items():
        growth = res["rss"][1] - res["rss"][0]
        print(f"{name}: 200 instantiate/reset/free cycles: RSS {res['rss'][0]} KiB after 20, "
              f"{res['rss'][1]} KiB after 200 (growth {growth} KiB, "
              f"{1024 * growth / 180:.0f} B a cycle); sys.modules {res['modules']}")
        assert res["path_same"], f"{name}: sys.path changed"
        assert res["modules"][0] == res["modules"][1], f"{name}: sys.modules grows"
        assert growth < CYCLE_RSS_BOUND_KB, (name, res)
