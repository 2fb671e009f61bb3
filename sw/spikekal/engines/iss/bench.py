"""The ``spikekal bench iss`` workloads: an ALU/branch loop and an NFU-heavy loop.

Both are real programs built from the instruction table and run to their exit on
a fresh Machine; the time covers translation and execution. Each run's outcome and
result register are checked so the benchmark cannot time a program that went wrong.
"""
from __future__ import annotations

import time

from spikekal.measurement import Measurement
from spikekal.engines.iss.builder import Builder
from spikekal.engines.iss.machine import Machine
from spikekal.machine.memory_map import RAM_BASE
from spikekal.machine.outcome import Outcome
from spikekal.engines.iss.run import run
from spikekal.nfu.bench import BENCH_REGISTERS
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel
from spikekal.nfu.registers import index_of

ALU_BODY = 11   # instructions per ALU loop iteration (10 when the inner branch is taken)
NFU_BODY = 12   # instructions per NFU loop iteration, 5 of them NFU operations
NFU_OPS = 5
# The NFU loop's network: 7 input neurons (0-6) -> 7 outputs (7-13), Spike-Kal-like decays.
NETWORK = (*BENCH_REGISTERS.items(), ("L0_PRE_BASE", 0), ("L0_PRE_COUNT", 7),
           ("L0_POST_BASE", 7), ("L0_POST_COUNT", 7), ("L0_W_BASE", 0))
WEIGHT = 300  # on the diagonal input k -> output 7 + k


def alu_loop(iterations: int) -> Builder:
    """Integer ALU work with a data-dependent branch; exits with a checksum in a0."""
    b = Builder()
    b.li("t0", iterations).li("t1", 0).li("a2", 0x12345)
    b.label("loop")
    b.op("add", "t1", "t1", "t0").op("xor", "t2", "t1", "a2").op("slli", "t3", "t2", imm=3)
    b.op("srai", "t4", "t3", imm=2).op("sub", "t1", "t1", "t4").op("andi", "t2", "t2", imm=255)
    b.op("sltu", "t5", "t2", "t1").op("beq", rs1="t5", rs2="zero", target="skip")
    b.op("or", "t1", "t1", "t2")
    b.label("skip")
    b.op("addi", "t0", "t0", imm=-1).op("bne", rs1="t0", rs2="zero", target="loop")
    b.op("addi", "a0", "t1", imm=0)
    return b.exit()


def alu_checksum(iterations: int) -> int:
    """The value ``alu_loop`` leaves in a0, computed directly in Python."""
    m = 0xFFFF_FFFF
    t0, t1 = iterations, 0
    while t0:
        t1 = (t1 + t0) & m
        t2 = t1 ^ 0x12345
        t4 = (((t2 << 3) & m ^ 0x8000_0000) - 0x8000_0000) >> 2 & m
        t1 = (t1 - t4) & m
        t2 &= 255
        if t2 < t1:
            t1 |= t2
        t0 -= 1
    return t1


def nfu_loop(iterations: int) -> Builder:
    """One network tick per iteration on the 14-neuron network ``NETWORK``: inject an
    input current, tick all neurons, propagate the spikes, update eligibilities, read a
    decoder trace. Exits with the sum of the output spike masks (mod 2^32) in a0."""
    b = Builder()
    for name, value in NETWORK:
        b.li("t1", value).op("nfu.cfgw", rs1="t1", imm=index_of(name))
    b.li("t1", WEIGHT)
    for row in range(7):  # pre neuron row -> post column row: a diagonal of weights
        b.li("t2", row * NFUConfig().syn_cols + row).op("nfu.set.w", rs1="t2", rs2="t1")
    b.li("t0", iterations).li("s1", 14).li("s2", 0).li("s3", 7).li("s4", 0)
    b.label("loop")
    b.op("andi", "t1", "t0", imm=7).op("slli", "t2", "t0", imm=6)
    b.op("nfu.inject", rs1="t1", rs2="t2")
    b.op("nfu.tick", "t3", "zero", "s1")
    b.op("nfu.prop", rs1="zero", rs2="t3")
    b.op("nfu.elig", rs1="zero")
    b.op("srli", "t4", "t3", imm=7).op("add", "s2", "s2", "t4")
    b.op("nfu.get.dec", "t5", "s3").op("add", "s4", "s4", "t5")
    b.op("addi", "t0", "t0", imm=-1).op("bne", rs1="t0", rs2="zero", target="loop")
    b.op("addi", "a0", "s2", imm=0)
    return b.exit()


def nfu_expected(iterations: int) -> int:
    """The exit code of ``nfu_loop`` (sum of output spike masks), from the same operations
    called on the golden model directly."""
    nfu = NFUModel()
    nfu.configure(**dict(NETWORK))
    for row in range(7):
        nfu.set_synapse(0, row * nfu.config.syn_cols + row, WEIGHT)
    total = 0
    for t0 in range(iterations, 0, -1):
        nfu.inject(t0 & 7, t0 << 6 & 0xFFFF_FFFF)
        mask, _ = nfu.tick(0, 14)
        nfu.prop(0, mask)
        nfu.elig(0)
        total += mask >> 7
    return total & 0xFFFF_FFFF


def time_program(builder: Builder, nfu=None) -> tuple[float, Outcome]:
    """(seconds, outcome) of one run of the program on a fresh Machine."""
    machine = Machine(nfu=nfu)
    machine.load(RAM_BASE, [(RAM_BASE, builder.image())])
    start = time.perf_counter()
    outcome = run(machine)
    return time.perf_counter() - start, outcome


def _samples(repeat, make, iterations, check, nfu_factory=None):
    """Instructions/s of ``repeat`` runs, and the instructions of one run."""
    rates = []
    for _ in range(repeat):
        seconds, outcome = time_program(make(iterations), nfu_factory() if nfu_factory else None)
        if outcome.reason != "exit" or not check(outcome):
            raise RuntimeError(f"benchmark program went wrong: {outcome}")
        rates.append(outcome.instret / seconds)
    return rates, outcome.instret


def bench_iss(repeat: int = 5, insns: int = 1_000_000) -> list[Measurement]:
    """Instructions per second on both loops of about ``insns`` instructions (the NFU loop
    a tenth of that), one sample per repetition (``spikekal bench iss``)."""
    alu_iterations = max(1, insns // ALU_BODY)
    expected = alu_checksum(alu_iterations)
    alu, alu_insns = _samples(repeat, alu_loop, alu_iterations, lambda o: o.code == expected)
    nfu_iterations = max(1, insns // NFU_BODY // 10)
    mask_sum = nfu_expected(nfu_iterations)
    nfu, nfu_insns = _samples(repeat, nfu_loop, nfu_iterations, lambda o: o.code == mask_sum,
                              nfu_factory=NFUModel)
    return [Measurement(f"ALU/branch loop ({alu_insns:,} insns)", "insns/s", alu),
            Measurement(f"NFU loop ({nfu_insns:,} insns, {NFU_OPS} of {NFU_BODY} NFU)",
                        "insns/s", nfu),
            Measurement("NFU loop, NFU operations", "NFU ops/s",
                        [r * NFU_OPS / NFU_BODY for r in nfu])]
