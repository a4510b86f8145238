"""The controller set up for a vehicle with limited actuators, under both stepping orders.

Run after `make fmus`, from any folder:  python examples/real_vehicle.py
Set AUV_EXAMPLE_T (seconds) for a shorter run.

The paper's law (the FMU's defaults) needs surge forces of kilonewtons and diverges under
realistic limits. The extensions beyond the paper (docs/SPEC.md section 6.1) are three FMI
selectors: a flow-angle-compensated, bounded kinematic law, anti-windup, and observers that
read the force the plant applied. The actuator limits go to both FMUs: the plant saturates,
the controller accounts for it. Gauss-Seidel (the plant gets this step's command) and Jacobi
(the previous step's, as libcosim and fmpy.ssp step) should both hold the path.
"""
import os
import sys

from auvmodel.vehicle import LIMIT_SOURCES, REALISTIC_LIMITS
from harness import CoSimulation, RunSpec, outcome, run_metrics

T = float(os.environ.get("AUV_EXAMPLE_T", "150"))      # end time [s]
EXTENSIONS = {"kinematic_law": "compensated", "saturation_handling": "anti_windup",
              "observer_force": "applied"}
LIMITS = REALISTIC_LIMITS["benchmark"]                  # X_max [N], M_max, N_max [N.m]


def main():
    print("limits:", LIMITS, "-", LIMIT_SOURCES["benchmark"][:60] + "...")
    try:
        sim = CoSimulation()                            # finds the built FMUs
    except FileNotFoundError as e:
        sys.exit(str(e))
    with sim:
        for law, controller in (("paper law", dict(LIMITS)),
                                ("extensions", {**EXTENSIONS, **LIMITS})):
            for scheme in ("gauss-seidel", "jacobi"):
                spec = RunSpec(case=1, method="Proposed", T=T, scheme=scheme,
                               controller=controller, plant=dict(LIMITS))
                m = run_metrics(sim.run(spec))
                tr = m["tracking"]
                print(f"{law:10s} {scheme:12s}: {outcome(m)} after {m['t_reached']:g} s, "
                      f"last-window mean |e| = {tr['final_mae_20s']:.3f} m, "
                      f"peak |X| = {m['control']['max_abs_X']:.0f} N")


if __name__ == "__main__":
    main()
