"""A gain sweep through FMI parameters: the Proposed law's k1 (surge) and the
constant o of (7), in one process, the FMUs loaded once and reset between runs.

Run after `make fmus`, from any folder:  python examples/gain_sweep.py
Set AUV_EXAMPLE_T (seconds) for shorter runs; the FMUs are found by
harness.cosim.master.find_fmus ($AUV_FMUS, ./build, or build/ of this source tree). For many runs on several processes
or a cluster, use harness.run_many (see quickstart.py).
"""
import itertools
import os
import sys

from harness import CoSimulation, RunSpec, outcome, run_metrics

T = float(os.environ.get("AUV_EXAMPLE_T", "150"))      # end time [s]
K1_U = (2.0, 5.0, 10.0)                                # Proposed_k1_u, paper value 5
O = (0.5, 1.0, 2.0)                                    # o of (7), default 1


def main():
    try:
        sim = CoSimulation()                           # find_fmus(): loaded once
    except FileNotFoundError as e:
        sys.exit(str(e))                               # one line: where it looked, what to do
    print(f"case 1, Proposed, T = {T:g} s")
    print(f"{'k1_u':>6} {'o':>5} {'outcome':>9} {'RMSE |e| [m]':>13} {'TV of X [N]':>12}")
    with sim:
        for k1, o in itertools.product(K1_U, O):
            spec = RunSpec(case=1, method="Proposed", T=T,
                           controller={"Proposed_k1_u": k1, "o": o})   # FMI parameter names
            m = run_metrics(sim.run(spec))
            print(f"{k1:6g} {o:5g} {outcome(m):>9} {m['tracking']['rmse']:13.4f} "
                  f"{m['control']['tv_X']:12.4g}")


if __name__ == "__main__":
    main()
