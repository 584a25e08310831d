"""The in-process backend in the compiled cycle: its plant's kernel and noise.

A :class:`~modelfree.realtime.SimBackend` runs compiled when its plant has a registered
SISO kernel (:mod:`modelfree.kernels.registry`). The plant is reset by the backend's
``open`` as in the Python engine; its kernel array is packed from the plant just reset,
and the cycle steps that array, not the Python object, which stays in its reset state.
After the run :meth:`SimPlant.sync` gives the backend's emulator the cycle's index,
measurement and held input, so ``release`` (the shutdown) reports the plant's count.

Noise: the measurement noise the Python plant would draw is streamed to the cycle in
chunks (:class:`NoiseSupply`), so a run of any length holds a bounded ring of it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from modelfree.kernels import registry
from modelfree.realtime.backends.sim import SimBackend
from modelfree.realtime.emulator import NoInputToHoldError
from modelfree.realtime.engine.compiled.state import SIM, STOPS, C
from modelfree.realtime.engine.plant import CyclePlant

__all__ = ["NOISE_CHUNK", "NoiseSupply", "SimPlant", "sim_unsupported"]

NOISE_CHUNK = 2**16
"""Noise samples drawn at a time (a multiple of the piezo stage's block of 4096)."""


def sim_unsupported(backend: SimBackend) -> str:
    """Why this in-process backend cannot run compiled, or "" if it can."""
    kernel = registry.plant_kernel(backend.plant)
    name = type(backend.plant).__name__
    if kernel is None:
        return f"the plant {name} has no compiled kernel"
    if backend.seed is None and kernel.noisy(backend.plant):
        return f"the plant {name} draws noise and SimBackend has no seed to replay it from"
    problem = NoiseSupply(kernel, backend.plant, backend.seed).check()
    return f"the plant {name}: {problem}" if problem else ""


class NoiseSupply:
    """The standard normal samples of y(0), y(1), ... of a plant reset with ``seed``.

    Drawn :data:`NOISE_CHUNK` at a time from one generator, through the plant kernel's
    ``noise(plant, seed, n)``, given the generator in place of the seed (which
    ``numpy.random.default_rng`` returns unchanged), so chunk after chunk continues the
    plant's own sequence; :meth:`check` confirms that the kernel draws that way.
    """

    def __init__(self, kernel: registry.PlantKernel, plant: Any, seed: int | None) -> None:
        self.kernel, self.plant, self.seed = kernel, plant, seed
        self.noisy = kernel.noisy(plant)
        self.generator = np.random.default_rng(seed)
        self.drawn = 0
        self.chunk = np.zeros(0)

    def check(self) -> str:
        """Why the chunks would not be the plant's sequence, or "" if they are."""
        if not self.noisy:
            return ""
        whole = self.kernel.noise(self.plant, self.seed, 2 * NOISE_CHUNK)
        generator = np.random.default_rng(self.seed)
        try:
            chunks = [self.kernel.noise(self.plant, generator, NOISE_CHUNK) for _ in range(2)]
        except (TypeError, ValueError) as error:
            return f"its noise cannot be drawn in chunks ({type(error).__name__}: {error})"
        if not np.array_equal(np.concatenate(chunks), whole):
            return "its noise drawn in chunks is not its noise drawn at once"
        return ""

    def fill(self, ring: np.ndarray, start: int, stop: int) -> None:
        """Put the samples of y(start) .. y(stop - 1) at their slots ``j % len(ring)``."""
        if not self.noisy:
            return
        j = start
        while j < stop:
            offset = j - (self.drawn - len(self.chunk))
            if offset >= len(self.chunk):
                self.chunk = self.kernel.noise(self.plant, self.generator, NOISE_CHUNK)
                self.drawn += NOISE_CHUNK
                continue
            take = min(stop - j, len(self.chunk) - offset, len(ring) - j % len(ring))
            ring[j % len(ring) : j % len(ring) + take] = self.chunk[offset : offset + take]
            j += take


class SimPlant(CyclePlant):
    """A :class:`~modelfree.realtime.SimBackend`, opened, as the compiled cycle's plant."""

    kind = SIM

    def __init__(self, backend: SimBackend) -> None:
        self.backend = backend
        self.kernel = registry.plant_kernel(backend.plant)
        self.step = self.kernel.step
        self.q = self.kernel.pack(backend.plant)
        self.noise = NoiseSupply(self.kernel, backend.plant, backend.seed)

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

    def cause(self, status: int, s: np.ndarray, inbox: np.ndarray) -> BaseException | None:
        """The exception the Python backend raises for this stop, if it is the backend's."""
        if status == STOPS.no_input:
            return NoInputToHoldError(
                f"hold to cycle {int(s[C.value])} before any input since the reset: "
                "no input to hold"
            )
        return None
