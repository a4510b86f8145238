"""Why an FMU refused a call, with plain fmpy: the FMU's log.

An FMU says why it refuses a call through the logger callback its host passes
it. fmpy's default logger prints each message on stdout (``[ERROR] ...``); the
exception that follows names only the FMI call that failed, e.g.
"fmi2SetReal failed with status 3": the controller refused the step with
fmi2Discard, fmpy's simulate_fmu went on, and the next call was illegal. To keep
the reason with the error, pass your own ``logger=`` (arguments: component,
instance name, status, category, message as bytes); ``fmi_call_logger=print``
also prints every FMI call with its status.

Run after `make fmus`, from any folder:  python examples/fmu_log.py
The FMU is build/AUVController.fmu next to this script's folder, or in $AUV_FMUS.
"""
import os
import sys
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

INPUTS = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r",             # measured state
          "x_r", "y_r", "z_r", "xd_r", "yd_r", "zd_r", "xdd_r", "ydd_r", "zdd_r",   # reference
          "X_applied", "M_applied", "N_applied")      # applied force (read with observer_force = 2)
FMUS = Path(os.environ.get("AUV_FMUS") or Path(__file__).resolve().parents[1] / "build")


def simulate_with_log(fmu, **kwargs):
    """``simulate_fmu`` whose error carries the FMU's own messages."""
    log = []

    def logger(component, instance, status, category, message):
        log.append(message.decode(errors="replace"))

    try:
        return simulate_fmu(str(fmu), logger=logger, **kwargs)
    except Exception as e:
        raise RuntimeError(f"{e} The FMU said: " + " | ".join(log)) from None


def main():
    fmu = FMUS / "AUVController.fmu"
    if not fmu.is_file():
        sys.exit(f"{fmu} not found: build it with 'make fmus', or set AUV_FMUS to its folder")
    nan_input = np.zeros(2, dtype=[("time", np.float64)] + [(n, np.float64) for n in INPUTS])
    nan_input["time"] = (0.0, 1.0)
    nan_input["u"] = np.nan                            # the measured surge speed: not a number
    for what, kwargs in (("a NaN input u", dict(stop_time=1.0, output_interval=0.01, input=nan_input)),
                         ("h = 2 s", dict(stop_time=4.0, output_interval=2.0))):
        try:
            simulate_with_log(fmu, **kwargs)
            print(f"{what}: no error")
        except RuntimeError as e:
            print(f"{what}: {e}")


if __name__ == "__main__":
    main()
