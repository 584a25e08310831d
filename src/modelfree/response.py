"""The closed-loop result :class:`Response` and the helpers every loop shares.

A leaf module: the plain-Python loop (:mod:`modelfree.simulation`) and the compiled
kernels (:mod:`modelfree.kernels`) both import it, and it imports neither, so the
two loops sample references and count samples with the same code.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from modelfree._validation import require_range

__all__ = [
    "ENGINES",
    "MAX_SAMPLES",
    "Channels",
    "Engine",
    "Response",
    "Units",
    "channel_names",
    "channel_units",
    "reference_samples",
    "sample_count",
]

ENGINES = ("auto", "compiled", "python")
"""The engines a loop may be asked for: ``simulate``'s in a study, ``run_loop``'s, the
CLI's ``--engine``; "auto" runs the compiled one wherever it can."""

Channels = dict[str, Sequence[str]]
Units = dict[str, str | Sequence[str]]

MAX_SAMPLES = 10_000_000
"""Most samples one run may have (1000 s of the piezo stage at 10 kHz): the loops
preallocate every record, about 60 bytes a sample for a scalar loop (0.6 GB here)
and 200 for the helicopter's, so a longer run is refused before anything is allocated."""


class Engine(str):
    """Which loop produced a :class:`Response`, and why: ``"compiled"`` or ``"python"``.

    It compares as the plain string (``response.engine == "compiled"``); ``reason``
    says why that loop ran, e.g. ``"plant Lag has no kernel"`` or ``"compiled=False"``.

    Parameters
    ----------
    loop : str
        ``"compiled"`` or ``"python"``.
    reason : str
        Why that loop ran.
    """

    LOOPS = ("compiled", "python")
    reason: str

    def __new__(cls, loop: str, reason: str = "") -> Engine:
        if loop not in cls.LOOPS:
            raise ValueError(f"Engine: loop={loop!r} must be one of {', '.join(cls.LOOPS)}")
        engine = super().__new__(cls, loop)
        engine.reason = str(reason)
        return engine

    def __getnewargs__(self) -> tuple[str, str]:
        return str(self), self.reason

    def __repr__(self) -> str:
        return f"Engine({str(self)!r}, reason={self.reason!r})"


def sample_count(dt: Any, duration: Any, owner: str = "simulate") -> int:
    """Samples in a run of ``duration`` seconds at period ``dt``: ``round(duration / dt)``.

    Raises
    ------
    ValueError
        If ``dt`` or ``duration`` is not a positive number, or the run is shorter
        than one sample or longer than :data:`MAX_SAMPLES`; the message starts
        with ``owner``.
    """
    dt = require_range(owner, "plant.dt", dt, low=0.0)
    duration = require_range(owner, "duration", duration, low=0.0)
    samples = duration / dt  # may be inf: compared before round() sees it
    if samples >= MAX_SAMPLES + 0.5:
        raise ValueError(
            f"{owner}: duration={duration!r} s is {samples:.3g} samples of dt={dt!r} s; at "
            f"most {MAX_SAMPLES} samples (duration <= {MAX_SAMPLES * dt:g} s) are allowed"
        )
    n = round(samples)
    if n < 1:
        raise ValueError(f"{owner}: duration={duration!r} is shorter than one sample dt={dt!r}")
    return n


PYTHON = Engine("python")
"""The engine of a response made by hand (no reason recorded)."""


@dataclass(frozen=True, eq=False)
class Response:
    """Sampled closed-loop response (after python-control's ``TimeResponseData``).

    Sample k pairs the quantities of one instant ``t[k] = k*dt``: ``y[k]`` is
    the measurement y(k), ``r[k] = r(k*dt)`` the reference at that instant,
    ``u[k]`` the input the controller computed from y(k) (and r(k+1), or the
    window r(k+1..k+N)) and applied over [t[k], t[k+1]). So ``r[k] - y[k]`` is
    the tracking error at t[k]; the controller aimed y(k+1) at r[k+1].

    Unpacks as a tuple: ``t, r, y, u = response``. ``time``, ``outputs`` and ``inputs``
    name the same data as python-control's ``TimeResponseData`` does: a vector
    channel is then transposed to (channels, n).

    Attributes
    ----------
    t : ndarray
        Sample times, shape (n,).
    r, y, u : ndarray
        Reference, measurement and input, shape (n,) for scalars or (n, m).
    phi : ndarray or None
        The controller's ``phi`` after each step (the estimate used for u[k]),
        shape (n,) + phi.shape; None if the controller has no ``phi``.
    reset_fired : ndarray or None
        The controller's ``reset_fired`` after each step (bool, shape (n,)).
    controller, plant : str
        ``repr`` of the controller and plant.
    dt : float
        Sample period in seconds.
    seed : int or None
        The ``seed`` passed to :func:`~modelfree.simulate`.
    engine : Engine
        The loop that ran (``"compiled"`` or ``"python"``) and why (``engine.reason``).
    names : dict or None
        Component names per vector channel (:func:`channel_names`), used by
        :meth:`to_pandas` and :meth:`plot`: e.g. the helicopter's
        ``{"y": ("elevation", ...), "u": ("Vf", "Vb")}``.
    units : dict or None
        Units per channel as the plant declares them (:func:`channel_units`): one
        string for every component, or one per component, e.g. the piezo stage's
        ``{"y": "µm", "u": "V"}``; :meth:`plot` labels its axes with them. None when
        the plant declares none.
    """

    t: np.ndarray
    r: np.ndarray
    y: np.ndarray
    u: np.ndarray
    phi: np.ndarray | None = None
    reset_fired: np.ndarray | None = None
    controller: str = ""
    plant: str = ""
    dt: float = 1.0
    seed: int | None = None
    engine: Engine = PYTHON
    names: Channels | None = None
    units: Units | None = None

    @property
    def time(self) -> np.ndarray:
        """Sample times, as ``TimeResponseData.time``: :attr:`t`."""
        return self.t

    @property
    def outputs(self) -> np.ndarray:
        """The measurement as ``TimeResponseData.outputs``: (n,), or (outputs, n) for a vector."""
        return self.y if self.y.ndim == 1 else self.y.T

    @property
    def inputs(self) -> np.ndarray:
        """The plant input as ``TimeResponseData.inputs``: (n,), or (inputs, n) for a vector."""
        return self.u if self.u.ndim == 1 else self.u.T

    def __iter__(self) -> Iterator[np.ndarray]:
        """Yield ``t, r, y, u`` so that the response unpacks as a tuple."""
        return iter((self.t, self.r, self.y, self.u))

    def __len__(self) -> int:
        """Number of samples."""
        return self.t.shape[0]

    def to_pandas(self, names: Channels | None = None) -> Any:
        """Return a ``pandas.DataFrame`` indexed by ``t``.

        Columns ``r``, ``y``, ``u`` (and ``phi``, ``reset_fired`` when
        recorded). A vector channel becomes one column per component,
        ``y_<name>`` with the names of :attr:`names` (a helicopter run gives
        ``y_elevation, ..., y_travel_rate, u_Vf, u_Vb``) or of ``names``, else
        ``y_0, y_1, ...``.

        Parameters
        ----------
        names : dict, optional
            Component names per channel, e.g. ``{"y": ["elevation", ...], "u": ["Vf", "Vb"]}``;
            they take precedence over :attr:`names`.
        """
        import pandas as pd

        names = {**(self.names or {}), **(names or {})}
        columns: dict[str, np.ndarray] = {}
        for channel in ("r", "y", "u", "phi", "reset_fired"):
            values = getattr(self, channel)
            if values is not None:
                columns |= _columns(channel, values, names.get(channel))
        return pd.DataFrame(columns, index=pd.Index(self.t, name="t"))

    def plot(self, ax: Sequence[Any] | None = None, names: Channels | None = None) -> np.ndarray:
        """Plot output and reference (top) and input (bottom) against time.

        The axes carry the units of :attr:`units` where the plant declared them:
        ``[µm]`` after the label when every line of an axis has the same unit, else
        the unit of each line in its legend entry. The reference is in the units of
        the output when the two have the same shape (a reference is the setpoint of
        the output it is compared with); otherwise only a plant's ``units["r"]``
        gives it one. Without declared units the labels say only what is plotted.
        Time is in seconds, the unit of ``dt``. matplotlib is imported on first use;
        works with any backend (e.g. Agg).

        Parameters
        ----------
        ax : pair of matplotlib Axes, optional
            Where to draw (output, input); a new figure with two stacked axes
            if omitted.
        names : dict, optional
            Component names per channel for the legend, as in :meth:`to_pandas`.

        Returns
        -------
        ndarray of Axes
            The two axes; ``axes[0].figure`` is the figure.
        """
        import matplotlib.pyplot as plt

        axes = plt.subplots(2, 1, sharex=True)[1] if ax is None else np.asarray(ax, dtype=object)
        if axes.shape != (2,):
            raise ValueError("Response.plot: ax must be a pair of Axes (output, input)")
        names = {**(self.names or {}), **(names or {})}
        top, bottom = axes
        lines = {channel: self._lines(channel, names) for channel in ("r", "y", "u")}
        _draw(top, "output y, reference r", self.t, lines["r"] + lines["y"], top.plot)
        _draw(bottom, "input u", self.t, lines["u"], bottom.step, where="post")
        bottom.set_xlabel("time t [s]")
        for axis in axes:
            axis.grid(True)
        return axes

    def _lines(self, channel: str, names: Channels) -> list[tuple[str, np.ndarray, str | None]]:
        """``(label, values, unit)`` of each component of ``channel``; unit None if unknown."""
        columns = _columns(channel, getattr(self, channel), names.get(channel))
        units = dict(self.units or {})
        if "r" not in units and self.r.shape == self.y.shape and "y" in units:
            units["r"] = units["y"]
        declared = units.get(channel)
        if declared is None or isinstance(declared, str):
            per_component = [declared] * len(columns)
        else:
            per_component = list(declared)
        if len(per_component) != len(columns):
            raise ValueError(
                f"Response.plot: units[{channel!r}]={declared!r} needs {len(columns)} entries"
            )
        pairs = zip(columns.items(), per_component, strict=True)
        return [(label, values, unit) for (label, values), unit in pairs]

    def _summary(self) -> list[tuple[str, str]]:
        from modelfree._repr import figure

        rows = [
            ("loop", f"{_name(self.controller)} on {_name(self.plant)}"),
            ("samples", f"{len(self)} x dt = {figure(self.dt, 's')}, seed {self.seed}"),
            (
                "engine",
                f"{self.engine}" + (f": {self.engine.reason}" if self.engine.reason else ""),
            ),
        ]
        names = self.names or {}
        for channel in ("r", "y", "u"):
            signal = getattr(self, channel)
            for label, values in _columns(channel, signal, names.get(channel)).items():
                low, high = figure(float(values.min())), figure(float(values.max()))
                rows.append((label, f"{low} .. {high}, last {figure(float(values[-1]))}"))
        if self.r.shape == self.y.shape:
            error = np.sqrt(np.mean((self.r - self.y) ** 2, axis=0))
            rows.append(("rmse", ", ".join(figure(float(e)) for e in np.atleast_1d(error))))
        return rows

    def __repr__(self) -> str:
        """One line: the loop, the samples, the channels' shapes; no arrays."""
        channels = ", ".join(
            f"{c} {getattr(self, c).shape[1:] or 'scalar'}"
            for c in ("r", "y", "u", "phi")
            if getattr(self, c) is not None
        )
        return (
            f"Response({_name(self.controller)} on {_name(self.plant)}: {len(self)} samples "
            f"of dt={self.dt:g} s, seed {self.seed}, {self.engine} loop; {channels})"
        )

    def _repr_html_(self) -> str:
        from modelfree._repr import html_table

        return html_table("Response", self._summary())


def _name(text: str) -> str:
    """The class name at the head of a repr, ``"CFDL(lam=...)"`` -> ``"CFDL"``."""
    return text.partition("(")[0] or "?"


def _draw(
    axis: Any,
    what: str,
    t: np.ndarray,
    lines: list[tuple[str, np.ndarray, str | None]],
    draw: Any,
    **options: Any,
) -> None:
    """Draw ``lines`` (references dashed); one shared unit on the axis, else in the legend."""
    units = {unit for _, _, unit in lines}
    shared = next(iter(units)) if len(units) == 1 else None
    for label, values, unit in lines:
        style = "--" if label == "r" or label.startswith("r_") else "-"
        shown = label if shared is not None or unit is None else f"{label} [{unit}]"
        draw(t, values, style, label=shown, **options)
    axis.set_ylabel(what if shared is None else f"{what} [{shared}]")
    axis.legend(loc="best")


def channel_units(plant: Any) -> Units | None:
    """Units of a run's channels as the plant declares them in ``units``, or None.

    A plant may declare ``units = {"y": "µm", "u": "V"}`` (one unit for every
    component) or one unit per component, e.g. the helicopter's
    ``{"y": ("rad", "rad", "rad", "rad/s", "rad/s", "rad/s"), "u": ("V", "V")}``.
    """
    return dict(getattr(plant, "units", None) or {}) or None


def channel_names(plant: Any, reference: Any) -> Channels | None:
    """Component names of a run: the plant's ``channels`` and a stacked reference's ``names``.

    A plant may declare ``channels = {"y": (...), "u": (...)}`` (as
    :class:`~modelfree.plants.Helicopter3DOF` does); a :func:`modelfree.signals.stack`
    reference names the ``r`` components.
    """
    names = dict(getattr(plant, "channels", None) or {})
    labels = getattr(reference, "names", None)
    if labels is not None:
        names["r"] = tuple(labels)
    return names or None


def _components(channel: str, values: np.ndarray) -> list[tuple[str, np.ndarray]]:
    if values.ndim == 1:
        return [(channel, values)]
    flat = values.reshape(values.shape[0], -1)
    return [(f"{channel}_{i}", flat[:, i]) for i in range(flat.shape[1])]


def _columns(
    channel: str, values: np.ndarray, labels: Sequence[str] | None
) -> dict[str, np.ndarray]:
    parts = _components(channel, values)
    if labels is None or values.ndim == 1:
        return dict(parts)
    if len(labels) != len(parts):
        raise ValueError(f"Response.to_pandas: names[{channel!r}] needs {len(parts)} entries")
    return {f"{channel}_{label}": column for label, (_, column) in zip(labels, parts, strict=True)}


def reference_samples(reference: Any, dt: float, count: int) -> np.ndarray:
    """Evaluate the reference at t = 0, dt, ..., (count-1)*dt once, up front.

    Shared by the Python loop and the compiled kernels so both see the same samples.
    """
    times = np.arange(count) * dt
    if callable(reference):
        values = np.asarray(reference(times), dtype=float)
    else:
        constant = np.asarray(reference, dtype=float)
        values = np.broadcast_to(constant, (count, *constant.shape)).copy()
    if values.shape[:1] != (count,) or not np.all(np.isfinite(values)):
        raise ValueError(
            f"simulate: reference must give finite values of shape ({count}, ...) for {count} "
            f"times, got shape {values.shape}"
        )
    return values
