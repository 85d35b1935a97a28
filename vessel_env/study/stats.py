"""Statistics over seeds: mean and bootstrap confidence interval, and the rule that decides a claim.

A learning result is a distribution over training seeds. Every DRL number in the reproduction is
the mean over seeds with a 95 % percentile-bootstrap interval of that mean (scipy.stats.bootstrap);
a deterministic controller (LOS, ILOS) has one value, its interval a point.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

CONFIDENCE = 0.95
RULE = (
    "a claim that X is above (below) Y holds when the 95 % bootstrap confidence interval of X's mean over "
    "training seeds lies entirely above (below) Y's, does not hold when it lies entirely on the other side, "
    "and is undecided when the intervals overlap; a deterministic controller (LOS, ILOS) has a point for its "
    "interval, and a claim of several parts holds when every part holds, does not hold when any part does not"
)
HOLDS, FAILS, UNDECIDED = "holds", "does not hold", "undecided"


def mean_ci(values: Sequence[float], confidence: float = CONFIDENCE, seed: int = 0) -> dict:
    """{"mean", "lo", "hi", "n", "values"}: the mean of `values` and its percentile-bootstrap interval.

    One value, or identical values, give a point interval; NaN values are left out (and counted out
    of n), and no finite value gives NaN everywhere.
    """
    given = [float(v) for v in values]
    x = np.array([v for v in given if math.isfinite(v)])
    if x.size == 0:
        nan = float("nan")
        return {"mean": nan, "lo": nan, "hi": nan, "n": 0, "values": given}
    mean = float(x.mean())
    if x.size == 1 or np.ptp(x) == 0:
        lo = hi = mean
    else:
        from scipy.stats import bootstrap  # here, not at import: scipy.stats costs ~0.6 s per training process

        res = bootstrap((x,), np.mean, confidence_level=confidence, method="percentile", n_resamples=10_000, rng=seed)
        lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return {"mean": mean, "lo": lo, "hi": hi, "n": int(x.size), "values": given}


def compare(x: dict, y: dict, direction: str) -> str:
    """The verdict on "x is above y" (`direction="above"`) or "below", by the module's RULE."""
    if direction not in ("above", "below"):
        raise ValueError(f"direction must be 'above' or 'below', got {direction!r}")
    if any(math.isnan(v) for v in (x["lo"], x["hi"], y["lo"], y["hi"])):
        return UNDECIDED
    above, below = x["lo"] > y["hi"], x["hi"] < y["lo"]
    if direction == "below":
        above, below = below, above
    return HOLDS if above else FAILS if below else UNDECIDED


def combine(verdicts: Sequence[str]) -> str:
    """A claim of several parts: holds if every part holds, does not hold if any part does not."""
    if not verdicts:
        return UNDECIDED
    if FAILS in verdicts:
        return FAILS
    return HOLDS if all(v == HOLDS for v in verdicts) else UNDECIDED


def fmt_ci(s: dict, digits: int | None = None) -> str:
    """ "mean [lo, hi]" (just the value for a point interval)."""

    def f(v: float) -> str:
        if math.isnan(v):
            return "nan"
        d = digits if digits is not None else (1 if abs(v) >= 10 else 2)
        return f"{v:.{d}f}"

    if s["lo"] == s["hi"]:
        return f(s["mean"])
    return f"{f(s['mean'])} [{f(s['lo'])}, {f(s['hi'])}]"


def band(x: np.ndarray, confidence: float = CONFIDENCE, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over axis 0 of (seeds, T) and its pointwise bootstrap interval (for the figures' seed bands).

    With one row the band is the row itself.
    """
    x = np.asarray(x, dtype=float)
    mean = x.mean(0)
    if x.shape[0] < 2:
        return mean, mean, mean
    from scipy.stats import bootstrap

    res = bootstrap(
        (x,),
        np.mean,
        axis=0,
        vectorized=True,
        confidence_level=confidence,
        method="percentile",
        n_resamples=2000,
        rng=seed,
    )
    lo, hi = res.confidence_interval
    flat = np.ptp(x, axis=0) == 0  # identical seeds: scipy returns NaN for a degenerate sample
    return mean, np.where(flat, mean, lo), np.where(flat, mean, hi)
