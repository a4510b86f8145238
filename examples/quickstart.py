"""Quick start (the README's snippet): one run, then a gain study on two worker processes.

Run after `make fmus`, from any folder:  python examples/quickstart.py
"""
import os

from harness import CoSimulation, RunSpec, find_fmus, run_metrics, run_many

T = float(os.environ.get("AUV_EXAMPLE_T", "150"))      # end time [s]; the test suite sets 3


def main():
    fmus = find_fmus()          # $AUV_FMUS, ./build or the source tree's build/ (else one-line error)
    with CoSimulation(fmus) as sim:                     # FMUs loaded once, reset per run
        res = sim.run(RunSpec(case=1, method="Proposed", T=T))
        print(run_metrics(res)["tracking"]["rmse"], res.column("X")[:5])

    # a gain study on two local worker processes (or pass scheduler="tcp://..." for a cluster)
    specs = [RunSpec(case=2, T=T, controller={"Proposed_k1_u": k}) for k in (2, 5, 10, 20)]
    for m, _ in run_many(specs, fmus, jobs=2, progress=False):
        print(m["controller"], m["status"], m["tracking"]["rmse"])


if __name__ == "__main__":      # required: dask's worker processes re-import this script
    try:
        main()
    except FileNotFoundError as e:                      # FMUs not built: one line, no traceback
        raise SystemExit(e)
