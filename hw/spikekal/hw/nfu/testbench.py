"""Pysim harness for the NFU: issue instructions, count cycles, read the whole state, diff it.

``run_differential`` executes an operation list on the gateware and on the golden
model side by side and raises ``Divergence`` at the first difference in result,
latency or state (naming the operation, the field and both values), after re-running
the prefix with a VCD. ``python -m spikekal.hw.nfu.testbench`` measures pysim
throughput on the random differential workload.
"""
from __future__ import annotations

import argparse
import os
import random
import tempfile
import time
from dataclasses import dataclass

import numpy as np
from amaranth import Cat
from amaranth.sim import Simulator

from spikekal.hw.nfu.banks import neuron_place, synapse_place
from spikekal.hw.nfu.unit import NFU
from spikekal.isa.encoding import encode
from spikekal.isa.table import BY_NAME, NEURON_FIELDS, NFU as NFU_ROWS, SYNAPSE_FIELDS, Instr
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.golden import NFU as GoldenNFU, NFUState
from spikekal.nfu.registers import LAYER_BASE, LAYER_STRIDE, register_map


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


class Divergence(AssertionError):
    """Gateware and golden model disagree; the message names op, field and both values."""


class Bench:
    """Drives one NFU instance inside a pysim testbench.

    A memory's contents change only through its write port, so the bench records,
    in every cycle, which write enables are high and re-reads exactly those memories
    (every row) for the next state; the state it returns equals a full read
    (``full=True`` forces one) at a fraction of the cost.
    """

    def __init__(self, dut: NFU):
        self.dut = dut
        self.config = dut.config
        self.registers = register_map(dut.config)
        self._memories = [*dut.neuron_mem, *dut.syn_mem]
        self._enables = None            # write enables, one bit per memory, once elaborated
        self._collision = None          # a read meets a write to its address, in any memory
        self._dirty = (1 << len(self._memories)) - 1
        self._cells: list[list[tuple]] | None = None
        c = self.config
        self._neurons = np.zeros((len(NEURON_FIELDS), c.neurons), dtype=np.int64)
        self._synapses = np.zeros((len(SYNAPSE_FIELDS), c.syn_rows, c.syn_cols), dtype=np.int64)

    async def _tick(self, ctx):
        self._dirty |= ctx.get(self._enables)
        if ctx.get(self._collision):
            raise Divergence("a memory read meets a write to its address in the same cycle: "
                             "the FPGA flows leave that read undefined (NO_COLLISION)")
        await ctx.tick()

    async def execute(self, ctx, operation: Operation):
        """Issue one instruction and wait for its result: (rd value or None, latency, tag)."""
        if self._enables is None:
            self._enables = Cat(*[mem.write_ports[0].en.any() for mem in self._memories])
            memories = [*self.dut.neuron_mem, *self.dut.pre_mem, *self.dut.syn_mem]
            self._collision = Cat(*[
                mem.read_ports[0].en & mem.write_ports[0].en.any()
                & (mem.read_ports[0].addr == mem.write_ports[0].addr) for mem in memories]).any()
        p = self.dut.port
        ctx.set(p.valid, 1)
        ctx.set(p.insn, operation.word)
        ctx.set(p.rs1, operation.rs1)
        ctx.set(p.rs2, operation.rs2)
        ctx.set(p.tag, operation.rd)
        assert ctx.get(p.ready), "NFU not ready at issue"
        await self._tick(ctx)
        ctx.set(p.valid, 0)
        cycles = 1
        while not ctx.get(p.result_valid):
            await self._tick(ctx)
            cycles += 1
            if cycles > 100_000:
                raise Divergence(f"{operation}: no result after {cycles} cycles")
        value = ctx.get(p.result) if ctx.get(p.result_write) else None
        tag = ctx.get(p.result_tag)
        await self._tick(ctx)
        return value, cycles, tag

    def _memory_cells(self) -> list[list[tuple]]:
        """Per memory (in ``_memories`` order): its (row object, row layout, array, index)
        cells; field f of the row goes to ``array[f][index]``."""
        c, d, lanes = self.config, self.dut, self.config.lanes
        cells: list[list[tuple]] = [[] for _ in self._memories]
        for n in range(c.neurons):
            bank, row = neuron_place(n, lanes)
            cells[bank].append((d.neuron_mem[bank].data[row], d.neuron_row, self._neurons, n))
        for r in range(c.syn_rows):
            for col in range(c.syn_cols):
                bank, addr = synapse_place(r, col, c.syn_cols, lanes)
                cells[lanes + bank].append((d.syn_mem[bank].data[addr], d.syn_row,
                                            self._synapses, (r, col)))
        return cells

    def read_state(self, ctx, full: bool = False) -> NFUState:
        """The architectural state, read from the memories and registers through the simulator."""
        if self._cells is None:
            self._cells = self._memory_cells()
        dirty = (1 << len(self._memories)) - 1 if full else self._dirty
        get = ctx.get
        for k, cells in enumerate(self._cells):
            if dirty >> k & 1:
                for row, layout, array, index in cells:
                    for f, value in enumerate(layout.decode(get(row))):
                        array[f][index] = value
        self._dirty = 0
        cfg = [0] * (LAYER_BASE + LAYER_STRIDE * self.config.layers)
        for index, reg in self.registers.items():
            cfg[index] = reg.reset if reg.kind == "ro" else get(self.dut.cfg[index])
        return NFUState(self._neurons.copy(), self._synapses.copy(), cfg)


def first_difference(rtl: NFUState, gold: NFUState) -> str | None:
    """'field[index]: rtl=.. golden=..' for the first differing state element, or None."""
    for index, (a, b) in enumerate(zip(rtl.cfg, gold.cfg, strict=True)):
        if a != b:
            return f"cfg[{index}]: rtl={a} golden={b}"
    for kind, names, ra, ga in (("neuron", NEURON_FIELDS, rtl.neurons, gold.neurons),
                                ("synapse", SYNAPSE_FIELDS, rtl.synapses, gold.synapses)):
        diff = np.argwhere(ra != ga)
        if len(diff):
            where = tuple(int(x) for x in diff[0])
            return (f"{kind} {names[where[0]]}{list(where[1:])}: rtl={int(ra[where])} "
                    f"golden={int(ga[where])}")
    return None


def _simulate(config: NFUConfig, operations, check, vcd_path=None):
    """Run ``operations`` on a fresh NFU; ``check(k, operation, result, bench, ctx)`` per op."""
    dut = NFU(config)
    bench = Bench(dut)
    sim = Simulator(dut)
    sim.add_clock(1e-8)

    async def testbench(ctx):
        for k, operation in enumerate(operations):
            result = await bench.execute(ctx, operation)
            check(k, operation, result, bench, ctx)

    sim.add_testbench(testbench)
    if vcd_path:
        with sim.write_vcd(vcd_path):
            sim.run()
    else:
        sim.run()


def run_differential(config: NFUConfig, operations, seed=None, compare_state=True,
                     golden: GoldenNFU | None = None) -> list[tuple[int | None, int]]:
    """Execute on gateware and golden model, comparing result, latency and whole state after
    every operation; return the gateware's (rd value, cycles) per operation; raise
    ``Divergence`` on a difference.

    ``golden`` defaults to a fresh golden NFU of the same configuration."""
    golden = golden or GoldenNFU(config)
    results = []

    def check(k, operation, result, bench, ctx):
        value, cycles, tag = result
        results.append((value, cycles))
        want, want_cycles = golden.execute(operation.instr, operation.word, operation.rs1,
                                           operation.rs2)
        problem = None
        if value != want:
            problem = f"rd value: rtl={value} golden={want}"
        elif cycles != want_cycles:
            problem = f"latency: rtl={cycles} golden={want_cycles}"
        elif want is not None and tag != operation.rd:
            problem = f"result tag: rtl={tag} golden={operation.rd}"
        elif compare_state:
            problem = first_difference(bench.read_state(ctx), golden.state)
        if problem:
            raise _Found(k, problem)

    try:
        _simulate(config, operations, check)
    except _Found as found:
        path = os.path.join(tempfile.gettempdir(),
                            f"spikekal-nfu-seed{seed}-lanes{config.lanes}-op{found.k}.vcd")
        _simulate(config, operations[:found.k + 1], lambda *a: None, vcd_path=path)
        raise Divergence(f"seed {seed}, op {found.k} ({operations[found.k]}), LANES "
                         f"{config.lanes}: {found.problem}; VCD: {path}") from None
    return results


class _Found(Exception):
    def __init__(self, k, problem):
        super().__init__(problem)
        self.k, self.problem = k, problem


def run_gateware(config: NFUConfig, operations):
    """(rd value or None, cycles) of each operation on the gateware, and the final state
    (a full read of every memory row)."""
    results, final = [], []

    def check(k, operation, result, bench, ctx):
        results.append(result[:2])
        if k == len(operations) - 1:
            final.append(bench.read_state(ctx, full=True))

    _simulate(config, operations, check)
    return results, final[0] if final else None


# ---- random operation sequences --------------------------------------------------
FIELD_ROWS = [row for row in NFU_ROWS if row.extra["group"] in ("neuron", "synapse")]


class RandomOps:
    """Seeded generator of NFU operations: mostly valid operands, often at the boundaries,
    sometimes out of range (indices beyond memory, counts overrunning, bad layers)."""

    def __init__(self, config: NFUConfig, seed: int):
        self.c = config
        self.rng = random.Random(seed)
        self.registers = register_map(config)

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
        return r.randrange(self.c.layers) if r.random() < 0.92 else self._pick(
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
            reg = self.registers[_index("RESET_MODE")]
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
            ops.append(op("nfu.cfgw", rs1=value, imm=_index(name)))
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
            return [op("nfu.cfgw", rs1=0b111, imm=_index("STATUS"))]
        return self.layer_setup(r.randrange(c.layers))

    def sequence(self, count: int) -> list[Operation]:
        """The prologue followed by random operations, ``count`` operations in all."""
        ops = self.initial()
        while len(ops) < count:
            ops += self.next()
        return ops[:count]


def _index(name: str) -> int:
    from spikekal.nfu.registers import index_of

    return index_of(name)


# Shifts fixed at elaboration as a network fixes them (the gateware's shifts by constants)
FIXED_SHIFTS = (("K_V", 3), ("K_I", 2), ("K_IV", 1), ("K_TR", 2), ("K_DEC", 4), ("K_E", 3),
                ("IN_SHIFT", 1), ("E_SHIFT", 5), ("LR_SHIFT", 4))


# Configurations the differential suites run: a small unit at the default widths (sizes
# not multiples of LANES, pre counts past 32), one with narrow fields that saturate, the
# first with its shifts fixed at elaboration, and the unit Spike-Kal runs on (every
# register its network sets fixed).
def suite_configs(lanes: int) -> list[NFUConfig]:
    """The NFU configurations of the differential suites for one LANES setting."""
    from spikekal.config import NetworkConfig
    from spikekal.fixedpoint.kernels import network_nfu

    return [NFUConfig(neurons=37, syn_rows=34, syn_cols=8, layers=3, lanes=lanes),
            NFUConfig(neurons=21, syn_rows=10, syn_cols=16, layers=2, lanes=lanes, v_bits=10,
                      i_bits=9, bias_bits=8, trace_bits=5, dec_bits=4, cnt_bits=3, w_bits=6,
                      e_bits=5, reward_bits=4, amp_bits=3),
            NFUConfig(neurons=37, syn_rows=34, syn_cols=8, layers=3, lanes=lanes,
                      fixed=FIXED_SHIFTS),
            network_nfu(NetworkConfig(n_state=1, n_obs=1), lanes)]


def main(argv=None) -> int:
    """Measure pysim throughput of the random differential workload (operations/s)."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--ops", type=int, default=500, help="operations per LANES setting")
    parser.add_argument("--lanes", type=int, action="append", choices=(1, 2, 4, 8))
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--no-state", action="store_true",
                        help="compare results and latencies only, not the whole state")
    args = parser.parse_args(argv)
    for lanes in args.lanes or (1, 2, 4, 8):
        config = suite_configs(lanes)[0]
        ops = RandomOps(config, args.seed).sequence(args.ops)
        start = time.perf_counter()
        run_differential(config, ops, seed=args.seed, compare_state=not args.no_state)
        elapsed = time.perf_counter() - start
        golden = GoldenNFU(config)
        cycles = sum(golden.execute(o.instr, o.word, o.rs1, o.rs2)[1] + 1 for o in ops)
        print(f"LANES {lanes}: {len(ops)} ops, {cycles} cycles in {elapsed:.2f} s: "
              f"{len(ops) / elapsed:.0f} ops/s, {cycles / elapsed:.0f} cycles/s"
              + (" (results only)" if args.no_state else " (whole state compared per op)"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
