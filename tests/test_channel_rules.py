"""Pinned rules of the channel model (``dualgraph.physics.channel``), each on hand-worked numbers away from
the unit values where a wrong power of ``b`` cannot hide, and at the boundary ``b = 0``.

Every test here fails on a mutant of the mutation run (``make mutation``) that changes its rule.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from dualgraph.physics.channel import (
    LN2,
    equivalent_gain,
    los_probability,
    path_gain,
    pmin,
    pmin_derivative,
    rate,
)


def test_pmin_scales_with_the_bandwidth():
    """eq. eqPowerLowerBound ``pmin(b) = (2^(R_min / b) - 1) N0 b / g``: b = 2 MHz, R_min = 2 Mbit/s,
    N0 = 0.5 W/MHz, g = 1 -> (2^1 - 1) * 0.5 * 2 / 1 = 1 W (``N0 / b`` would give 0.25 W); b = 4 ->
    (2^0.5 - 1) * 2 = 0.8284 W; g = 4 divides both by 4."""
    got = pmin(np.array([2.0, 4.0]), 1.0, 0.5, 2.0)
    np.testing.assert_allclose(got, [1.0, 2.0 * (math.sqrt(2.0) - 1.0)], rtol=1e-12)
    np.testing.assert_allclose(pmin(np.array([2.0]), 4.0, 0.5, 2.0), [0.25], rtol=1e-12)


def test_pmin_is_infinite_at_zero_bandwidth_without_warnings():
    """``pmin(0) = +inf`` (no bandwidth carries no rate), and tiny bandwidths overflow to +inf, all without
    a numpy warning: b = 1e-4 MHz at R_min = 1 needs 2^10000 - 1."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = pmin(np.array([0.0, 1e-4, 1.0]), 1.0, 1.0, 1.0)
    assert got[0] == math.inf and got[1] == math.inf and got[2] == pytest.approx(1.0, rel=1e-12)


def test_rate_is_zero_at_zero_bandwidth_without_warnings():
    """eq. eqCommRate ``R = b log2(1 + p g / (N0 b))``: b = 0 gives 0 (not NaN: 0 * log2(inf)), silently;
    b = 2, p = 3, g = 2, N0 = 0.5: 2 log2(1 + 6) = 5.6147 Mbit/s."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = rate(np.array([0.0, 2.0]), np.array([1.0, 3.0]), 2.0, 0.5)
    assert got[0] == 0.0
    assert got[1] == pytest.approx(2.0 * math.log2(7.0), rel=1e-12)


def test_pmin_derivative_value_and_overflow_without_warnings():
    """``pmin'(b) = (N0 / g) (e^u - 1 - u e^u)`` with ``u = ln2 R_min / b``: b = 2, R_min = 2, N0 = 0.5,
    g = 1 -> u = ln 2, 0.5 (1 - 2 ln 2) = -0.1931; its sign is negative (pmin decreases). At b = 1e-4 the
    exponentials overflow: the result is not finite, and no warning is raised."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = pmin_derivative(np.array([2.0, 1e-4]), 1.0, 0.5, 2.0)
    assert got[0] == pytest.approx(0.5 * (1.0 - 2.0 * LN2), rel=1e-12)
    assert not math.isfinite(got[1])


def test_equivalent_gain_is_float_for_integer_inputs():
    """eq. eqEquivalentChannelGain ``g_bar = g rho_LOS`` as a float array, also for integer inputs (a rule of
    the API; its single-factor dtype mutants are equivalent: the other factor stays float)."""
    got = equivalent_gain(np.array([2, 3]), np.array([3, 1]))
    assert got.dtype == np.float64 and got.tolist() == [6.0, 3.0]


def test_distances_are_taken_as_floats():
    """``g = beta0 max(d, d_min)^(-alpha)`` and ``rho_LOS = exp(-d / d_LOS)`` on integer inputs as on floats:
    d = (1, 2, 4), beta0 = 100, alpha = 2, d_min = 1 (all integers) -> (100, 25, 6.25) (an integer power
    ``2^-2`` is not defined on integer arrays); unsigned distances (0, 150) m, d_LOS = 150 -> (1, e^-1)
    (negated as unsigned integers they would wrap around)."""
    np.testing.assert_allclose(path_gain(np.array([1, 2, 4]), 100, 2, 1), [100.0, 25.0, 6.25], rtol=1e-15)
    got = los_probability(np.array([0, 150], dtype=np.uint16), 150)
    np.testing.assert_allclose(got, [1.0, math.exp(-1.0)], rtol=1e-15)
