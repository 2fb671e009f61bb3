"""Programs the pysim and Verilator SoC tests share: halts, ISS-equivalence programs,
engine cases, and the ISS's commit trace of a program (tests/hw/test_soc.py states
what each checks)."""
from spikekal.hw.core.layouts import Halt
from spikekal.machine.memory_map import RAM_BASE
from spikekal.engines.iss import Machine, run as iss_run
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel
from tests.support.core_asm import EXIT, TEST_RAM, image

PRINT_AFTER = """
    li t5, 0x10000000
    li t4, 0x21
    sb t4, 0(t5)
"""

HALTS = {
    "ecall-exit": ("li a0, 7\nli a7, 93\nhalt: ecall", Halt.ECALL_EXIT, 7),
    "ecall-other": ("li a7, 1\nhalt: ecall", Halt.ECALL, 1),
    "ebreak": ("halt: ebreak", Halt.EBREAK, 0),
    "illegal-word": ("halt: .word 0xffffffff", Halt.ILLEGAL, 0xFFFF_FFFF),
    "misaligned-load": ("la t0, data\nhalt: lw a0, 2(t0)", Halt.MISALIGNED_LOAD, "data+2"),
    "misaligned-store": ("la t0, data\nhalt: sh a0, 1(t0)", Halt.MISALIGNED_STORE, "data+1"),
    "misaligned-target": ("la t0, data\nhalt: jalr ra, 2(t0)", Halt.MISALIGNED_FETCH,
                          "data+2"),
    "misaligned-branch": ("halt: beq zero, zero, .+6", Halt.MISALIGNED_FETCH, "halt+6"),
    "bus-error-load": ("halt: lw a0, 0(zero)", Halt.BUS_ERROR_LOAD, 0),
    "bus-error-store": ("li t0, 0x20000000\nhalt: sw a0, 0(t0)", Halt.BUS_ERROR_STORE,
                        0x2000_0000),
    "host-device-load": ("li t0, 0x10000000\nhalt: lw a0, 0(t0)", Halt.BUS_ERROR_LOAD,
                         0x1000_0000),
    "byte-exit-store": ("li t0, 0x10000004\nhalt: sb a0, 0(t0)", Halt.BUS_ERROR_STORE,
                        0x1000_0004),
    "past-ram-end": (f"li t0, {RAM_BASE + TEST_RAM:#x}\nhalt: lw a0, 0(t0)",
                     Halt.BUS_ERROR_LOAD, RAM_BASE + TEST_RAM),
}

PROGRAMS = {
    "loop-with-memory": """
        la s0, data
        li s1, 20
        li a0, 0
    loop:
        lw t0, 0(s0)
        add a0, a0, t0
        slli t1, a0, 3
        xor t0, t0, t1
        sw t0, 0(s0)
        sb a0, 5(s0)
        lbu t2, 5(s0)
        lh t3, 4(s0)
        add a0, a0, t2
        mul t4, a0, t3
        addi s1, s1, -1
        bnez s1, loop
        rdcycle a1
        rdinstret a2
        li t0, 0x10000000
        sb a0, 0(t0)
        li a7, 93
        ecall
        .data
    data: .word 0x1234, 0x8001
    """,
    "calls-and-division": """
        li s0, 1000
        li s1, -7
        call f
        call f
        rdcycle a3
        li t0, 0x10000004
        sw a0, 0(t0)
    f:  div a0, s0, s1
        rem a1, s0, s1
        divu a2, s0, zero
        add a0, a0, a1
        blt a0, zero, 1f
        addi a0, a0, 1
    1:  ret
    """,
    "trap-after-work": """
        li t0, 5
        mulh t1, t0, t0
        csrr t2, instret
        ebreak
    """,
}


def iss_trace(source: str, nfu: NFUConfig | None = None, console=None):
    """(rows, outcome, host trace) of ``source`` on the ISS with its default timing model."""
    entry, segments = image(source)
    machine = Machine(TEST_RAM, nfu=NFUModel(nfu) if nfu else None, console=console)
    machine.load(entry, segments)
    rows: list[tuple] = []
    outcome = iss_run(machine, trace=rows)
    return rows, outcome, machine.host_trace


NFU_PROGRAM = """
    li t2, 150000
    nfu.cfgw t2, 16          # V_TH
    nfu.cfgw zero, 32        # layer 0: pre 0..5, post 8..15, weights at 0
    li t2, 6
    nfu.cfgw t2, 33
    li t2, 8
    nfu.cfgw t2, 34
    nfu.cfgw t2, 35
    nfu.cfgw zero, 36
    li s0, 0
    li s1, 8
    li t0, 40000
    li a0, 0
1:  nfu.set.v a0, t0
    nfu.inject a0, t0
    slli t0, t0, 1
    addi a0, a0, 1
    bne a0, s1, 1b
    nfu.get.v a2, s1
    addi a3, a2, 1
    nfu.tick a5, s0, s1
    add a6, a5, a5
    nfu.tick a5, s0, s1
    nfu.get.cnt a4, s0
    nfu.get.v a2, s0
    nfu.prop zero, a5
    nfu.elig zero
    li t3, 9
    li t4, 100
    nfu.reward t3, t4
    nfu.get.w a1, t3
    nfu.cfgr a7, 0
    li t0, 0x10000004
    sw a5, 0(t0)
"""

ENGINE_CASES = {
    "exit": (PROGRAMS["calls-and-division"], {}),
    "ecall-exit": (PROGRAMS["loop-with-memory"], {}),
    "illegal-csr": ("li t0, 1\ncsrw cycle, t0", {}),
    "bus-error": ("li t0, 4\nlw a0, 0(t0)", {}),
    "misaligned-fetch": ("la t0, 1f\njalr 2(t0)\n1: nop", {}),
    "max-cycles": ("li a0, 0\n1: addi a0, a0, 1\nj 1b", {"max_cycles": 300}),
    "max-insns": ("li a0, 0\n1: addi a0, a0, 1\nj 1b", {"max_insns": 77}),
    "nfu": (NFU_PROGRAM, {"lanes": 2}),
    "misaligned-entry": ("nop" + EXIT, {"entry_offset": 2}),
    # writes in back-to-back cycles (the same byte twice, two trace words), after a
    # quiet stretch, and a console byte in the cycle before the exit store
    "host-writes": ("""
        li t0, 0x10000000
        li t1, 'l'
        li t2, 0x1234
        li a0, 40
    1:  addi a0, a0, -1
        bnez a0, 1b
        sb t1, 0(t0)
        sb t1, 0(t0)
        sw t2, 8(t0)
        sw t2, 8(t0)
        li a0, 30
    2:  addi a0, a0, -1
        bnez a0, 2b
        sb t2, 0(t0)
        sw zero, 4(t0)
    """, {}),
    "max-insns-after-writes": ("""
        li t0, 0x10000000
        li t1, 'x'
        sb t1, 0(t0)
    1:  addi a0, a0, 1
        j 1b
    """, {"max_insns": 200}),
}
