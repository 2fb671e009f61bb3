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
import tempfile
import time

import numpy as np
from amaranth import Cat
from amaranth.sim import Simulator

from spikekal.hw.nfu.banks import neuron_place, synapse_place
from spikekal.hw.nfu.unit import NFU
from spikekal.isa.table import NEURON_FIELDS, SYNAPSE_FIELDS
from spikekal.nfu.config import LANES, NFUConfig
from spikekal.nfu.semantics import NFUModel, NFUState
from spikekal.nfu.random_ops import Operation, RandomOps, suite_configs
from spikekal.nfu.registers import LAYER_BASE, LAYER_STRIDE, register_map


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
    for index, (a, b) in enumerate(zip(rtl.registers, gold.registers, strict=True)):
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
                     golden: NFUModel | None = None) -> list[tuple[int | None, int]]:
    """Execute on gateware and golden model, comparing result, latency and whole state after
    every operation; return the gateware's (rd value, cycles) per operation; raise
    ``Divergence`` on a difference.

    ``golden`` defaults to a fresh golden NFU of the same configuration."""
    golden = golden or NFUModel(config)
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


def main(argv=None) -> int:
    """Measure pysim throughput of the random differential workload (operations/s)."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--ops", type=int, default=500, help="operations per LANES setting")
    parser.add_argument("--lanes", type=int, action="append", choices=LANES)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--no-state", action="store_true",
                        help="compare results and latencies only, not the whole state")
    args = parser.parse_args(argv)
    for lanes in args.lanes or LANES:
        config = suite_configs(lanes)[0]
        ops = RandomOps(config, args.seed).sequence(args.ops)
        start = time.perf_counter()
        run_differential(config, ops, seed=args.seed, compare_state=not args.no_state)
        elapsed = time.perf_counter() - start
        golden = NFUModel(config)
        cycles = sum(golden.execute(o.instr, o.word, o.rs1, o.rs2)[1] + 1 for o in ops)
        print(f"LANES {lanes}: {len(ops)} ops, {cycles} cycles in {elapsed:.2f} s: "
              f"{len(ops) / elapsed:.0f} ops/s, {cycles / elapsed:.0f} cycles/s"
              + (" (results only)" if args.no_state else " (whole state compared per op)"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
