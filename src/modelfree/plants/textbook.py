"""SISO example plants of Hou & Jin's textbook, chapter 4.

Reference: Hou, Z. and Jin, S., *Model Free Adaptive Control: Theory and
Applications*, CRC Press / Science Press, 2013, chapter 4 (the simulation
examples of the CFDL, PFDL and FFDL schemes).

All three plants are discrete-time difference equations: the sample period is
``dt = 1.0`` (one sample, so time t = k) and the input u and output y are
dimensionless. The returned measurement is ``y + noise`` with optional seeded
Gaussian noise (``noise_std``); the noise never enters the dynamics. Samples
before ``reset`` (y(-1), y(-2), u(-1), ...) are zero; y(0) is ``y0``.

The book's desired trajectories for these examples are
:func:`modelfree.signals.hou_jin_example_41` and
:func:`modelfree.signals.hou_jin_example_42`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from modelfree._validation import plant_input, require_finite, require_range

__all__ = ["HouCubic", "HouSwitched", "HouTimeVarying"]


def matlab_round(x: float) -> int:
    """Round half away from zero, as MATLAB's ``round`` (the books' scripts use it)."""
    return int(math.copysign(math.floor(abs(x) + 0.5), x))


# The difference equations, as plain functions of floats: the classes below call them
# and the compiled kernels (modelfree.kernels.textbook) compile them.


def cubic_next(y: float, u: float) -> float:
    """``y(k+1) = y(k)/(1 + y(k)^2) + u(k)^3``, the cube as ``u*u*u`` (two roundings).

    ``u*u*u`` rather than ``u**3`` (one correctly rounded power): the two differ in
    the last bit for about a quarter of inputs, and the product is what the compiled
    kernel computes fast, so both paths use it.
    """
    return y / (1.0 + y * y) + u * u * u


def time_varying_next(y: float, y1: float, y2: float, u: float, u1: float, gain: float) -> float:
    """Second regime of :class:`HouTimeVarying` (k > 500), with the gain a(k)."""
    return (y * y1 * y2 * u1 * (y2 - 1.0) + gain * u) / (1.0 + y1 * y1 + y2 * y2)


def switched_next(y: float, y1: float, y2: float, u: float, u1: float, early: bool) -> float:
    """:class:`HouSwitched`: the first regime if ``early`` (k <= 500), else the second."""
    if early:
        return 5.0 * y * y1 / (1.0 + y * y + y1 * y1 + y2 * y2) + u + 1.1 * u1
    half = 0.5 * (y + y1)
    coupling = 0.7 * math.sin(half) * math.cos(half)
    return 2.5 * y * y1 / (1.0 + y * y + y1 * y1) + 1.2 * u + 1.4 * u1 + coupling


class _TextbookPlant(ABC):
    """Shared state handling: output and input history, noise, validation."""

    dt = 1.0

    def __init__(self, y0: float = 0.0, noise_std: float = 0.0) -> None:
        name = type(self).__name__
        self._y0 = require_finite(name, "y0", y0)
        self._noise_std = require_range(name, "noise_std", noise_std, low=0.0, low_inclusive=True)
        self.reset()

    @property
    def y0(self) -> float:
        """Initial output y(0)."""
        return self._y0

    @property
    def noise_std(self) -> float:
        """Standard deviation of the additive Gaussian measurement noise."""
        return self._noise_std

    @property
    def k(self) -> int:
        """Time index of the next input: the plant has taken ``k`` steps since reset."""
        return self._k

    @property
    def output(self) -> float:
        """The noise-free output y(k)."""
        return self._y[0]

    def reset(self, seed: int | None = None) -> float:
        """Return to y(0) = ``y0`` with zero history and reseed the noise.

        Parameters
        ----------
        seed : int, optional
            Seed of the measurement-noise generator (``numpy.random.default_rng``).

        Returns
        -------
        float
            The measured y(0).
        """
        self._rng = np.random.default_rng(seed)
        self._y = [self._y0, 0.0, 0.0]  # y(k), y(k-1), y(k-2)
        self._u = [0.0, 0.0]  # u(k-1), u(k-2)
        self._k = 0
        return self._measure()

    def step(self, u: float) -> float:
        """Apply u(k) and return the measured y(k+1).

        Raises
        ------
        ValueError
            If ``u`` is NaN, infinite or not a number; the state is unchanged.
        """
        u = plant_input(type(self).__name__, u, self._k)
        y_next = self._next(u)
        self._y = [y_next, *self._y[:2]]
        self._u = [u, self._u[0]]
        self._k += 1
        return self._measure()

    def draw_noise(self, n: int) -> np.ndarray:
        """The standard normal samples of the next ``n`` measurements, from the plant's generator.

        Advances the generator exactly as ``n`` calls of :meth:`step` do (no draw
        without noise), so the compiled loop can apply them in place of the steps.
        """
        if self._noise_std == 0.0:
            return np.zeros(n)
        return self._rng.standard_normal(n)

    def _measure(self) -> float:
        if self._noise_std == 0.0:
            return self._y[0]
        return self._y[0] + self._noise_std * float(self._rng.standard_normal())

    @abstractmethod
    def _next(self, u: float) -> float:
        """Noise-free y(k+1) from the stored history and u(k)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(y0={self._y0!r}, noise_std={self._noise_std!r})"


class HouCubic(_TextbookPlant):
    """The classic nonlinear example ``y(k+1) = y(k)/(1 + y(k)^2) + u(k)^3``.

    First regime of Hou & Jin (2013) Example 4.1 (chapter 4, CFDL-MFAC), itself
    taken from Narendra & Parthasarathy (1990). The static gain du -> dy is
    ``3u^2 >= 0``, so a positive PPD estimate fits it.

    Parameters
    ----------
    y0 : float
        Initial output y(0) (dimensionless).
    noise_std : float
        Standard deviation of the measurement noise; >= 0 (0: noise-free).
    """

    def _next(self, u: float) -> float:
        return cubic_next(self._y[0], u)


class HouTimeVarying(_TextbookPlant):
    """Hou & Jin (2013) Example 4.1: a nonlinear plant whose structure and gain change.

    ::

        y(k+1) = y(k)/(1 + y(k)^2) + u(k)^3                               k <= 500
        y(k+1) = (y(k) y(k-1) y(k-2) u(k-1) (y(k-2) - 1) + a(k) u(k))
                 / (1 + y(k-1)^2 + y(k-2)^2)                              k > 500

    with the time-varying gain ``a(k) = round(k/500)`` (half away from zero, as
    MATLAB rounds): 1 for 500 < k < 750, 2 for 750 <= k < 1250, ... The order
    and relative degree change at k = 500, which the MFAC schemes do not need
    to know. Public re-implementations of the example disagree on a(k): some
    use ``1 + round(k/500)``; ``gain_offset=1`` gives that variant.

    Parameters
    ----------
    y0 : float
        Initial output y(0) (dimensionless).
    noise_std : float
        Standard deviation of the measurement noise; >= 0.
    gain_offset : float
        Added to ``round(k/500)`` in a(k); 0 (the book's form) by default.
    """

    switch_step = 500

    def __init__(self, y0: float = 0.0, noise_std: float = 0.0, gain_offset: float = 0.0) -> None:
        self._gain_offset = require_finite("HouTimeVarying", "gain_offset", gain_offset)
        super().__init__(y0, noise_std)

    def gain(self, k: int) -> float:
        """The time-varying gain a(k) = gain_offset + round(k/500)."""
        return self._gain_offset + matlab_round(k / self.switch_step)

    def _next(self, u: float) -> float:
        y, y1, y2 = self._y
        if self._k <= self.switch_step:
            return cubic_next(y, u)
        return time_varying_next(y, y1, y2, u, self._u[0], self.gain(self._k))

    def __repr__(self) -> str:
        return (
            f"HouTimeVarying(y0={self._y0!r}, noise_std={self._noise_std!r}, "
            f"gain_offset={self._gain_offset!r})"
        )


class HouSwitched(_TextbookPlant):
    """Switched nonlinear example with input memory, Hou & Jin (2013) chapter 4.

    ::

        y(k+1) = 5 y(k) y(k-1) / (1 + y(k)^2 + y(k-1)^2 + y(k-2)^2)
                 + u(k) + 1.1 u(k-1)                                        k <= 500
        y(k+1) = 2.5 y(k) y(k-1) / (1 + y(k)^2 + y(k-1)^2)
                 + 1.2 u(k) + 1.4 u(k-1)
                 + 0.7 sin(0.5 (y(k) + y(k-1))) cos(0.5 (y(k) + y(k-1)))    k > 500

    The nonlinear benchmark used with Example 4.2 of the book (and with the PFDL
    examples): u(k-1) enters with a larger weight than u(k), which is what
    motivates the partial-form linearisation. Public re-implementations differ
    on the u(k-1) coefficient of the first regime (1.1 or 1.2); this class uses 1.1.

    Parameters
    ----------
    y0 : float
        Initial output y(0) (dimensionless).
    noise_std : float
        Standard deviation of the measurement noise; >= 0.
    """

    switch_step = 500

    def _next(self, u: float) -> float:
        y, y1, y2 = self._y
        return switched_next(y, y1, y2, u, self._u[0], self._k <= self.switch_step)
