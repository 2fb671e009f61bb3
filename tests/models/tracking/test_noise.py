"""The maximum-likelihood noise estimate: its likelihood and maximum against statsmodels,
and q, r and the model recovered from simulated tracks."""
from __future__ import annotations

import numpy as np
import pytest

from spikekal.models.tracking import motion
from spikekal.models.tracking.noise import DIFFUSE, concentrated_loglik, fit_model, fit_noise
from tests.models.tracking.simulate import simulate


def statsmodels_cv(y: np.ndarray, dt: float):
    """The same constant-velocity model as a statsmodels state-space model, started as
    our estimator starts (position at the first observation, velocity diffuse), the
    first two observations' likelihood burnt."""
    # statsmodels is in the test extra; the skip only guards an environment without it
    pytest.importorskip("statsmodels")
    from statsmodels.tsa.statespace.mlemodel import MLEModel

    F = motion.axis_transition("cv", dt)
    Finv = np.linalg.inv(F)
    first = float(y[0])

    class CV(MLEModel):
        def __init__(self, endog):
            super().__init__(endog, k_states=2, k_posdef=2)
            self["design"] = np.array([[1.0, 0.0]])
            self["transition"] = F
            self["selection"] = np.eye(2)
            self.loglikelihood_burn = 2

        @property
        def param_names(self):
            return ["log_q2", "log_r2"]

        @property
        def start_params(self):
            return np.array([0.0, 0.0])

        def update(self, params, **kwargs):
            params = super().update(params, **kwargs)
            q2, r2 = np.exp(params)
            self["obs_cov"] = np.array([[r2]])
            self["state_cov"] = q2 * motion.axis_noise("cv", dt)
            # ours takes y0 as the position with the velocity diffuse; statsmodels
            # predicts once before y0, so its start is that state one step back
            P1 = r2 * np.diag([DIFFUSE, DIFFUSE / dt ** 2])
            P0 = Finv @ (P1 - q2 * motion.axis_noise("cv", dt)) @ Finv.T
            self.ssm.initialize_known(Finv @ np.array([first, 0.0]), P0)

    return CV(y)


def test_the_likelihood_equals_statsmodels_and_so_does_its_maximum():
    dt = 0.5
    y = simulate("cv", 2.0, 3.0, dt, 600, seed=7)
    ours = fit_model(y, dt, "cv")[0][0]
    model = statsmodels_cv(y[:, 0], dt)
    # the same log-likelihood at the same parameters (ours concentrated: r at its best)
    ll, _, _ = concentrated_loglik(y, dt, "cv", np.array([(ours.q / ours.r) ** 2]))
    params = np.log([ours.q ** 2, ours.r ** 2])
    assert model.loglike(params) == pytest.approx(float(ll[0, 0]), rel=1e-6, abs=1e-6)
    fitted = model.fit(start_params=params + 0.3, disp=False, method="nm", maxiter=2000)
    q_sm, r_sm = np.sqrt(np.exp(fitted.params))
    assert ours.q == pytest.approx(q_sm, rel=0.02) and ours.r == pytest.approx(r_sm, rel=0.02)
    assert ours.loglik >= fitted.llf - 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_estimate_recovers_q_and_r_and_the_model(seed):
    y = simulate("cv", 1.5, 1.6, 0.01, 6000, seed, axes=2)
    fit = fit_noise(y, 0.01)
    assert fit.model == "cv", f"seed {seed}"
    assert np.allclose(fit.q, 1.5, rtol=0.25) and np.allclose(fit.r, 1.6, rtol=0.05), f"seed {seed}"
    y = simulate("ca", 0.5, 2.0, 0.1, 3000, seed, axes=1)
    assert fit_noise(y, 0.1).model == "ca", f"seed {seed}"


def test_the_estimate_is_in_the_data_units():
    # the same track in km and in s/10 gives the same noise, rescaled
    y = simulate("cv", 2.0, 3.0, 1.0, 400, seed=2)
    a, b = fit_model(y, 1.0, "cv")[0][0], fit_model(y / 1000.0, 0.1, "cv")[0][0]
    assert b.r == pytest.approx(a.r / 1000.0, rel=1e-3)
    assert b.q == pytest.approx(a.q / 1000.0 * 10 ** 1.5, rel=1e-3)
