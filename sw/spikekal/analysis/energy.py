"""Energy per filter step: the machine's activity counts, each priced at a published 45 nm figure.

The counts are the ISS's (``spikekal.engines.iss.activity``: every event the core and the NFU
perform, exact against the RTL's own, tests/hw/test_activity.py). The prices come
from one source, M. Horowitz, "Computing's energy problem (and what we can do about
it)", ISSCC 2014, for a 45 nm process at 0.9 V (``HOROWITZ``); an event's price is a
sum of those figures, its composition stated beside it (``EnergyTable.how``). What the
model leaves out (leakage, the clock tree, control, the FPGA fabric) is in
docs/energy.md, with every value.

``run_energy`` runs a firmware on the ISS with counters (or reads the counters of a run
that had them) and returns the nJ per filter step of the teacher phase and of the
steps after it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

HOROWITZ = {
    "add8": 0.03, "add16": 0.05, "add32": 0.1,        # integer add, pJ
    "mul8": 0.2, "mul32": 3.1,                        # integer multiply, pJ
    "sram8k": 10.0, "sram32k": 20.0, "sram1m": 100.0,  # 64-bit SRAM read (8 KB, 32 KB, 1 MB), pJ
}
"""Horowitz, ISSCC 2014, 45 nm, 0.9 V: the figures every price below is made of."""

_SRAM_POINTS = ((8 * 1024, HOROWITZ["sram8k"]), (32 * 1024, HOROWITZ["sram32k"]),
                (1024 * 1024, HOROWITZ["sram1m"]))
REGISTER_FILE_BYTES = 32 * 4


def sram_access(size_bytes: int, width_bits: int) -> float:
    """pJ of one access of ``width_bits`` to an SRAM of ``size_bytes``: the 64-bit read
    energy interpolated in log-log between Horowitz's three sizes (beyond them, the
    nearest segment's slope), times width / 64 (bit lines and sense amplifiers scale
    with the width read; a write is priced as a read)."""
    (s0, e0), (s1, e1) = _SRAM_POINTS[:2] if size_bytes < _SRAM_POINTS[1][0] else _SRAM_POINTS[1:]
    slope = math.log(e1 / e0) / math.log(s1 / s0)
    return e0 * (size_bytes / s0) ** slope * width_bits / 64


def add(bits: int) -> float:
    """pJ of an add (or subtract, compare, shift step) of ``bits``: Horowitz's 8-, 16- or
    32-bit add, the smallest that holds it."""
    return HOROWITZ["add8"] if bits <= 8 else HOROWITZ["add16"] if bits <= 16 else \
        HOROWITZ["add32"]


def multiply(a_bits: int, b_bits: int) -> float:
    """pJ of an ``a_bits`` x ``b_bits`` multiply: Horowitz's 8-bit figure scaled with the
    partial products (a x b / 64; at 32 x 32 this gives 3.2 pJ against the table's 3.1)."""
    return HOROWITZ["mul8"] * a_bits * b_bits / 64


@dataclass(frozen=True)
class EnergyTable:
    """pJ per event (``per_event``) and how each price is made (``how``)."""

    per_event: dict[str, float]
    how: dict[str, str]


def energy_table(nfu=None, ram_size: int | None = None) -> EnergyTable:
    """The prices for a machine with ``ram_size`` bytes of RAM and the NFU ``nfu`` (an
    ``NFUConfig``, default the default unit)."""
    from spikekal.machine.activity import EVENTS
    from spikekal.machine.memory_map import DEFAULT_RAM_SIZE
    from spikekal.nfu.config import NFUConfig

    c = nfu or NFUConfig()
    ram = ram_size or DEFAULT_RAM_SIZE
    word = sram_access(ram, 32)
    rf = sram_access(REGISTER_FILE_BYTES, 32)
    banks = c.lanes
    neuron_bits = c.v_bits + c.i_bits + c.trace_bits + c.dec_bits + c.bias_bits + 1 + c.cnt_bits
    pre_bits = c.trace_bits + 1
    syn_bits = c.w_bits + c.e_bits
    neuron_row = sram_access(c.neurons // banks * neuron_bits // 8, neuron_bits)
    pre_row = sram_access(c.neurons // banks * pre_bits // 8, pre_bits)
    syn_row = sram_access(c.synapses // banks * syn_bits // 8, syn_bits)
    a32 = add(32)
    wide_bits, narrow_bits = max(c.v_bits, c.i_bits), max(c.trace_bits, c.dec_bits, c.cnt_bits)
    wide, narrow = add(wide_bits), add(narrow_bits)
    product = c.amp_bits + c.trace_bits
    rows = {
        "fetch": (word, f"one 32-bit read of the {ram // 1024} KiB RAM"),
        "rf_read": (rf, "one 32-bit read of the 128-byte register file"),
        "rf_write": (rf, "one 32-bit write of the register file (priced as a read)"),
        "ram_load": (word, "one 32-bit RAM read"),
        "ram_store": (word, "one RAM write (priced as a 32-bit read)"),
        "insn.alu": (a32, "one 32-bit add (logic and shifts priced as an add)"),
        "insn.branch": (a32, "the compare, a 32-bit add"),
        "insn.jump": (2 * a32, "target and link, two 32-bit adds"),
        "insn.load": (a32, "the address, a 32-bit add"),
        "insn.store": (a32, "the address, a 32-bit add"),
        "insn.mul": (HOROWITZ["mul32"], "one 32-bit multiply"),
        "insn.div": (32 * a32, "32 subtract-and-shift steps of the radix-2 divider"),
        "neuron_read": (neuron_row, f"a {neuron_bits}-bit row of a {c.neurons // banks}-row "
                                    "neuron bank"),
        "neuron_write": (neuron_row, "as a neuron row read"),
        "pre_read": (pre_row, f"a {pre_bits}-bit row of the presynaptic copy"),
        "pre_write": (pre_row, "as a presynaptic row read"),
        "synapse_read": (syn_row, f"a {syn_bits}-bit row of a {c.synapses // banks}-row "
                                  "synapse bank"),
        "synapse_write": (syn_row, "as a synapse row read"),
        "neuron_update": (18 * wide + 12 * narrow,
                          f"the LIF tick: 18 adds, compares and shifts of {wide_bits} bits (V, "
                          "I, drive, saturation, threshold, reset) and 12 of "
                          f"{narrow_bits} bits (traces, count)"),
        "sop": (add(max(c.i_bits, c.w_bits + 6) + 2), "one accumulator add"),
        "elig_update": (2 * multiply(c.amp_bits, c.trace_bits) + 4 * add(product)
                        + 7 * add(c.e_bits),
                        f"A+ tr_pre and A- tr_post ({c.amp_bits} x {c.trace_bits} bits), "
                        f"their rounding shifts, the leak, two adds and the clamp of e"),
        "weight_update": (multiply(c.reward_bits, c.e_bits) + 2 * add(c.reward_bits + c.e_bits)
                          + 3 * add(c.w_bits),
                          f"R e ({c.reward_bits} x {c.e_bits} bits), its rounding shift, "
                          "the add and the clamp of w"),
    }
    per_event = dict.fromkeys(EVENTS, 0.0)
    how = dict.fromkeys(EVENTS, "not priced (see docs/energy.md)")
    for event, (pj, text) in rows.items():
        per_event[event], how[event] = pj, text
    return EnergyTable(per_event, how)


@dataclass(frozen=True)
class Energy:
    """pJ of a stretch of a run, in all and per event; ``nfu_pj``: the NFU's events."""

    pj: float
    by_event: dict[str, float]
    nfu_pj: float


def energy(events: dict[str, int], table: EnergyTable) -> Energy:
    """The energy of the ``events`` (counts) at the ``table``'s prices."""
    from spikekal.machine.activity import NFU_EVENTS

    by_event = {e: n * table.per_event.get(e, 0.0) for e, n in events.items()}
    return Energy(sum(by_event.values()), by_event,
                  sum(by_event.get(e, 0.0) for e in NFU_EVENTS))


STEP_MARK = "fx_step"   # the firmware's label at the start of every filter step


def phase_counters(firmware, steps: int, teacher: int):
    """ISS counters that snapshot the starts of step 0, ``teacher`` and the last step of a
    Spike-Kal (or KF/EKF) firmware: the teacher phase is steps 0 .. teacher - 1
    (``golden.teacher_end``), the trained filter steps teacher .. steps - 2 (the last
    step has no successor to end it)."""
    from spikekal.engines.iss.activity import Counters

    pc = _step_address(firmware)
    return Counters({pc: {0, min(teacher, steps - 1), steps - 1}})


@dataclass(frozen=True)
class PhaseEnergy:
    """The energy of one phase of a run: its steps, nJ per step in all and the NFU's part,
    and the events per step."""

    steps: int
    nj_per_step: float
    nfu_nj_per_step: float
    events_per_step: dict[str, float]


def phase_energy(counters, firmware, steps: int, teacher: int,
                 nfu=None) -> dict[str, PhaseEnergy]:
    """Per phase that has a step (``"teacher phase"``, ``"after training"``), its energy."""
    table = energy_table(nfu)
    taken = counters.snapshots[_step_address(firmware)]
    last = steps - 1
    out = {}
    for name, (a, b) in {"teacher phase": (0, min(teacher, last)),
                         "after training": (teacher, last)}.items():
        if b <= a or a not in taken or b not in taken:
            continue
        events = counters.events(taken[a], taken[b])
        spent = energy(events, table)
        out[name] = PhaseEnergy(b - a, spent.pj / 1000 / (b - a), spent.nfu_pj / 1000 / (b - a),
                                {e: n / (b - a) for e, n in events.items() if n})
    return out


def _step_address(firmware) -> int:
    for symbol in firmware.linked.symbols:
        if symbol.name == STEP_MARK:
            return symbol.value
    raise ValueError(f"the firmware has no {STEP_MARK} label")


def markdown_table(table: EnergyTable) -> str:
    """The priced events as the Markdown table of docs/energy.md (a test keeps the page's
    copy equal to this)."""
    lines = ["| event | pJ | made of |", "|---|---:|---|"]
    lines += [f"| `{event}` | {pj:.3f} | {table.how[event]} |"
              for event, pj in table.per_event.items() if pj]
    return "\n".join(lines)
