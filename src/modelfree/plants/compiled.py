"""Plants written as a state update: :func:`plant_kernel` and :class:`KernelPlant`.

A user writes one sample of the plant as a plain function of the state array, the
input and the parameters array, changing the state in place::

    import modelfree as mf

    @mf.plant_kernel(dt=1.0, initial_state=[0.0], params={"a": 1.0, "b": 1.0})
    def cubic(x, u, p):
        '''y(k+1) = a y(k) / (1 + y(k)^2) + b u(k)^3.'''
        x[0] = p[0] * x[0] / (1.0 + x[0] * x[0]) + p[1] * u * u * u

    plant = cubic(b=0.5, noise_std=0.01, seed=0)    # a modelfree plant
    mf.simulate(mf.CFDL(...), plant, 0.5, 200)       # runs in the compiled loop

The decorator turns the function into a plant class of the same name (a
:class:`KernelPlant`). Its Python ``step`` calls the function as it is written
(``simulate(..., compiled=False)``, the real-time emulator, a debugger), and
:mod:`modelfree.kernels` compiles the same function with numba, the first time
the class runs compiled, into a plant kernel of the one compiled loop: every
compiled controller, ``simulate``, ``batch_simulate``, sweeps and tuning run it.
The two paths agree to rounding (tested to 1e-12).

Sample pairing, as every plant: ``reset()`` returns ``y(0) = output(x0, p)``;
``step(u(k))`` applies ``update(x, u(k), p)`` and returns ``y(k+1) = output(x, p)``,
plus ``noise_std`` times a standard normal sample from the plant's generator
(seeded by ``seed`` at construction or by ``reset(seed=...)``; ``reset()`` keeps
drawing from it).

Writing the function so that numba compiles it: floats and the two arrays only,
``math`` or ``numpy`` functions, loops rather than array expressions that
allocate, no Python objects. This module does not import numba.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import make_dataclass
from typing import Any

import numpy as np

from modelfree._validation import plant_input, require_finite, require_range

__all__ = ["KernelPlant", "first_state", "plant_kernel"]

_RESERVED = ("noise_std", "seed", "initial_state")


def first_state(x: np.ndarray, p: np.ndarray) -> float:
    """The default output of a :func:`plant_kernel` plant: the first state, ``x[0]``."""
    return x[0]


def _floats(owner: str, name: str, values: Any, size: int | None = None) -> np.ndarray:
    """A 1-D float array of finite values (of ``size`` entries if given), or ``ValueError``."""
    try:
        array = np.array(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"{owner}: {name}={values!r} must be a sequence of numbers") from None
    if array.size == 0 or (size is not None and array.size != size):
        wanted = "at least one" if size is None else str(size)
        raise ValueError(f"{owner}: {name}={values!r} must have {wanted} entries")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{owner}: {name}={values!r} must be finite")
    return array


class KernelPlant:
    """A SISO plant given by ``update(x, u, p)`` and ``output(x, p)`` (see the module).

    Subclasses set the two as static methods; :func:`plant_kernel` writes such a
    subclass from a function. The compiled twin is made from the same two
    functions, so a subclass may redefine them (and ``__init__``) and keep a
    kernel; one that overrides another method (``step``, say) runs the Python loop.

    Parameters
    ----------
    parameters : sequence of float
        The parameter array ``p``.
    initial_state : sequence of float
        The state ``x`` after :meth:`reset`.
    dt : float
        Sample period, s.
    noise_std : float
        Standard deviation of the additive Gaussian measurement noise, >= 0.
    seed : int, optional
        Seed of the noise generator (``numpy.random.default_rng``).
    """

    KERNEL_HOOKS = ("update", "output", "DEFAULTS", "INITIAL_STATE", "DT", "Params")
    """Class attributes a subclass sets without losing its compiled kernel."""

    @staticmethod
    def update(x: np.ndarray, u: float, p: np.ndarray) -> None:
        """Advance the state ``x`` in place over one sample with input ``u``."""
        raise NotImplementedError

    output = staticmethod(first_state)

    def __init__(
        self,
        parameters: Sequence[float],
        initial_state: Sequence[float],
        dt: float,
        *,
        noise_std: float = 0.0,
        seed: int | None = None,
    ) -> None:
        name = type(self).__name__
        self._p = np.array(parameters, dtype=float).ravel()
        self._x0 = _floats(name, "initial_state", initial_state)
        self._dt = require_range(name, "dt", dt, low=0.0)
        self._noise_std = require_range(name, "noise_std", noise_std, low=0.0, low_inclusive=True)
        self._rng = np.random.default_rng(seed)
        self.reset()

    @property
    def dt(self) -> float:
        """Sample period, s."""
        return self._dt

    @property
    def noise_std(self) -> float:
        """Standard deviation of the measurement noise."""
        return self._noise_std

    @property
    def parameters(self) -> np.ndarray:
        """The parameter array ``p`` (a copy)."""
        return self._p.copy()

    @property
    def initial_state(self) -> np.ndarray:
        """The state after :meth:`reset` (a copy)."""
        return self._x0.copy()

    @property
    def state(self) -> np.ndarray:
        """The current state ``x`` (a copy)."""
        return self._x.copy()

    @property
    def k(self) -> int:
        """Steps since the last reset."""
        return self._k

    def reset(self, seed: int | None = None) -> float:
        """Return to ``initial_state`` and return the measurement y(0).

        Parameters
        ----------
        seed : int, optional
            Reseed the noise generator; ``None`` keeps drawing from it.
        """
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._x = self._x0.copy()
        self._k = 0
        return self._measure()

    def step(self, u: float) -> float:
        """Apply ``u(k)`` for one sample (``update``) and return the measurement y(k+1).

        Raises
        ------
        ValueError
            If ``u`` is not a finite real number; the state is left untouched.
        """
        u = plant_input(type(self).__name__, u, self._k)
        self.update(self._x, u, self._p)
        self._k += 1
        return self._measure()

    def draw_noise(self, n: int) -> np.ndarray:
        """The standard normal samples of the next ``n`` measurements, from the plant's generator.

        Advances the generator as ``n`` calls of :meth:`step` do (no draw without
        noise); the compiled loop applies them in place of the steps.
        """
        if self._noise_std == 0.0:
            return np.zeros(n)
        return self._rng.standard_normal(n)

    def _measure(self) -> float:
        y = float(self.output(self._x, self._p))
        if self._noise_std == 0.0:
            return y
        return y + self._noise_std * float(self._rng.standard_normal())

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(parameters={self._p.tolist()!r}, "
            f"initial_state={self._x0.tolist()!r}, dt={self._dt!r}, "
            f"noise_std={self._noise_std!r})"
        )


class _NamedKernelPlant(KernelPlant):
    """The base of :func:`plant_kernel` classes: parameters by name, defaults on the class."""

    DEFAULTS: Mapping[str, float] = {}
    INITIAL_STATE: tuple[float, ...] = ()
    DT: float = 1.0
    Params: type = object

    def __init__(
        self,
        *,
        noise_std: float = 0.0,
        seed: int | None = None,
        initial_state: Sequence[float] | None = None,
        **values: float,
    ) -> None:
        name = type(self).__name__
        unknown = [key for key in values if key not in self.DEFAULTS]
        if unknown:
            allowed = ", ".join([*self.DEFAULTS, *_RESERVED])
            raise TypeError(f"{name}: unknown parameter {unknown[0]!r}; allowed: {allowed}")
        merged = {**self.DEFAULTS, **values}
        params = [require_finite(name, key, value) for key, value in merged.items()]
        state = self.INITIAL_STATE if initial_state is None else initial_state
        state = _floats(name, "initial_state", state, len(self.INITIAL_STATE))
        super().__init__(params, state, self.DT, noise_std=noise_std, seed=seed)

    @property
    def params(self) -> Any:
        """The parameters by name (a frozen dataclass)."""
        return self.Params(*self._p.tolist())

    def __repr__(self) -> str:
        named = zip(self.DEFAULTS, self._p.tolist(), strict=True)
        items = [f"{key}={value!r}" for key, value in named] + [f"noise_std={self._noise_std!r}"]
        return f"{type(self).__name__}({', '.join(items)})"


def _signature(defaults: Mapping[str, float]) -> inspect.Signature:
    keyword = inspect.Parameter.KEYWORD_ONLY
    names = {**defaults, "noise_std": 0.0, "seed": None, "initial_state": None}
    return inspect.Signature([inspect.Parameter(k, keyword, default=v) for k, v in names.items()])


def plant_kernel(
    *,
    dt: float,
    initial_state: Sequence[float],
    params: Mapping[str, float] | None = None,
    output: Callable[[np.ndarray, np.ndarray], float] | None = None,
) -> Callable[[Callable[[np.ndarray, float, np.ndarray], None]], type[KernelPlant]]:
    """Decorator: a plant class, compiled on first use, from its state update.

    Parameters
    ----------
    dt : float
        Sample period, s (> 0).
    initial_state : sequence of float
        The state ``x`` after ``reset``; its length is the number of states.
    params : mapping of str to float, optional
        Parameter names and default values, in the order of the array ``p`` the
        function reads (``p[0]`` is the first). Instances override them by name:
        ``cubic(a=2.0)``. ``noise_std``, ``seed`` and ``initial_state`` are the other
        constructor arguments, so no parameter may take those names.
    output : callable, optional
        ``output(x, p) -> float``, the measurement of state ``x``; default
        :func:`first_state` (``x[0]``).

    Returns
    -------
    callable
        The decorator: ``update(x, u, p) -> None`` in, a :class:`KernelPlant`
        subclass named after it out.

    Raises
    ------
    ValueError
        For a bad ``dt``, ``initial_state`` or parameter value, or a reserved or
        invalid parameter name.

    Examples
    --------
    >>> import modelfree as mf
    >>> @mf.plant_kernel(dt=0.1, initial_state=[0.0], params={"a": 0.9})
    ... def lag(x, u, p):
    ...     x[0] = p[0] * x[0] + (1.0 - p[0]) * u
    >>> lag(a=0.5).step(1.0)
    0.5
    """
    owner = "plant_kernel"
    dt = require_range(owner, "dt", dt, low=0.0)
    state = tuple(_floats(owner, "initial_state", initial_state).tolist())
    defaults = dict(params or {})
    for key, value in defaults.items():
        if not (isinstance(key, str) and key.isidentifier()) or key in _RESERVED:
            raise ValueError(
                f"{owner}: parameter name {key!r} must be an identifier other than "
                f"{', '.join(_RESERVED)}"
            )
        defaults[key] = require_finite(owner, key, value)
    if output is not None and not callable(output):
        raise ValueError(f"{owner}: output={output!r} must be a function output(x, p) -> y")

    def decorate(update: Callable[[np.ndarray, float, np.ndarray], None]) -> type[KernelPlant]:
        if not callable(update):
            raise ValueError(f"{owner}: {update!r} must be a function update(x, u, p)")
        name = update.__name__
        fields = [(key, float, value) for key, value in defaults.items()]
        namespace = {
            "update": staticmethod(update),
            "output": staticmethod(output or first_state),
            "DEFAULTS": defaults,
            "INITIAL_STATE": state,
            "DT": dt,
            "Params": make_dataclass(f"{name}Params", fields, frozen=True),
            "__signature__": _signature(defaults),
            "__doc__": update.__doc__ or f"The plant of state update {name}(x, u, p).",
            "__module__": update.__module__,
            "__qualname__": update.__qualname__,
        }
        return type(name, (_NamedKernelPlant,), namespace)

    return decorate
