"""The formulas written once: plain Python functions the kernels compile.

Each function below is the one the Python class calls (in :mod:`modelfree.controllers`
or :mod:`modelfree.plants`, which never import numba); registering it here with
``numba.extending.register_jitable`` lets ``@njit`` code call the very same function,
so the Python reference and the compiled kernel run the same operations. A kernel
module imports this module and then calls, e.g., ``update_ppd(...)`` directly.
"""

from __future__ import annotations

from numba.extending import register_jitable

from modelfree._validation import all_finite, clip, slew_clamp
from modelfree.controllers._ppd import update_ppd
from modelfree.controllers.mfac import cfdl_law
from modelfree.controllers.mfapc import (
    first_increment,
    forecast_ppd,
    push,
    solve_spd_first,
    update_theta,
)
from modelfree.plants import helicopter_model, piezo_model, textbook

__all__ = ["SHARED"]

SHARED = (
    clip,
    slew_clamp,
    all_finite,
    update_ppd,
    cfdl_law,
    update_theta,
    push,
    forecast_ppd,
    solve_spd_first,
    first_increment,
    textbook.matlab_round,
    textbook.cubic_next,
    textbook.time_varying_next,
    textbook.switched_next,
    piezo_model.bw_slope,
    piezo_model.bw_integrate,
    piezo_model.advance,
    piezo_model.measure,
    helicopter_model.rhs,
    helicopter_model._shifted,
    helicopter_model._rk4_sum,
    helicopter_model.stop,
    helicopter_model.substep,
)
"""Every shared function, each registered once."""

for _function in SHARED:
    register_jitable(_function)
