"""Golden NFU against the readable scalar reference (``spikekal.nfu.reference``), for
every LANES.

The reference works neuron by neuron and synapse by synapse on Python ints, with its
own formulation of the rounding rules (absolute values and floor division instead
of shifts). Seeded random instruction sequences must give the same rd values,
latencies and whole state after every instruction; the results must also be
identical for LANES 1, 2, 4 and 8.
"""
import dataclasses
import random

import pytest

from spikekal.isa.encoding import encode
from spikekal.isa.table import NFU as ROWS
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.golden import NFU
from spikekal.nfu.reference import M32, Reference
from spikekal.nfu.registers import index_of, register_map


CONFIGS = [NFUConfig(neurons=40, syn_rows=36, syn_cols=8, layers=3),
           NFUConfig(v_bits=12, i_bits=10, bias_bits=9, trace_bits=6, dec_bits=7, cnt_bits=3,
                     w_bits=5, e_bits=6, reward_bits=4, amp_bits=3, neurons=20, syn_rows=10,
                     syn_cols=16, layers=2),
           # the shifts and the reset fixed at elaboration, as a network would fix them
           NFUConfig(neurons=40, syn_rows=36, syn_cols=8, layers=3,
                     fixed=(("K_V", 3), ("K_I", 1), ("K_IV", 2), ("K_TR", 2), ("K_DEC", 4),
                            ("K_E", 3), ("IN_SHIFT", 1), ("E_SHIFT", 5), ("LR_SHIFT", 4),
                            ("RESET_MODE", 1)))]


def _operand(rng, c):
    choice = rng.random()
    if choice < 0.5:
        return rng.randrange(0, min(c.neurons, 48))
    if choice < 0.7:
        return rng.choice([0, 1, 31, 32, 33, c.neurons - 1, c.neurons, c.synapses - 1,
                           c.synapses, M32, 0x8000_0000, 0x7FFF_FFFF])
    if choice < 0.85:
        return rng.randrange(-3000, 3000) & M32
    return rng.getrandbits(32)


def _program(seed, c, length):
    """A seeded random instruction sequence: setup writes, then mixed operations.

    RESET_MODE starts as seed % 2 and flips halfway, so every seed runs both spike
    resets; it draws nothing from ``rng``, so the rest of each program is as it was
    before the register existed.
    """
    rng = random.Random(seed)
    regs = register_map(c)
    mode = index_of("RESET_MODE")
    out = []
    for index, reg in regs.items():
        if index == mode:
            out.append(("nfu.cfgw", seed % 2, 0, index))
        elif reg.kind == "rw":
            if reg.name.endswith(("_BASE", "_COUNT")):
                value = rng.randrange(0, 24)
            else:
                value = rng.randrange(reg.lo, reg.hi + 1)
                if reg.name.startswith("K_") or reg.name.endswith("SHIFT"):
                    value = rng.randrange(0, 6)
                if reg.name == "V_TH":
                    value = rng.randrange(0, max(1, reg.hi // 8))
            out.append(("nfu.cfgw", value & M32, 0, index))
    for _ in range(30):
        out.append((rng.choice(["nfu.set.w", "nfu.set.e"]), rng.randrange(c.synapses),
                    rng.randrange(-40, 40) & M32, 0))
        out.append(("nfu.inject", rng.randrange(c.neurons), rng.randrange(-500, 3000) & M32, 0))
    names = [r.name for r in ROWS]
    weights = [12 if n in ("nfu.tick", "nfu.prop", "nfu.elig", "nfu.reward") else 1 for n in names]
    indices = [i for i in regs if i != mode] + [-1, 5, 2047, 37]
    for step in range(length):
        if step == length // 2:
            out.append(("nfu.cfgw", 1 - seed % 2, 0, mode))
        name = rng.choices(names, weights)[0]
        rs1, rs2 = _operand(rng, c), _operand(rng, c)
        if name == "nfu.reward" and rng.random() < 0.7:
            rs1 = rng.randrange(c.layers + 1) | rng.randrange(18) << 8
        if name in ("nfu.prop", "nfu.elig") and rng.random() < 0.8:
            rs1 = rng.randrange(c.layers + 1)
        if name == "nfu.tick" and rng.random() < 0.6:
            rs1, rs2 = rng.randrange(c.neurons), rng.randrange(36)
        imm = rng.choice(indices) if name.startswith("nfu.cf") else 0
        out.append((name, rs1, rs2, imm))
    return out


@pytest.mark.parametrize("config", CONFIGS, ids=["default-widths", "narrow-widths", "fixed"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_golden_equals_reference_for_every_lanes(config, seed):
    program = _program(seed, config, 250)
    results = {}
    by_name = {r.name: r for r in ROWS}
    for lanes in (1, 2, 4, 8):
        c = dataclasses.replace(config, lanes=lanes)
        nfu, ref = NFU(c), Reference(c)
        trace = []
        for step, (name, rs1, rs2, imm) in enumerate(program):
            row = by_name[name]
            predicted = nfu.latency_of(row, rs1, rs2)
            got = nfu.execute(row, encode(row, 5, 6, 7, imm), rs1, rs2)
            assert predicted == got[1], f"latency_of, step {step} {name}"
            want = ref.run(name, rs1, rs2, imm)
            where = f"seed {seed} lanes {lanes} step {step} {name} rs1={rs1:#x} rs2={rs2:#x}"
            assert got == want, where
            diff = ref.matches(nfu)
            assert diff is None, f"{where}: {diff}"
            trace.append(got[0])
        results[lanes] = (trace, nfu.state)
    for lanes in (2, 4, 8):
        assert results[lanes][0] == results[1][0], f"rd values differ, seed {seed}, lanes {lanes}"
        assert results[lanes][1] == results[1][1], f"state differs, seed {seed}, lanes {lanes}"


def test_random_programs_exercise_spikes_and_flags():
    """The random programs above are not trivial: neurons fire, weights move, flags rise."""
    c = CONFIGS[0]
    nfu = NFU(c)
    by_name = {r.name: r for r in ROWS}
    masks = []
    for name, rs1, rs2, imm in _program(1, c, 250):
        row = by_name[name]
        value, _ = nfu.execute(row, encode(row, 5, 6, 7, imm), rs1, rs2)
        if name == "nfu.tick":
            masks.append(value)
    assert sum(1 for m in masks if m) >= 5
    assert nfu.state.synapses[1].any() and nfu.state.neurons[6].any()
    assert nfu.state.cfg[0] == 0b111
