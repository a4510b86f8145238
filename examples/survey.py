"""A lawnmower survey in closed loop: 4 lines of 200 m, 40 m apart, at 20 m depth.

The trajectory FMU's shape 4 flies the String parameter ``waypoints`` at the
horizontal speed ``U_path`` with clothoid-arc-clothoid turns of radius ``R_turn``
(SPEC section 6). The vehicle starts on the path (at the first waypoint, heading
along the first line, at the path's speed), without disturbance; the script prints
the tracking error |P - P_r| and the cross-track error (distance from the survey
line) on each of the 4 lines, and over the turns.

Run after `make fmus`, from any folder:  python examples/survey.py
Set AUV_EXAMPLE_T (seconds) for a shorter run (the whole survey takes about 600 s).
The FMUs are found by harness.cosim.master.find_fmus ($AUV_FMUS, ./build, or build/ of
this source tree); the CSV goes to results/examples/ under the current folder.
"""
import math
import os
import sys
from pathlib import Path

import numpy as np

from auvplant.interface import LAWNMOWER
from auvplant.trajectories import WaypointPath, parse_waypoints
from harness import CoSimulation, RunSpec, outcome, run_metrics
from harness.cases import survey_setup

U_PATH = 1.5          # horizontal speed along the path [m/s]
R_TURN = 10.0         # turn radius [m] (at most 14.12 m fits the 40 m legs)
OUT = Path("results/examples")


def main():
    path = WaypointPath(LAWNMOWER, U_PATH, R_TURN)       # the FMU's own path, for the timing
    # the vehicle on the path at t = 0, no disturbance (the named scenario 'survey' does the same)
    plant, trajectory, T_survey = survey_setup(LAWNMOWER, U_PATH, R_TURN)
    T = float(os.environ.get("AUV_EXAMPLE_T", T_survey))
    spec = RunSpec(case=1, method="Proposed", T=T, plant=plant, trajectory=trajectory)
    try:
        sim = CoSimulation()
    except FileNotFoundError as e:
        sys.exit(str(e))
    with sim:
        res = sim.run(spec)
    m = run_metrics(res)
    t = res.time
    P = res.columns(["x", "y", "z"])
    Pr = res.columns(["x_r", "y_r", "z_r"])
    err = np.linalg.norm(P - Pr, axis=1)
    print(f"lawnmower survey, {path.length:.1f} m in {path.duration:.1f} s at U_path = {U_PATH} "
          f"m/s, R_turn = {R_TURN} m; run of {T:g} s: {outcome(m)}, RMSE |e| = "
          f"{m['tracking']['rmse']:.4f} m")
    print(f"{'':10} {'from t [s]':>10} {'to t [s]':>9} {'RMS |e| [m]':>12} {'max |e| [m]':>12} "
          f"{'max cross-track [m]':>20}")
    # the survey lines: the straight pieces of the 200 m legs (waypoints 1-2, 3-4, 5-6, 7-8)
    pts = parse_waypoints(LAWNMOWER)
    lines = [g for g in path._segs if g[5] == 0.0 and g[6] == 0.0 and g[1] > 100.0]
    on_lines = np.zeros(len(t), bool)
    for k, g in enumerate(lines, 1):
        t0, t1 = g[0] / U_PATH, (g[0] + g[1]) / U_PATH
        sel = (t >= t0) & (t <= t1)
        on_lines |= sel
        if not sel.any():
            break
        y_line = pts[2 * (k - 1)][1]
        cross = np.hypot(P[sel, 1] - y_line, P[sel, 2] - pts[0][2])
        print(f"line {k:<5} {t0:10.1f} {t1:9.1f} {math.sqrt(np.mean(err[sel] ** 2)):12.4f} "
              f"{err[sel].max():12.4f} {cross.max():20.4f}")
    turns = ~on_lines & (t <= path.duration)
    if turns.any():
        print(f"{'turns':10} {'':10} {'':9} {math.sqrt(np.mean(err[turns] ** 2)):12.4f} "
              f"{err[turns].max():12.4f}")
    csv = res.write_csv(OUT / "survey.csv")
    print(f"wrote {csv} ({len(res.data)} rows; plot it with: auv-harness plot {csv})")


if __name__ == "__main__":
    main()
