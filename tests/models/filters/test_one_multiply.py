"""The one-multiply rival: its least-squares fit against the closed form, and the fit it
makes at the end of the teacher phase against one recomputed by hand."""
import numpy as np

from spikekal.models.filters.one_multiply import fit_affine
from spikekal.models.filters.spikekal import make_spikekal
from spikekal.models.scenarios import make

X = np.array([0.1, 0.4, 0.35, 0.8, 0.6])
Y = np.array([0.02, 0.05, 0.045, 0.1, 0.07])


def test_fit_with_a_constant_is_the_closed_form_regression_line():
    slope = ((X - X.mean()) * (Y - Y.mean())).sum() / ((X - X.mean()) ** 2).sum()
    beta, c = fit_affine(X[:, None], Y, intercept=True)
    np.testing.assert_allclose(beta, [slope], rtol=1e-12)
    np.testing.assert_allclose(c, Y.mean() - slope * X.mean(), rtol=1e-12)


def test_fit_without_a_constant_is_the_line_through_zero():
    beta, c = fit_affine(X[:, None], Y, intercept=False)
    np.testing.assert_allclose(beta, [(X * Y).sum() / (X * X).sum()], rtol=1e-12)
    assert c == 0.0


def test_a_bound_clips_the_coefficient_and_refits_the_constant():
    beta, c = fit_affine(X[:, None], Y, intercept=True, bound=0.05)
    np.testing.assert_array_equal(beta, [0.05])
    np.testing.assert_allclose(c, np.mean(Y - 0.05 * X), rtol=1e-12)


def test_an_input_that_never_varies_leaves_its_share_to_the_constant():
    beta, c = fit_affine(np.full((4, 1), 0.5), np.array([1.0, 2.0, 3.0, 2.0]), intercept=True)
    np.testing.assert_array_equal(beta, [0.0])
    assert c == 2.0


def _lorenz_by_hand(scenario, filt):
    """Run the teacher phase, recomputing LP8(drive of |x1|) and the fit's samples."""
    cfg = filt.cfg
    low, rows, targets = 0.0, [], []
    for t, z in enumerate(scenario.obs[:cfg.n_train]):
        filt.predict()
        xh = filt.xh.copy()
        filt.update(z)
        drive = min(abs(xh[0]) * cfg.drive_max / cfg.input_range[0], cfg.drive_max)
        low += (drive - low) / 8                       # k_dec 6 over 8 ticks: 2^-3 per step
        if t >= cfg.n_settle and not np.isnan(z).any():
            k = filt.teacher.K[:, 0]
            rows.append(low)
            targets.append([k[0], k[1], np.sign(xh[0]) * k[2]])
    return low, np.array(rows), np.array(targets)


def test_lorenz_fit_at_the_end_of_the_teacher_phase_recomputed_by_hand():
    # K3 is odd: sign(x1) beta LP8(|x1|) with no constant; K1, K2 beta LP8(|x1|) + c
    scenario = make("lorenz", 7, steps=150)
    filt = make_spikekal(scenario, "one-multiply")
    cfg = filt.cfg
    low, u, y = _lorenz_by_hand(scenario, filt)
    A = np.column_stack([u, np.ones_like(u)])
    for j in (0, 1):
        want = np.linalg.solve(A.T @ A, A.T @ y[:, j])
        np.testing.assert_allclose([filt.affine.beta[j, 0], filt.affine.c[j]], want, rtol=1e-9)
    np.testing.assert_allclose(filt.affine.beta[2, 0], (u @ y[:, 2]) / (u @ u), rtol=1e-9)
    assert filt.affine.c[2] == 0.0 and filt.neurons is None
    # after the teacher the network's part is the affine map of the low-passed drive
    filt.predict()
    xh = filt.xh.copy()
    filt.update(scenario.obs[cfg.n_train])
    drive = min(abs(xh[0]) * cfg.drive_max / cfg.input_range[0], cfg.drive_max)
    low += (drive - low) / 8
    parity = np.array([1.0, 1.0, np.sign(xh[0])])
    np.testing.assert_allclose(filt.network_share[:3], parity * filt.affine.beta[:, 0] * low,
                               rtol=1e-12)


def test_a_missed_last_teacher_step_still_fits():
    scenario = make("lorenz", 7, steps=150)
    filt = make_spikekal(scenario, "one-multiply")
    scenario.obs[filt.cfg.n_train - 1] = np.nan
    _, u, y = _lorenz_by_hand(scenario, filt)
    np.testing.assert_allclose(filt.affine.beta[2, 0], (u @ y[:, 2]) / (u @ u), rtol=1e-9)
