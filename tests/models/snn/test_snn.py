"""The spiking blocks of Spike-Kal against hand-worked values: integrate-and-fire with
reset by subtraction, current-based synapses, the eligibility of one synapse under a
known spike pattern, the reward rule, the decoder and the input coder."""
import numpy as np
import pytest

from spikekal.models.config import NetworkConfig
from spikekal.models.snn.decoder import Decoder, readout_slope
from spikekal.models.snn.inputs import InputCoder
from spikekal.models.snn.lif import Population
from spikekal.models.snn.network import GainNetwork, connectivity
from spikekal.models.snn.plasticity import Eligibility, reward_update


def _population(size, k_mem=15, k_cur=1, k_trace=2, k_dec=2):
    return Population(size, k_mem, k_cur, k_trace, k_dec, v_th=1.0, v_sat=8.0)


def test_integrate_and_fire_resets_by_subtraction_hand_worked():
    # leak 2^-15 per tick (k_mem = 15), below the rounding here: drive 0.3 per tick
    # v: 0.3, 0.6, 0.9, 1.2 -> spike, 0.2; 0.5; 0.8; 1.1 -> spike, 0.1
    pop = _population(1)
    pop.bias[0] = 0.3
    seen = []
    for _ in range(8):
        s = pop.tick()
        seen.append((round(float(pop.v[0]), 3), int(s[0])))
    assert seen == [(0.3, 0), (0.6, 0), (0.9, 0), (0.2, 1), (0.5, 0), (0.8, 0), (0.1, 1), (0.4, 0)]


@pytest.mark.parametrize("drive", [0.1, 0.3, 0.5, 0.625, 0.875])
def test_rate_is_linear_in_the_drive(drive):
    # reset by subtraction carries the charge: over N ticks the count is N * drive to within one
    pop = _population(1)
    pop.bias[0] = drive
    count = sum(int(pop.tick()[0]) for _ in range(256))
    assert abs(count - 256 * drive) <= 1


def test_an_input_spike_delivers_one_weight_of_charge_from_the_next_tick():
    # k_cur = 1: the current halves before it is added, so a weight w arrives as
    # w/2, w/4, w/8, ... in the ticks after the spike: w in all
    pop = _population(2)
    pop.bias[0] = 1.0                                  # the input spikes at every tick
    pop.tick()
    assert pop.spikes[0] == 1 and pop.v[1] == 0.0
    pop.bias[0] = 0.0
    pop.propagate(np.array([[0.5]]), slice(0, 1), slice(1, 2))
    assert pop.i[1] == 0.5
    membrane = []
    for _ in range(4):
        pop.tick()
        membrane.append(float(pop.v[1]))
    np.testing.assert_allclose(membrane, [0.25, 0.375, 0.4375, 0.46875], rtol=1e-4)


def test_membrane_and_current_saturate():
    pop = Population(2, 15, 15, 2, 2, v_th=100.0, v_sat=2.0)
    pop.bias[:] = [5.0, -5.0]
    pop.tick()
    np.testing.assert_array_equal(pop.v, [2.0, -2.0])


def test_eligibility_of_one_synapse_under_a_known_spike_pattern():
    # k_trace = 1 (trace halves per tick, +1 per spike), k_elig = 1 (e halves per tick),
    # A+ = 1, A- = 1/2. Ticks: 1 pre spikes; 2 post spikes; 3 pre spikes; 4 nothing.
    # traces after each tick: pre 1, 0.5, 1.25, 0.625; post 0, 1, 0.5, 0.25
    # e: t1 0 - 0.5*1*tr_post(0) = 0; t2 0/2 + 1*1*tr_pre(0.5) = 0.5;
    #    t3 0.25 - 0.5*1*tr_post(0.5) = 0; t4 0
    elig = Eligibility(1, 1, k_elig=1, a_plus=1.0, a_minus=0.5)
    tr_pre, tr_post, seen = 0.0, 0.0, []
    for s_pre, s_post in ((1, 0), (0, 1), (1, 0), (0, 0)):
        tr_pre, tr_post = tr_pre / 2 + s_pre, tr_post / 2 + s_post
        elig.advance(np.array([s_pre]), np.array([tr_pre]), np.array([s_post]), np.array([tr_post]))
        seen.append(float(elig.e[0, 0]))
    assert seen == [0.0, 0.5, 0.0, 0.0]
    # a post spike right after pre activity potentiates, a pre spike after post activity depresses
    elig = Eligibility(1, 1, k_elig=4, a_plus=1.0, a_minus=1.0)
    elig.advance(np.array([0]), np.array([0.5]), np.array([1]), np.array([1.0]))
    assert elig.e[0, 0] == 0.5
    elig = Eligibility(1, 1, k_elig=4, a_plus=1.0, a_minus=1.0)
    elig.advance(np.array([1]), np.array([1.0]), np.array([0]), np.array([0.5]))
    assert elig.e[0, 0] == -0.5


def test_reward_update_hand_worked_clipped_and_masked():
    w = np.array([[0.0, 0.2], [0.0, 0.0]])
    e = np.array([[1.0, 1.0], [-2.0, 0.5]])
    plastic = np.array([[1.0, 1.0], [1.0, 0.0]])
    reward_update(w, e, np.array([0.5, 1.0]), k_lr=2, w_min=-0.25, w_max=0.25, plastic=plastic)
    # w += 1/4 * R_j * e_ji: row 0 +0.125 each (0.325 clipped to 0.25); row 1 -0.5 -> -0.25,
    # and its second synapse is not plastic
    np.testing.assert_allclose(w, [[0.125, 0.25], [-0.25, 0.0]])


def test_readout_slope_and_decoder_with_parity():
    slope = readout_slope(np.array([0.13, 0.08, 0.5, 0.0]), np.array([0, 1, 0, 0], bool))
    np.testing.assert_array_equal(slope, [0.25, 0.25, 0.5, 0.0])
    dec = Decoder(2, k_dec=2, odd=np.array([False, True]))
    dec.a[:] = [0.5, 0.25]
    dec.c[:] = [0.1, 0.0]
    d = np.array([2.0, 4.0])                           # rates 0.5 and 1 spike per tick
    np.testing.assert_allclose(dec.gain(d, np.array([1.0, -1.0])), [0.35, -0.25])
    before = dec.gain(d, np.ones(2))[0]
    dec.set_slope(np.array([0.6, 0.1]), d)             # a = (1, 0.25): K of the even element kept
    assert dec.a.tolist() == [1.0, 0.25]
    assert dec.gain(d, np.ones(2))[0] == pytest.approx(before) and dec.c[1] == 0.0


def _lorenz_like_config(**changes):
    fields = dict(n_state=3, n_obs=1, gain_elements=(0, 1, 2), odd_elements=(2,), parity_state=0,
                  adapted_elements=(0, 1), state_inputs=(0,), input_range=(20.0,))
    fields.update(changes)
    return NetworkConfig(**fields)


def test_coder_drives_by_magnitude_and_the_parity_follows_the_sign():
    coder = InputCoder(_lorenz_like_config())
    assert coder.size == 1
    np.testing.assert_allclose(coder.drives(np.array([-10.0, 0, 0])), [0.4375])  # 10/20 * 0.875
    np.testing.assert_allclose(coder.drives(np.array([30.0, 0, 0])), [0.875])    # saturated
    np.testing.assert_array_equal(coder.parities(np.array([-3.0, 1, 1])), [1, 1, -1])
    np.testing.assert_array_equal(coder.parities(np.array([0.0, 1, 1])), [1, 1, 1])


def test_the_odd_output_has_no_synapse_from_the_bias_neuron():
    cfg = _lorenz_like_config()
    np.testing.assert_array_equal(connectivity(cfg), [[True, True], [True, True], [True, False]])
    net = GainNetwork(cfg)          # and that synapse never becomes plastic
    assert net.weights[2, 1] == 0.0 and net.plastic[2, 1] == 0.0 and net.weights[0, 1] == 1.0


def test_network_gain_is_odd_in_the_parity_state():
    gains = []
    for sign in (1.0, -1.0):
        net = GainNetwork(_lorenz_like_config())
        net.decoder.a[:] = [0.25, 0.25, 0.25]
        for _ in range(10):
            k = net.run(np.array([8.0 * sign, sign, 1.0]), learn=False)
        gains.append(k)
    np.testing.assert_allclose(gains[1], gains[0] * np.array([1, 1, -1]))
    assert gains[0][2] > 0
