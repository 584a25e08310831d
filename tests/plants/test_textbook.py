"""Hou & Jin's textbook plants: exact recursions, the k = 500 switch, closed loops."""

import math

import numpy as np
import pytest

import modelfree as mf
from modelfree import signals
from modelfree.plants.textbook import matlab_round

PLANTS = [mf.HouCubic, mf.HouTimeVarying, mf.HouSwitched]


def _cfdl() -> mf.CFDL:
    return mf.CFDL(lam=1, rho=0.6, eta=1, mu=1, eps=1e-5, phi0=0.5)


def test_cubic_recursion_by_hand():
    plant = mf.HouCubic()
    assert plant.reset() == 0.0
    assert plant.step(1.0) == 1.0  # 0/(1+0) + 1^3
    assert plant.step(0.5) == pytest.approx(0.625)  # 1/2 + 0.125
    assert plant.step(-1.0) == pytest.approx(0.625 / 1.390625 - 1.0, abs=1e-15)


def test_time_varying_is_cubic_up_to_k_500_then_switches():
    plant = mf.HouTimeVarying()
    plant.reset()
    for _ in range(500):  # k = 0..499 with u = 0 keep y = 0
        assert plant.step(0.0) == 0.0
    assert plant.k == 500
    assert plant.step(0.5) == pytest.approx(0.125)  # k = 500: still the cubic law
    assert plant.step(0.2) == pytest.approx(0.2)  # k = 501: a(501)*u / (1 + 0 + 0), not 0.008
    assert plant.step(0.1) == pytest.approx(0.1 / (1 + 0.125**2))  # k = 502
    y, y1, y2, u1, u = 0.1 / (1 + 0.125**2), 0.2, 0.125, 0.1, 0.3
    expected = (y * y1 * y2 * u1 * (y2 - 1) + 1 * u) / (1 + y1**2 + y2**2)
    assert plant.step(u) == pytest.approx(expected, rel=1e-14)  # k = 503


@pytest.mark.parametrize(
    ("k", "offset", "gain"),
    [(501, 0, 1), (749, 0, 1), (750, 0, 2), (1249, 0, 2), (1250, 0, 3), (600, 1, 2)],
)
def test_time_varying_gain_rounds_half_away_from_zero(k, offset, gain):
    assert mf.HouTimeVarying(gain_offset=offset).gain(k) == gain


def test_matlab_round():
    assert [matlab_round(x) for x in (0.5, 1.5, 2.5, -0.5, 0.49)] == [1, 2, 3, -1, 0]


def test_switched_recursion_by_hand():
    plant = mf.HouSwitched()
    plant.reset()
    assert plant.step(1.0) == 1.0  # u(k)
    assert plant.step(0.0) == pytest.approx(1.1)  # 1.1 u(k-1)
    assert plant.step(0.0) == pytest.approx(5 * 1.1 / (1 + 1.21 + 1))  # 5 y y1 / (...)


def test_switched_second_regime():
    plant = mf.HouSwitched(y0=0.3)
    plant.reset()
    for _ in range(501):
        plant.step(0.0)
    y, y1 = plant.output, 0.0
    y, y1 = plant.step(0.0), y  # k = 501 uses the second law
    half = 0.5 * (y + y1)
    expected = (
        2.5 * y * y1 / (1 + y * y + y1 * y1) + 1.2 * 0.4 + 0.7 * math.sin(half) * math.cos(half)
    )
    assert plant.step(0.4) == pytest.approx(expected, rel=1e-14)


@pytest.mark.parametrize("cls", PLANTS)
def test_contract_and_units(cls):
    plant = cls(y0=0.25)
    assert plant.dt == 1.0
    assert plant.reset(seed=1) == 0.25
    assert isinstance(plant.step(0.1), float)
    assert "y0=0.25" in repr(plant)


@pytest.mark.parametrize("cls", PLANTS)
@pytest.mark.parametrize("bad", [math.nan, math.inf, "x"])
def test_bad_input_rejected_state_unchanged(cls, bad):
    plant = cls()
    plant.reset()
    plant.step(0.2)
    before = (plant.k, plant.output)
    with pytest.raises(ValueError, match=r"step: u=.* at step 1"):
        plant.step(bad)
    assert (plant.k, plant.output) == before


@pytest.mark.parametrize(("field", "value"), [("y0", math.nan), ("noise_std", -1.0)])
def test_bad_parameters(field, value):
    with pytest.raises(ValueError, match=field):
        mf.HouCubic(**{field: value})


def test_noise_is_seeded_and_stays_out_of_the_dynamics():
    noisy, clean = mf.HouCubic(noise_std=0.1), mf.HouCubic()
    first = [noisy.reset(seed=3)] + [noisy.step(0.3) for _ in range(5)]
    again = [noisy.reset(seed=3)] + [noisy.step(0.3) for _ in range(5)]
    other = [noisy.reset(seed=4)] + [noisy.step(0.3) for _ in range(5)]
    exact = [clean.reset()] + [clean.step(0.3) for _ in range(5)]
    assert first == again
    assert first != other
    assert noisy.output == pytest.approx(exact[-1], abs=0)  # the noise never entered y
    assert 0 < np.std(np.subtract(first, exact)) < 0.5


def _settled_error(plant, reference) -> np.ndarray:
    """|r - y| over the last 20 samples of every 100-sample half period."""
    _, r, y, _ = mf.simulate(_cfdl(), plant, reference, 1000)
    error = np.abs(r - y)
    return np.array([error[a - 20 : a].max() for a in range(100, 1001, 100)])


def test_cfdl_tracks_square_on_cubic_plant():
    # measured: 2e-13 in every half period
    assert _settled_error(mf.HouCubic(), signals.square(200, -0.5, 0.5)).max() < 1e-9


def test_cfdl_tracks_square_on_time_varying_plant():
    # measured: up to 2.5e-4 after the k = 500 switch, 2e-13 before
    errors = _settled_error(mf.HouTimeVarying(), signals.square(200, -0.5, 0.5))
    assert errors[:5].max() < 1e-9
    assert errors.max() < 5e-3


def test_cfdl_setpoint_on_time_varying_plant_recovers_after_switch():
    _, r, y, _ = mf.simulate(_cfdl(), mf.HouTimeVarying(), 0.5, 1000)
    error = np.abs(r - y)
    assert error[100:500].max() < 1e-9
    assert error[502] > 0.1  # the structure switch disturbs the loop (measured 0.21)
    assert error[600:750].max() < 1e-3  # measured 3.5e-5
    assert error[751] > 0.1  # a(k) jumps from 1 to 2 at k = 750 (measured 0.53)
    assert error[900:].max() < 1e-8  # measured 1e-11
