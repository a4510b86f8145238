"""The vehicle model of Yuan et al. (2026), eqs. (1)-(3): shared by the plant
(which integrates it) and the controller (whose nominal model it is).

Standard library only: it runs inside the FMUs. Neither the controller nor the
plant depends on the other; both depend on this package.
"""
__version__ = "0.2.0"
