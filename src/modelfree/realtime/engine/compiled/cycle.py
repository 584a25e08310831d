"""The whole real-time cycle as one compiled loop, run with the GIL released.

:func:`run` is the Python engine's cycle (:mod:`modelfree.realtime.runner`) written
once more in numba, rule for rule: absolute deadlines ``t0 + k * period`` with time zero
at the end of cycle 0; wake, read y(k), step the controller on y*(k+1..k+H), refuse a
non-finite output, slew-limit then clamp it, write it, record the row; after a miss (or
a measurement that did not arrive) skip the cycles whose deadlines passed, holding the
input, one row each; ``max_misses`` misses in a row abort. It returns a code of
:data:`~.state.STOPS` saying why it stopped, the details in ``s``; the supervisor turns
it into the exception the Python engine would have raised and ends the run through
:class:`~modelfree.realtime.shutdown.Shutdown`.

What it shares with the supervisor, all preallocated:

- the rows, in ten column rings of ``ring`` rows (row k at ``k % ring``), published by
  ``sync[rows]``; the cycle never overwrites a row the supervisor has not logged
  (``sync[freed]``): if it would, it stops (``log_behind``) before the cycle touches
  the plant (on the virtual clock, which binds no deadline, it waits for the supervisor);
- the reference y*(j) and the sim plant's noise sample for y(j), at ``j % inputs`` of
  two input rings the supervisor fills ahead (``sync[supplied]``; ``inputs_behind`` if
  the cycle catches up);
- the stop flag (:attr:`~modelfree.realtime.StopRequest.flag`) and ``sync[abort]``,
  read at the top of every cycle;
- the live scope's telemetry ring (:mod:`modelfree.realtime.telemetry`), one row per
  executed cycle when ``s[telemetry]`` is set, by the same ``push`` as the Python
  engine's: it drops the oldest row when the ring is full and never waits.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types

from modelfree.kernels._cache import kernel, typed_kernel
from modelfree.kernels.contract import PLANT, STEP
from modelfree.kernels.shared import slew_clamp
from modelfree.kernels.wrappers import chain
from modelfree.realtime.engine.compiled import clock, daq, ffi, sim, udp
from modelfree.realtime.engine.compiled.state import SIM, STOPS, SYNC, UDP, VIRTUAL, C
from modelfree.realtime.telemetry import push

__all__ = ["CYCLE", "limit", "run"]

_f64, _i64, _u8 = types.float64[::1], types.int64[::1], types.uint8[::1]
CYCLE = types.int64(
    types.FunctionType(STEP),
    _f64,
    _f64,
    types.FunctionType(PLANT),
    _f64,
    _f64,
    _i64,
    _i64,
    _i64,
    _i64,
    _i64,
    _f64,
    _f64,
    _f64,
    _f64,
    _u8,
    _u8,
    _i64,
    _f64,
    _f64,
    _f64,
    _f64,
    _f64,
    _f64,
    _u8,
    _i64,
    _u8,
    types.float64[:, ::1],
    _i64,
)
"""Signature of :func:`run`."""

VIRTUAL_WAIT = 1e-3
"""Real seconds a cycle on the virtual clock sleeps between looks at a full ring."""


@kernel
def limit(s, u: float) -> float:
    """The runner's output stage (:class:`~modelfree.realtime.limiter.OutputLimiter`) on a
    finite ``u``: slew limit, then clamp, counting each change and keeping the first
    (stored before it is counted, so the supervisor never warns with a value unset)."""
    slewed, applied = slew_clamp(u, s[C.last_u], s[C.slew], s[C.lo], s[C.hi])
    if slewed != u:
        if s[C.slewed] == 0.0:
            s[C.slew_wanted], s[C.slew_applied] = u, slewed
        s[C.slewed] += 1.0
    if applied != slewed:
        if s[C.clamped] == 0.0:
            s[C.clamp_wanted], s[C.clamp_applied] = slewed, applied
        s[C.clamped] += 1.0
    s[C.last_u] = applied
    return applied


@kernel
def _stop(s, sync, code: int) -> int:
    s[C.status] = code
    ffi.store_release(sync, SYNC.rows, int(s[C.rows]))
    return code


@kernel
def _publish(s, sync, rows: int) -> None:
    s[C.rows] = rows
    ffi.store_release(sync, SYNC.rows, rows)


@kernel
def _asked_to_stop(s, sync, flag) -> int:
    """``STOPS.requested`` (the signal kept) or ``STOPS.aborted`` if Python asked the cycle
    to stop, else ``STOPS.completed``."""
    signal = ffi.load_acquire(flag, 0)
    if signal != 0:
        s[C.signal] = signal
        return STOPS.requested
    if ffi.load_acquire(sync, SYNC.abort) != 0:
        return STOPS.aborted
    return STOPS.completed


@kernel
def _room(s, fns, scratch, sync, flag, rows_end: int, sample: int) -> int:
    """Whether the row ring has room for every row before ``rows_end`` and the reference
    ring holds ``sample``: ``STOPS.completed``, or why not.

    On a real clock a ring the supervisor has not served in time stops the run. The
    virtual clock binds no deadline, so there the cycle waits for the supervisor's next
    visit instead (a stop request or an abort still ends the wait): a run on a
    :class:`~modelfree.realtime.FakeClock` longer than its ring completes, as on the
    Python engine.
    """
    while True:
        if rows_end - ffi.load_acquire(sync, SYNC.freed) > s[C.ring]:
            stop = STOPS.log_behind
        elif sample >= ffi.load_acquire(sync, SYNC.supplied):
            stop = STOPS.inputs_behind
        else:
            return STOPS.completed
        if s[C.clock] != VIRTUAL:
            return stop
        asked = _asked_to_stop(s, sync, flag)
        if asked != STOPS.completed:
            return asked
        clock.pause(fns, scratch, VIRTUAL_WAIT)


@kernel
def _hold(s, fns, handles, out, plant, q, noise, n: int) -> int:
    kind = s[C.backend]
    if kind == SIM:
        return sim.hold(s, plant, q, noise, n)
    if kind == UDP:
        return udp.hold(s, fns, handles, out, n)
    daq.hold(s, n)
    return STOPS.completed


@kernel
def _skip(
    s, fns, handles, scratch, sync, flag, out, plant, q, noise, ref, cols, first: int, n: int
) -> int:
    """Hold the input over cycles ``first`` to ``first + n - 1``, recorded as skipped."""
    k_col, t_col, r_col, y_col, u_col, late_col, comp_col, miss_col, seq_col, skip_col = cols
    ring, inputs, period = int(s[C.ring]), int(s[C.inputs]), s[C.period]
    stop = _room(s, fns, scratch, sync, flag, first + n, first + n)
    if stop != STOPS.completed:
        return stop
    stop = _hold(s, fns, handles, out, plant, q, noise, n)
    if stop != STOPS.completed:
        return stop
    s[C.skipped] += n
    for j in range(first, first + n):
        i = j % ring
        k_col[i], t_col[i], r_col[i], u_col[i] = j, j * period, ref[j % inputs], s[C.last_u]
        y_col[i] = late_col[i] = comp_col[i] = np.nan
        miss_col[i], seq_col[i], skip_col[i] = 0, -1, 1
    _publish(s, sync, first + n)
    return STOPS.completed


@kernel
def _read(s, fns, handles, scratch, inbox):
    kind = s[C.backend]
    if kind == SIM:
        return STOPS.completed, True, sim.read(s)
    if kind == UDP:
        return udp.read(s, fns, handles, scratch, inbox)
    stop, y = daq.read(s, fns, handles, scratch)
    return stop, True, y


@kernel
def _write(s, fns, handles, scratch, out, plant, q, noise, u: float) -> int:
    kind = s[C.backend]
    if kind == SIM:
        sim.write(s, plant, q, noise, u)
        return STOPS.completed
    if kind == UDP:
        return udp.write(s, fns, handles, out, u)
    return daq.write(s, fns, handles, scratch, u)


@kernel
def _telemetry(s, c, tel, head, k: int, r: float, y: float, u: float, late: float) -> None:
    """The scope's row of an executed cycle (:func:`modelfree.realtime.telemetry.push`)."""
    phi_at = int(s[C.phi_at])
    phi = c[phi_at] if phi_at >= 0 else np.nan
    push(tel, head, k, k * s[C.period], r, y, u, late, phi, int(s[C.skipped]), int(s[C.missed]))


@typed_kernel(CYCLE, nogil=True)
def run(
    step,
    c,
    w,
    plant,
    q,
    s,
    fns,
    handles,
    sync,
    flag,
    scratch,
    ref,
    noise,
    win,
    zwin,
    out,
    inbox,
    k_col,
    t_col,
    r_col,
    y_col,
    u_col,
    late_col,
    comp_col,
    miss_col,
    seq_col,
    skip_col,
    tel,
    tel_head,
) -> int:
    """Run the cycles from ``s[rows]`` to ``s[cycles] - 1`` (module docstring); a stop code."""
    cols = (k_col, t_col, r_col, y_col, u_col, late_col, comp_col, miss_col, seq_col, skip_col)
    period, cycles, horizon = s[C.period], int(s[C.cycles]), int(s[C.horizon])
    ring, inputs = int(s[C.ring]), int(s[C.inputs])
    t0 = clock.now(s, fns, scratch)
    k = 0
    while k < cycles:
        stop = _asked_to_stop(s, sync, flag)
        if stop != STOPS.completed:
            return _stop(s, sync, stop)
        deadline = t0 + k * period
        stop = clock.sleep_until(s, fns, handles, scratch, deadline)
        if stop != STOPS.completed:
            return _stop(s, sync, stop)
        wake = clock.now(s, fns, scratch)
        stop = _room(s, fns, scratch, sync, flag, k + 1, k + horizon)
        if stop != STOPS.completed:
            return _stop(s, sync, stop)
        stop, got, y = _read(s, fns, handles, scratch, inbox)
        if stop != STOPS.completed:
            return _stop(s, sync, stop)
        if not got:  # no measurement within the reply budget: skip k, hold the input
            s[C.unanswered] += 1.0
            first, end = k, clock.now(s, fns, scratch)
            late = end > deadline + period
        else:
            if not math.isfinite(y):
                s[C.value] = y
                return _stop(s, sync, STOPS.bad_measurement)
            for i in range(horizon):
                win[i] = ref[(k + 1 + i) % inputs]
            u = chain(step, c, w, y, math.nan, win, 0, zwin)
            if not math.isfinite(u):  # the kernel left c as it was: the supervisor asks why
                s[C.value], s[C.measured] = u, y
                return _stop(s, sync, STOPS.bad_output)
            u = limit(s, u)
            stop = _write(s, fns, handles, scratch, out, plant, q, noise, u)
            if stop != STOPS.completed:
                return _stop(s, sync, stop)
            end = clock.now(s, fns, scratch)
            missed = end > deadline + period
            if k == 0:  # time zero is the first output (the first calls are slow)
                t0, missed = end, False
            i, r = k % ring, ref[k % inputs]
            k_col[i], t_col[i], r_col[i], y_col[i], u_col[i] = k, k * period, r, y, u
            late_col[i], comp_col[i], miss_col[i] = wake - deadline, end - wake, missed
            seq_col[i], skip_col[i] = int(s[C.seq]), 0
            first = k + 1
            _publish(s, sync, first)
            s[C.consecutive] = s[C.consecutive] + 1.0 if missed else 0.0
            if missed:
                s[C.missed] += 1.0
                s[C.longest] = max(s[C.longest], s[C.consecutive])
                if s[C.consecutive] >= s[C.max_misses]:
                    s[C.value], s[C.at] = end - wake, k
                    return _stop(s, sync, STOPS.overrun)
            if s[C.telemetry] != 0.0:
                _telemetry(s, c, tel, tel_head, k, r, y, u, wake - deadline)
            late = missed
        k = int((end - t0) / period) + 1 if late else k + 1
        if min(k, cycles) > first:
            stop = _skip(
                s,
                fns,
                handles,
                scratch,
                sync,
                flag,
                out,
                plant,
                q,
                noise,
                ref,
                cols,
                first,
                min(k, cycles) - first,
            )
            if stop != STOPS.completed:
                return _stop(s, sync, stop)
    return _stop(s, sync, STOPS.completed)
