"""Golden NFU operations against hand-worked vectors (docs/isa.md, "Semantics per instruction")."""
import numpy as np
import pytest

from spikekal.errors import UserError
from spikekal.isa.encoding import encode
from spikekal.isa.table import BY_NAME
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel
from spikekal.nfu.config import BIAS, CNT, DEC, E, I, SPK, TR, V, W
from spikekal.nfu.registers import STATUS_CFG, STATUS_LAYER, STATUS_RANGE, index_of

VMAX, VMIN = (1 << 23) - 1, -(1 << 23)


def status(nfu):
    return nfu.cfg_read(0)[0]


def put(nfu, neuron, **fields):
    idx = {"v": V, "i": I, "tr": TR, "dec": DEC, "bias": BIAS, "spk": SPK, "cnt": CNT}
    for name, value in fields.items():
        nfu.state.neurons[idx[name], neuron] = value


def neuron(nfu, n):
    return nfu.state.neurons[:, n].tolist()  # v, i, tr, dec, bias, spk, cnt


# ---- nfu.tick --------------------------------------------------------------------------
@pytest.fixture
def ticker():
    nfu = NFUModel()
    nfu.configure(K_V=2, K_I=1, K_IV=1, V_TH=100, V_RESET=-10, V_REST=5, A_TR=50, A_DEC=30,
                  K_TR=1, K_DEC=2)
    put(nfu, 1, v=45, i=21, bias=10, tr=9, dec=7, cnt=3)      # stays below threshold
    put(nfu, 2, v=150, i=21, bias=10, tr=9, dec=7, cnt=3)     # fires
    put(nfu, 3, v=-100, i=-7, bias=0)                         # negative values decay up
    put(nfu, 0, v=1000, bias=1000)                            # outside the range: untouched
    put(nfu, 4, v=1000, bias=1000)
    return nfu


def test_tick_hand_vector(ticker):
    before0, before4 = neuron(ticker, 0), neuron(ticker, 4)
    mask, cycles = ticker.tick(1, 3)
    assert mask == 0b010
    # I' = leak(21,1) = 10; V' = 5 + leak(40,2)=30 + rshr(20,1)=10 = 45
    assert neuron(ticker, 1) == [45, 10, 4, 5, 10, 0, 3]
    # V' = 5 + leak(145,2)=108 + 10 = 123 >= 100 -> V_RESET; tr = 4 + 50; dec = 5 + 30
    assert neuron(ticker, 2) == [-10, 10, 54, 35, 10, 1, 4]
    # I' = leak(-7,1) = -3; V' = 5 + leak(-105,2)=-78 + rshr(-3,1)=-1 = -74
    assert neuron(ticker, 3) == [-74, -3, 0, 0, 0, 0, 0]
    assert neuron(ticker, 0) == before0 and neuron(ticker, 4) == before4
    assert cycles == 6 + 3 and status(ticker) == 0


def test_tick_execute_matches_method(ticker):
    instr = BY_NAME["nfu.tick"]
    assert ticker.execute(instr, encode(instr, 10, 11, 12), 1, 3) == (0b010, 9)


def test_tick_saturates_both_bounds():
    nfu = NFUModel()                                   # K_V = 0: V' = V_REST + rshr(I + bias, 0)
    put(nfu, 0, i=VMAX, bias=VMAX)
    put(nfu, 1, i=VMIN, bias=VMIN)
    put(nfu, 2, tr=65535, dec=65535, cnt=65535, i=VMAX, bias=VMAX)
    nfu.configure(K_I=15, K_TR=15, K_DEC=15, A_TR=100, A_DEC=65535)
    mask, _ = nfu.tick(0, 3)
    assert mask == 0b101                          # V_TH resets to VMAX: only a saturated V fires
    assert nfu.state.neurons[V, 0] == 0           # V_RESET
    assert nfu.state.neurons[V, 1] == VMIN
    assert nfu.state.neurons[I, 1] == VMIN + (1 << 8)   # leak(-2^23, 15) = -2^23 + 2^8
    assert neuron(nfu, 2)[2:4] == [65535, 65535] and neuron(nfu, 2)[6] == 65535


def test_tick_reset_by_subtraction_hand_vector(ticker):
    """RESET_MODE 1: a spiking V' loses V_TH - V_RESET = 110 instead of becoming V_RESET."""
    ticker.configure(RESET_MODE=1)
    put(ticker, 3, v=132, i=0, bias=0)      # V' = 5 + leak(127,2)=95 + 0 = 100: at threshold
    mask, _ = ticker.tick(1, 3)
    assert mask == 0b110
    assert neuron(ticker, 1) == [45, 10, 4, 5, 10, 0, 3]          # below threshold: as mode 0
    # V' = 123 as in mode 0, minus 110; traces, count and flag exactly as mode 0
    assert neuron(ticker, 2) == [13, 10, 54, 35, 10, 1, 4]
    assert neuron(ticker, 3)[0] == -10                             # exactly V_TH -> V_RESET


def test_tick_reset_by_subtraction_saturates_above():
    """The subtraction saturates to the V range: V' is clamped first, then V' - (V_TH -
    V_RESET); the result is at least V_RESET, so only the upper bound can bind."""
    nfu = NFUModel()                                   # K_V = K_I = 0: V' = V_REST + bias
    nfu.configure(RESET_MODE=1, V_TH=0, V_RESET=VMAX - 5)
    put(nfu, 0, bias=10)                          # 10 - (0 - (VMAX - 5)) = VMAX + 5 -> VMAX
    put(nfu, 1, bias=0)                           # at threshold: V_RESET
    assert nfu.tick(0, 2)[0] == 0b11
    assert nfu.state.neurons[V, :2].tolist() == [VMAX, VMAX - 5]
    nfu.configure(V_REST=VMAX, V_TH=VMAX - 100, V_RESET=VMAX - 200)
    put(nfu, 2, bias=VMAX)                        # V_REST + bias = 2 VMAX, V' = VMAX
    assert nfu.tick(2, 1)[0] == 1
    assert nfu.state.neurons[V, 2] == VMAX - 100  # VMAX - 100, not sat(2 VMAX - 100)
    nfu.configure(RESET_MODE=0)
    assert nfu.tick(2, 1)[0] == 1
    assert nfu.state.neurons[V, 2] == VMAX - 200  # mode 0: V_RESET


def test_tick_threshold_at_minimum_fires_everything():
    nfu = NFUModel()
    nfu.configure(V_TH=VMIN)
    put(nfu, 0, v=VMIN, bias=VMIN)
    assert nfu.tick(0, 32)[0] == 0xFFFF_FFFF


def test_tick_decay_reaches_rest_exactly():
    nfu = NFUModel()
    nfu.configure(K_V=4, V_REST=-20)
    put(nfu, 0, v=-20 + 15)                       # 15 above rest: x -= x >> 4 would stall here
    put(nfu, 1, v=-20 - 15)
    for _ in range(15):
        nfu.tick(0, 2)
    assert nfu.state.neurons[V, :2].tolist() == [-20, -20]


@pytest.mark.parametrize("base, count, n, flagged", [
    (0, 0, 0, False), (0, 32, 32, False), (0, 33, 32, True), (60, 10, 4, True),
    (64, 1, 0, True), (64, 0, 0, False), (0xFFFF_FFFF, 5, 0, True),
])
def test_tick_range_rules(base, count, n, flagged):
    nfu = NFUModel()
    nfu.configure(V_TH=VMIN)                      # every processed neuron fires
    mask, cycles = nfu.tick(base, count)
    assert mask == (1 << n) - 1 and cycles == 6 + n
    assert bool(status(nfu) & STATUS_RANGE) == flagged
    assert int(nfu.state.neurons[SPK].sum()) == n


# ---- nfu.prop ----------------------------------------------------------------------------
@pytest.fixture
def layered():
    nfu = NFUModel()
    nfu.set_layer(0, pre_base=0, pre_count=3, post_base=10, post_count=4, w_base=2)
    nfu.state.synapses[W, 2:5, :4] = [[1, 2, 3, 4], [10, 20, 30, 40], [100, 200, 300, 400]]
    nfu.state.neurons[I, 10:14] = [5, -5, 0, 7]
    return nfu


@pytest.mark.parametrize("lanes, cycles", [(1, 11), (2, 7), (4, 5), (8, 5)])
def test_prop_hand_vector(layered, lanes, cycles):
    nfu = NFUModel(NFUConfig(lanes=lanes))
    nfu.state = layered.state.copy()
    assert nfu.prop(0, 0b101 | 1 << 5) == (None, cycles)   # bit 5 is beyond pre: ignored
    assert nfu.state.neurons[I, 10:14].tolist() == [106, 197, 303, 411]
    assert nfu.state.neurons[I, 14] == 0 and status(nfu) == 0


def test_prop_empty_mask(layered):
    before = layered.state.copy()
    assert layered.prop(0, 0) == (None, 3)
    assert layered.state == before


def test_prop_sums_exactly_then_saturates_once(layered):
    imax = (1 << 23) - 1
    layered.state.neurons[I, 10] = imax - 5
    layered.state.synapses[W, 2:4, 0] = [10, -10]  # sequential saturation would give imax-10
    layered.state.neurons[I, 11] = VMIN + 3
    layered.state.synapses[W, 2:5, 1] = -32768
    layered.prop(0, 0b111)
    assert layered.state.neurons[I, 10] == imax              # exact sum +100 saturates
    layered.state.neurons[I, 10] = imax - 5
    layered.prop(0, 0b011)
    assert layered.state.neurons[I, 10] == imax - 5
    assert layered.state.neurons[I, 11] == VMIN


def test_prop_full_mask_and_maximum_counts():
    nfu = NFUModel(NFUConfig(lanes=4, syn_cols=16))
    nfu.set_layer(1, 0, 32, 32, 16, 0)
    nfu.state.synapses[W, :32, :16] = np.arange(32 * 16).reshape(32, 16) - 200
    _, cycles = nfu.prop(1, 0xFFFF_FFFF)
    assert cycles == 3 + 32 * 4
    expected = (np.arange(32 * 16).reshape(32, 16) - 200).sum(axis=0)
    assert nfu.state.neurons[I, 32:48].tolist() == expected.tolist()


def test_prop_bad_layer_and_clipped_layer(layered):
    before = layered.state.copy()
    assert layered.prop(4, 0xFF) == (None, 3)
    assert status(layered) == STATUS_LAYER
    assert layered.state.neurons.tolist() == before.neurons.tolist()
    layered.cfg_write(0, 0xFF)
    layered.set_layer(0, 0, 3, 60, 8, 2)                     # post clipped to 64 - 60 = 4
    layered.state.synapses[W, 2, :8] = [2, 3, 4, 5, 6, 7, 8, 9]
    assert layered.prop(0, 1) == (None, 3 + 4)
    assert status(layered) == STATUS_RANGE
    assert layered.state.neurons[I, 60:64].tolist() == [2, 3, 4, 5]


# ---- nfu.elig ----------------------------------------------------------------------------
def _elig_fixture(lanes=1):
    nfu = NFUModel(NFUConfig(lanes=lanes))
    nfu.configure(K_E=1, A_PLUS=3, A_MINUS=2, E_SHIFT=1)
    nfu.set_layer(0, 0, 2, 2, 2, 0)
    nfu.state.neurons[SPK, :4] = [1, 0, 1, 0]
    nfu.state.neurons[TR, :4] = [10, 7, 4, 5]
    nfu.state.synapses[E, :2, :2] = [[10, -10], [3, 0]]
    return nfu


@pytest.mark.parametrize("lanes, cycles", [(1, 9), (2, 7), (4, 7), (8, 7)])
def test_elig_hand_vector(lanes, cycles):
    nfu = _elig_fixture(lanes)
    assert nfu.elig(0) == (None, cycles)
    # pot = rshr(3*[10, 7], 1) = [15, 11]; dep = rshr(2*[4, 5], 1) = [4, 5]
    assert nfu.state.synapses[E, :2, :2].tolist() == [[5 + 15 - 4, -5 - 5], [1 + 11, 0]]
    assert nfu.state.synapses[E, :2, 2].tolist() == [0, 0]


def test_elig_saturates_both_bounds():
    nfu = _elig_fixture()
    nfu.configure(A_PLUS=255, A_MINUS=255, E_SHIFT=0, K_E=15)
    nfu.state.neurons[TR, :4] = 65535
    nfu.state.synapses[E, :2, :2] = [[32767, -32768], [0, 0]]
    nfu.elig(0)
    # (0,0): +pot -dep = 0 -> leak(32767,15) = 32766; (0,1): post 1 silent: -dep -> min
    # (1,0): pre 1 silent: +pot -> max; (1,1): no spike on either side -> 0
    assert nfu.state.synapses[E, :2, :2].tolist() == [[32766, -32768], [32767, 0]]


def test_elig_without_spikes_only_decays():
    nfu = _elig_fixture()
    nfu.state.neurons[SPK] = 0
    nfu.elig(0)
    assert nfu.state.synapses[E, :2, :2].tolist() == [[5, -5], [1, 0]]


# ---- nfu.reward ---------------------------------------------------------------------------
@pytest.fixture
def rewarded(layered):
    layered.configure(LR_SHIFT=2)
    layered.state.synapses[E, 2:5, 1] = [5, -6, 1]
    layered.state.synapses[W, 2:5, 1] = [100, 100, 32767]
    return layered


@pytest.mark.parametrize("lanes, cycles", [(1, 8), (2, 7), (4, 6), (8, 6)])
def test_reward_hand_vector(rewarded, lanes, cycles):
    nfu = NFUModel(NFUConfig(lanes=lanes))
    nfu.state = rewarded.state.copy()
    w_before = nfu.state.synapses[W].copy()
    assert nfu.reward(0 | 1 << 8, 3) == (None, cycles)
    # rshr(3*[5, -6, 1], 2) = [4, -4, 1]; the last saturates at W_MAX
    assert nfu.state.synapses[W, 2:5, 1].tolist() == [104, 96, 32767]
    w_before[2:5, 1] = [104, 96, 32767]
    assert (nfu.state.synapses[W] == w_before).all()


def test_reward_bounds_and_reward_saturation(rewarded):
    rewarded.configure(W_MIN=0, W_MAX=100)
    rewarded.reward(1 << 8, 3)
    assert rewarded.state.synapses[W, 2:5, 1].tolist() == [100, 96, 100]
    rewarded.configure(W_MIN=-32768, W_MAX=32767, LR_SHIFT=0)
    rewarded.state.synapses[W, 2:5, 1] = 0
    rewarded.reward(1 << 8, 0x7FFF_FFFF)                    # R saturates to 32767
    assert rewarded.state.synapses[W, 2:5, 1].tolist() == [32767, -32768, 32767]
    rewarded.state.synapses[W, 2:5, 1] = 0
    rewarded.reward(1 << 8, 0x8000_0000)                    # R saturates to -32768
    assert rewarded.state.synapses[W, 2:5, 1].tolist() == [-32768, 32767, -32768]
    rewarded.configure(W_MIN=50, W_MAX=10)                  # lo > hi: the result is W_MAX
    rewarded.reward(1 << 8, 0)
    assert rewarded.state.synapses[W, 2:5, 1].tolist() == [10, 10, 10]


def test_reward_out_of_range_post_and_layer(rewarded):
    before = rewarded.state.copy()
    assert rewarded.reward(4 << 8, 100) == (None, 5)        # post count is 4
    assert status(rewarded) == STATUS_RANGE
    rewarded.cfg_write(0, 0xFF)
    assert rewarded.reward(7 | 1 << 8, 100) == (None, 5)
    assert status(rewarded) == STATUS_LAYER
    assert rewarded.state.synapses.tolist() == before.synapses.tolist()


# ---- inject, clear, fields, config -------------------------------------------------------
@pytest.mark.parametrize("shift, value, stored", [
    (4, 40, 3), (4, -40, -2), (4, 0xFFFF_FFFF, 0), (0, 0x7FFF_FFFF, VMAX),
    (0, 0x8000_0000, VMIN), (31, 0x4000_0000, 1), (2, 22, 6),
])
def test_inject(shift, value, stored):
    nfu = NFUModel()
    nfu.configure(IN_SHIFT=shift)
    assert nfu.inject(5, value) == (None, 1)
    assert nfu.state.neurons[BIAS, 5] == stored and status(nfu) == 0


def test_inject_drives_every_tick_and_beyond_memory_flags():
    nfu = NFUModel()
    nfu.configure(K_V=1, V_TH=1000)
    nfu.inject(0, 100)
    nfu.tick(0, 1)
    nfu.tick(0, 1)
    assert nfu.state.neurons[V, 0] == 150                   # 100, then leak(100,1) + 100
    before = nfu.state.copy()
    nfu.inject(64, 5)
    assert status(nfu) == STATUS_RANGE and nfu.state.neurons.tolist() == before.neurons.tolist()


def test_clear():
    nfu = NFUModel()
    nfu.configure(V_REST=7)
    nfu.state.neurons[:, 58:64] = 99
    assert nfu.clear(59, 3) == (None, 2 + 3)
    assert neuron(nfu, 60) == [7, 0, 0, 0, 99, 0, 0]
    assert neuron(nfu, 58)[0] == 99 and neuron(nfu, 62)[0] == 99
    assert nfu.clear(60, 10) == (None, 2 + 4)
    assert status(nfu) == STATUS_RANGE and neuron(nfu, 63) == [7, 0, 0, 0, 99, 0, 0]


def test_neuron_field_access_saturates_and_views_32_bits():
    nfu = NFUModel()
    set_v, get_v = BY_NAME["nfu.set.v"], BY_NAME["nfu.get.v"]
    assert nfu.execute(set_v, encode(set_v, 0, 1, 2), 3, 0xFFFF_FFFF) == (None, 1)
    assert nfu.execute(get_v, encode(get_v, 5, 1), 3, 0) == (0xFFFF_FFFF, 3)
    nfu.execute(set_v, 0, 3, 0x7FFF_FFFF)
    assert nfu.get_neuron(V, 3) == (VMAX, 3)
    nfu.set_neuron(TR, 3, 0xFFFF_FFFF)                      # unsigned field: 2^32 - 1 -> 65535
    nfu.set_neuron(SPK, 3, 5)
    nfu.set_neuron(CNT, 3, 77)
    assert neuron(nfu, 3)[2] == 65535 and neuron(nfu, 3)[5:] == [1, 77]
    assert status(nfu) == 0
    assert nfu.get_neuron(V, 64) == (0, 3) and status(nfu) == STATUS_RANGE


def test_synapse_field_access():
    nfu = NFUModel()
    set_w, get_e = BY_NAME["nfu.set.w"], BY_NAME["nfu.get.e"]
    nfu.execute(set_w, 0, 3 * 8 + 5, 40000)                 # row 3, column 5 of 64 x 8
    assert nfu.state.synapses[W, 3, 5] == 32767
    nfu.set_synapse(E, 511, -40000)
    assert nfu.state.synapses[E, 63, 7] == -32768
    assert nfu.execute(get_e, 0, 511, 0) == (0xFFFF_8000, 3)
    assert status(nfu) == 0
    before = nfu.state.copy()
    nfu.set_synapse(W, 512, 1)
    assert nfu.get_synapse(W, 512) == (0, 3)
    assert status(nfu) == STATUS_RANGE and nfu.state.synapses.tolist() == before.synapses.tolist()


def test_config_registers():
    nfu = NFUModel()
    cfgr, cfgw = BY_NAME["nfu.cfgr"], BY_NAME["nfu.cfgw"]
    v_th = index_of("V_TH")
    assert nfu.execute(cfgw, encode(cfgw, 0, 5, imm=v_th), 100, 0) == (None, 1)
    assert nfu.execute(cfgr, encode(cfgr, 6, imm=v_th), 0, 0) == (100, 2)
    assert status(nfu) == 0
    nfu.cfg_write(index_of("V_REST"), 0xFFFF_FFFF)
    assert nfu.cfg_read(index_of("V_REST")) == (0xFFFF_FFFF, 2) and status(nfu) == 0
    nfu.cfg_write(index_of("K_V"), 20)
    assert nfu.cfg_read(index_of("K_V"))[0] == 15 and status(nfu) == STATUS_CFG
    nfu.cfg_write(0, STATUS_CFG)
    nfu.cfg_write(index_of("K_V"), 0xFFFF_FFFF)             # unsigned register: clamps to 15
    assert nfu.cfg_read(index_of("K_V"))[0] == 15 and status(nfu) == STATUS_CFG
    nfu.cfg_write(v_th, 0x7FFF_FFFF)
    assert nfu.cfg_read(v_th)[0] == VMAX


def test_config_status_and_bad_indices():
    nfu = NFUModel()
    nfu.tick(64, 1)
    nfu.cfg_read(5)
    assert status(nfu) == STATUS_RANGE | STATUS_CFG
    nfu.cfg_write(0, STATUS_RANGE)                          # write one to clear
    assert status(nfu) == STATUS_CFG
    nfu.cfg_write(0, 0xFFFF_FFFF)
    assert status(nfu) == 0
    cfgr = BY_NAME["nfu.cfgr"]
    assert nfu.execute(cfgr, encode(cfgr, 1, imm=-1), 0, 0) == (0, 2)
    assert status(nfu) == STATUS_CFG
    nfu.cfg_write(0, 0xFF)
    for index in (index_of("NEURONS"), 37, 64, 2047):       # read-only, reserved, layer 4, far
        nfu.cfg_write(index, 9)
        assert status(nfu) == STATUS_CFG
        nfu.cfg_write(0, 0xFF)
    assert nfu.cfg_read(index_of("NEURONS")) == (64, 2)
    assert nfu.cfg_read(index_of("LAYERS")) == (4, 2)
    assert nfu.cfg_read(37) == (0, 2)


def test_reset_values():
    nfu = NFUModel(NFUConfig(w_bits=10))
    assert nfu.cfg_read(index_of("V_TH"))[0] == VMAX
    assert nfu.cfg_read(index_of("W_MIN"))[0] == (-512) & 0xFFFF_FFFF
    assert nfu.cfg_read(index_of("W_MAX"))[0] == 511
    assert not nfu.state.neurons.any() and not nfu.state.synapses.any()


def test_fixed_register_reads_its_value_and_refuses_another():
    """A register fixed at elaboration: reset to its value, a cfgw of the same value is a
    plain write, of any other a clamped one (STATUS.CFG, the value stays); the host's
    ``configure`` refuses another value outright."""
    nfu = NFUModel(NFUConfig(fixed=(("K_V", 3), ("V_REST", -5))))
    k_v, v_rest = index_of("K_V"), index_of("V_REST")
    assert nfu.cfg_read(k_v) == (3, 2) and nfu.cfg_read(v_rest)[0] == (-5) & 0xFFFF_FFFF
    nfu.cfg_write(k_v, 3)
    nfu.cfg_write(v_rest, -5 & 0xFFFF_FFFF)
    assert status(nfu) == 0
    nfu.cfg_write(k_v, 4)
    assert nfu.cfg_read(k_v)[0] == 3 and status(nfu) == STATUS_CFG
    nfu.configure(K_V=3, V_REST=-5)
    with pytest.raises(UserError, match="K_V is fixed at 3"):
        nfu.configure(K_V=2)
    assert nfu.cfg_read(k_v)[0] == 3


def test_fixed_shifts_compute_as_written_ones():
    """The same tick on a unit with its shifts fixed and on one that had them written."""
    shifts = {"K_V": 2, "K_I": 1, "K_IV": 1, "K_TR": 2, "K_DEC": 3}
    fixed = NFUModel(NFUConfig(fixed=tuple(shifts.items())))
    written = NFUModel()
    written.configure(**shifts)
    for nfu in (fixed, written):
        nfu.configure(V_TH=40, A_TR=9, A_DEC=5)
        for n, (v, i, bias) in enumerate([(30, 20, 7), (-9, -3, 1), (39, 1, 0)]):
            nfu.set_neuron(V, n, v)
            nfu.set_neuron(I, n, i)
            nfu.set_neuron(BIAS, n, bias)
    for _ in range(4):
        assert fixed.tick(0, 3) == written.tick(0, 3)
    assert np.array_equal(fixed.state.neurons, written.state.neurons)
