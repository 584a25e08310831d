"""Piezoelectric micro-positioning stage of Cao & Tan (2025), simulated.

The rig of Cao & Tan (2025) (section 1): an NI USB-6218 DAQ drives a x15 voltage amplifier,
the amplifier drives a one-axis piezo stage (0-120 V, 0-25 um) and a KEYENCE
LK-H020 laser sensor (repeatability 0.02 um) measures the displacement, all at
10 kHz. Cao & Tan's Fig. 5 shows hysteresis loops that widen with the drive
frequency. This module simulates that chain, from the stage drive voltage (what
the amplifier delivers, V) to the measured displacement (um):

1. Saturation of the commanded voltage ``u`` to ``[0, voltage_max]``.
2. Amplifier: first-order lag ``tau_a dv/dt = u - v`` (small-signal bandwidth
   ``amp_bandwidth``).
3. Rate-dependent Bouc-Wen hysteresis (n = 1) integrated in the voltage domain::

       dh/dv = alpha(r) * d - beta * sign(dv/dt) * h - gamma * |h|,
       alpha(r) = alpha + alpha_rate * r / (r + rate_scale),  r = |dv/dt|,

   giving the hysteretic free displacement ``w = d * v - (h - h_rest)``.
4. Optional creep: ``c_i`` with ``tau_i dc_i/dt = g_i * w - c_i`` (a sum of slow
   first-order terms), added to ``w``.
5. Stage: ``x'' = wn^2 (w + sum c_i - x) - 2 zeta wn x'`` (resonance
   ``resonance``, damping ``damping``).
6. Sensor: whole-sample transport ``delay``, Gaussian noise ``noise_std`` from a
   seeded :class:`numpy.random.Generator`, rounding to ``quantum``.

Sample pairing
--------------
``y(k)`` is measured before ``u(k)`` is applied, and ``u(k)`` holds over
``[k dt, (k+1) dt)``. ``reset()`` returns ``y(0)``; ``step(u(k))`` advances the
plant over one sample with ``u(k)`` held and returns ``y(k+1)``.

Discretisation
--------------
The amplifier and stage are linear in ``z = [v, x, x']``; they are discretised
once, at construction, with :func:`scipy.linalg.expm`: exact zero-order hold for
``u`` (which is held) and exact first-order hold for the nonlinear input
``p = -(h - h_rest) + sum c_i`` (linear in time between samples). With no
hysteresis and no creep the sampled response is therefore exact. Within a sample
the amplifier voltage moves monotonically and exactly along
``v(t) = u + (v0 - u) exp(-t / tau_a)``, so ``dv/dt = (u - v) / tau_a`` is a
function of ``v`` and the Bouc-Wen equation is integrated over ``v`` with
classical RK4 in ``ceil(|v1 - v0| / substep)`` equal sub-steps: a full-range step
in one sample stays accurate. Creep terms hold their input at the sample mean
(their time constants are at least 10 samples, typically 0.1-10 s).

The per-sample arithmetic is in :mod:`modelfree.plants.piezo_model` (shared with
the compiled kernel); the state is ``(v, x, xdot, h, c_1, ..., c_m)``, units V, um,
um/s, um, um.

References
----------
Cao & Tan, 2025, sections 1.1-1.3 (rig, ranges, sensor, Fig. 5).
Ismail, Ikhouane & Rodellar, "The hysteresis Bouc-Wen model, a survey", Arch.
Comput. Methods Eng. 16 (2009) 161-188 (n = 1 Bouc-Wen, parameter roles).
Kang et al., "A fractional-order normalized Bouc-Wen model for piezoelectric
hysteresis nonlinearity", 2020 (the classical Bouc-Wen model is rate-independent;
piezo loops are rate-dependent).
Ang, Khosla & Riviere, "Feedforward controller with inverse rate-dependent model
for piezoelectric actuators in trajectory-tracking applications", IEEE/ASME
Trans. Mechatronics 12 (2007) 134-142 (hysteresis shape parameters made functions
of the input rate ``|dv/dt|``).
PiezoDrive PD200 manual, "Power bandwidth" (with a capacitive load the amplifier
is limited by its current: f_max = I / (pi V_pp C); a few kHz for ~1 uF).
Falco Systems application note "Driving piezoelectric actuators with high voltage
amplifiers, part II", 2022 (piezo positioners are lightly damped resonators).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, replace
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from modelfree._validation import clip, plant_input, require_int, require_range
from modelfree.plants.piezo_model import advance, bw_integrate, measure
from modelfree.plants.piezo_params import PiezoParams

__all__ = ["PiezoParams", "PiezoStage", "hysteresis_loop", "loop_width"]

NOISE_BLOCK = 4096
"""Sensor-noise samples drawn from the generator at a time (the compiled twin replays them)."""


def _linear_model(p: PiezoParams, d: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous ``A`` and input columns ``b_u``, ``b_p`` of ``z = [v, x, x']``."""
    tau_a = 1.0 / (2.0 * math.pi * p.amp_bandwidth)
    wn = 2.0 * math.pi * p.resonance
    a = np.array(
        [
            [-1.0 / tau_a, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [wn * wn * d, -wn * wn, -2.0 * p.damping * wn],
        ]
    )
    return a, np.array([1.0 / tau_a, 0.0, 0.0]), np.array([0.0, 0.0, wn * wn])


def _discretise(p: PiezoParams, d: float) -> tuple[tuple[float, ...], ...]:
    """Exact ZOH (for ``u``) and FOH (for ``p``) matrices via one matrix exponential."""
    import scipy.linalg  # imported here: a slow import, needed only at construction

    a, b_u, b_p = _linear_model(p, d)
    m = np.zeros((6, 6))
    m[:3, :3] = a
    m[:3, 3] = b_u
    m[:3, 4] = b_p
    m[4, 5] = 1.0 / p.dt
    e = scipy.linalg.expm(m * p.dt)
    ad = tuple(float(x) for x in e[:3, :3].ravel())
    return ad, tuple(e[:3, 3].tolist()), tuple(e[:3, 4].tolist()), tuple(e[:3, 5].tolist())


def _major_loop(p: PiezoParams) -> tuple[float, float]:
    """Bouc-Wen state (for d = 1) at 0 V and at ``voltage_max`` on the major loop.

    The quasi-static (rate -> 0) loop 0 -> voltage_max -> 0 is iterated from a
    virgin state until the state at 0 V repeats. For n = 1 the state scales with
    ``d``, so the loop for any ``d`` follows by multiplication.
    """
    bw = (1.0, p.alpha, 0.0, 1.0, p.beta, p.gamma)
    step = p.substep
    h_low, h_high = 0.0, 0.0
    for _ in range(200):
        h_high = bw_integrate(h_low, 0.0, p.voltage_max, p.voltage_max, bw, step)
        h_next = bw_integrate(h_high, p.voltage_max, 0.0, 0.0, bw, step)
        if abs(h_next - h_low) < 1e-13:
            return h_next, h_high
        h_low = h_next
    return h_low, h_high


class PiezoStage:
    """Simulated piezo micro-positioning stage of Cao & Tan (2025): V in, um out, 10 kHz.

    See the module docstring for the model, its discretisation and the state
    layout. ``y(k)`` is measured before ``u(k)`` is applied and ``u(k)`` holds over
    ``[k dt, (k+1) dt)``: ``reset()`` returns ``y(0)``, ``step(u(k))`` returns
    ``y(k+1)``. The stage starts at rest at 0 V, in the state left by a previous
    full-range cycle (on the major loop), and the sensor is zeroed there.

    Parameters
    ----------
    seed : int, optional
        Seed of the measurement-noise generator (``numpy.random.default_rng``).
    **parameters
        Overrides of the fields of :class:`PiezoParams`; an unknown keyword raises
        ``TypeError``, a bad value ``ValueError`` naming the field.

    Examples
    --------
    >>> stage = PiezoStage(seed=0)
    >>> y0 = stage.reset()
    >>> y1 = stage.step(60.0)
    """

    units: ClassVar[Mapping[str, str]] = MappingProxyType({"y": "µm", "u": "V"})
    """Units of the measurement (displacement, µm) and the input (commanded voltage, V)."""

    def __init__(self, seed: int | None = None, **parameters: Any) -> None:
        self._params = PiezoParams(**parameters)
        p = self._params
        h_low, h_high = _major_loop(p)
        self._d = p.stroke / (p.voltage_max - (h_high - h_low))
        self._h_rest = self._d * h_low
        tau_a = 1.0 / (2.0 * math.pi * p.amp_bandwidth)
        ad, bu, g0, g1 = _discretise(p, self._d)
        bw = (self._d, p.alpha, p.alpha_rate, p.rate_scale * tau_a, p.beta, p.gamma)
        creep = tuple(
            value
            for gain, tau in zip(p.creep_gains, p.creep_time_constants, strict=True)
            for value in (math.exp(-p.dt / tau), (1.0 - math.exp(-p.dt / tau)) * gain)
        )
        self._coef = (ad, bu, g0, g1, bw, p.substep, self._h_rest, creep)
        self._rng = np.random.default_rng(seed)
        self._noise: list[float] = []
        self._rest()

    @property
    def params(self) -> PiezoParams:
        """The validated parameters."""
        return self._params

    @property
    def dt(self) -> float:
        """Sample time in s."""
        return self._params.dt

    @property
    def coefficients(self) -> tuple[Any, ...]:
        """Per-step coefficients ``(ad, bu, g0, g1, bw, substep, h_rest, creep)``.

        As :func:`modelfree.plants.piezo_model.advance` takes them (see that module
        for their meaning).
        """
        return self._coef

    @property
    def piezo_coefficient(self) -> float:
        """Derived small-signal piezo coefficient ``d`` in um/V."""
        return self._d

    @property
    def state(self) -> tuple[float, ...]:
        """Plant state ``(v, x, xdot, h, c_1, ..., c_m)``, V, um, um/s, um, um."""
        return tuple(self._state)

    @property
    def voltage(self) -> float:
        """Amplifier output voltage v in V."""
        return self._state[0]

    @property
    def position(self) -> float:
        """True stage displacement x in um (no noise, no delay, no quantisation)."""
        return self._state[1]

    @property
    def hysteresis(self) -> float:
        """Bouc-Wen offset ``h - h_rest`` in um (0 at rest; displacement lost to it)."""
        return self._state[3] - self._h_rest

    @property
    def creep(self) -> tuple[float, ...]:
        """Creep terms ``c_i`` in um."""
        return tuple(self._state[4:])

    @property
    def k(self) -> int:
        """Number of steps since the last reset."""
        return self._k

    def reset(self, seed: int | None = None) -> float:
        """Return to rest at 0 V and return the measurement ``y(0)``.

        Parameters
        ----------
        seed : int, optional
            Re-seed the noise generator (Gymnasium style); ``None`` keeps drawing
            from the current generator. ``PiezoStage(seed=s).reset()`` and
            ``stage.reset(seed=s)`` give the same measurements.
        """
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            self._noise = []
        self._rest()
        return self._measure(0.0)

    def _rest(self) -> None:
        """Put the plant at rest at 0 V on the major loop, with an empty delay line."""
        n_creep = len(self._params.creep_gains)
        self._state = [0.0, 0.0, 0.0, self._h_rest, *([0.0] * n_creep)]
        self._buffer = [0.0] * (self._params.delay + 1)
        self._slot = 0
        self._k = 0

    def step(self, u: float) -> float:
        """Apply ``u(k)`` (V, saturated to [0, voltage_max]) for one sample.

        Returns
        -------
        float
            The measurement ``y(k+1)`` in um.

        Raises
        ------
        ValueError
            If ``u`` is not a finite real number; the state is left untouched.
        """
        u = clip(plant_input("PiezoStage", u, self._k, "V"), 0.0, self._params.voltage_max)
        advance(self._state, u, *self._coef, len(self._params.creep_gains))
        self._k += 1
        buffer = self._buffer
        buffer[self._slot] = self._state[1]
        self._slot = (self._slot + 1) % len(buffer)
        return self._measure(buffer[self._slot])

    def draw_noise(self, n: int) -> np.ndarray:
        """The standard normal samples of the next ``n`` measurements, from the stage's generator.

        Takes them as ``n`` calls of :meth:`step` would (the pending block first,
        then fresh blocks of ``NOISE_BLOCK``) and leaves the generator and the
        pending block where those calls would; no draw without noise. The compiled
        loop applies them in place of the steps.
        """
        z = np.zeros(n)
        if self._params.noise_std == 0.0:
            return z
        done = min(n, len(self._noise))
        z[:done] = self._noise[::-1][:done]
        del self._noise[len(self._noise) - done :]
        while done < n:
            block = self._rng.standard_normal(NOISE_BLOCK)
            take = min(NOISE_BLOCK, n - done)
            z[done : done + take] = block[::-1][:take]
            self._noise = block[: NOISE_BLOCK - take].tolist()
            done += take
        return z

    def _measure(self, x: float) -> float:
        """Sensor reading of position ``x``: noise, then quantisation."""
        p = self._params
        z = 0.0
        if p.noise_std > 0.0:
            if not self._noise:
                self._noise = self._rng.standard_normal(NOISE_BLOCK).tolist()
            z = self._noise.pop()
        return measure(x, p.noise_std, z, p.quantum)

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in asdict(self._params).items())
        return f"PiezoStage({fields})"


def hysteresis_loop(
    stage_or_params: PiezoStage | PiezoParams,
    frequency: float,
    amplitude: float = 60.0,
    offset: float = 60.0,
    cycles: int = 2,
) -> tuple[np.ndarray, np.ndarray]:
    """Open-loop sine drive of a fresh noiseless stage; return the last full cycle.

    The drive is ``u(k) = offset - amplitude * cos(2 pi f k dt)``, starting at its
    minimum (0 V by default) so the stage leaves rest smoothly. A cycle has
    ``round(1 / (f dt))`` samples. The pairs returned are ``(u(k), y(k))``, the
    rows a rig logs: each input with the measurement taken just before it is
    applied, so the loop includes the zero-order hold, the amplifier lag, the
    stage dynamics and the sensor delay, as a measured loop does.

    Parameters
    ----------
    stage_or_params : PiezoStage or PiezoParams
        Parameters of the stage to simulate; a new stage is built with
        ``noise_std = 0`` (the given stage is not touched).
    frequency : float
        Drive frequency in Hz; > 0 and at most a tenth of the sample rate.
    amplitude, offset : float
        Sine amplitude and offset in V (defaults: the full 0-120 V range).
    cycles : int
        Number of cycles to run, >= 1; only the last is returned.

    Returns
    -------
    v, y : numpy.ndarray
        Drive voltage (V) and measured displacement (um) over the last cycle.
    """
    params = stage_or_params.params if isinstance(stage_or_params, PiezoStage) else stage_or_params
    rate = 1.0 / params.dt
    frequency = require_range("hysteresis_loop", "frequency", frequency, low=0.0, high=rate / 10)
    cycles = require_int("hysteresis_loop", "cycles", cycles, minimum=1)
    stage = PiezoStage(**asdict(replace(params, noise_std=0.0)))
    n = max(1, round(rate / frequency))
    k = np.arange(cycles * n)
    drive = (offset - amplitude * np.cos(2.0 * math.pi * frequency * k * params.dt)).tolist()
    measured = [stage.reset()]
    measured.extend(stage.step(u) for u in drive[:-1])
    return np.asarray(drive[-n:]), np.asarray(measured[-n:])


def loop_width(v: np.ndarray, y: np.ndarray) -> float:
    """Relative width of a hysteresis loop over one cycle.

    The cycle is split at its lowest and highest voltage into the ascending and
    the descending branch (each must be monotone in ``v``). Both are linearly
    interpolated onto 2001 voltages spanning the range the two branches share,
    and the width is ``max |y_ascending - y_descending|`` over those voltages,
    divided by the output range ``max(y) - min(y)`` of the cycle.

    Parameters
    ----------
    v, y : array_like
        Voltage and displacement samples of one closed cycle (as returned by
        :func:`hysteresis_loop`).

    Returns
    -------
    float
        The width as a fraction of the output range (0.12 means 12 %).

    Raises
    ------
    ValueError
        If the arrays differ in length, hold fewer than 4 samples, the output
        range is zero, or a branch is not monotone in voltage.
    """
    v = np.asarray(v, dtype=float)
    y = np.asarray(y, dtype=float)
    if v.shape != y.shape or v.ndim != 1 or v.size < 4:
        raise ValueError("loop_width: v and y must be 1-D arrays of the same length >= 4")
    start = int(np.argmin(v))
    v, y = np.roll(v, -start), np.roll(y, -start)
    top = int(np.argmax(v))
    up_v, up_y = v[: top + 1], y[: top + 1]
    down_v = np.append(v[top:], v[0])[::-1]
    down_y = np.append(y[top:], y[0])[::-1]
    if np.any(np.diff(up_v) < 0.0) or np.any(np.diff(down_v) < 0.0):
        raise ValueError("loop_width: each branch of the cycle must be monotone in v")
    span = float(np.ptp(y))
    if span == 0.0:
        raise ValueError("loop_width: the output range of the cycle is zero")
    grid = np.linspace(max(up_v[0], down_v[0]), min(up_v[-1], down_v[-1]), 2001)
    gap = np.interp(grid, up_v, up_y) - np.interp(grid, down_v, down_y)
    return float(np.max(np.abs(gap))) / span
