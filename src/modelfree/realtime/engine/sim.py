"""The in-process backend in the compiled cycle: its plant's kernel and noise.

A :class:`~modelfree.realtime.SimBackend` runs compiled when its plant has a registered
SISO kernel (:mod:`modelfree.kernels.registry`). The plant is reset by the backend's
``open`` as in the Python engine; its kernel array is packed from the plant just reset,
and the cycle steps that array, not the Python object, which stays in its reset state.
After the run :meth:`SimPlant.sync` gives the backend's emulator the cycle's index,
measurement and held input, so ``release`` (the shutdown) reports the plant's count.

Noise: the measurement noise the Python plant would draw is streamed to the cycle in
chunks from the plant's own generator (:class:`NoiseSupply`), so a run of any length
holds a bounded ring of it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from modelfree.kernels import registry
from modelfree.realtime.backends.sim import SimBackend
from modelfree.realtime.engine.compiled.state import SIM, C
from modelfree.realtime.engine.plant import CyclePlant

__all__ = ["NOISE_CHUNK", "NoiseSupply", "SimPlant"]

NOISE_CHUNK = 2**16
"""Noise samples drawn at a time."""


class NoiseSupply:
    """The standard normal samples of y(1), y(2), ... of a plant just reset, in order.

    Drawn :data:`NOISE_CHUNK` at a time by the plant kernel's ``noise(plant, n)``, from
    the plant's own generator, which advances as the Python plant's steps would advance
    it; so chunk after chunk is the noise the Python plant would have measured with.
    """

    def __init__(self, kernel: registry.PlantKernel, plant: Any) -> None:
        self.kernel, self.plant = kernel, plant
        self.next = 1  # the measurement the next chunk starts at
        self.chunk = np.zeros(0)

    def fill(self, ring: np.ndarray, start: int, stop: int) -> None:
        """Put the samples of y(start) .. y(stop - 1) at their slots ``j % len(ring)``.

        y(0) was measured by the plant's reset: its slot holds 0.
        """
        j = max(start, 1)
        while j < stop:
            offset = j - (self.next - len(self.chunk))
            if offset >= len(self.chunk):
                self.chunk = self.kernel.noise(self.plant, NOISE_CHUNK)
                self.next += NOISE_CHUNK
                continue
            slot = j % len(ring)
            take = min(stop - j, len(self.chunk) - offset, len(ring) - slot)
            ring[slot : slot + take] = self.chunk[offset : offset + take]
            j += take


class SimPlant(CyclePlant):
    """A :class:`~modelfree.realtime.SimBackend`, opened, as the compiled cycle's plant."""

    kind = SIM

    def __init__(self, backend: SimBackend) -> None:
        self.backend = backend
        self.kernel = registry.plant_kernel(backend.plant)
        self.step = self.kernel.step
        self.q = self.kernel.pack(backend.plant)
        self.noise = NoiseSupply(self.kernel, backend.plant)

    def settings(self) -> dict[str, float]:
        """The cycle's plant fields: cycle 0 with y(0), no input yet."""
        return {"index": self.backend.emulator.index, "y": float(self.backend.emulator.y)}

    def sync(self, s: np.ndarray) -> None:
        """Give the backend's emulator the cycle's index, measurement and held input."""
        emulator = self.backend.emulator
        emulator.index, emulator.y = int(s[C.index]), float(s[C.y])
        if s[C.has_input]:
            emulator.u = float(s[C.last_u])
        self.backend.seq = int(s[C.seq])
