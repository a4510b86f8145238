"""Ocean current of the plant: an irrotational current in the earth frame (Fossen 2021,
Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed., section 10.3) whose
speed is constant or a first-order Gauss-Markov process.

Direction: :func:`auvmodel.vehicle.current_earth` (``beta_c``, ``alpha_c``, Fossen's
notation). Speed: the mean ``V_c`` [m/s] or, when ``sigma_c > 0``, the Gauss-Markov process
of Fossen's section 10.3, ``V' = -(V - V_c) / T_c + w`` with white noise ``w`` scaled so
that the stationary standard deviation is ``sigma_c`` [m/s]. It is discretised exactly at the
communication steps: the speed is held over each step ``[t_k, t_k + h]`` and then

``V_{k+1} = V_c + phi (V_k - V_c) + sigma_c sqrt(1 - phi^2) n_{k+1}``, ``phi = exp(-h / T_c)``,

with ``V_0 = V_c + sigma_c n_0`` (a draw of the stationary distribution, so every ``V_k`` has
mean ``V_c`` and standard deviation ``sigma_c``). ``n_k`` is a standard normal that is a
deterministic function of ``(seed_c, k)`` (:func:`normal`: Box-Muller of a BLAKE2b hash),
so a run is reproducible from its seed whatever the master, and restoring the state
``(k, V_k)`` continues the same sequence. The speed is not clipped: a negative sample
reverses the current (with ``sigma_c`` well below ``V_c`` this is rare). Standard library
only (it runs inside the plant FMU).
"""
import hashlib
import math

from auvmodel.vehicle import current_earth

__all__ = ["OceanCurrent", "normal", "DEFAULT_T_C"]

#: Default Gauss-Markov time constant ``T_c`` [s]: slowly varying compared with the
#: vehicle's own time constants (m1/d1 = 3.1 s, m2/d2 = 2.65 s for ``benchmark``) and
#: shorter than a run (150-200 s) so that the variation shows within one.
DEFAULT_T_C = 100.0

_TWO_53 = float(1 << 53)


def normal(seed, k):
    """The standard normal sample ``n_k`` of seed ``seed`` (int) and index ``k`` (int >= 0):
    Box-Muller ``sqrt(-2 ln u1) cos(2 pi u2)`` of two uniforms in (0, 1) taken from the
    BLAKE2b-128 hash of ``"seed:k"``; the same on every platform and Python build."""
    d = hashlib.blake2b(f"{seed}:{k}".encode(), digest_size=16).digest()
    u1 = ((int.from_bytes(d[:8], "little") >> 11) + 0.5) / _TWO_53
    u2 = (int.from_bytes(d[8:], "little") >> 11) / _TWO_53
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


class OceanCurrent:
    """The current the plant moves in.

    Parameters
    ----------
    V_c : float
        Mean speed [m/s].
    beta_c, alpha_c : float
        Horizontal direction and vertical angle [rad] (:func:`auvmodel.vehicle.current_earth`).
    T_c : float
        Gauss-Markov time constant [s] (> 0; used only with ``sigma_c > 0``).
    sigma_c : float
        Stationary standard deviation of the speed [m/s]; 0 = constant speed ``V_c``.
    seed_c : int
        Seed of the speed's noise.
    k : int, optional
        Index of the current sample (steps taken since the start), with ``V`` its speed:
        the state to continue from (default: the start, ``k = 0`` and ``V_0``).
    V : float, optional

    Attributes
    ----------
    k : int
    V : float
        Speed now [m/s], held over the next step.
    """

    def __init__(self, V_c, beta_c=0.0, alpha_c=0.0, T_c=DEFAULT_T_C, sigma_c=0.0, seed_c=0,
                 k=0, V=None):
        self.V_c, self.beta_c, self.alpha_c = float(V_c), float(beta_c), float(alpha_c)
        self.T_c, self.sigma_c, self.seed_c = float(T_c), float(sigma_c), int(seed_c)
        self.k = int(k)
        if V is None:
            V = self.V_c + self.sigma_c * normal(self.seed_c, 0) if self.sigma_c > 0.0 else self.V_c
        self.V = float(V)
        self._h = self._phi = self._gain = None

    def velocity(self):
        """The earth-frame current ``v_c^n`` [m/s] now (speed :attr:`V`)."""
        return current_earth(self.V, self.beta_c, self.alpha_c)

    def advance(self, h):
        """The speed of the next step, after a step of ``h`` [s] (the exact discretisation
        above; nothing changes with ``sigma_c = 0``)."""
        if self.sigma_c <= 0.0:
            return
        if h != self._h:     # phi = exp(-h/T_c) and sigma_c sqrt(1 - phi^2), once per step size
            self._h, self._phi = h, math.exp(-h / self.T_c)
            self._gain = self.sigma_c * math.sqrt(-math.expm1(-2.0 * h / self.T_c))
        self.k += 1
        self.V = (self.V_c + self._phi * (self.V - self.V_c)
                  + self._gain * normal(self.seed_c, self.k))

    def state(self):
        """``[k, V]``: what :class:`OceanCurrent` needs to continue (the FMU state)."""
        return [self.k, self.V]
