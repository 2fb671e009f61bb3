"""Golden semantics of the Xnfu instructions: what each does to the NFU state, bit for bit.

Pure integer NumPy (int64 arrays whose values always lie inside the field widths
of ``NFUConfig``), no float. The ISS executes NFU instructions through
``NFU.execute``; the fixed-point Spike-Kal model calls the per-operation methods
(``tick``, ``prop``, ...) directly. Every method returns ``(rd value as uint32 or
None, latency in cycles)``. Results never depend on LANES; only latency does.
docs/isa.md states the same rules in prose. The views, constants and buffers an
operation needs besides the changing data come from ``plans.py`` (built once per
operand value, for speed: docs/isa.md, "Cost of the golden model").
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spikekal.errors import UserError
from spikekal.isa.encoding import imm_i
from spikekal.isa.table import (NEURON_FIELDS, NEURON_SCHEMA, NFU as NFU_ROWS, SYNAPSE_FIELDS,
                                Instr)
from spikekal.nfu import latency
from spikekal.machine.words import WORD_MASK, signed32
from spikekal.nfu.arith import clamp, leak_inplace, rshr
from spikekal.nfu.config import (BIAS, MASK_BITS, NFUConfig,
                                 V)
from spikekal.nfu.plans import SELECTORS_MAX, Plans
from spikekal.nfu.registers import (LAYER_BASE, LAYER_STRIDE, STATUS_BITS, STATUS_CFG,
                                    STATUS_LAYER, STATUS_RANGE, index_of, register_map)

SIGNED_NEURON = tuple(f.signed for f in NEURON_SCHEMA)

R = {name: index_of(name) for name in (
    "STATUS", "IN_SHIFT", "V_REST")}
STATUS = R["STATUS"]


@dataclass
class NFUState:
    """Architectural state: neuron memory (field, neuron), synapse memory (field, row, col), config.

    ``neurons[f]`` follows ``table.NEURON_FIELDS`` (v, i, tr, dec, bias, spk, cnt);
    ``synapses[f]`` follows ``SYNAPSE_FIELDS`` (w, e); synapse index = row * syn_cols + col.
    ``registers[index]`` holds configuration register ``index`` (unmapped indices stay 0).
    """

    neurons: np.ndarray
    synapses: np.ndarray
    registers: list[int]

    def copy(self) -> NFUState:
        return NFUState(self.neurons.copy(), self.synapses.copy(), list(self.registers))

    def __eq__(self, other) -> bool:
        return (isinstance(other, NFUState) and self.registers == other.registers
                and np.array_equal(self.neurons, other.neurons)
                and np.array_equal(self.synapses, other.synapses))


class NFUModel:
    """One neuromorphic functional unit with its state, executing Xnfu operations."""

    def __init__(self, config: NFUConfig | None = None):
        self.config = config = config or NFUConfig()
        self.registers = register_map(config)
        self.lanes = config.lanes
        n_ranges = config.neuron_field_ranges()
        s_ranges = config.synapse_field_ranges()
        self.neuron_lo = [lo for lo, _ in n_ranges]
        self.neuron_hi = [hi for _, hi in n_ranges]
        self.synapse_lo = [lo for lo, _ in s_ranges]
        self.synapse_hi = [hi for _, hi in s_ranges]
        self.reward_lo, self.reward_hi = config.signed_range(config.reward_bits)
        self._col_bits = config.syn_cols.bit_length() - 1
        self.state = self.reset_state()
        self._plans = Plans()
        self._handlers = self._build_handlers()

    # ---- state -----------------------------------------------------------------
    def reset_state(self) -> NFUState:
        """The state after reset: memories 0 (V = V_REST = 0), registers at their reset values."""
        c = self.config
        registers = [0] * (LAYER_BASE + LAYER_STRIDE * c.layers)
        for index, reg in self.registers.items():
            registers[index] = reg.reset
        return NFUState(np.zeros((len(NEURON_FIELDS), c.neurons), dtype=np.int64),
                        np.zeros((len(SYNAPSE_FIELDS), c.syn_rows, c.syn_cols), dtype=np.int64),
                        registers)

    def configure(self, **values: int) -> None:
        """Write configuration registers by name (``V_TH=...``, ``L0_PRE_COUNT=...``).

        A register fixed at elaboration (``NFUConfig.fixed``) refuses another value: here,
        where the host sets up a unit, that is an error naming the register; an
        ``nfu.cfgw`` of it is a clamped write (STATUS.CFG), as docs/isa.md says."""
        for name, value in values.items():
            fixed = self.config.fixed_value(name)
            if fixed is not None and fixed != (signed32(value) if fixed < 0 else value):
                raise UserError(f"NFU register {name} is fixed at {fixed} in this unit's "
                                f"configuration; {value} cannot be written")
            self.cfg_write(index_of(name), value)

    def set_layer(self, layer: int, pre_base: int, pre_count: int, post_base: int,
                  post_count: int, w_base: int) -> None:
        """Write all five fields of a layer descriptor."""
        base = LAYER_BASE + LAYER_STRIDE * layer
        for k, value in enumerate((pre_base, pre_count, post_base, post_count, w_base)):
            self.cfg_write(base + k, value)

    def _flag(self, bit: int) -> None:
        self.state.registers[STATUS] |= bit

    # ---- range rules -----------------------------------------------------------
    def span_count(self, base: int, count: int, limit: int) -> int:
        """How many of neurons base .. base+count-1 are processed: clipped to memory and
        ``limit``."""
        avail = self.config.neurons - base
        return min(count, limit, avail) if avail > 0 else 0

    def _span(self, base: int, count: int, limit: int) -> int:
        """``span_count``, raising STATUS.RANGE if it clipped anything."""
        n = self.span_count(base, count, limit)
        if n < count:
            self._flag(STATUS_RANGE)
        return n

    def layer_clip(self, layer: int) -> tuple[int, int, int, int, int, int]:
        """(STATUS bit its use raises or 0, pre_base, pre, post_base, post, w_base) of a layer.

        Counts are clipped to the mask width, memories and columns; an invalid layer has 0 counts.
        """
        c = self.config
        if layer >= c.layers:
            return STATUS_LAYER, 0, 0, 0, 0, 0
        d = LAYER_BASE + LAYER_STRIDE * layer
        pb, pc, qb, qc, wb = self.state.registers[d:d + 5]
        pre = min(pc, MASK_BITS, max(0, c.neurons - pb), max(0, c.syn_rows - wb))
        post = min(qc, c.syn_cols, max(0, c.neurons - qb))
        return (STATUS_RANGE if pre < pc or post < qc else 0), pb, pre, qb, post, wb

    def latency_of(self, instr: Instr, rs1_value: int, rs2_value: int) -> int:
        """The cycles ``execute`` will report for these operands in the current state, without
        executing (for latency checks of an implementation before it runs the operation)."""
        op, lanes = instr.extra["op"], self.lanes
        rs1, rs2 = rs1_value & WORD_MASK, rs2_value & WORD_MASK
        if op == "tick":
            return latency.tick(lanes, self.span_count(rs1, rs2, MASK_BITS))
        if op == "clear":
            return latency.clear(lanes, self.span_count(rs1, rs2, self.config.neurons))
        if op == "reward":
            _, _, pre, _, post, _ = self.layer_clip(rs1 & 0xFF)
            return latency.reward(lanes, pre if rs1 >> 8 < post else 0)
        if op in ("prop", "elig"):
            _, _, pre, _, post, _ = self.layer_clip(rs1)
            if op == "elig":
                return latency.elig(lanes, pre, post)
            return latency.prop(lanes, post, (rs2 & ((1 << pre) - 1)).bit_count())
        return latency.SINGLE[op]

    # ---- compute operations ----------------------------------------------------
    def tick(self, base: int, count: int):
        """Advance neurons base .. base+count-1 (at most 32) one tick; rd = spike mask (bit k:
        base+k).

        Per neuron: I' = leak(I, K_I); V' = sat(V_REST + leak(V - V_REST, K_V)
        + rshr(I' + bias, K_IV)); spike = V' >= V_TH, then V' = V_RESET (RESET_MODE 0)
        or sat(V' - (V_TH - V_RESET)) (RESET_MODE 1); tr, dec: leak then + A_TR / A_DEC
        on a spike (saturating); cnt += spike (saturating).
        """
        p = self._plans.tick(self, base & WORD_MASK, count & WORD_MASK)
        if p.flag:
            self._flag(p.flag)
        if p.n == 0:
            return 0, p.cycles
        np.copyto(p.x, p.source)
        v, drive = p.v, p.drive
        if p.vrest:
            v -= p.vrest_c
        leak_inplace(p.decaying, p.factor, p.shift, p.sign)   # V - V_REST, I, tr, dec
        np.add(p.i, p.bias, out=drive)
        if p.kiv:
            drive += p.half
            drive >>= p.kiv_c
        if p.vrest:
            drive += p.vrest_c
        v += drive
        # sat_v: V' above the V maximum is >= V_TH (a register within the V range), so it
        # fires; replaced by V_RESET, only the lower bound can survive to be stored, so
        # the upper one is applied only when a spike subtracts (RESET_MODE 1)
        np.maximum(v, p.vlo, out=v)
        np.greater_equal(v, p.vth, out=p.fired)
        np.copyto(p.spk, p.fired)
        mask = int(p.pow2.dot(p.spk))
        if mask:
            if p.subtract:
                np.minimum(v, p.vhi, out=v)
                np.subtract(v, p.vstep, out=p.reduced)
                np.clip(p.reduced, p.vlo, p.vhi, out=p.reduced)
                np.putmask(v, p.fired, p.reduced)
            else:
                np.putmask(v, p.fired, p.vreset)
            np.multiply(p.step_amp, p.spk, out=p.step)   # tr += A_TR, dec += A_DEC, cnt += 1
            p.tail += p.step
            np.minimum(p.tail, p.tail_hi, out=p.tail)
        p.source[...] = p.x
        return mask, p.cycles

    def prop(self, layer: int, mask: int):
        """Add, per post neuron j, the weights w[w_base+i, j] of the pre neurons i set in ``mask``.

        The sum is exact and saturated once (order-free). Mask bits >= pre are ignored.
        """
        p = self._plans.layer(self, layer & WORD_MASK)
        if p.flag:
            self._flag(p.flag)
        bits = mask & p.pre_mask
        if bits == 0 or p.post == 0:
            return None, latency.prop(self.lanes, p.post, bits.bit_count())
        sel = p.selectors.get(bits)
        if sel is None:
            if len(p.selectors) >= SELECTORS_MAX:
                p.selectors.clear()
            sel = p.selectors[bits] = (bits >> np.arange(p.pre, dtype=np.int64)) & 1
        np.matmul(sel, p.weights, out=p.sums)   # whole rows; columns >= post are unused
        cur = p.current
        cur += p.sums_post
        np.maximum(cur, p.ilo, out=cur)
        np.minimum(cur, p.ihi, out=cur)
        return None, latency.prop(self.lanes, p.post, bits.bit_count())

    def elig(self, layer: int):
        """e[w_base+i, j] = sat(leak(e, K_E) + spk_post[j] * rshr(A_PLUS * tr_pre[i], E_SHIFT)
        - spk_pre[i] * rshr(A_MINUS * tr_post[j], E_SHIFT)), from the stored flags and traces."""
        p = self._plans.layer(self, layer & WORD_MASK)
        if p.flag:
            self._flag(p.flag)
        if p.pre == 0 or p.post == 0:
            return None, p.elig_cycles
        e = p.e_work
        if p.copy_e:
            np.copyto(e, p.e)
        leak_inplace(e, p.e_factor, p.e_shift, p.sign)
        np.multiply(p.tr_pre, p.a_plus, out=p.pot)
        np.multiply(p.tr_post, p.a_minus, out=p.dep)
        if p.es:                              # pot, dep = rshr(., E_SHIFT) in one go
            p.terms += p.es_half
            p.terms >>= p.es_c
        # e += pot (x) spk_post - spk_pre (x) dep, as one rank-2 product (plans.LayerPlan)
        np.negative(p.spk_pre, out=p.neg_spk_pre)
        np.copyto(p.spk_post_copy, p.spk_post)
        np.matmul(p.left, p.right, out=p.update)
        e += p.update
        np.minimum(e, p.ehi, out=e)
        np.maximum(e, p.elo, out=e)
        if p.copy_e:
            p.e[...] = e
        return None, p.elig_cycles

    def reward(self, target: int, value: int):
        """On post neuron j = target[31:8] of layer target[7:0]: w = min(max(w + rshr(R * e,
        LR_SHIFT), W_MIN), W_MAX) for every pre row, R = value saturated to reward_bits."""
        target &= WORD_MASK
        layer, j = target & 0xFF, target >> 8
        p = self._plans.layer(self, layer)
        if p.flag:
            self._flag(p.flag)
        if j >= p.post:
            if layer < self.config.layers:
                self._flag(STATUS_RANGE)
            return None, latency.reward(self.lanes, 0)
        if p.pre == 0:
            return None, latency.reward(self.lanes, 0)
        p.reward[...] = clamp(signed32(value), self.reward_lo, self.reward_hi)
        step = np.multiply(p.e_columns[j], p.reward, out=p.reward_step)
        if p.lr:
            step += p.lr_half
            step >>= p.lr_c
        w = p.w_columns[j]
        w += step
        np.maximum(w, p.wmin, out=w)
        np.minimum(w, p.wmax, out=w)
        return None, p.reward_cycles

    def inject(self, neuron: int, value: int):
        """Injected current of ``neuron`` = sat(rshr(value, IN_SHIFT)); it drives V every tick."""
        neuron &= WORD_MASK
        if neuron >= self.config.neurons:
            self._flag(STATUS_RANGE)
        else:
            scaled = rshr(signed32(value), self.state.registers[R["IN_SHIFT"]])
            self.state.neurons[BIAS, neuron] = clamp(scaled, self.neuron_lo[BIAS],
                                                     self.neuron_hi[BIAS])
        return None, latency.SINGLE["inject"]

    def clear(self, base: int, count: int):
        """Neurons base .. base+count-1: V = V_REST; I, tr, dec, spk, cnt = 0; bias kept."""
        base &= WORD_MASK
        n = self._span(base, count & WORD_MASK, self.config.neurons)
        if n:
            x = self.state.neurons[:, base:base + n]
            bias = x[BIAS].copy()
            x[:] = 0
            x[V] = self.state.registers[R["V_REST"]]
            x[BIAS] = bias
        return None, latency.clear(self.lanes, n)

    # ---- field and configuration access ---------------------------------------
    def get_neuron(self, field: int, neuron: int):
        """rd = field ``field`` of ``neuron`` (0 and STATUS.RANGE if beyond memory)."""
        neuron &= WORD_MASK
        if neuron >= self.config.neurons:
            self._flag(STATUS_RANGE)
            return 0, latency.SINGLE["get_n"]
        return int(self.state.neurons[field, neuron]) & WORD_MASK, latency.SINGLE["get_n"]

    def set_neuron(self, field: int, neuron: int, value: int):
        """Field ``field`` of ``neuron`` = value (read signed or unsigned as the field),
        saturated."""
        neuron &= WORD_MASK
        if neuron >= self.config.neurons:
            self._flag(STATUS_RANGE)
        else:
            value = signed32(value) if SIGNED_NEURON[field] else value & WORD_MASK
            self.state.neurons[field, neuron] = clamp(value, self.neuron_lo[field],
                                                      self.neuron_hi[field])
        return None, latency.SINGLE["set_n"]

    def get_synapse(self, field: int, index: int):
        """rd = field of synapse ``index`` = row * syn_cols + col (0 and RANGE if beyond)."""
        index &= WORD_MASK
        if index >= self.config.synapses:
            self._flag(STATUS_RANGE)
            return 0, latency.SINGLE["get_s"]
        value = self.state.synapses[field, index >> self._col_bits,
                                    index & (self.config.syn_cols - 1)]
        return int(value) & WORD_MASK, latency.SINGLE["get_s"]

    def set_synapse(self, field: int, index: int, value: int):
        """Field of synapse ``index`` = signed32(value) saturated to the field width."""
        index &= WORD_MASK
        if index >= self.config.synapses:
            self._flag(STATUS_RANGE)
        else:
            self.state.synapses[field, index >> self._col_bits,
                                index & (self.config.syn_cols - 1)] = clamp(
                signed32(value), self.synapse_lo[field], self.synapse_hi[field])
        return None, latency.SINGLE["set_s"]

    def cfg_read(self, index: int):
        """rd = configuration register ``index`` (0 and STATUS.CFG if there is none)."""
        reg = self.registers.get(index)
        if reg is None:
            self._flag(STATUS_CFG)
            return 0, latency.SINGLE["cfgr"]
        return self.state.registers[index] & WORD_MASK, latency.SINGLE["cfgr"]

    def cfg_write(self, index: int, value: int):
        """Register ``index`` = value read with its signedness, clamped to its range.

        STATUS clears the bits written as 1; read-only, unmapped or clamped writes set STATUS.CFG.
        """
        reg = self.registers.get(index)
        registers = self.state.registers
        if reg is None or reg.kind == "ro":
            self._flag(STATUS_CFG)
        elif reg.kind == "w1c":
            registers[index] &= ~value & STATUS_BITS
        else:
            value = signed32(value) if reg.signed else value & WORD_MASK
            clamped = clamp(value, reg.lo, reg.hi)
            registers[index] = clamped
            if clamped != value:
                self._flag(STATUS_CFG)
        return None, latency.SINGLE["cfgw"]

    # ---- instruction interface -------------------------------------------------
    def _build_handlers(self):
        """name -> handler(word, rs1, rs2) for every NFU row of the ISA table, from its op."""
        return {row.name: self._handler(row) for row in NFU_ROWS}

    def _handler(self, row: Instr):
        """The handler of one row: its operation (``extra["op"]``) with its field bound."""
        op = row.extra["op"]
        if op in ("get_n", "set_n", "get_s", "set_s"):
            names = NEURON_FIELDS if op.endswith("_n") else SYNAPSE_FIELDS
            field = names.index(row.extra["field"])
            if op.startswith("get"):
                get = self.get_neuron if op == "get_n" else self.get_synapse
                return lambda w, a, b: get(field, a)
            put = self.set_neuron if op == "set_n" else self.set_synapse
            return lambda w, a, b: put(field, a, b)
        return {
            "tick": lambda w, a, b: self.tick(a, b),
            "prop": lambda w, a, b: self.prop(a, b),
            "elig": lambda w, a, b: self.elig(a),
            "reward": lambda w, a, b: self.reward(a, b),
            "inject": lambda w, a, b: self.inject(a, b),
            "clear": lambda w, a, b: self.clear(a, b),
            "cfgr": lambda w, a, b: self.cfg_read(imm_i(w)),
            "cfgw": lambda w, a, b: self.cfg_write(imm_i(w), a),
        }[op]

    def execute(self, instr: Instr, word: int, rs1_value: int, rs2_value: int):
        """Execute one decoded NFU instruction: (rd value as uint32 or None, latency cycles)."""
        return self._handlers[instr.name](word, rs1_value, rs2_value)
