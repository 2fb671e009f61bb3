"""A readable reference of the Xnfu semantics: docs/isa.md, one element at a time.

``golden.NFU`` is the fast model (NumPy, plans and in-place arithmetic, docs/isa.md
"Cost of the golden model"); this module states the same rules as plainly as they
are written in docs/isa.md: neuron by neuron and synapse by synapse on Python ints,
one short method per operation, with its own formulation of the rounding rules
(absolute values and floor division instead of shifts). The fast model is checked
against it on seeded random programs (tests/nfu/test_reference.py), so a speed-up of
the golden model cannot change what it computes.
"""
from __future__ import annotations

from spikekal.isa.table import BY_NAME, NEURON_FIELDS, NEURON_SCHEMA, SYNAPSE_FIELDS, SYNAPSE_SCHEMA
from spikekal.nfu.config import MASK_BITS, NFUConfig
from spikekal.machine.words import signed32
from spikekal.nfu.registers import (LAYER_FIELDS, STATUS_CFG, STATUS_LAYER, STATUS_RANGE,
                                    index_of, register_map)

M32 = 0xFFFF_FFFF


def leak(x: int, k: int) -> int:
    """x * (2^k - 1) / 2^k truncated towards zero."""
    mag = abs(x) * ((1 << k) - 1) // (1 << k)
    return mag if x >= 0 else -mag


def rshr(x: int, k: int) -> int:
    """x / 2^k rounded to nearest, ties up."""
    return (2 * x + (1 << k)) // (2 << k) if k else x


def ceil_div(a: int, b: int) -> int:
    return (a + b - 1) // b


class Reference:
    """The NFU of docs/isa.md: fields as lists of ints, registers by index.

    ``n[field][neuron]``, ``s[field][row][col]``, ``registers[index]``, ``status`` (the
    STATUS register, kept apart). ``run(name, rs1, rs2, imm)`` executes one NFU
    instruction: (rd value or None, latency in cycles).
    """

    def __init__(self, c: NFUConfig):
        self.c = c
        self.rng = {f.name: c.field_range(f) for f in NEURON_SCHEMA + SYNAPSE_SCHEMA}
        self.signed = {f.name for f in NEURON_SCHEMA + SYNAPSE_SCHEMA if f.signed}
        self.n = {f: [0] * c.neurons for f in NEURON_FIELDS}
        self.s = {f: [[0] * c.syn_cols for _ in range(c.syn_rows)] for f in SYNAPSE_FIELDS}
        self.regs = register_map(c)
        self.registers = {i: r.reset for i, r in self.regs.items()}
        self.status = 0

    # ---- rules shared by the operations ---------------------------------------------
    def sat(self, f: str, x: int) -> int:
        """``x`` saturated to the range of field ``f``."""
        lo, hi = self.rng[f]
        return min(max(x, lo), hi)

    def r(self, name: str) -> int:
        """Configuration register ``name``."""
        return self.registers[index_of(name)]

    def span(self, base: int, count: int, limit: int) -> int:
        """Neurons base .. base+count-1 clipped to the memory and ``limit``; RANGE if clipped."""
        n = max(0, min(count, limit, self.c.neurons - base))
        if n < count:
            self.status |= STATUS_RANGE
        return n

    def layer(self, number: int):
        """(pre_base, pre, post_base, post, w_base) of layer ``number``, counts clipped; None if
        there is no such layer (LAYER). RANGE if a count was clipped."""
        if number >= self.c.layers:
            self.status |= STATUS_LAYER
            return None
        pb, pc, qb, qc, wb = (self.r(f"L{number}_{f}") for f in LAYER_FIELDS)
        pre = max(0, min(pc, MASK_BITS, self.c.neurons - pb, self.c.syn_rows - wb))
        post = max(0, min(qc, self.c.syn_cols, self.c.neurons - qb))
        if pre < pc or post < qc:
            self.status |= STATUS_RANGE
        return pb, pre, qb, post, wb

    # ---- the operations -------------------------------------------------------------
    def tick(self, base: int, count: int):
        """Each neuron: I leaks, V leaks towards V_REST and gains (I + bias) >> K_IV,
        saturated; V >= V_TH spikes (traces and count step up) and V becomes V_RESET
        (RESET_MODE 0) or V - (V_TH - V_RESET), saturated (RESET_MODE 1)."""
        n = self.span(base, count, MASK_BITS)
        mask = 0
        for k in range(n):
            j = base + k
            i1 = leak(self.n["i"][j], self.r("K_I"))
            v = (self.r("V_REST") + leak(self.n["v"][j] - self.r("V_REST"), self.r("K_V"))
                 + rshr(i1 + self.n["bias"][j], self.r("K_IV")))
            v = self.sat("v", v)
            spike = v >= self.r("V_TH")
            self.n["i"][j] = i1
            if spike and self.r("RESET_MODE"):
                v = self.sat("v", v - (self.r("V_TH") - self.r("V_RESET")))
            elif spike:
                v = self.r("V_RESET")
            self.n["v"][j] = v
            self.n["tr"][j] = self.sat("tr", leak(self.n["tr"][j], self.r("K_TR"))
                                       + spike * self.r("A_TR"))
            self.n["dec"][j] = self.sat("dec", leak(self.n["dec"][j], self.r("K_DEC"))
                                        + spike * self.r("A_DEC"))
            self.n["cnt"][j] = self.sat("cnt", self.n["cnt"][j] + spike)
            self.n["spk"][j] = int(spike)
            mask |= spike << k
        return mask, 6 + ceil_div(n, self.c.lanes)

    def prop(self, layer: int, mask: int):
        """Each post neuron's I += the weights of the pre neurons set in ``mask``, summed
        exactly, saturated once."""
        _pb, pre, qb, post, wb = self.layer(layer) or (0, 0, 0, 0, 0)
        bits = [i for i in range(pre) if mask >> i & 1]
        for j in range(post):
            total = self.n["i"][qb + j] + sum(self.s["w"][wb + i][j] for i in bits)
            self.n["i"][qb + j] = self.sat("i", total)
        return None, 3 + len(bits) * ceil_div(post, self.c.lanes)

    def elig(self, layer: int):
        """Each synapse's e leaks, gains the potentiation term when its post neuron spiked
        and loses the depression term when its pre neuron spiked; saturated."""
        pb, pre, qb, post, wb = self.layer(layer) or (0, 0, 0, 0, 0)
        es = self.r("E_SHIFT")
        for i in range(pre):
            for j in range(post):
                e = leak(self.s["e"][wb + i][j], self.r("K_E"))
                if self.n["spk"][qb + j]:
                    e += rshr(self.r("A_PLUS") * self.n["tr"][pb + i], es)
                if self.n["spk"][pb + i]:
                    e -= rshr(self.r("A_MINUS") * self.n["tr"][qb + j], es)
                self.s["e"][wb + i][j] = self.sat("e", e)
        return None, 5 + pre * ceil_div(post, self.c.lanes)

    def reward(self, target: int, value: int):
        """On post neuron j = target >> 8 of layer target & 0xFF: w += (R * e) >> LR_SHIFT
        for every pre row, R = value saturated to reward_bits, w kept in W_MIN..W_MAX."""
        layer, j = target & 0xFF, target >> 8
        lay = self.layer(layer)
        pre = 0
        if lay is not None:
            _, pre, _, post, wb = lay
            if j >= post:
                self.status |= STATUS_RANGE
                pre = 0
        bits = self.c.reward_bits
        rw = min(max(signed32(value), -(1 << (bits - 1))), (1 << (bits - 1)) - 1)
        for i in range(pre):
            w = self.s["w"][wb + i][j] + rshr(rw * self.s["e"][wb + i][j], self.r("LR_SHIFT"))
            self.s["w"][wb + i][j] = min(max(w, self.r("W_MIN")), self.r("W_MAX"))
        return None, 5 + ceil_div(pre, self.c.lanes)

    def inject(self, neuron: int, value: int):
        """The neuron's injected current = value >> IN_SHIFT (rounded), saturated."""
        if neuron >= self.c.neurons:
            self.status |= STATUS_RANGE
        else:
            self.n["bias"][neuron] = self.sat("bias", rshr(signed32(value), self.r("IN_SHIFT")))
        return None, 1

    def clear(self, base: int, count: int):
        """Neurons base .. base+count-1: V = V_REST, I, traces, spike flag and count 0."""
        n = self.span(base, count, 1 << 40)
        for j in range(base, base + n):
            for f in ("i", "tr", "dec", "spk", "cnt"):
                self.n[f][j] = 0
            self.n["v"][j] = self.r("V_REST")
        return None, 2 + ceil_div(n, self.c.lanes)

    def cfg_read(self, index: int):
        """Register ``index``; 0 and CFG if there is none."""
        if index not in self.regs:
            self.status |= STATUS_CFG
            return 0, 2
        return (self.status if index == index_of("STATUS") else self.registers[index]) & M32, 2

    def cfg_write(self, index: int, value: int):
        """Register ``index`` = value clamped to its range (CFG if clamped, read-only or
        missing); STATUS clears the bits written as 1."""
        reg = self.regs.get(index)
        if reg is None or reg.kind == "ro":
            self.status |= STATUS_CFG
        elif index == index_of("STATUS"):
            self.status &= ~value
        else:
            value = signed32(value) if reg.lo < 0 else value
            self.registers[index] = min(max(value, reg.lo), reg.hi)
            if self.registers[index] != value:
                self.status |= STATUS_CFG
        return None, 1

    def field(self, kind: str, f: str, index: int, value: int):
        """nfu.get.f / nfu.set.f of neuron or synapse ``index`` (0 and RANGE if beyond)."""
        neuron = f in NEURON_FIELDS
        if index >= (self.c.neurons if neuron else self.c.synapses):
            self.status |= STATUS_RANGE
            return (0, 3) if kind == "get" else (None, 1)
        cols = self.c.syn_cols
        seq, idx = (self.n[f], index) if neuron else (self.s[f][index // cols], index % cols)
        if kind == "get":
            return seq[idx] & M32, 3
        seq[idx] = self.sat(f, signed32(value) if f in self.signed else value)
        return None, 1

    # ---- instruction interface ------------------------------------------------------
    def run(self, name: str, rs1: int, rs2: int, imm: int):
        """Execute NFU instruction ``name`` (its row's operation key) on these operands."""
        row = BY_NAME[name]
        op = row.extra["op"]
        if op in ("get_n", "set_n", "get_s", "set_s"):
            return self.field(op[:3], row.extra["field"], rs1, rs2)
        return {
            "tick": lambda: self.tick(rs1, rs2), "prop": lambda: self.prop(rs1, rs2),
            "elig": lambda: self.elig(rs1), "reward": lambda: self.reward(rs1, rs2),
            "inject": lambda: self.inject(rs1, rs2), "clear": lambda: self.clear(rs1, rs2),
            "cfgr": lambda: self.cfg_read(imm), "cfgw": lambda: self.cfg_write(imm, rs1),
        }[op]()

    def matches(self, nfu) -> tuple | None:
        """(field, golden, reference) of the first difference from ``golden.NFU`` ``nfu``,
        or None."""
        st = nfu.state
        for k, f in enumerate(NEURON_FIELDS):
            if st.neurons[k].tolist() != self.n[f]:
                return f, st.neurons[k].tolist(), self.n[f]
        for k, f in enumerate(SYNAPSE_FIELDS):
            if st.synapses[k].tolist() != self.s[f]:
                return f, st.synapses[k].tolist(), self.s[f]
        if st.registers[0] != self.status:
            return "STATUS", st.registers[0], self.status
        for i in self.regs:
            if i and st.registers[i] != self.registers[i]:
                return self.regs[i].name, st.registers[i], self.registers[i]
        return None
