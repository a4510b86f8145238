"""Interface tables of the plant and reference-trajectory FMUs (SPEC section 6),
written in the :data:`fmislave.variables.Variable` record every FMU's table uses.

The FMU slaves register their variables from these tables; ``build_fmu.py``
takes units, bounds, selector values and documentation from them.
"""
from fmislave.variables import Variable, params_class

from auvmodel.vehicle import (STATE_NAMES, STATE_DOC, STATE_UNITS, VEHICLE_DOC,  # noqa: F401
                             VehicleParams)

__all__ = ["Variable", "SCENARIO_CHOICES", "MAX_SUBSTEPS", "PLANT_PARAMETERS", "PLANT_INPUTS",
           "PLANT_OUTPUTS", "SHAPE_CHOICES", "TRAJECTORY_PARAMETERS",
           "TRAJECTORY_OUTPUTS", "STATE_NAMES", "VEHICLE_DOC", "CASE_INITIAL_STATES",
           "params_class", "PlantParams", "TrajectoryParams"]

#: Initial states of SPEC section 5 (case -> state in STATE_NAMES order).
CASE_INITIAL_STATES = {
    1: (-5.0, 45.0, 3.0, 0.0, 0.0, 0.15, 0.0, 0.0, 0.0, 0.0),
    2: (45.0, 5.0, 0.0, 0.0, 0.0, 0.5, 0.2, 0.2, 0.0, 0.0),
}

#: Values of the plant's ``scenario`` selector (an FMI Integer, SPEC section 6).
SCENARIO_CHOICES = ((0, "none", "no disturbance"),
                    (1, "case1", "eq. (45), on for 50 <= t <= 100 s"),
                    (2, "case2", "eq. (47), piecewise, always on"))
#: Upper bound of ``n_substeps`` (a step costs n_substeps RK4 steps).
MAX_SUBSTEPS = 1000

PLANT_PARAMETERS = (
    *(Variable(n, float(getattr(VehicleParams(), n)), unit, what, "fixed")
      for n, (unit, what) in VEHICLE_DOC.items()),
    *(Variable(n + "0", float(x0), unit, "initial " + doc, "fixed")
      for n, x0, unit, doc in zip(STATE_NAMES, CASE_INITIAL_STATES[1], STATE_UNITS, STATE_DOC)),
    Variable("scenario", 0, "", "disturbance scenario (selects the disturbance only): "
             "0 = none, 1 = case 1 eq. (45), 2 = case 2 eq. (47)", "fixed", "integer", 0, 2,
             SCENARIO_CHOICES),
    Variable("n_substeps", 1, "", "Runge-Kutta-4 steps per communication step", "fixed",
             "integer", 1, MAX_SUBSTEPS),
)

PLANT_INPUTS = (
    Variable("X", 0.0, "N", "surge force"),
    Variable("M", 0.0, "N.m", "pitch moment"),
    Variable("N", 0.0, "N.m", "yaw moment"),
    Variable("tau_du_ext", 0.0, "N", "additive surge disturbance"),
    Variable("tau_dv_ext", 0.0, "N", "additive sway disturbance"),
    Variable("tau_dw_ext", 0.0, "N", "additive heave disturbance"),
    Variable("tau_dq_ext", 0.0, "N.m", "additive pitch disturbance"),
    Variable("tau_dr_ext", 0.0, "N.m", "additive yaw disturbance"),
)

PLANT_OUTPUTS = (
    *(Variable(n, None, unit, doc) for n, unit, doc in zip(STATE_NAMES, STATE_UNITS, STATE_DOC)),
    Variable("tau_du", None, "N", "true lumped surge disturbance (scenario + external)"),
    Variable("tau_dv", None, "N", "true lumped sway disturbance"),
    Variable("tau_dw", None, "N", "true lumped heave disturbance"),
    Variable("tau_dq", None, "N.m", "true lumped pitch disturbance"),
    Variable("tau_dr", None, "N.m", "true lumped yaw disturbance"),
)

#: Values of the trajectory's ``shape`` selector (an FMI Integer).
SHAPE_CHOICES = ((1, "spiral_44", "variable-pitch spiral, eq. (44)"),
                 (2, "helix_46", "helix, eq. (46)"))

TRAJECTORY_PARAMETERS = (
    Variable("shape", 1, "", "reference trajectory: 1 = spiral eq. (44), 2 = helix eq. (46)",
             "fixed", "integer", 1, 2, SHAPE_CHOICES),
)

TRAJECTORY_OUTPUTS = (
    Variable("x_r", None, "m", "reference position x_r"),
    Variable("y_r", None, "m", "reference position y_r"),
    Variable("z_r", None, "m", "reference position z_r"),
    Variable("xd_r", None, "m/s", "reference velocity x_r'"),
    Variable("yd_r", None, "m/s", "reference velocity y_r'"),
    Variable("zd_r", None, "m/s", "reference velocity z_r'"),
    Variable("xdd_r", None, "m/s2", "reference acceleration x_r''"),
    Variable("ydd_r", None, "m/s2", "reference acceleration y_r''"),
    Variable("zdd_r", None, "m/s2", "reference acceleration z_r''"),
)

PlantParams = params_class("PlantParams", PLANT_PARAMETERS,
                           "Parameters of AUVPlant.fmu (see PLANT_PARAMETERS).")
TrajectoryParams = params_class("TrajectoryParams", TRAJECTORY_PARAMETERS,
                                "Parameters of ReferenceTrajectory.fmu.")
