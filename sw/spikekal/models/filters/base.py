"""The filter interface (filterpy convention) and the loop that runs a filter over a scenario.

A filter has attributes ``x, P, Q, R, F, H, K`` (P, Q, R None for one that keeps no
covariance) and ``neurons`` (int, or None for a non-spiking filter) and methods
``predict()`` and ``update(z)``; ``update(None)`` or a ``z`` containing NaN is a missed
frame (the step stays predict-only).
"""
from __future__ import annotations

from typing import Protocol

import numpy as np


class Filter(Protocol):
    """What every filter in ``spikekal.models.methods`` provides (``run`` only reads it); P, Q
    and R are None for a filter that keeps no covariance (the SNN Kalman)."""

    @property
    def x(self) -> np.ndarray: ...
    @property
    def P(self) -> np.ndarray | None: ...
    @property
    def Q(self) -> np.ndarray | None: ...
    @property
    def R(self) -> np.ndarray | None: ...
    @property
    def F(self) -> np.ndarray: ...
    @property
    def H(self) -> np.ndarray: ...
    @property
    def K(self) -> np.ndarray: ...
    @property
    def neurons(self) -> int | None: ...

    def predict(self) -> None: ...

    def update(self, z: np.ndarray | None) -> None: ...


def missing(z) -> bool:
    """True for a missed frame: ``None`` or any NaN component."""
    return z is None or bool(np.isnan(np.asarray(z, dtype=float)).any())


PROGRESS_EVERY = 1024    # steps between calls of ``run_filter``'s progress hook


def run_filter(filt: Filter, scenario, shares: bool = False, progress=None):
    """Filter every observation of ``scenario``; returns estimates (T x n) and gains (T x n x m),
    and with ``shares`` also the spiking network's part of each gain (T x n x m; zero for a
    filter without one, read from its ``network_share``). ``progress(t)`` is called
    every PROGRESS_EVERY steps with the steps done (for a long run's status line).

    The gain recorded at a missed frame is the filter's current K (the last one used).
    """
    T, n, m = scenario.T, scenario.n, scenario.m
    estimates = np.empty((T, n))
    gains = np.empty((T, n, m))
    network = np.zeros((T, n, m)) if shares else None
    for t, z in enumerate(scenario.obs):
        filt.predict()
        filt.update(z)
        estimates[t] = filt.x
        gains[t] = filt.K
        if network is not None and hasattr(filt, "network_share"):
            network[t] = filt.network_share.reshape(n, m)
        if progress is not None and (t + 1) % PROGRESS_EVERY == 0:
            progress(t + 1)
    return (estimates, gains, network) if shares else (estimates, gains)
