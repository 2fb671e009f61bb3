"""Golden NFU against the readable scalar reference (``spikekal.nfu.reference``), for
every LANES.

The reference works neuron by neuron and synapse by synapse on Python ints, with its
own formulation of the rounding rules (absolute values and floor division instead
of shifts). Seeded random instruction sequences must give the same rd values,
latencies and whole state after every instruction; the results must also be
identical for LANES 1, 2, 4 and 8.
"""
import dataclasses

import pytest

from spikekal.isa.encoding import encode
from spikekal.isa.table import NFU as ROWS
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel
from spikekal.nfu.random_ops import RandomOps
from spikekal.nfu.reference import Reference


CONFIGS = [NFUConfig(neurons=40, syn_rows=36, syn_cols=8, layers=3),
           NFUConfig(v_bits=12, i_bits=10, bias_bits=9, trace_bits=6, dec_bits=7, cnt_bits=3,
                     w_bits=5, e_bits=6, reward_bits=4, amp_bits=3, neurons=20, syn_rows=10,
                     syn_cols=16, layers=2),
           # the shifts and the reset fixed at elaboration, as a network would fix them
           NFUConfig(neurons=40, syn_rows=36, syn_cols=8, layers=3,
                     fixed=(("K_V", 3), ("K_I", 1), ("K_IV", 2), ("K_TR", 2), ("K_DEC", 4),
                            ("K_E", 3), ("IN_SHIFT", 1), ("E_SHIFT", 5), ("LR_SHIFT", 4),
                            ("RESET_MODE", 1)))]


def _program(seed, c, length):
    """A seeded random instruction sequence (``RandomOps``: a configuration prologue, then
    mixed operations, operands often at the boundaries or out of range)."""
    return [(o.instr.name, o.rs1, o.rs2, o.imm) for o in RandomOps(c, seed).sequence(length)]


@pytest.mark.parametrize("config", CONFIGS, ids=["default-widths", "narrow-widths", "fixed"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_golden_equals_reference_for_every_lanes(config, seed):
    program = _program(seed, config, 250)
    results = {}
    by_name = {r.name: r for r in ROWS}
    for lanes in (1, 2, 4, 8):
        c = dataclasses.replace(config, lanes=lanes)
        nfu, ref = NFUModel(c), Reference(c)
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
    nfu = NFUModel(c)
    by_name = {r.name: r for r in ROWS}
    masks, flags, weights_moved = [], 0, False
    for name, rs1, rs2, imm in _program(1, c, 250):
        row = by_name[name]
        before = nfu.state.synapses[0].copy()
        value, _ = nfu.execute(row, encode(row, 5, 6, 7, imm), rs1, rs2)
        if name == "nfu.tick":
            masks.append(value)
        if name == "nfu.reward":
            weights_moved |= bool((nfu.state.synapses[0] != before).any())
        flags |= nfu.state.registers[0]
    assert sum(1 for m in masks if m) >= 5
    assert weights_moved and nfu.state.synapses[1].any() and nfu.state.neurons[6].any()
    assert flags == 0b111
