"""AUV plant model of Yuan et al. (2026): vehicle equations (2)-(3), disturbance
scenarios (45)/(47), reference trajectories (44)/(46) and a plant stepper.

Standard library only: this package runs inside the FMUs, where each build
imports its bundled copy under a package name of its own (see
``fmu_src/runtime/``), so copies of different builds never meet.
"""
__version__ = "0.1.0"
