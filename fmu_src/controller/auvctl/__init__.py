"""Trajectory-tracking control laws of Yuan et al. (2026) for an underactuated
AUV: kinematic law (7), DSC filters (10)-(13), super-twisting observer (21),
ESO (A3), and the dynamic-level laws (A1), (A4), (A5)-(A6), (31)-(33).

FMI-free and standard-library only; :class:`auvctl.controller.Controller`
composes them per method. The FMU slave ``AUVController.py`` only adapts it.
"""
__version__ = "0.1.0"
