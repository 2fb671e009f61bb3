"""Helpers for the core and SoC tests: assemble a snippet, run it on the SoC under pysim."""
from spikekal.toolchain.asm import assemble
from spikekal.hw.pysim_engine import run
from spikekal.hw.soc import SoC
from spikekal.machine.memory_map import RAM_BASE

TEST_RAM = 16 * 1024  # small RAM: the simulator initialises every word at start-up

EXIT = """
    li t6, 0x10000004
    sw zero, 0(t6)
"""


def image(source: str):
    """(entry, segments) of an assembled snippet."""
    program = assemble([("test.s", source)], text_base=RAM_BASE)
    return program.entry, [(s.addr, bytes(s.data)) for s in program.sections
                           if s.kind != "bss" and s.data]


def run_asm(source: str, *, max_cycles: int = 5000, ram_size: int = TEST_RAM, nfu=None,
            **options):
    """Assemble ``source`` and run it on the SoC (with an NFU of config ``nfu``)."""
    entry, segments = image(source)
    return run(SoC(entry, segments, ram_size=ram_size, nfu=nfu), max_cycles, **options)


def final_registers(result) -> dict[int, int]:
    """Register values at the end of the run, from the retirement records' rd writes."""
    regs = {}
    for record in result.retired:
        if record.rd_addr and not record.trap:
            regs[record.rd_addr] = record.rd_wdata
    return regs


def retire_cycles(result, first_pc: int, count: int) -> list[int]:
    """Retirement cycles of ``count`` consecutive records starting at pc ``first_pc``."""
    records = result.retired
    start = next(i for i, r in enumerate(records) if r.pc == first_pc)
    return [r.cycle for r in records[start:start + count]]
