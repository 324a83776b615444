"""Confidence intervals of stabilised fractions and their ratio."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from impctl.errors import RoaMapError

__all__ = [
    "wilson_interval",
    "enlargement_ratio",
    "enlargement_interval_delta",
    "enlargement_interval_bootstrap",
]


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n (95 % by default)."""
    if n <= 0:
        raise RoaMapError("a confidence interval needs n > 0 samples")
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def enlargement_ratio(k_base: int, k_sup: int) -> float:
    """Enlargement R = k_sup / k_base of the stabilised counts on the same samples.

    ``inf`` when only the supervised controller stabilises any sample; ``nan`` when neither does
    (0/0: the box says nothing about the ratio, and reporting ``inf`` would claim a gain).
    """
    if k_base:
        return k_sup / k_base
    return math.inf if k_sup else math.nan


def enlargement_interval_delta(
    k_base: int, k_sup: int, k_both: int, n: int, z: float = 1.959963984540054
) -> tuple[float, float]:
    """95 % interval of the enlargement R = p_s / p_b by the delta method on log R (paired).

    Baseline and supervised outcomes are measured on the *same* samples, so the two
    proportions are correlated: Var(log R̂) ≈ (1 − p_s)/(n p_s) + (1 − p_b)/(n p_b)
    − 2 (p_sb − p_s p_b)/(n p_s p_b), with p_sb the fraction stabilised by both.

    Returns:
        (lo, hi); (nan, nan) when a count is zero (the ratio or its log is undefined).
    """
    if n <= 0:
        raise RoaMapError("a confidence interval needs n > 0 samples")
    if k_base == 0 or k_sup == 0:
        return math.nan, math.nan
    pb, ps, pbs = k_base / n, k_sup / n, k_both / n
    var = (1 - ps) / (n * ps) + (1 - pb) / (n * pb) - 2 * (pbs - ps * pb) / (n * ps * pb)
    se = math.sqrt(max(var, 0.0))
    r = ps / pb
    return r * math.exp(-z * se), r * math.exp(z * se)


def enlargement_interval_bootstrap(
    outcomes: NDArray[np.bool_], n_boot: int = 4000, rng_seed: int = 0, level: float = 0.95
) -> tuple[float, float]:
    """Paired percentile-bootstrap interval of R = p_s / p_b (rows resampled together).

    Args:
        outcomes: Shape (n, 2): (baseline stabilised, supervised stabilised) per sample.
        n_boot: Bootstrap replicates.
        rng_seed: Seed of :func:`numpy.random.default_rng`.
        level: Coverage.

    Returns:
        (lo, hi); replicates with no baseline success count as R = ∞.
    """
    o = np.asarray(outcomes, bool)
    if o.ndim != 2 or o.shape[1] != 2 or o.shape[0] == 0:
        raise RoaMapError(f"outcomes must have shape (n > 0, 2), got {o.shape}")
    rng = np.random.default_rng(rng_seed)
    idx = rng.integers(0, o.shape[0], (n_boot, o.shape[0]))
    kb = o[idx, 0].sum(axis=1).astype(float)
    ks = o[idx, 1].sum(axis=1).astype(float)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(kb > 0, ks / np.where(kb > 0, kb, 1.0), np.inf)
    a = (1 - level) / 2
    return (
        float(np.quantile(r, a, method="inverted_cdf")),
        float(np.quantile(r, 1 - a, method="inverted_cdf")),
    )
