"""How well a filter's model fits a track: the normalised innovation squared (NIS).

For a consistent filter, NIS_t = nu_t^T S_t^-1 nu_t is chi-square with m degrees of
freedom (m observed axes) and independent from step to step (Bar-Shalom, Li and
Kirubarajan 2001, 5.4.2). Three checks: the mean NIS over N steps against the two-sided
95 % bounds of chi-square(N m) / N; the share of steps beyond the single-step 95 % bound
(5 % expected; more means heavier tails than the model's: manoeuvres); and the lag-1
autocorrelation of the normalised innovations against +-1.96 / sqrt(N) (a positive one
means the gain lags the target). Chi-square quantiles are exact (the regularised gamma
function by its series, inverted by bisection) up to EXACT_DOF degrees of freedom and the
Wilson-Hilferty approximation beyond (within 0.1 % there).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

LEVEL = 0.95
EXACT_DOF = 30


def chi2_cdf(x: float, dof: int) -> float:
    """P(chi-square(dof) <= x): the regularised lower gamma P(dof/2, x/2) by its series."""
    if x <= 0:
        return 0.0
    a, h = dof / 2.0, x / 2.0
    term = total = 1.0 / a
    n = 0
    while term > 1e-17 * total:
        n += 1
        term *= h / (a + n)
        total += term
    return min(1.0, math.exp(-h + a * math.log(h) - math.lgamma(a)) * total)


def chi2_quantile(p: float, dof: float) -> float:
    """Quantile p of chi-square with ``dof`` degrees of freedom."""
    z = NormalDist().inv_cdf(p)
    h = 2.0 / (9.0 * dof)
    approx = dof * max(1.0 - h + z * math.sqrt(h), 0.0) ** 3
    if dof > EXACT_DOF or dof != int(dof):
        return approx
    lo, hi = 0.0, max(2.0 * approx, 1.0)
    while chi2_cdf(hi, int(dof)) < p:
        hi *= 2.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if chi2_cdf(mid, int(dof)) < p else (lo, mid)
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class FitCheck:
    """The NIS checks of one filter run over a track."""

    steps: int
    axes: int
    mean_nis: float
    bounds: tuple[float, float]      # 95 % bounds of the mean NIS
    share_above: float               # share of steps above the single-step 95 % bound
    lag1: float                      # lag-1 autocorrelation of the normalised innovations
    lag1_bound: float

    @property
    def consistent(self) -> bool:
        return self.bounds[0] <= self.mean_nis <= self.bounds[1]

    def summary(self) -> str:
        lo, hi = self.bounds
        verdict = "within" if self.consistent else "outside"
        return (f"NIS mean {self.mean_nis:.2f} over {self.steps} steps ({verdict} its 95 % "
                f"chi-square bounds {lo:.2f}-{hi:.2f}); {100 * self.share_above:.1f} % of steps "
                f"above the single-step 95 % bound (5 % expected); lag-1 correlation of the "
                f"innovations {self.lag1:+.2f} (+-{self.lag1_bound:.2f} expected)")


def nis_check(nis: np.ndarray, normalised: np.ndarray) -> FitCheck:
    """Checks from the NIS of the observed steps and their normalised innovations
    (steps x axes, each axis's innovation over its own std; NaN rows are skipped)."""
    nis = np.asarray(nis, dtype=float)
    keep = np.isfinite(nis)
    nis = nis[keep]
    axes = normalised.shape[1]
    n = max(len(nis), 1)
    lo = chi2_quantile((1 - LEVEL) / 2, n * axes) / n
    hi = chi2_quantile((1 + LEVEL) / 2, n * axes) / n
    single = chi2_quantile(LEVEL, axes)
    e = normalised[keep]
    lag1 = 0.0
    if len(e) > 2:
        a, b = e[1:], e[:-1]
        lag1 = float(np.mean(np.sum(a * b, axis=1)) / max(np.mean(np.sum(e * e, axis=1)), 1e-300))
    return FitCheck(steps=len(nis), axes=axes, mean_nis=float(np.mean(nis)) if len(nis) else 0.0,
                    bounds=(lo, hi), share_above=float(np.mean(nis > single)) if len(nis) else 0.0,
                    lag1=lag1, lag1_bound=1.96 / math.sqrt(n))
