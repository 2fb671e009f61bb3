"""The execute stage's halt decision: every trap and the exit store, in priority order.

Priority: fetch bus error, illegal instruction (no table row, an NFU row without an
NFU, a CSR that is not a counter, or a read-only one written), ebreak, ecall (exit
when a7 = ``ECALL_EXIT``), misaligned jump or branch target, misaligned load/store,
load/store bus error, exit store. All are known in execute, so a halt is precise:
nothing younger has any effect. The causes and their texts are ``iss.outcome.Cause``.
"""
from amaranth import Mux

from spikekal.hw.core.layouts import Halt, Unit
from spikekal.isa.table import ECALL_EXIT
from spikekal.machine.outcome import Illegal


def misaligned_target(target):
    """Whether a jump or taken branch to ``target`` traps: the only trap such an
    instruction takes that depends on what it computes (bit 1; bit 0 is cleared). Its
    other traps (fetch error, illegal) are decided with the rest of the halt; fetch may
    steer on this condition alone, since nothing younger than a halting instruction
    takes effect."""
    return target[1]


def _conditions(memory_map, fx, addr, target, redirect, csr_known, csr_writes):
    """The trap conditions of ``fx``, as a dict of named expressions."""
    dec, insn = fx.dec, fx.insn
    unit = dec.unit
    size = insn[12:14]
    is_load = unit == Unit.LOAD
    is_store = unit == Unit.STORE
    misaligned = ((size == 1) & addr[0]) | ((size == 2) & (addr[:2] != 0)) | (size == 3)
    read_only = insn[30:32] == 3                 # CSR numbers 0xCxx (privileged spec 2.1)
    ok = memory_map.access_ok(addr, is_store, size)
    return {
        "fetch": fx.ferr,
        "illegal": (unit == Unit.ILLEGAL) | ((unit == Unit.CSR) & (
            ~csr_known | (csr_writes & read_only))),
        "system": unit == Unit.SYSTEM,
        "target": redirect & misaligned_target(target),
        "misaligned": (is_load | is_store) & misaligned,
        "bus": (is_load | is_store) & ~ok,
    }


def decide_halt(m, memory_map, fx, rs1, rs2, addr, target, redirect, csr_known, csr_writes,
                halt, value, trap):
    """Drive ``halt``, ``value`` and ``trap`` for the instruction ``fx`` in module ``m``.

    One if/elif chain, so each condition is evaluated once. ``value``: the exit code
    (EXIT: the stored word, ECALL_EXIT: a0), a7 (ECALL), the faulting address
    (misaligned and bus errors; the pc for a fetch error), the instruction word
    (ILLEGAL), else 0. For ecall, ``rs1``/``rs2`` carry a7/a0. ``trap``: any halt but
    the exit store.
    """
    dec, insn = fx.dec, fx.insn
    is_load = dec.unit == Unit.LOAD
    is_store = dec.unit == Unit.STORE
    c = _conditions(memory_map, fx, addr, target, redirect, csr_known, csr_writes)
    rules = [                                    # (condition, reason, value), first wins
        (c["fetch"], Halt.BUS_ERROR_FETCH, fx.pc),
        (c["illegal"], Halt.ILLEGAL, insn),
        (c["system"] & ~dec.is_ecall, Halt.EBREAK, 0),
        (dec.is_ecall & (rs1 == ECALL_EXIT), Halt.ECALL_EXIT, rs2),
        (dec.is_ecall, Halt.ECALL, rs1),
        (c["target"], Halt.MISALIGNED_FETCH, target),
        (c["misaligned"], Mux(is_load, Halt.MISALIGNED_LOAD, Halt.MISALIGNED_STORE), addr),
        (c["bus"], Mux(is_load, Halt.BUS_ERROR_LOAD, Halt.BUS_ERROR_STORE), addr),
    ]
    for index, (cond, why, val) in enumerate(rules):
        with (m.If if index == 0 else m.Elif)(cond):
            m.d.comb += [halt.eq(why), value.eq(val), trap.eq(1)]
    with m.Elif(memory_map.is_exit(addr, is_store, insn[12:14])):
        m.d.comb += [halt.eq(Halt.EXIT), value.eq(rs2)]


def why_illegal(dec, csr_known):
    """The ``Illegal`` code of the instruction decoded as ``dec``, for when it halts as
    ILLEGAL: an NFU row without an NFU, a CSR access (to a CSR that is not a counter,
    or a write to a read-only one) or a word no table row matches."""
    csr = Mux(csr_known, Illegal.CSR_READ_ONLY, Illegal.CSR_MISSING)
    return Mux(dec.nfu, Illegal.NO_NFU, Mux(dec.unit == Unit.CSR, csr, Illegal.NO_ROW))
