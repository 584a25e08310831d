"""What the compiled cycle needs from a backend, and its defaults.

Each backend that runs compiled has an adapter (:mod:`~modelfree.realtime.engine.sim`,
:mod:`~modelfree.realtime.engine.udp`, :mod:`~modelfree.realtime.engine.daq`), built
once the backend is open. It gives the cycle its fields of the cycle array, its handles
and C functions (and, in-process, the plant's kernel, array and noise), and after the
run writes the cycle's state back into the backend, so the backend's own ``release``
and ``close`` end the run as in the Python engine.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from modelfree.realtime.engine.compiled.sim import no_plant

__all__ = ["CyclePlant"]


class CyclePlant:
    """Defaults of a backend adapter: no plant kernel, handles or C functions of its own."""

    kind: int
    step: Any = staticmethod(no_plant)
    q: np.ndarray = np.zeros(1)
    noise: Any = None

    def settings(self) -> dict[str, float]:
        """Fields of the cycle array this backend sets."""
        return {}

    def clock(self, clock: Any) -> dict[str, float] | None:
        """The cycle's clock fields if this backend paces the run with ``clock``, else None."""
        return None

    def handles(self, table: np.ndarray) -> None:
        """Fill this backend's slots of the handle table."""

    def functions_into(self, table: np.ndarray) -> None:
        """Fill this backend's slots of the C function table."""

    def sync(self, s: np.ndarray) -> None:
        """Write the cycle's state back into the backend."""

    def cause(self, status: int, s: np.ndarray, inbox: np.ndarray) -> BaseException | None:
        """The exception the Python backend raises for this stop, if the stop is the backend's."""
        return None
