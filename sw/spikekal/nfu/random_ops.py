"""NFU operations as values, and seeded random sequences of them: what the differential
tests run on the gateware, the software NFU and the golden semantics alike.

``RandomOps`` draws mostly valid operands, often at the boundaries, sometimes out of range
(indices beyond memory, counts overrunning, bad layers); ``suite_configs`` are the NFU
configurations the differential suites run at one LANES.
"""
from __future__ import annotations

import random
from dataclasses import dataclass

from spikekal.isa.encoding import encode
from spikekal.isa.table import BY_NAME, NEURON_FIELDS, NFU as NFU_ROWS, SYNAPSE_FIELDS, Instr
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.registers import LAYER_BASE, LAYER_STRIDE, index_of, register_map


@dataclass(frozen=True)
class Operation:
    """One NFU instruction with its operand values (rd is the destination tag)."""

    instr: Instr
    rs1: int = 0
    rs2: int = 0
    imm: int = 0
    rd: int = 0

    @property
    def word(self) -> int:
        return encode(self.instr, rd=self.rd, rs1=1, rs2=2, imm=self.imm)

    def __str__(self) -> str:
        return (f"{self.instr.name} rs1={self.rs1 & 0xFFFFFFFF:#x} rs2={self.rs2 & 0xFFFFFFFF:#x}"
                + (f" imm={self.imm}" if self.instr.fmt == "I" else ""))


def op(name: str, rs1: int = 0, rs2: int = 0, imm: int = 0, rd: int = 0) -> Operation:
    """An Operation by mnemonic (operand values are taken modulo 2^32)."""
    return Operation(BY_NAME[name], rs1 & 0xFFFFFFFF, rs2 & 0xFFFFFFFF, imm, rd)


FIELD_ROWS = [row for row in NFU_ROWS if row.extra["group"] in ("neuron", "synapse")]


class RandomOps:
    """Seeded generator of NFU operations: mostly valid operands, often at the boundaries,
    sometimes out of range (indices beyond memory, counts overrunning, bad layers)."""

    def __init__(self, config: NFUConfig, seed: int):
        self.c = config
        self.rng = random.Random(seed)
        self.registers = register_map(config)
        # the layers a prop, elig or reward names: those that can have synapses (a layer
        # whose pre or post count is fixed at 0 has none)
        counts = [[config.fixed_value(f"L{layer}_{field}") for field in ("PRE_COUNT",
                                                                         "POST_COUNT")]
                  for layer in range(config.layers)]
        self.live_layers = [layer for layer, fixed in enumerate(counts) if 0 not in fixed]

    def _pick(self, choices):
        return self.rng.choice(choices)

    def value(self, lo: int, hi: int) -> int:
        """A 32-bit operand around a field range [lo, hi]: bounds, beyond, inside, anything."""
        r = self.rng
        kind = r.random()
        if kind < 0.35:
            return r.randint(lo, hi)
        if kind < 0.7:
            return self._pick([lo, hi, lo + 1, hi - 1, 0, 1, -1, lo - 1, hi + 1])
        if kind < 0.85:
            return r.randint(lo // 4, hi // 4)
        return self._pick([0x7FFFFFFF, -0x80000000, r.getrandbits(32)])

    def neuron(self) -> int:
        r = self.rng
        if r.random() < 0.9:
            return r.randrange(self.c.neurons)
        return self._pick([self.c.neurons, self.c.neurons + 1, 0xFFFFFFFF, r.getrandbits(32)])

    def count(self, limit: int) -> int:
        r = self.rng
        if r.random() < 0.85:
            return r.randint(0, limit)
        return self._pick([limit + 1, 33, self.c.neurons + 3, 0xFFFFFFFF])

    def layer(self) -> int:
        r = self.rng
        return self._pick(self.live_layers) if r.random() < 0.92 else self._pick(
            [self.c.layers, 255, r.getrandbits(32)])

    def mask(self) -> int:
        r = self.rng
        return self._pick([r.getrandbits(32), r.getrandbits(32) & r.getrandbits(32),
                           1 << r.randrange(32), 0, 0xFFFFFFFF])

    def layer_setup(self, layer: int) -> list[Operation]:
        """cfgw writes of one layer descriptor, sometimes overrunning memories or columns."""
        c, r = self.c, self.rng
        big = r.random() < 0.15
        pre_base = r.randrange(c.neurons)
        post_base = r.randrange(c.neurons)
        values = [pre_base, r.randint(0, 40 if big else min(32, c.neurons - pre_base)),
                  post_base, r.randint(0, c.syn_cols + 4 if big else
                                       min(c.syn_cols, c.neurons - post_base)),
                  r.randrange(c.syn_rows + (4 if big else 0))]
        if r.random() < 0.03:
            values[r.randrange(5)] = self._pick([0xFFFF, 0x10000, 0xFFFFFFFF])
        base = LAYER_BASE + LAYER_STRIDE * layer
        return [op("nfu.cfgw", rs1=v, imm=base + k) for k, v in enumerate(values)]

    def config_write(self) -> Operation:
        r = self.rng
        if r.random() < 0.05:
            return op("nfu.cfgw", rs1=r.getrandbits(32), imm=self._pick([5, 7, 100, -1, 1, 2]))
        regs = [reg for reg in self.registers.values()
                if reg.index < LAYER_BASE or r.random() < 0.1]
        reg = self._pick(regs)
        # switch the spike reset often enough that ticks fire under both modes
        if reg.name != "RESET_MODE" and r.random() < 0.1:
            reg = self.registers[index_of("RESET_MODE")]
        if reg.kind == "w1c":
            return op("nfu.cfgw", rs1=self._pick([1, 2, 4, 7, r.getrandbits(32)]), imm=reg.index)
        if reg.name.startswith("K_") and r.random() < 0.8:
            value = r.randint(0, 15)          # keep decays and threshold realistic mostly
        elif reg.name == "V_TH" and r.random() < 0.7:
            value = r.randint(1, reg.hi // 64)
        elif reg.name == "RESET_MODE" and r.random() < 0.9:
            value = r.randint(0, 1)
        else:
            value = self.value(reg.lo, reg.hi)
        return op("nfu.cfgw", rs1=value, imm=reg.index)

    def initial(self) -> list[Operation]:
        """A configuration prologue that makes neurons fire and learn."""
        c, r = self.c, self.rng
        _vmin, vmax = c.signed_range(c.v_bits)
        ops = []
        for layer in range(c.layers):
            ops += self.layer_setup(layer)
        th = r.randint(1, vmax // 64)
        for name, value in (("K_V", r.randint(1, 6)), ("K_I", r.randint(1, 6)),
                            ("K_IV", r.randint(0, 4)), ("K_TR", r.randint(1, 6)),
                            ("K_DEC", r.randint(1, 6)), ("K_E", r.randint(1, 6)),
                            ("V_TH", th), ("V_RESET", r.randint(-th, 0)),
                            ("A_TR", r.randint(1, (1 << c.trace_bits) // 4)),
                            ("A_DEC", r.randint(1, (1 << c.dec_bits) // 4)),
                            ("A_PLUS", r.randint(1, (1 << c.amp_bits) - 1)),
                            ("A_MINUS", r.randint(1, (1 << c.amp_bits) - 1)),
                            ("E_SHIFT", r.randint(0, 8)), ("LR_SHIFT", r.randint(0, 10)),
                            ("RESET_MODE", r.randint(0, 1))):
            ops.append(op("nfu.cfgw", rs1=value, imm=index_of(name)))
        wmin, wmax = c.signed_range(c.w_bits)
        for _ in range(min(12, c.synapses)):
            ops.append(op("nfu.set.w", rs1=r.randrange(c.synapses),
                          rs2=r.randint(wmin // 4, wmax // 4)))
        for _ in range(4):
            ops.append(op("nfu.inject", rs1=r.randrange(c.neurons),
                          rs2=r.randint(th // 2, 4 * th) << r.randint(0, 2)))
        return ops

    def next(self) -> list[Operation]:
        """One random operation (a layer reconfiguration is a few cfgw operations)."""
        c, r = self.c, self.rng
        kind = r.choices(
            ["tick", "prop", "elig", "reward", "inject", "clear", "field", "cfgr", "cfgw",
             "layer", "status"], weights=[20, 14, 10, 10, 7, 3, 20, 4, 8, 2, 3])[0]
        if kind == "tick":
            return [op("nfu.tick", self.neuron(), self.count(min(32, c.neurons)),
                       rd=r.randint(1, 31))]
        if kind == "prop":
            return [op("nfu.prop", self.layer(), self.mask())]
        if kind == "elig":
            return [op("nfu.elig", self.layer())]
        if kind == "reward":
            j = r.randrange(c.syn_cols + 2) if r.random() < 0.95 else r.getrandbits(24)
            layer = self.layer() & 0xFF
            return [op("nfu.reward", j << 8 | layer,
                       self.value(*c.signed_range(c.reward_bits)))]
        if kind == "inject":
            return [op("nfu.inject", self.neuron(), self.value(*c.signed_range(c.bias_bits + 2)))]
        if kind == "clear":
            return [op("nfu.clear", self.neuron(), self.count(c.neurons))]
        if kind == "field":
            row = self._pick(FIELD_ROWS)
            neuron = row.extra["group"] == "neuron"
            index = self.neuron() if neuron else (
                r.randrange(c.synapses) if r.random() < 0.9 else
                self._pick([c.synapses, 0xFFFFFFFF]))
            names = NEURON_FIELDS if neuron else SYNAPSE_FIELDS
            ranges = c.neuron_field_ranges() if neuron else c.synapse_field_ranges()
            lo, hi = ranges[names.index(row.extra["field"])]
            if row.name.startswith("nfu.get."):
                return [Operation(row, index & 0xFFFFFFFF, 0, 0, r.randint(1, 31))]
            return [Operation(row, index & 0xFFFFFFFF, self.value(lo, hi) & 0xFFFFFFFF)]
        if kind == "cfgr":
            index = self._pick(list(self.registers)) if r.random() < 0.9 else self._pick(
                [5, 100, -1, 2047])
            return [op("nfu.cfgr", imm=index, rd=r.randint(1, 31))]
        if kind == "cfgw":
            return [self.config_write()]
        if kind == "status":
            return [op("nfu.cfgw", rs1=0b111, imm=index_of("STATUS"))]
        return self.layer_setup(r.randrange(c.layers))

    def sequence(self, count: int) -> list[Operation]:
        """The prologue followed by random operations, ``count`` operations in all."""
        ops = self.initial()
        while len(ops) < count:
            ops += self.next()
        return ops[:count]


# Shifts fixed at elaboration as a network fixes them (the gateware's shifts by constants)
FIXED_SHIFTS = (("K_V", 3), ("K_I", 2), ("K_IV", 1), ("K_TR", 2), ("K_DEC", 4), ("K_E", 3),
                ("IN_SHIFT", 1), ("E_SHIFT", 5), ("LR_SHIFT", 4))


# Configurations the differential suites run: a small unit at the default widths (sizes
# not multiples of LANES, pre counts past 32), one with narrow fields that saturate, and
# the first with its shifts fixed at elaboration. The unit Spike-Kal runs on (every
# register its network sets fixed) is the models' ``network_nfu``; the suites add it.
def suite_configs(lanes: int) -> list[NFUConfig]:
    """The NFU configurations of the differential suites for one LANES setting."""
    return [NFUConfig(neurons=37, syn_rows=34, syn_cols=8, layers=3, lanes=lanes),
            NFUConfig(neurons=21, syn_rows=10, syn_cols=16, layers=2, lanes=lanes, v_bits=10,
                      i_bits=9, bias_bits=8, trace_bits=5, dec_bits=4, cnt_bits=3, w_bits=6,
                      e_bits=5, reward_bits=4, amp_bits=3),
            NFUConfig(neurons=37, syn_rows=34, syn_cols=8, layers=3, lanes=lanes,
                      fixed=FIXED_SHIFTS)]
