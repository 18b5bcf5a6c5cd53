"""Channel model: path gain, line-of-sight probability, rates and the minimum-power curve.

Units (docs/design.md#units): distance m, bandwidth MHz, power W, noise PSD W/MHz, rate Mbit/s.
"""

from __future__ import annotations

import numpy as np

LN2 = float(np.log(2.0))


def path_gain(
    d: np.ndarray | float, beta0: float = 1e4, alpha: float = 2.0, d_min: float = 1.0
) -> np.ndarray:
    """Large-scale gain ``g = beta0 * max(d, d_min)^(-alpha)`` (docs/design.md#scenario)."""
    return beta0 * np.maximum(np.asarray(d, dtype=float), d_min) ** (-alpha)


def los_probability(d: np.ndarray | float, d_los: float = 150.0) -> np.ndarray:
    """Line-of-sight probability ``rho_LOS = exp(-d / d_LOS)`` (docs/design.md#scenario)."""
    return np.exp(-np.asarray(d, dtype=float) / d_los)


def equivalent_gain(gain: np.ndarray | float, los: np.ndarray | float) -> np.ndarray:
    """Implements eq. eqEquivalentChannelGain: ``g_bar = g * rho_LOS``."""
    return np.asarray(gain, dtype=float) * np.asarray(los, dtype=float)


def rate(b: np.ndarray, p: np.ndarray, g_bar: np.ndarray, n0: float) -> np.ndarray:
    """Implements eq. eqCommRate / eqScaCommRate: ``R = b log2(1 + p g_bar / (N0 b))`` (Mbit/s).

    Zero bandwidth gives zero rate.
    """
    b = np.asarray(b, dtype=float)
    p = np.asarray(p, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = b * np.log2(1.0 + p * g_bar / (n0 * b))
    return np.where(b > 0, r, 0.0)


def pmin(b: np.ndarray, g_bar: np.ndarray, n0: float, r_min: float) -> np.ndarray:
    """Implements eq. eqPowerLowerBound: ``pmin(b) = (2^(R_min/b) - 1) N0 b / g_bar``.

    Convex and decreasing in ``b``; ``+inf`` at ``b = 0``.
    """
    b = np.asarray(b, dtype=float)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        out = np.expm1(LN2 * r_min / b) * n0 * b / g_bar
    return np.where(b > 0, out, np.inf)


def pmin_derivative(b: np.ndarray, g_bar: np.ndarray, n0: float, r_min: float) -> np.ndarray:
    """``d pmin / d b`` (the ``d_ij^(q)`` of eq. eqLinearizedPowerBound).

    With ``u = ln2 R_min / b``: ``pmin'(b) = (N0 / g_bar) (e^u - 1 - u e^u) < 0``.
    """
    u = LN2 * r_min / np.asarray(b, dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):
        return (n0 / g_bar) * (np.expm1(u) - u * np.exp(u))


def full_band_rates(b_max: np.ndarray, p_max: np.ndarray, g_bar: np.ndarray, n0: float) -> np.ndarray:
    """``R1_ij = B_i log2(1 + P_i g_bar_ij / (N0 B_i))``, Mbit/s, ``[N, N]`` (eq. eqScaCommRate at the whole
    band and power of transmitter i).

    The equal-share estimate of the baselines' ``aware`` split (``b = B_i / k``, ``p = P_i / k`` on each of k
    retained out-links) is ``R1_ij / k``: the SNR ``p g / (N0 b)`` does not depend on k. Diagonal: 0.
    """
    b = np.asarray(b_max, dtype=float)[:, None]
    p = np.asarray(p_max, dtype=float)[:, None]
    r = b * np.log2(1.0 + p * np.asarray(g_bar, dtype=float) / (n0 * b))
    np.fill_diagonal(r, 0.0)
    return r
