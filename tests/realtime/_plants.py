"""A tiny seeded plant and helpers shared by the real-time tests."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from modelfree.realtime import EmulatedPlant

HELPERS_ROOT = Path(__file__).resolve().parent.parent
"""The folder holding this test package: the working directory of :func:`helper` programs."""


def helper(module: str, *args: str) -> dict[str, Any]:
    """``subprocess`` arguments that run this package's ``module`` in a fresh Python.

    Use as ``subprocess.run(**helper("_serve"))``: ``python -m <package>.<module>``
    started in :data:`HELPERS_ROOT`, so the program imports these helpers as the tests do.
    """
    return {
        "args": [sys.executable, "-m", f"{__package__}.{module}", *args],
        "cwd": HELPERS_ROOT,
    }


class FirstOrder:
    """y(k+1) = a*y(k) + b*u(k) + noise*w(k), w ~ N(0, 1) from a seeded generator.

    Sampled every ``dt`` seconds (1 ms by default, the rate of most runner tests).
    """

    def __init__(
        self, a: float = 0.9, b: float = 0.02, noise: float = 1e-3, dt: float = 1e-3
    ) -> None:
        self.a, self.b, self.noise, self.dt = a, b, noise, dt
        self.reset()

    def reset(self, seed: int | None = None) -> float:
        self.rng = np.random.default_rng(seed)
        self.y = 0.0
        return self.y

    def step(self, u: float) -> float:
        self.y = self.a * self.y + self.b * float(u) + self.noise * self.rng.standard_normal()
        return self.y

    def __repr__(self) -> str:
        return f"FirstOrder(a={self.a}, b={self.b}, noise={self.noise})"


def sine(t: np.ndarray) -> np.ndarray:
    """Cao & Tan's 80 Hz reference, 10*sin(2*pi*80*t - pi/4) + 10."""
    return 10.0 * np.sin(2.0 * np.pi * 80.0 * t - np.pi / 4.0) + 10.0


class Ticks:
    """A fake monotonic clock for the watchdog."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class Recorder:
    """A fake backend over an emulated plant that records writes and misbehaves on cue.

    Keyed by the number of the read (0, 1, ...): ``slow`` maps it to seconds the
    following write pretends to take on a :class:`~modelfree.realtime.FakeClock`;
    ``bad`` to the value ``read`` returns; ``silent`` holds the reads that find no
    measurement (``None``); ``fail`` to an exception that read raises. ``write`` and
    ``hold(n)`` go to an :class:`~modelfree.realtime.EmulatedPlant`
    (one cycle, n held cycles); ``holds`` records each n; ``release(u)`` (the shutdown's
    safe output) is recorded in ``released`` and calls ``on_release`` first, if given.
    """

    def __init__(
        self,
        plant=None,
        clock=None,
        slow=None,
        bad=None,
        fail=None,
        silent=(),
        on_release=None,
    ):
        self.emulator = EmulatedPlant(plant or FirstOrder(noise=0.0))
        self.clock, self.slow, self.bad = clock, slow or {}, bad or {}
        self.fail, self.silent = fail or {}, set(silent)
        self.on_release = on_release
        self.writes: list[float] = []
        self.holds: list[int] = []
        self.released: list[float] = []
        self.closed = 0
        self.opened = 0
        self.seq = -1
        self.reads = 0

    def open(self) -> float:
        self.opened += 1
        return self.emulator.reset(seed=0)

    def release(self, safe_output: float) -> int:
        if self.on_release is not None:
            self.on_release()
        self.released.append(safe_output)
        self.emulator.apply(safe_output)
        return self.emulator.index

    def read(self) -> float | None:
        n, self.reads = self.reads, self.reads + 1
        if n in self.fail:
            raise self.fail[n]
        if n in self.silent:
            self.seq = -1
            return None
        self.seq = self.emulator.index
        return self.bad.get(n, self.emulator.y)

    def write(self, u: float) -> None:
        self.writes.append(u)
        self.emulator.step(u)
        if self.clock is not None:
            self.clock.advance(self.slow.get(self.reads - 1, 0.0))

    def hold(self, n: int) -> None:
        self.holds.append(n)
        self.emulator.hold_until(self.emulator.index + n)

    def close(self) -> None:
        self.closed += 1


def replay(plant, u: np.ndarray, seed: int = 0) -> np.ndarray:
    """y(0..n-1) of ``plant`` reset with ``seed`` and stepped with u(0..n-2)."""
    y = [plant.reset(seed=seed)]
    y += [plant.step(value) for value in u[:-1]]
    return np.asarray(y, dtype=float)


class Constant:
    """A controller that always asks for ``value`` (or calls ``hook(k)`` first)."""

    horizon = 1

    def __init__(self, value: float = 1.0, hook=None) -> None:
        self.value, self.hook, self.k = value, hook, 0

    def step(self, y: float, r: float) -> float:
        if self.hook is not None:
            self.hook(self.k)
        self.k += 1
        return self.value


class Staller:
    """A controller asking for a new input every cycle, 1, 2, 3, ...

    Its steps numbered in ``stalls`` pretend to take 7.2 periods on a
    :class:`~modelfree.realtime.FakeClock`, so the runner skips the 7 cycles whose
    deadlines passed meanwhile.
    """

    horizon = 1

    def __init__(self, clock, period: float, stalls=(10, 30)) -> None:
        self.clock, self.period, self.stalls, self.k = clock, period, set(stalls), 0

    def step(self, y: float, r: float) -> float:
        if self.k in self.stalls:
            self.clock.advance(7.2 * self.period)
        self.k += 1
        return float(self.k)
