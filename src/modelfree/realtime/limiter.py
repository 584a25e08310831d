"""The runner's output stage: finite check, slew limit and clamp, and the controller's limits.

No non-finite value ever leaves for a plant: :class:`OutputLimiter` raises
:class:`~modelfree.realtime.shutdown.ControllerFaultError` for a NaN or infinite
controller output before anything is written (the run then ends with the safe output,
status "controller fault"). The check is the runner's own; it does not rely on the
controller noticing its overflow.

The controller must learn from the input the plant saw. A controller whose own
``params.output_limits`` are looser than the runner's is refused
(:func:`check_controller_limits`), since the runner's clamp would change every saturated
input after the controller stored it. The slew limit (which no controller applies
itself), and the clamp for a controller without readable limits, can still change the
output: :class:`OutputLimiter` warns the first time they do and counts every time.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

from modelfree._validation import bounds, slew_clamp
from modelfree.realtime.settings import RunnerSettings
from modelfree.realtime.shutdown import ControllerFaultError

__all__ = ["OutputLimiter", "changed_message", "check_controller_limits"]


def changed_message(how: str, wanted: float, applied: float) -> str:
    """The warning of the first output the runner ``how`` ("slewed", "clamped") changed."""
    return (
        f"the runner {how} the controller output {wanted!r} to {applied!r}: the controller "
        "learns from its own output, not the applied one (counts in the run's limiter metadata)"
    )


class OutputLimiter:
    """Refuse a non-finite output, slew-limit then clamp it; count and warn when it changes.

    Parameters
    ----------
    settings : RunnerSettings
        Its ``output_limits``, ``slew_rate`` (per second, applied per period) and
        ``safe_output`` (the output before the first cycle, which the slew limit starts
        from).

    Attributes
    ----------
    lo, hi : float
        The clamp's bounds (``-inf``, ``inf`` where open).
    step : float
        The largest change of the output per period (NaN: no slew limit).
    last : float
        The last output applied (held over skipped cycles).
    counts : dict
        Outputs changed by the slew limit (``"slewed"``) and by the clamp (``"clamped"``).
    """

    def __init__(self, settings: RunnerSettings) -> None:
        self.lo, self.hi = bounds(settings.output_limits)
        self.step = math.nan if settings.slew_rate is None else settings.slew_rate * settings.period
        self.last = settings.safe_output
        self.counts = {"clamped": 0, "slewed": 0}

    def __call__(self, u: float) -> float:
        """The output to apply for the controller's ``u``.

        Raises
        ------
        ControllerFaultError
            If ``u`` is NaN or infinite (or not a real number).
        """
        try:
            finite = math.isfinite(u)
        except TypeError:
            finite = False
        if not finite:
            raise ControllerFaultError.not_finite(u)
        slewed, applied = slew_clamp(u, self.last, self.step, self.lo, self.hi)
        if slewed != u:
            self._changed("slewed", u, slewed)
        if applied != slewed:
            self._changed("clamped", slewed, applied)
        self.last = applied
        return applied

    def _changed(self, how: str, wanted: float, applied: float) -> None:
        self.counts[how] += 1
        if self.counts[how] == 1:
            warnings.warn(
                changed_message(how, wanted, applied),
                RuntimeWarning,
                stacklevel=4,  # the runner's loop, past __call__ and the cycle
            )


def check_controller_limits(controller: Any, settings: RunnerSettings) -> None:
    """Refuse a controller whose own output limits are looser than the runner's."""
    own = getattr(getattr(controller, "params", None), "output_limits", None)
    if own is None:
        return
    (lo, hi), (own_lo, own_hi) = settings.output_limits, own
    looser_lo = lo is not None and (own_lo is None or own_lo < lo)
    looser_hi = hi is not None and (own_hi is None or own_hi > hi)
    if looser_lo or looser_hi:
        raise ValueError(
            f"run_loop: the controller's output_limits={tuple(own)!r} are looser than "
            f"RunnerSettings.output_limits={settings.output_limits!r}, so it would learn from "
            f"inputs the plant never saw; build the controller with "
            f"output_limits={settings.output_limits!r}"
        )
