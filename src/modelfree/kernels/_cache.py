"""numba's on-disk cache for the kernels, invalidated by any change to their sources.

numba compiles module-level ints and tuples (the :class:`~modelfree._layout.Layout`
offsets) and the functions a kernel calls into the kernel's machine code, but it
checks the freshness of a cached kernel against the source file of that kernel alone:
a layout or a shared formula edited in another file would leave stale compiled
offsets or arithmetic behind. So every kernel is declared with :func:`kernel` (or
:func:`typed_kernel`), whose cache entries are stamped with a digest of *every*
file in :data:`SOURCES`: editing any of them invalidates all kernels at once, by
construction. ``tests/kernels/test_cache.py`` checks that every compiled function
the kernels reach is defined in one of these files, so a new dependency cannot be
left out of the digest.

The cache directory is numba's usual one (``NUMBA_CACHE_DIR`` if set, else next
to the sources or in the user's cache folder).
"""

from __future__ import annotations

import functools
import hashlib
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from numba import njit
from numba.core import caching
from numba.core.errors import NumbaExperimentalFeatureWarning

__all__ = ["SOURCES", "TypedKernel", "kernel", "source_digest", "typed_kernel"]

_PACKAGE = Path(__file__).resolve().parents[1]

SOURCES: tuple[Path, ...] = (
    *sorted((_PACKAGE / "kernels").glob("*.py")),
    _PACKAGE / "_layout.py",
    _PACKAGE / "_validation.py",
    _PACKAGE / "controllers" / "_ppd.py",
    _PACKAGE / "controllers" / "mfac.py",
    _PACKAGE / "controllers" / "mfapc.py",
    _PACKAGE / "plants" / "textbook.py",
    _PACKAGE / "plants" / "piezo_model.py",
    _PACKAGE / "plants" / "helicopter_model.py",
    *sorted((_PACKAGE / "realtime" / "engine" / "compiled").glob("*.py")),
    _PACKAGE / "realtime" / "backends" / "daq.py",
    _PACKAGE / "realtime" / "protocol.py",
    _PACKAGE / "realtime" / "telemetry.py",
)
"""The files the kernels compile from: the kernels package, the shared formulas, and the
real-time engine's compiled cycle with the protocol layout it reads, the sample-clock
count it shares with the DAQ backend and the telemetry ``push`` it calls."""


def source_digest(paths: Sequence[Path]) -> str:
    """SHA-256 over the names and contents of ``paths``, in order."""
    digest = hashlib.sha256()
    for path in paths:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


@functools.cache
def _digest() -> str:
    return source_digest(SOURCES)


class _SourcesLocator(caching._CacheLocator):
    """numba's usual cache location, with a freshness stamp covering :data:`SOURCES`."""

    def __init__(self, inner: caching._CacheLocator, py_file: str) -> None:
        self._inner = inner
        self._py_file = py_file  # numba names it in its warnings

    def ensure_cache_path(self) -> None:
        self._inner.ensure_cache_path()

    def get_cache_path(self) -> str:
        return self._inner.get_cache_path()

    def get_source_stamp(self) -> Any:
        return (self._inner.get_source_stamp(), _digest())

    def get_disambiguator(self) -> str:
        return self._inner.get_disambiguator()

    @classmethod
    def from_function(cls, py_func: Callable, py_file: str) -> _SourcesLocator | None:
        if Path(py_file).resolve() not in set(SOURCES):
            return None
        for locator_class in caching.CacheImpl._locator_classes:
            if locator_class is cls:
                continue
            inner = locator_class.from_function(py_func, py_file)
            if inner is not None:
                return cls(inner, py_file)
        return None


# The loops take their steps as first-class functions (stable in use since numba 0.49,
# still labelled experimental); the label is not news to a user of this package.
warnings.filterwarnings(
    "ignore", message="First-class function type", category=NumbaExperimentalFeatureWarning
)

if _SourcesLocator not in caching.CacheImpl._locator_classes:
    caching.CacheImpl._locator_classes.insert(0, _SourcesLocator)


def kernel(function: Callable | None = None, **options: Any) -> Any:
    """``numba.njit(cache=True, **options)``, compiled on first call, cached as above.

    Use as ``@kernel``, ``@kernel`` or ``kernel(plain_function)``
    to compile a plain Python function shared with the Python classes.
    """
    if function is None:
        return functools.partial(kernel, **options)
    return njit(cache=True, **options)(function)


class TypedKernel:
    """A kernel with one explicit signature, compiled (or loaded) on its first call.

    ``numba.njit(signature)`` compiles at import; this waits for the first call, so
    importing :mod:`modelfree.kernels` stays cheap. The signature is what lets a loop
    take its controller and plant as first-class function arguments
    (``numba.types.FunctionType``): one compiled loop for every pair. Other kernels
    call :attr:`jit`, which compiles the same signature when they are compiled.
    """

    def __init__(self, function: Callable, signature: Any, options: dict[str, Any]) -> None:
        self.signature = signature
        self.py_func = function
        self.jit = njit(cache=True, **options)(function)
        self.__doc__ = function.__doc__
        self.__name__ = function.__name__
        self._ready = False

    def __call__(self, *args: Any) -> Any:
        """Call the compiled function (compiling it for :attr:`signature` the first time)."""
        if not self._ready:
            self.jit.compile(self.signature.args)
            self.jit.disable_compile()
            self._ready = True
        return self.jit(*args)


def typed_kernel(signature: Any, **options: Any) -> Callable[[Callable], TypedKernel]:
    """Decorator: a :class:`TypedKernel` with ``signature`` and numba ``options``."""
    return lambda function: TypedKernel(function, signature, options)
