"""The controller FMU alone, with plain fmpy: no plant, no harness.

The measured state is held fixed (the vehicle at the origin, surging at 0.5 m/s)
while the reference sits 5 m ahead, so the output shows what the law commands
for that error. `simulate_fmu` sets the inputs from a structured array at each
communication point; `output_interval` is the communication step h of the
controller's sampled-data laws (always pass it).

Run after `make fmus`, from any folder:  python examples/controller_alone.py
The FMU is build/AUVController.fmu next to this script's folder, or in $AUV_FMUS.
Why an FMU refused a call (a NaN input, h = 2 s) is in its log: examples/fmu_log.py.
"""
import os
import sys
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

FMUS = Path(os.environ.get("AUV_FMUS") or Path(__file__).resolve().parents[1] / "build")

T = float(os.environ.get("AUV_EXAMPLE_T", "5"))        # end time [s]
H = 0.01                                               # communication step [s]

STATE = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")
REFERENCE = ("x_r", "y_r", "z_r", "xd_r", "yd_r", "zd_r", "xdd_r", "ydd_r", "zdd_r")
APPLIED = ("X_applied", "M_applied", "N_applied")    # read only with observer_force = 2


def main():
    names = STATE + REFERENCE + APPLIED
    signals = np.zeros(2, dtype=[("time", np.float64)] + [(n, np.float64) for n in names])
    signals["time"] = (0.0, T)                         # constant inputs from 0 to T
    signals["u"] = 0.5                                 # measured surge speed [m/s]
    signals["x_r"] = 5.0                               # reference 5 m ahead [m]
    fmu = FMUS / "AUVController.fmu"
    if not fmu.is_file():
        sys.exit(f"{fmu} not found: build it with 'make fmus', or set AUV_FMUS to its folder")
    result = simulate_fmu(
        str(fmu),
        stop_time=T,
        output_interval=H,
        input=signals,
        start_values={"method": 3},                    # 3 = NTSMC (1 BSMC, 2 BDSC_ESO, 4 Proposed)
        output=["X", "M", "N", "u_d", "u_df", "x_e"],
    )
    print(f"{len(result)} output rows, h = {H} s")
    print(f"{'t [s]':>6} {'X [N]':>10} {'u_d [m/s]':>10} {'u_df [m/s]':>11} {'x_e [m]':>8}")
    for row in result[:: max(1, len(result) // 5)]:
        print(f"{row['time']:6.2f} {row['X']:10.2f} {row['u_d']:10.4f} {row['u_df']:11.4f} "
              f"{row['x_e']:8.3f}")


if __name__ == "__main__":
    main()
