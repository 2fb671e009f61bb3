"""The evidence inputs of Spike-Kal's network (issue 21; ``NetworkConfig.evidence_inputs``,
off by default): the CPU-side coding of the normalised innovation and its lag product,
the connectivity by observation channel, the one-multiply rival reading the same inputs,
and the adaptation's evidence coefficients."""
import numpy as np
import pytest

from spikekal.errors import UserError
from spikekal.models.config import config_for
from spikekal.models.filters.spikekal import make_spikekal
from spikekal.models.scenarios import make
from spikekal.models.snn.inputs import EvidenceCoder
from spikekal.models.snn.network import GainNetwork, connectivity


def _run(filt, scenario):
    for z in scenario.obs:
        filt.predict()
        filt.update(z)


def test_evidence_is_off_by_default_and_the_network_keeps_its_five_neurons():
    for name in ("linear", "lorenz", "uav"):
        cfg = config_for(make(name, 0, steps=20))
        assert cfg.evidence_inputs == () and cfg.n_evidence == 0 and cfg.neurons == 5


def test_evidence_adds_three_inputs_per_channel_reaching_only_that_channels_outputs():
    cfg = config_for(make("linear", 0, steps=20), evidence_inputs=("nu", "lag"))
    assert cfg.n_evidence == 6 and cfg.neurons == 5 + 6
    mask = connectivity(cfg)
    elements = np.array(cfg.gain_elements)
    # columns: X channel (nu, lag+, lag-), Y channel (nu, lag+, lag-), then the bias
    assert mask[:, :3].tolist() == [[e % 2 == 0] * 3 for e in elements]
    assert mask[:, 3:6].tolist() == [[e % 2 == 1] * 3 for e in elements]
    assert mask[:, 6].all()
    net = GainNetwork(cfg)
    assert np.all(net.weights[:, net.ev] == 0.0)          # w_evidence: they start silent


def test_bad_evidence_kinds_are_refused():
    with pytest.raises(UserError, match="evidence_inputs must be distinct kinds"):
        config_for(make("linear", 0, steps=20), evidence_inputs=("nu", "nu"))
    with pytest.raises(UserError, match="evidence_inputs must be distinct kinds"):
        config_for(make("linear", 0, steps=20), evidence_inputs=("rho",))


def test_evidence_coder_normalises_by_a_power_of_two_and_splits_the_lag_product():
    cfg = config_for(make("lorenz", 0, steps=20), evidence_inputs=("nu", "lag"))
    coder = EvidenceCoder(cfg)
    first = coder.observe(np.array([2.0]))    # v = nu^2 = 4: nu^2 / v = 1, range 4
    assert first.tolist() == [0.25 * 0.875, 0.0, 0.0]   # no lag product on the first step
    second = coder.observe(np.array([-2.0]))  # lag = -4 / 4 = -1, range 2
    assert second.tolist() == [0.25 * 0.875, 0.0, 0.5 * 0.875]
    coder.skip()
    assert coder.observe(np.array([2.0]))[1:].tolist() == [0.0, 0.0]   # none across a gap
    rng = np.random.default_rng(0)
    drives = np.array([coder.observe(rng.normal(size=1) * 3.0) for _ in range(4000)])
    # white innovations: E[nu^2 / v] is about 1 (the reciprocal rounded to a power of
    # two: within a factor 1.5), the lag pair symmetric
    assert 0.6 < drives[:, 0].mean() / (0.875 / 4) < 1.5
    assert abs(drives[:, 1].mean() - drives[:, 2].mean()) < 0.02


@pytest.mark.parametrize("ablation", ["full", "one-multiply", "teacher-only"])
def test_evidence_rows_run_and_the_one_multiply_reads_the_same_inputs(ablation):
    scenario = make("linear", 3, steps=400)
    filt = make_spikekal(scenario, ablation=ablation, evidence_inputs=("nu", "lag"))
    _run(filt, scenario)
    assert np.all(np.isfinite(filt.x))
    if ablation == "one-multiply":
        assert filt.affine.low.shape == (6,)        # the six evidence drives, low-passed
    if ablation != "teacher-only":                  # the adaptation has evidence coefficients
        assert len(filt.adapter.owner) > filt.adapter.constants


def test_without_evidence_adaptation_the_evidence_weights_stay_where_the_teacher_left_them():
    scenario = make("linear", 3, steps=400)
    filt = make_spikekal(scenario, evidence_inputs=("lag",), pem_evidence=False,
                         evidence_plastic=False)
    plain = make_spikekal(scenario)
    _run(filt, scenario)
    _run(plain, scenario)
    # silent evidence synapses that never move: the filter is the one without them
    assert np.all(filt.net.weights[:, filt.net.ev] == 0.0)
    np.testing.assert_array_equal(filt.x, plain.x)


@pytest.mark.parametrize("ablation", ["full", "one-multiply"])
def test_lag_prior_sets_the_lag_pairs_coefficients_from_the_teachers_last_gain(ablation):
    scenario = make("uav", 2, steps=120)
    filt = make_spikekal(scenario, ablation=ablation, evidence_inputs=("lag",),
                         lag_prior=2.0, pem_evidence=False)
    _run(filt, scenario)
    size = np.abs(np.asarray(filt.teacher.K).reshape(-1)[filt.elements])
    channel = filt.elements % scenario.m
    rows = np.arange(len(filt.elements))
    if ablation == "full":
        w, a = filt.net.weights[:, filt.net.ev], filt.net.decoder.a
        expected = np.clip(2.0 * size / a, filt.cfg.w_min, filt.cfg.w_max)
    else:
        w, expected = filt.affine.beta[:, filt.affine.ev], 2.0 * size
    np.testing.assert_allclose(w[rows, 2 * channel], expected)      # lag+ raises the gain
    np.testing.assert_allclose(w[rows, 2 * channel + 1], -expected)  # lag- lowers it
    assert np.all(w[rows, 2 * (1 - channel)] == 0.0)                 # the other channel's pair
