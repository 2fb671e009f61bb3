"""Prepared operands of the golden compute operations: views, constants and scratch buffers.

On Spike-Kal sizes a golden operation costs NumPy's per-call overhead, not arithmetic, so
everything an operation needs besides the changing data is built once per operand value
(a neuron range, a layer) and kept while the state arrays and the registers stay the
same (``Plans.current`` checks that on every operation). What makes a call cheap here:
contiguous operands (a multi-row slice of the state is strided and takes NumPy's slow
iterator path, so ``nfu.tick`` and ``nfu.elig`` work on contiguous copies), constants
as 0-d arrays (a Python int or NumPy scalar operand costs a conversion per call) and
preallocated outputs (``out=``). The arithmetic itself is in ``golden.py``.
"""
from __future__ import annotations

import numpy as np

from spikekal.isa.table import NEURON_FIELDS
from spikekal.nfu import latency
from spikekal.nfu.config import BIAS, DEC, CNT, MASK_BITS, SPK, TR, E, I, V, W
from spikekal.nfu.registers import STATUS_RANGE, index_of
REG = {name: index_of(name) for name in (
    "K_V", "K_I", "K_IV", "K_TR", "K_DEC", "K_E", "V_TH", "V_RESET", "V_REST",
    "A_TR", "A_DEC", "A_PLUS", "A_MINUS", "E_SHIFT", "LR_SHIFT", "W_MIN", "W_MAX",
    "RESET_MODE")}
SELECTORS_MAX = 4096  # cached mask -> 0/1 row selectors per layer, for nfu.prop
PLANS_MAX = 256       # cached plans per kind (random operands must not grow the cache)


def const(value: int) -> np.ndarray:
    """A 0-d int64 array: as cheap a ufunc operand as an array, unlike a Python or NumPy scalar."""
    return np.array(value, dtype=np.int64)


def decay_factors(shifts: list[int], n: int) -> tuple[np.ndarray, np.ndarray]:
    """(2^k - 1, k) per row for ``arith.leak_inplace``, each row repeated n times."""
    k = np.array(shifts, dtype=np.int64)[:, None].repeat(n, axis=1)
    return (1 << k) - 1, k


class TickPlan:
    """``nfu.tick`` of neurons base .. base+count-1 under the current registers.

    ``x`` is a contiguous copy of the processed neurons' fields (``source`` the state's
    view of them); rows V..DEC leak as one block, rows TR..CNT take the spike increments
    as one block (``step_amp`` is A_TR, A_DEC, 0 for bias and spk, 1 for cnt; ``tail_hi``
    their maxima, so the one ``minimum`` is exact for every row of the block).
    """

    def __init__(self, nfu, base: int, count: int):
        self.n = n = nfu.span_count(base, count, MASK_BITS)
        self.flag = STATUS_RANGE if n < count else 0
        self.cycles = latency.tick(nfu.lanes, n)
        if n == 0:
            return
        registers, lo, hi = nfu.state.registers, nfu.neuron_lo, nfu.neuron_hi
        self.source = nfu.state.neurons[:, base:base + n]
        self.x = x = np.empty((len(NEURON_FIELDS), n), dtype=np.int64)
        self.v, self.i, self.bias, self.spk = x[V], x[I], x[BIAS], x[SPK]
        self.decaying, self.tail = x[V:DEC + 1], x[TR:CNT + 1]
        self.sign = np.empty(self.decaying.shape, dtype=np.int64)
        self.factor, self.shift = decay_factors(
            [registers[REG[k]] for k in ("K_V", "K_I", "K_TR", "K_DEC")], n)
        self.drive = np.empty(n, dtype=np.int64)
        self.fired = np.empty(n, dtype=bool)
        self.step = np.empty(self.tail.shape, dtype=np.int64)
        self.step_amp = np.array([[registers[REG["A_TR"]]], [registers[REG["A_DEC"]]], [0], [0],
                                  [1]], dtype=np.int64).repeat(n, axis=1)
        self.tail_hi = np.array([[hi[f]] for f in range(TR, CNT + 1)],
                                dtype=np.int64).repeat(n, axis=1)
        self.pow2 = np.left_shift(1, np.arange(n, dtype=np.int64))
        self.kiv = registers[REG["K_IV"]]
        self.vrest = registers[REG["V_REST"]]
        self.kiv_c, self.half = const(self.kiv), const((1 << self.kiv) >> 1)
        self.vrest_c, self.vlo = const(self.vrest), const(lo[V])
        self.vth, self.vreset = const(registers[REG["V_TH"]]), const(registers[REG["V_RESET"]])
        # RESET_MODE 1 (subtraction): a spiking V' is reduced by V_TH - V_RESET, saturated
        self.subtract = registers[REG["RESET_MODE"]] == 1
        self.vhi = const(hi[V])
        self.vstep = const(registers[REG["V_TH"]] - registers[REG["V_RESET"]])
        self.reduced = np.empty(n, dtype=np.int64)


class LayerPlan:
    """``nfu.prop`` / ``nfu.elig`` / ``nfu.reward`` of one layer under the current registers.

    The clipped descriptor (``flag`` is the STATUS bit a use raises), views of the
    state it touches and buffers. ``weights`` are whole synapse rows (contiguous);
    ``e`` is the state's eligibility block, ``e_work`` the same block if contiguous,
    else a contiguous copy that ``nfu.elig`` writes back.
    """

    def __init__(self, nfu, layer: int):
        self.flag, pb, pre, qb, post, wb = nfu.layer_clip(layer)
        self.pre, self.post = pre, post
        self.pre_mask = (1 << pre) - 1
        self.elig_cycles = latency.elig(nfu.lanes, pre, post)
        if pre == 0 or post == 0:
            return
        st, registers = nfu.state, nfu.state.registers
        nm, syn = st.neurons, st.synapses
        # nfu.prop
        self.current = nm[I, qb:qb + post]
        self.weights = syn[W, wb:wb + pre]
        self.sums = np.empty(syn.shape[2], dtype=np.int64)
        self.sums_post = self.sums[:post]
        self.selectors: dict[int, np.ndarray] = {}
        self.ilo, self.ihi = const(nfu.neuron_lo[I]), const(nfu.neuron_hi[I])
        # nfu.elig
        self.e = syn[E, wb:wb + pre, :post]
        self.copy_e = not self.e.flags.c_contiguous
        self.e_work = np.empty((pre, post), dtype=np.int64) if self.copy_e else self.e
        self.sign = np.empty((pre, post), dtype=np.int64)
        k = registers[REG["K_E"]]
        self.e_factor, self.e_shift = const((1 << k) - 1), const(k)
        self.tr_pre, self.spk_pre = nm[TR, pb:pb + pre], nm[SPK, pb:pb + pre]
        self.tr_post, self.spk_post = nm[TR, qb:qb + post], nm[SPK, qb:qb + post]
        self.a_plus = const(registers[REG["A_PLUS"]])
        self.a_minus = const(registers[REG["A_MINUS"]])
        self.es = registers[REG["E_SHIFT"]]
        self.es_c, self.es_half = const(self.es), const((1 << self.es) >> 1)
        # the STDP update as one rank-2 product e += left @ right with left = [pot | -spk_pre]
        # (pre x 2) and right = [spk_post ; dep] (2 x post), all views of ``stdp`` =
        # [[pot, dep], [-spk_pre, spk_post]], so pot and dep round in one pair of calls
        self.stdp = np.empty((2, pre + post), dtype=np.int64)
        self.terms, self.pot, self.dep = self.stdp[0], self.stdp[0, :pre], self.stdp[0, pre:]
        self.neg_spk_pre, self.spk_post_copy = self.stdp[1, :pre], self.stdp[1, pre:]
        self.left, self.right = self.stdp[:, :pre].T, self.stdp[::-1, pre:]
        self.update = np.empty((pre, post), dtype=np.int64)
        self.elo, self.ehi = const(nfu.synapse_lo[E]), const(nfu.synapse_hi[E])
        # nfu.reward: column views per post neuron (1-D strided views are fast operands)
        self.w_columns = [syn[W, wb:wb + pre, j] for j in range(post)]
        self.e_columns = [syn[E, wb:wb + pre, j] for j in range(post)]
        self.reward = const(0)                  # R of the current call, written in place
        self.reward_step = np.empty(pre, dtype=np.int64)
        self.lr = registers[REG["LR_SHIFT"]]
        self.lr_c, self.lr_half = const(self.lr), const((1 << self.lr) >> 1)
        self.wmin, self.wmax = const(registers[REG["W_MIN"]]), const(registers[REG["W_MAX"]])
        self.reward_cycles = latency.reward(nfu.lanes, pre)


class Plans:
    """The plans of one NFU, dropped whenever its state arrays or registers change."""

    def __init__(self):
        self._neurons = self._synapses = self._cfg = None
        self.ticks: dict[tuple[int, int], TickPlan] = {}
        self.layers: dict[int, LayerPlan] = {}

    def current(self, state) -> Plans:
        """Self, emptied first if ``state`` holds other arrays or any register changed since.

        (A change of STATUS alone also empties it: flags change rarely, a whole-list
        compare is cheaper than a slice.)
        """
        if (state.registers != self._cfg or state.neurons is not self._neurons
                or state.synapses is not self._synapses):
            self._neurons, self._synapses = state.neurons, state.synapses
            self._cfg = list(state.registers)
            self.ticks.clear()
            self.layers.clear()
        return self

    def tick(self, nfu, base: int, count: int) -> TickPlan:
        """The plan of ``nfu.tick base, count`` (both already 32-bit)."""
        plan = self.current(nfu.state).ticks.get((base, count))
        if plan is None:
            if len(self.ticks) >= PLANS_MAX:
                self.ticks.clear()
            plan = self.ticks[(base, count)] = TickPlan(nfu, base, count)
        return plan

    def layer(self, nfu, layer: int) -> LayerPlan:
        """The plan of layer operand ``layer`` (32-bit; an invalid layer gets an empty plan)."""
        plan = self.current(nfu.state).layers.get(layer)
        if plan is None:
            if len(self.layers) >= PLANS_MAX:
                self.layers.clear()
            plan = self.layers[layer] = LayerPlan(nfu, layer)
        return plan

