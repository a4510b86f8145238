"""AUV plant model of Yuan et al. (2026): vehicle equations (2)-(3), disturbance
scenarios (45)/(47), reference trajectories (44)/(46) and a plant stepper.

Standard library only: this package is bundled, byte-identical, in every FMU
of the project (see :mod:`auvplant.bundle`).
"""
__version__ = "0.1.0"
