"""Navigation-sensor model of ``NavigationSensors.fmu`` (SPEC section 6, NavigationSensors.fmu): the measured
vehicle state, the true state with white Gaussian noise per channel and a transport delay.

Standard library only, and independent of the plant and the controller packages: the
sensor FMU bundles this package and :mod:`fmislave` and nothing else (no vehicle
equations). Inside the FMU each build imports its bundled copy under a package name
of its own (see ``fmu_src/runtime/``).
"""
__version__ = "0.1.0"
