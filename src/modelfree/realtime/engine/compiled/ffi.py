"""Calls into C from the compiled cycle, and the few memory operations threads share.

The cycle calls C functions (the C library's clock and sockets, NI-DAQmx) through
their addresses, which Python looks up with :mod:`ctypes` and passes in an ``int64``
array (:mod:`modelfree.realtime.engine.cfuncs`). Each intrinsic here emits a call
through a function pointer of one fixed C signature, so the compiled code holds no
address and numba can cache it; pointers travel as 64-bit integers (``arr.ctypes.data``),
which the x86-64 and AArch64 calling conventions pass exactly as they pass pointers.

Threads: the cycle (a worker thread) and its supervisor (Python) share counters in an
``int64`` array. :func:`load_acquire` and :func:`store_release` are atomic with
acquire / release ordering, so the rows a counter publishes are visible before the
counter, and the compiler can neither hoist a load out of the loop nor reorder the
stores around it. The supervisor, in Python, reads and writes the counters through
:func:`acquire` and :func:`release`, the same operations compiled, since a plain numpy
store carries no ordering on a weakly ordered CPU (AArch64).
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from modelfree.kernels._cache import kernel

__all__ = [
    "acquire",
    "bits_to_float",
    "clock_gettime",
    "clock_nanosleep",
    "daqmx_control_watchdog",
    "daqmx_read_scalar",
    "daqmx_wait_for_next_sample_clock",
    "daqmx_write_scalar",
    "errno",
    "float_to_bits",
    "load_acquire",
    "recv",
    "release",
    "sendto",
    "store_release",
]

_I32, _I64, _F64 = types.int32, types.int64, types.float64
_LLVM = {_I32: ir.IntType(32), _I64: ir.IntType(64), _F64: ir.DoubleType()}


def _foreign(restype, argtypes):
    """The numba signature and codegen of a call to the C function at a given address."""
    signature = restype(_I64, *argtypes)

    def codegen(context, builder, sig, args):
        function = ir.FunctionType(_LLVM[restype], [_LLVM[a] for a in argtypes])
        pointer = builder.inttoptr(args[0], function.as_pointer())
        values = [
            context.cast(builder, value, given, wanted)
            for value, given, wanted in zip(args[1:], sig.args[1:], argtypes, strict=True)
        ]
        return builder.call(pointer, values)

    return signature, codegen


@intrinsic
def clock_gettime(typingctx, address, clock, timespec):
    """``int clock_gettime(clockid_t clock, struct timespec *timespec)``."""
    return _foreign(_I32, (_I32, _I64))


@intrinsic
def clock_nanosleep(typingctx, address, clock, flags, request, remain):
    """``int clock_nanosleep(clockid_t, int flags, const timespec *request, timespec *remain)``."""
    return _foreign(_I32, (_I32, _I32, _I64, _I64))


@intrinsic
def sendto(typingctx, address, fd, buffer, length, flags, to, to_length):
    """``ssize_t sendto(int fd, const void *buffer, size_t length, int flags, addr, addrlen)``."""
    return _foreign(_I64, (_I32, _I64, _I64, _I32, _I64, _I32))


@intrinsic
def recv(typingctx, address, fd, buffer, length, flags):
    """``ssize_t recv(int fd, void *buffer, size_t length, int flags)``."""
    return _foreign(_I64, (_I32, _I64, _I64, _I32))


@intrinsic
def errno(typingctx, address):
    """The calling thread's ``errno``, through ``int *__errno_location(void)`` at ``address``."""

    def codegen(context, builder, sig, args):
        function = ir.FunctionType(ir.IntType(32).as_pointer(), [])
        location = builder.call(builder.inttoptr(args[0], function.as_pointer()), [])
        return builder.sext(builder.load(location), ir.IntType(64))

    return _I64(_I64), codegen


@intrinsic
def daqmx_read_scalar(typingctx, address, task, timeout, value, reserved):
    """``int32 DAQmxReadAnalogScalarF64(TaskHandle, float64 timeout, float64 *value, bool32 *)``."""
    return _foreign(_I32, (_I64, _F64, _I64, _I64))


@intrinsic
def daqmx_write_scalar(typingctx, address, task, auto_start, timeout, value, reserved):
    """``int32 DAQmxWriteAnalogScalarF64(TaskHandle, bool32, float64, float64 value, bool32 *)``."""
    return _foreign(_I32, (_I64, _I32, _F64, _F64, _I64))


@intrinsic
def daqmx_wait_for_next_sample_clock(typingctx, address, task, timeout, is_late):
    """``int32 DAQmxWaitForNextSampleClock(TaskHandle, float64 timeout, bool32 *isLate)``."""
    return _foreign(_I32, (_I64, _F64, _I64))


@intrinsic
def daqmx_control_watchdog(typingctx, address, task, action):
    """``int32 DAQmxControlWatchdogTask(TaskHandle, int32 action)``."""
    return _foreign(_I32, (_I64, _I32))


def _element(context, builder, array_type, array, index):
    struct = context.make_array(array_type)(context, builder, array)
    return cgutils.get_item_pointer(context, builder, array_type, struct, [index])


@intrinsic
def load_acquire(typingctx, array, index):
    """``array[index]`` of an ``int64`` array, loaded atomically with acquire ordering."""
    if not (isinstance(array, types.Array) and array.dtype == _I64):
        return None

    def codegen(context, builder, sig, args):
        pointer = _element(context, builder, sig.args[0], args[0], args[1])
        return builder.load_atomic(pointer, "acquire", 8)

    return _I64(array, index), codegen


@intrinsic
def store_release(typingctx, array, index, value):
    """``array[index] = value`` on an ``int64`` array, atomically with release ordering."""
    if not (isinstance(array, types.Array) and array.dtype == _I64):
        return None

    def codegen(context, builder, sig, args):
        pointer = _element(context, builder, sig.args[0], args[0], args[1])
        stored = context.cast(builder, args[2], sig.args[2], _I64)
        builder.store_atomic(stored, pointer, "release", 8)
        return context.get_dummy_value()

    return types.void(array, index, value), codegen


@intrinsic
def float_to_bits(typingctx, value):
    """The IEEE 754 bits of a ``float64`` as an ``int64``."""

    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return _I64(_F64), codegen


@intrinsic
def bits_to_float(typingctx, bits):
    """The ``float64`` whose IEEE 754 bits are the ``int64`` ``bits``."""

    def codegen(context, builder, sig, args):
        return builder.bitcast(context.cast(builder, args[0], sig.args[0], _I64), ir.DoubleType())

    return _F64(bits), codegen


@kernel
def acquire(array, index: int) -> int:
    """:func:`load_acquire` for Python callers: ``array[index]`` with acquire ordering."""
    return load_acquire(array, index)


@kernel
def release(array, index: int, value: int) -> None:
    """:func:`store_release` for Python callers: ``array[index] = value`` with release
    ordering, after every store before it."""
    store_release(array, index, value)
