"""The tracking front end: a track's observations to the Scenario every filter runs on.

Steps (docs/real-tracks.md): the rows on a time grid (``timegrid``: gaps are missed
frames); positions relative to the first observation (large coordinates lose no
precision, in floating point or in the machine's fixed point); the motion model and its
noise from the data by maximum likelihood (``noise``) unless q and r are given; glitches
gated (``gating``) and the noise fitted again without them; the fit check
(``consistency``) from the final gating pass.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spikekal.models.scenarios.base import Scenario
from spikekal.models.scenarios.models import LinearModel
from spikekal.models.tracking import motion
from spikekal.models.tracking.consistency import FitCheck, nis_check
from spikekal.models.tracking.gating import Gated, gate
from spikekal.models.tracking.noise import NoiseFit, fit_noise
from spikekal.models.tracking.timegrid import TimeGrid, on_grid

# Spike-Kal's constants for a track (docs/decisions.md, "Learning in the teacher phase"):
# its teacher phase is n_train observed steps, since a recording that starts sparse
# (rega_sg: 12 of its first 100 grid steps observed) would otherwise leave the network a
# few teacher gains to learn from; and, on a track with missed frames, the gain after a
# gap is its gap class's, since a recording's gaps have every length (a glider's fixes
# every 4-8 s, pauses of minutes). A track without one keeps one class: the same filter
# without the classes' cost on the machine.
TRACK_GAP_CLASSES = 8


def track_network(scenario: Scenario) -> dict:
    """Spike-Kal's constants for a track (the comment above)."""
    network: dict = {"teacher_phase": "observations"}
    if not scenario.observed.all():
        network["gap_classes"] = TRACK_GAP_CLASSES
    return network


@dataclass
class Track:
    """What the front end made of a track."""

    scenario: Scenario
    grid: TimeGrid
    model: str
    q: tuple[float, ...]
    r: tuple[float, ...]
    fit: NoiseFit | None              # None when q and r were given
    gated: Gated
    check: FitCheck
    origin: np.ndarray                # added back to the position estimates
    measurements: np.ndarray          # the observations on the grid before gating (centred)

    @property
    def outlier_steps(self) -> tuple[int, ...]:
        return self.gated.outliers


def prepare(obs: np.ndarray, truth: dict, grid: TimeGrid, positions, model: str = "auto",
            q=None, r=None, times: np.ndarray | None = None) -> Track:
    """The Track of observations ``obs`` (rows x m, NaN: missed) at the grid steps of
    ``grid``, named ``positions``, with ground truth ``truth`` (state name -> rows; the
    states of the chosen model that have one are reported) and the time of each grid
    step ``times`` (None: the data had no t column); ``model`` is cv, ca or auto (the
    likelihood chooses); q and r per axis or scalars, each estimated when not given."""
    m = obs.shape[1]
    origin = np.array([col[~np.isnan(col)][0] for col in obs.T])
    y = on_grid(grid, obs - origin)
    models = motion.MODELS if model == "auto" else (model,)
    given = (q, r)
    fit = None
    if q is None or r is None:
        fit = fit_noise(y, grid.dt, models)
        model, q, r = fit.model, _given(given[0], fit.q), _given(given[1], fit.r)
    elif model == "auto":
        model = "cv"
    q, r = np.broadcast_to(q, m).astype(float), np.broadcast_to(r, m).astype(float)
    scenario = _scenario(y, truth, grid, positions, model, q, r, origin, times)
    gated = gate(scenario)
    if gated.outliers and fit is not None:
        fit = fit_noise(gated.obs, grid.dt, models)
        model, q, r = fit.model, _given(given[0], fit.q), _given(given[1], fit.r)
        q, r = np.broadcast_to(q, m).astype(float), np.broadcast_to(r, m).astype(float)
        scenario = _scenario(y, truth, grid, positions, model, q, r, origin, times)
        gated = gate(scenario)
    scenario.obs = gated.obs
    scenario.network = track_network(scenario)      # a gated outlier is a missed frame
    scenario.r_fitted = given[1] is None
    return Track(scenario, grid, model, tuple(float(v) for v in q), tuple(float(v) for v in r),
                 fit, gated, nis_check(gated.nis, gated.normalised), origin, y)


def _given(value, fitted):
    """A noise level given by the user, else the fitted one."""
    return fitted if value is None else value


def _scenario(y, truth, grid, positions, model, q, r, origin, times) -> Scenario:
    """The Scenario of the centred observations y (grid steps x m)."""
    m = y.shape[1]
    d = motion.ORDER[model]
    names = motion.state_names(model, positions)
    F = motion.transition(model, grid.dt, m)
    H = motion.observation(model, m)
    Q, R = motion.process_noise(model, grid.dt, q), np.diag(r ** 2)
    x0 = np.zeros(d * m)
    x0[:m] = [col[~np.isnan(col)][0] for col in y.T]
    P0 = np.diag(np.concatenate([r ** 2] + [start_spread(y, grid.dt, i) ** 2
                                            for i in range(1, d)]))
    truth_g, reported = None, tuple(range(len(names)))
    present = [i for i, name in enumerate(names) if name in truth]
    if present:
        rows = np.full((len(grid.slots), len(names)), np.nan)
        for i in present:
            rows[:, i] = truth[names[i]] - (origin[i] if i < m else 0.0)
        truth_g, reported = on_grid(grid, rows), tuple(present)
    return Scenario(name="csv", state_names=names, dt=grid.dt, model=LinearModel(F, H), Q=Q, R=R,
                    Q_true=None, R_true=None, x0=x0, P0=P0, truth=truth_g, obs=y,
                    reported=reported, burn_in=0, times=times,
                    params={"q": float(np.max(q)), "r": float(np.max(r)), "model": model})


def start_spread(y: np.ndarray, dt: float, order: int) -> np.ndarray:
    """Per axis, the start's std of derivative ``order`` (1 velocity, 2 acceleration): the
    largest such finite difference of the observations between consecutive grid steps
    (a generous prior: the filter's first steps take the derivatives from the data)."""
    d = y
    for _ in range(order):
        d = np.diff(d, axis=0) / dt
    spread = np.array([np.max(np.abs(col[np.isfinite(col)]), initial=0.0) for col in d.T])
    return np.where(spread > 0, spread, dt ** -order)   # none seen: one unit per step
