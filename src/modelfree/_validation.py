"""Shared checks that turn bad values into one clear ``ValueError``.

Every message names the offending value, where it came from (``owner.field``)
and what is allowed, so a user reading one line knows what to change.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

Limits = tuple[float | None, float | None]


def require_finite(owner: str, name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{owner}.{name}={value!r} is not a real number") from None
    if not math.isfinite(number):
        raise ValueError(f"{owner}.{name}={value!r} must be finite")
    return number


def require_range(
    owner: str,
    name: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_inclusive: bool = False,
    high_inclusive: bool = True,
) -> float:
    """Check ``low < value <= high`` (inclusivity configurable) and return the float.

    ``None`` bounds are open. The message spells the allowed interval in the
    usual bracket notation, e.g. ``(0, 2]``.
    """
    number = require_finite(owner, name, value)
    too_low = low is not None and (number < low if low_inclusive else number <= low)
    too_high = high is not None and (number > high if high_inclusive else number >= high)
    if too_low or too_high:
        left = "[" if low_inclusive else "("
        right = "]" if high_inclusive else ")"
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        raise ValueError(
            f"{owner}.{name}={value!r} is outside the allowed range {left}{lo}, {hi}{right}"
        )
    return number


def require_int(owner: str, name: str, value: Any, *, minimum: int) -> int:
    """Check that ``value`` is an integer (not a bool) of at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or int(value) != value:
        raise ValueError(f"{owner}.{name}={value!r} must be an integer >= {minimum}")
    if value < minimum:
        raise ValueError(f"{owner}.{name}={value!r} must be an integer >= {minimum}")
    return int(value)


def require_limits(owner: str, value: Any) -> Limits:
    """Validate an ``output_limits`` pair ``(lo, hi)`` where either may be ``None``."""
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 2:
        raise ValueError(
            f"{owner}.output_limits={value!r} must be a pair (lo, hi); use None for no bound"
        )
    lo, hi = (None if v is None else require_finite(owner, "output_limits", v) for v in value)
    if lo is not None and hi is not None and lo >= hi:
        raise ValueError(f"{owner}.output_limits={value!r} needs lo < hi")
    return lo, hi


def clip(value: float, lo: float, hi: float) -> float:
    """``value`` limited to ``[lo, hi]``; an infinite bound is open, NaN passes through.

    The one output clamp of the package: the Python classes call it (through
    :func:`clamp`) and the compiled kernels compile it.
    """
    if value > hi:
        return hi
    if value < lo:
        return lo
    return value


def all_finite(values: Any, n: int) -> bool:
    """Whether ``values[0:n]`` are all finite (any indexable of floats; kernels compile it)."""
    for i in range(n):  # noqa: SIM110 (numba compiles no generators here)
        if not math.isfinite(values[i]):
            return False
    return True


def non_finite_update(owner: str, step: int) -> ValueError:
    """The error of a step whose own update is not finite although its inputs are.

    Raised (not returned) by every controller whose arithmetic overflows from finite
    inputs (e.g. a measurement of 1e308 followed by -1e308): the step's result is
    rejected and the controller's state left as it was, so a caller may hold the
    last output and go on.
    """
    return ValueError(
        f"{owner}.step: the update at step {step} is not finite (an overflow from finite "
        "inputs: check their scale and the parameters); controller state is unchanged"
    )


def slew_clamp(u: float, last: float, step: float, lo: float, hi: float) -> tuple[float, float]:
    """The real-time runner's output stage on a finite ``u``: ``(slewed, applied)``.

    ``slewed`` is ``u`` kept within ``step`` of the last output ``last`` (a NaN ``step``
    sets no slew limit), ``applied`` is ``slewed`` clamped to ``[lo, hi]``, both by
    :func:`clip`. The Python engine's :class:`~modelfree.realtime.limiter.OutputLimiter`
    calls it and the compiled cycle compiles it.
    """
    slewed = u if math.isnan(step) else clip(u, last - step, last + step)
    return slewed, clip(slewed, lo, hi)


def bounds(limits: Limits) -> tuple[float, float]:
    """``output_limits`` as floats for :func:`clip`: ``None`` becomes ``-inf`` / ``inf``."""
    lo, hi = limits
    return -math.inf if lo is None else float(lo), math.inf if hi is None else float(hi)


def clamp(value: float, limits: Limits) -> float:
    """Clamp a float to ``limits``; ``None`` bounds are open (:func:`clip`)."""
    lo, hi = bounds(limits)
    return clip(value, lo, hi)


def require_within_limits(owner: str, name: str, value: float, limits: Limits) -> float:
    """Raise if ``value`` lies outside ``limits`` (used for initial inputs)."""
    if clamp(value, limits) != value:
        raise ValueError(f"{owner}.{name}={value!r} lies outside output_limits={limits!r}")
    return value


def measurement(owner: str, name: str, value: Any, step: int) -> float:
    """Check a per-step scalar signal (measurement or reference) is finite.

    The message names the step so a caller can locate the bad sample.
    """
    if value.__class__ is float and -math.inf < value < math.inf:
        return value  # the common case, decided without a conversion
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(
            f"{owner}.step: {name}={value!r} at step {step} is not a real number"
        ) from None
    if not math.isfinite(number):
        raise ValueError(
            f"{owner}.step: {name}={value!r} at step {step} must be finite; "
            "controller state is unchanged"
        )
    return number


def plant_input(owner: str, value: Any, step: int, unit: str = "") -> float:
    """Check a plant's input ``u`` is a finite real number (the plant's state untouched).

    The message names the plant, the value and the step (and ``unit``, if given).
    """
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{owner}.step: u={value!r} at step {step} is not a real number") from None
    if not math.isfinite(number):
        unit = f" ({unit})" if unit else ""
        raise ValueError(
            f"{owner}.step: u={value!r} at step {step} is not finite{unit}; "
            "plant state is unchanged"
        )
    return number


def measurement_vector(
    owner: str, name: str, value: Any, sizes: tuple[int, ...], step: int, *, by_entry: bool = False
) -> np.ndarray:
    """Check a per-step vector signal has an allowed number of finite entries.

    Parameters
    ----------
    owner, name : str
        Named in the messages as ``owner.step: name=value at step k ...``.
    value : array_like
        The signal.
    sizes : tuple of int
        Allowed numbers of entries.
    step : int
        Step index named in the messages.
    by_entry : bool
        If True, ``value`` may have any shape and each entry is checked with
        :func:`measurement`, so a bad entry is named on its own (``name[i]``).
        Otherwise ``value`` must be a scalar or 1-D and the whole of it is named.

    Returns
    -------
    numpy.ndarray
        The entries as a new 1-D float array (never a view of ``value``).

    Raises
    ------
    ValueError
        If the number of entries is not in ``sizes`` or an entry is not a
        finite real number.
    """
    if by_entry:
        array = np.ravel(np.asarray(value, dtype=object))
    else:
        try:
            array = np.array(value, dtype=float)  # a copy: a caller's buffer may change later
        except (TypeError, ValueError):
            raise ValueError(
                f"{owner}.step: {name}={value!r} at step {step} is not a real array"
            ) from None
    if array.ndim > 1 or array.size not in sizes:
        allowed = " or ".join(str(s) for s in sizes)
        raise ValueError(
            f"{owner}.step: {name}={value!r} at step {step} must have {allowed} entries"
        )
    if by_entry:
        return np.array([measurement(owner, f"{name}[{i}]", v, step) for i, v in enumerate(array)])
    if not np.all(np.isfinite(array)):
        raise ValueError(
            f"{owner}.step: {name}={value!r} at step {step} must be finite; "
            "controller state is unchanged"
        )
    return array.reshape(array.size)
