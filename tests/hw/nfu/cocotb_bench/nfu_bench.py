"""A cocotb test bench for the exported NFU (``spikekal export nfu -o nfu.v``): random
operation sequences through the port handshake, every result and the whole state checked
against the golden NFU semantics (``spikekal.nfu.semantics``).

cocotb runs this module inside the simulator (docs/hardware.md, "Taking the gateware
away", shows how; tests/hw/nfu/test_cocotb.py runs it on Verilator). It drives only
the ports of docs/hardware.md and the handshake's rules: an instruction is accepted at
the rising edge where ``port__valid`` and ``port__ready`` are both high, its result is
the one cycle with ``port__result_valid`` high, however many cycles later; the bench
waits for that pulse rather than counting on a latency, and then checks the count
against the golden model's. Inputs change just after a rising edge and outputs are read
at the falling edge, when they have settled.

Environment: ``SPIKEKAL_SEEDS`` (comma-separated, default ``1``), ``SPIKEKAL_OPS``
(operations per seed, default 300), ``SPIKEKAL_LANES`` (the exported unit's LANES,
default 1). A failure names the seed, the operation's index and text.
"""
from __future__ import annotations

import os

import cocotb
from cocotb.clock import Clock
from cocotb.triggers import FallingEdge, RisingEdge

from spikekal.nfu.random_ops import Operation, RandomOps, op
from spikekal.isa.table import BY_NAME, NEURON_FIELDS, SYNAPSE_FIELDS
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel

TIMEOUT_CYCLES = 10_000     # far beyond any latency of the unit (a stuck handshake)


class Mismatch(AssertionError):
    """The exported unit and the golden model disagree (the message says where)."""


async def reset(dut) -> None:
    """Hold reset for two cycles (the registers go to their reset values, the memories
    keep their contents), leave the port idle."""
    dut.rst.value = 1
    dut.port__valid.value = 0
    for name in ("insn", "rs1", "rs2", "tag"):
        getattr(dut, f"port__{name}").value = 0
    for _ in range(2):
        await RisingEdge(dut.clk)
    dut.rst.value = 0
    await FallingEdge(dut.clk)


async def issue(dut, operation: Operation) -> tuple[int | None, int, int]:
    """Offer ``operation`` until it is accepted, then wait for its result: (rd value or
    None, cycles from acceptance to the result, result tag)."""
    dut.port__insn.value = operation.word
    dut.port__rs1.value = operation.rs1 & 0xFFFF_FFFF
    dut.port__rs2.value = operation.rs2 & 0xFFFF_FFFF
    dut.port__tag.value = operation.rd
    dut.port__valid.value = 1
    waited = 0
    while not dut.port__ready.value:     # read at a falling edge: settled
        await FallingEdge(dut.clk)
        waited += 1
        if waited > TIMEOUT_CYCLES:
            raise Mismatch(f"{operation}: never ready")
    await RisingEdge(dut.clk)            # accepted here (cycle 0 ends)
    dut.port__valid.value = 0
    cycles = 0
    while True:
        await FallingEdge(dut.clk)
        cycles += 1
        if dut.port__result_valid.value:
            break
        if cycles > TIMEOUT_CYCLES:
            raise Mismatch(f"{operation}: no result after {cycles} cycles")
    value = int(dut.port__result.value) if dut.port__result_write.value else None
    return value, cycles, int(dut.port__result_tag.value)


async def check(dut, golden: NFUModel, operation: Operation, where: str) -> None:
    """Run ``operation`` on the unit and the golden model; raise ``Mismatch`` on any
    difference in rd, its write, the tag or the latency."""
    expected, latency = golden.execute(operation.instr, operation.word, operation.rs1,
                                       operation.rs2)
    got, cycles, tag = await issue(dut, operation)
    if (got, tag, cycles) != (expected, operation.rd, latency):
        raise Mismatch(f"{where}: {operation}: unit rd {got}, tag {tag}, {cycles} cycles; "
                       f"golden rd {expected}, tag {operation.rd}, {latency} cycles")


def state_reads(golden: NFUModel) -> list[Operation]:
    """An ``nfu.get.*`` of every field of every neuron and synapse and an ``nfu.cfgr`` of
    every register: the whole state through the port (none of them changes it)."""
    c = golden.config
    reads = [op(f"nfu.get.{field}", rs1=n, rd=1) for field in NEURON_FIELDS
             for n in range(c.neurons)]
    reads += [op(f"nfu.get.{field}", rs1=s, rd=2) for field in SYNAPSE_FIELDS
              for s in range(c.synapses)]
    reads += [Operation(BY_NAME["nfu.cfgr"], imm=index, rd=3) for index in golden.registers]
    return reads


def after_reset(golden: NFUModel) -> NFUModel:
    """The golden model of a unit just reset: registers at reset, memories as they were."""
    fresh = NFUModel(golden.config)
    fresh.state.neurons[...] = golden.state.neurons
    fresh.state.synapses[...] = golden.state.synapses
    return fresh


@cocotb.test()
async def random_sequences_match_the_golden_model(dut):
    """Per seed: reset, a random sequence, then the whole state read back."""
    lanes = int(os.environ.get("SPIKEKAL_LANES", "1"))
    count = int(os.environ.get("SPIKEKAL_OPS", "300"))
    seeds = [int(s) for s in os.environ.get("SPIKEKAL_SEEDS", "1").split(",")]
    config = NFUConfig(lanes=lanes)
    cocotb.start_soon(Clock(dut.clk, 10, unit="ns").start())
    golden = NFUModel(config)
    for seed in seeds:
        await reset(dut)
        golden = after_reset(golden)
        for k, operation in enumerate(RandomOps(config, seed).sequence(count)):
            await check(dut, golden, operation, f"seed {seed}, LANES {lanes}, operation {k}")
        for operation in state_reads(golden):
            await check(dut, golden, operation, f"seed {seed}, LANES {lanes}, state read")
        dut._log.info(f"seed {seed}: {count} operations and the whole state equal the "
                      "golden model's")
