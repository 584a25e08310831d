"""The in-process emulated plant in the compiled cycle: the rule of ``EmulatedPlant``.

The plant is its registered compiled step (:data:`~modelfree.kernels.contract.PLANT`,
``step(q, u, z) -> y``) over its array ``q``, packed from the Python plant just reset.
As :class:`~modelfree.realtime.emulator.EmulatedPlant`: ``index`` is the cycle of the
latest measurement ``y``; ``write(u)`` steps once, ``hold(n)`` steps ``n`` times with
the last input (the cycle holds only after a write, so the emulator's refusal of a
hold before any input cannot arise here). The measurement noise of
y(j) is ``noise[j % len(noise)]``, a ring the supervisor fills ahead of the cycle.
"""

from __future__ import annotations

import math

from modelfree.kernels._cache import kernel
from modelfree.realtime.engine.compiled.state import STOPS, C

__all__ = ["hold", "no_plant", "read", "write"]


@kernel
def read(s) -> float:
    """The latest measurement; ``seq`` is the plant's cycle index."""
    s[C.seq] = s[C.index]
    return s[C.y]


@kernel
def write(s, plant, q, noise, u: float) -> None:
    """Step the plant one cycle with ``u``."""
    j = int(s[C.index]) + 1
    s[C.y] = plant(q, u, noise[j % noise.shape[0]])
    s[C.index] = j
    s[C.has_input] = 1.0


@kernel
def hold(s, plant, q, noise, n: int) -> int:
    """Step the plant ``n`` cycles with the last input; a stop code."""
    u = s[C.last_u]
    for _ in range(n):
        j = int(s[C.index]) + 1
        s[C.y] = plant(q, u, noise[j % noise.shape[0]])
        s[C.index] = j
    return STOPS.completed


@kernel
def no_plant(q, u: float, z: float) -> float:
    """The plant argument of a cycle whose plant is not in-process (never called);
    :data:`~modelfree.kernels.contract.PLANT`."""
    return math.nan
