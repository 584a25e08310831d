"""The compiled half of the cycle engine: everything the worker thread runs.

Every function here is a numba kernel (:func:`modelfree.kernels._cache.kernel`, so its
cache is stamped with every source it compiles from); the Python half, which builds the
arrays, starts the thread and reads the results, is :mod:`modelfree.realtime.engine`.
"""
