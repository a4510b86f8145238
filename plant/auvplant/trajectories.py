"""Reference trajectories (44) and (46) with analytic velocity and acceleration.

Each function returns ``(x_r, y_r, z_r, xd_r, yd_r, zd_r, xdd_r, ydd_r,
zdd_r)`` [m, m/s, m/s^2] at time ``t`` [s] (earth frame, z positive down).
"""
import math

__all__ = ["spiral_44", "helix_46", "SHAPES"]


def spiral_44(t):
    """Variable-pitch spiral of eq. (44) (case 1):
    ``x_r = 40 sin(0.05 t)``, ``y_r = 40 cos(0.05 t)``, ``z_r = 10 sin(0.1 t)``."""
    s, c = math.sin(0.05 * t), math.cos(0.05 * t)
    s2, c2 = math.sin(0.1 * t), math.cos(0.1 * t)
    return (40.0 * s, 40.0 * c, 10.0 * s2,
            2.0 * c, -2.0 * s, c2,
            -0.1 * s, -0.1 * c, -0.1 * s2)


def helix_46(t):
    """Helix of eq. (46) (case 2):
    ``x_r = 40 cos(0.05 t)``, ``y_r = 40 sin(0.05 t)``, ``z_r = -2 - 0.2 t``."""
    s, c = math.sin(0.05 * t), math.cos(0.05 * t)
    return (40.0 * c, 40.0 * s, -2.0 - 0.2 * t,
            -2.0 * s, 2.0 * c, -0.2,
            -0.1 * c, -0.1 * s, 0.0)


#: ``shape`` parameter of ReferenceTrajectory.fmu -> trajectory function.
SHAPES = {1: spiral_44, 2: helix_46}

