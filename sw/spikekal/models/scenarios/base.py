"""The Scenario record every filter, metric and table works from."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from spikekal.models.scenarios.models import LinearModel
from spikekal.models.scenarios.nonlinear import ExpressionModel, TaylorModel

Model = LinearModel | ExpressionModel | TaylorModel


@dataclass
class Scenario:
    """One seeded run of a scenario: the model, the noise (true and as the filters believe
    it), the filters' start, the ground truth and the observations.

    Step t (0-based) of a run: the truth moves ``truth[t-1] -> truth[t]`` (``x_init`` before
    step 0), then ``obs[t] = H truth[t] + v_t``. A filter starts from ``x0, P0`` (its belief
    about ``x_init``), then per step ``predict()`` and ``update(obs[t])``; a NaN row in
    ``obs`` is a missed frame (predict only).
    """

    name: str
    state_names: tuple[str, ...]    # the paper's column names, one per state
    dt: float
    model: Model                    # f(x), jacobian(x), H, n, m
    Q: np.ndarray                   # filters' (mismatched) process covariance, n x n
    R: np.ndarray                   # filters' (mismatched) observation covariance, m x m
    Q_true: np.ndarray | None       # true process covariance per step, T x n x n (None:
    R_true: np.ndarray | None       # unknown); true observation covariance, T x m x m
    x0: np.ndarray                  # filters' initial estimate
    P0: np.ndarray                  # filters' initial covariance
    truth: np.ndarray | None        # T x n, None when unknown (user CSV without truth)
    obs: np.ndarray                 # T x m, NaN row = missed frame
    reported: tuple[int, ...]       # state indices the tables report (positions for uav)
    burn_in: int                    # steps excluded from the "after convergence" metrics
    seed: int | None = None
    params: dict = field(default_factory=dict)   # the constants that built it (for docs/tables)
    times: np.ndarray | None = None  # the time of each step, where the data gave it (a CSV's t)
    network: dict = field(default_factory=dict)  # the network constants tuned for this model
    r_fitted: bool = False          # R is the likelihood fit of these observations (a track's)

    @property
    def n(self) -> int:
        return self.model.n

    @property
    def m(self) -> int:
        return self.model.m

    @property
    def H(self) -> np.ndarray:
        return self.model.H

    @property
    def T(self) -> int:
        return self.obs.shape[0]

    @property
    def observed(self) -> np.ndarray:
        """Per step, whether it has an observation (a row with a NaN is a missed frame)."""
        return ~np.isnan(self.obs).any(axis=1)

    @property
    def reported_names(self) -> tuple[str, ...]:
        return tuple(self.state_names[i] for i in self.reported)

    @property
    def nonlinear(self) -> bool:
        """True when the filters linearise (EKF rows instead of KF rows)."""
        return not hasattr(self.model, "F")
