"""In-process cost of the FMU run-time code: median over repeats.

    .venv/bin/python benchmarks/perf_bench.py [--repeats 9] [--n 3000]

Inputs are those of a recorded closed loop (paper case 1/2, h = 0.05 s), passed
as lists of floats, as the FMU slaves pass them. Times are process CPU time per
call [us] (median, min, max over the repeats), which other users' load on the
machine disturbs far less than wall-clock time.
"""
import argparse
import statistics
import time

from auvctl.controller import Controller
from auvctl.params import ControllerParams
from auvplant.interface import CASE_INITIAL_STATES
from auvplant.plant import Plant
from auvplant.trajectories import helix_46, spiral_44

H = 0.05


def record(case, n):
    traj = spiral_44 if case == 1 else helix_46
    ctl, plant = Controller(), Plant(x0=CASE_INITIAL_STATES[case], scenario=case)
    seq = []
    for k in range(n):
        meas, ref = list(plant.state), list(traj(k * H))
        out = ctl.step(meas, ref, H)
        seq.append((meas, ref, [out[0], out[1], out[2]]))
        plant.step(out[0], out[1], out[2], H)
    return seq


def per_call(fn, n, repeats, clock=time.process_time):
    # CPU time of this process: robust to other users' load on the shared machine
    times = []
    for _ in range(repeats):
        t0 = clock()
        fn()
        times.append((clock() - t0) / n * 1e6)
    return statistics.median(times), min(times), max(times)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--n", type=int, default=3000)
    a = ap.parse_args()
    rows = []
    for case in (1, 2):
        seq = record(case, a.n)
        for name, kw in (("BSMC", dict(method=1)), ("BDSC_ESO", dict(method=2)),
                         ("NTSMC", dict(method=3)), ("Proposed implicit", dict(method=4)),
                         ("Proposed explicit", dict(method=4, sto_discretization=1))):
            if case == 2 and not name.startswith("Proposed"):
                continue
            def run(kw=kw):
                ctl = Controller(ControllerParams(**kw))
                step = ctl.step
                for meas, ref, _ in seq:
                    step(meas, ref, H)
            rows.append((f"Controller.step {name} (case {case})", per_call(run, a.n, a.repeats)))

        def run_plant(case=case):
            plant = Plant(x0=CASE_INITIAL_STATES[case], scenario=case)
            step, dist = plant.step, plant.disturbance
            zero = [0.0, 0.0, 0.0, 0.0, 0.0]
            for _, _, tau in seq:  # replays the recorded loop exactly
                step(tau[0], tau[1], tau[2], H, zero)
                dist()
        rows.append((f"Plant.step + disturbance, scenario {case}, RK4 n=1",
                     per_call(run_plant, a.n, a.repeats)))
        traj = spiral_44 if case == 1 else helix_46
        ts = [k * H for k in range(a.n)]

        def run_traj(traj=traj):
            for t in ts:
                traj(t)
        rows.append((f"{traj.__name__}(t)", per_call(run_traj, a.n, a.repeats)))
    w = max(len(r[0]) for r in rows)
    print(f"{'function':{w}}  median_us  min_us  max_us")
    for name, (med, lo, hi) in rows:
        print(f"{name:{w}}  {med:9.2f}  {lo:6.2f}  {hi:6.2f}")


if __name__ == "__main__":
    main()
