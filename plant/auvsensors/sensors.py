"""Navigation sensors: the measured state ``y_k = x_{k-D} + sigma * n_k`` of the true
vehicle state ``x`` sampled at the communication points ``t_k = t0 + k h`` (SPEC section 6, NavigationSensors.fmu).

* Sampling (SPEC section 4, the controller's sampled-data semantic): the measurement
  of step ``k`` is computed from the true state at ``t_k`` and held over the step.
* Transport delay: ``D = delay / h`` whole steps (:func:`delay_steps`); the delay line
  starts filled with the first state it receives, the state at ``t0``, so for
  ``k < D`` the measurement is the state at ``t0`` (with the noise of step ``k``).
* Noise: white, Gaussian, independent per channel, standard deviation ``sigma_position``
  [m] on ``x y z``, ``sigma_attitude`` [rad] on ``theta psi``, ``sigma_velocity`` [m/s]
  on ``u v w``, ``sigma_rate`` [rad/s] on ``q r``. The standard normal sample of step
  ``k`` and channel ``i`` is a function of ``(seed, k, i)`` only (:func:`normals`:
  counter-based, SHAKE-128 of ``(seed, k)`` then the Box-Muller transform, G. E. P. Box
  and M. E. Muller, Ann. Math. Statist. 29 (1958) 610-611), so every master, and a
  restored FMU state, give the same noise.
* With every ``sigma`` 0 and ``delay`` 0 the measurement is the true state bit for bit
  (a channel with ``sigma = 0`` is copied, never added to: ``-0.0 + 0.0`` would be
  ``+0.0``).

Standard library only.
"""
from collections import deque
import hashlib
import math
import struct

from .interface import CHANNELS, MAX_DELAY_STEPS, SIGMA_OF_CHANNEL

__all__ = ["normals", "delay_steps", "step_index", "Sensor"]

_KEY = struct.Struct("<qq")
_TWO_PI = 2.0 * math.pi
_U53 = 2.0 ** -53
#: Relative tolerance of "delay is a multiple of h" and of "h stays the same".
STEP_TOLERANCE = 1e-9


def normals(seed, k, n=len(CHANNELS)):
    """The standard normal samples of step ``k`` for channels ``0 .. n-1`` (a list), a
    function of ``(seed, k, channel)`` only.

    Counter-based: the SHAKE-128 digest (FIPS 202) of ``(seed, k)`` (two little-endian
    int64) read as 64-bit words ``w_0, w_1, ...``; pair ``j`` of uniforms
    ``u = ((w >> 11) + 1/2) 2**-53`` in (0, 1) from ``(w_2j, w_2j+1)`` gives, by the
    Box-Muller transform (Box and Muller 1958), channel ``2j`` as
    ``sqrt(-2 ln u1) cos(2 pi u2)`` and channel ``2j + 1`` as the same with ``sin``.
    SHAKE's output is a stream: channel ``i`` does not depend on ``n``.

    Parameters
    ----------
    seed : int
        The sensor's ``seed`` (int32).
    k : int
        Step index from the start time, ``round((t_k - t0) / h)`` (:func:`step_index`).
    n : int
        Number of channels.
    """
    pairs = (n + 1) // 2
    w = struct.unpack(f"<{2 * pairs}Q", hashlib.shake_128(_KEY.pack(seed, k)).digest(16 * pairs))
    out = []
    for j in range(0, 2 * pairs, 2):
        r = math.sqrt(-2.0 * math.log(((w[j] >> 11) + 0.5) * _U53))
        a = _TWO_PI * (((w[j + 1] >> 11) + 0.5) * _U53)
        out.append(r * math.cos(a))
        out.append(r * math.sin(a))
    return out[:n]


def step_index(t, t0, h):
    """The step index ``k = round((t - t0) / h)`` of the communication point ``t``
    (robust to the rounding of ``t`` by the master)."""
    return int(round((t - t0) / h))


def delay_steps(delay, h):
    """The delay in whole communication steps, ``D = delay / h``.

    Raises
    ------
    ValueError
        ``delay / h`` is not an integer within :data:`STEP_TOLERANCE` (relative), or
        above :data:`auvsensors.interface.MAX_DELAY_STEPS`; the message names both.
    """
    ratio = delay / h
    n = round(ratio)
    if abs(ratio - n) > STEP_TOLERANCE * max(1.0, n):
        lo, hi = math.floor(ratio) * h, math.ceil(ratio) * h
        raise ValueError(f"delay = {delay!r} s is not a multiple of the communication step "
                         f"h = {h!r} s (delay / h = {ratio:.6g}); use delay = {lo:.12g} or "
                         f"{hi:.12g} s, or a step that divides it")
    if n > MAX_DELAY_STEPS:
        raise ValueError(f"delay = {delay!r} s is {n} communication steps of h = {h!r} s, more "
                         f"than {MAX_DELAY_STEPS}")
    return int(n)


class Sensor:
    """The sensor of one run: parameters, the communication step once known, the delay line.

    Parameters
    ----------
    params : auvsensors.interface.SensorParams
    t0 : float
        Start time [s] (step index 0).
    h : float or None
        Communication step [s]; None until the first :meth:`step`.
    line : sequence of sequences or None
        The delay line, oldest first (at most ``D + 1`` states); None = empty.
    """

    def __init__(self, params, t0=0.0, h=None, line=None):
        self.params = params
        self.t0 = t0
        # (channel index, sigma) of the noisy channels
        self.noisy = tuple((i, getattr(params, SIGMA_OF_CHANNEL[c])) for i, c in enumerate(CHANNELS)
                           if getattr(params, SIGMA_OF_CHANNEL[c]) > 0.0)
        self.n_normals = 1 + max((i for i, _ in self.noisy), default=-1)
        self.h = h
        self.D = None if h is None else delay_steps(params.delay, h)
        self.line = deque((tuple(x) for x in (line or ())),
                          maxlen=None if self.D is None else self.D + 1)

    def measure(self, x, k):
        """``x`` (the delayed true state, in CHANNELS order) plus the noise of step ``k``."""
        if not self.noisy:
            return tuple(x)
        n = normals(self.params.seed, k, self.n_normals)
        y = list(x)
        for i, s in self.noisy:
            y[i] = x[i] + s * n[i]
        return tuple(y)

    def step(self, x, t, h):
        """The measurement of step ``k`` (at ``t = t_k``) from the true state ``x`` at
        ``t_k``: pushes ``x`` into the delay line and returns ``x_{k-D}`` (``x_0`` while
        ``k < D``) plus the noise of step ``k``.

        Raises
        ------
        ValueError
            A non-finite input, ``delay`` not a multiple of ``h`` (first step), or ``h``
            not the step of the first call; the sensor is left as it was.
        """
        if not math.isfinite(sum(x)):          # fast path: all finite (a sum may overflow)
            bad = ", ".join(f"{c} = {v!r}" for c, v in zip(CHANNELS, x) if not math.isfinite(v))
            if bad:
                raise ValueError(f"input(s) not finite: {bad}")
        if self.h is None:
            D = delay_steps(self.params.delay, h)
            self.h, self.D = h, D
            self.line = deque(maxlen=D + 1)
        elif abs(h - self.h) > STEP_TOLERANCE * self.h:
            raise ValueError(f"communication step h = {h!r} s differs from the first step's "
                             f"{self.h!r} s: the delay and the noise are counted in steps of a "
                             "constant h")
        line = self.line
        if self.D == 0:
            delayed = x
        else:
            line.append(tuple(x))
            delayed = line[0]
        return self.measure(delayed, step_index(t, self.t0, self.h))

    def state(self):
        """The step and the delay line (JSON-serialisable; the parameters are the caller's)."""
        return {"h": self.h, "line": [list(x) for x in self.line]}

