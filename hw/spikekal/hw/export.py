"""``spikekal export nfu|core|soc``: synthesisable Verilog of the gateware, for a user's own flow.

Amaranth's Verilog back end (the one the Verilator engine compiles) writes the design
as one file; every module is named with the ``spikekal_`` prefix. The ports are the
design's signature, flattened (``port__valid`` is member ``valid`` of ``port``), plus
``clk`` and ``rst`` (synchronous, active high); ``ports`` lists them with their meaning
and docs/hardware.md carries that list ("Taking the gateware away"; a test keeps the
two equal). The output is written whole or not at all (``spikekal.files.Outputs``).
"""
from __future__ import annotations

from dataclasses import dataclass

from spikekal.errors import UserError
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE

DESIGNS = ("nfu", "core", "soc")
MAX_SOC_RAM = 1 << 20     # an exported SoC's RAM is written out word by word (256K: seconds)
TOP_NAMES = {name: f"spikekal_{name}" for name in DESIGNS}

CLOCK_AND_RESET: dict[tuple[str, ...], str] = {
    ("clk",): "the clock; every register changes on its rising edge",
    ("rst",): "synchronous reset, active high: registers to their initial values (memories "
              "keep their contents)",
}
MEANINGS: dict[str, dict[tuple[str, ...], str]] = {
    "nfu": {
        ("port", "valid"): "an NFU instruction is offered (hold until `ready`)",
        ("port", "insn"): "its instruction word (the unit decodes opcode, funct3, funct7, imm)",
        ("port", "rs1"): "the rs1 operand value",
        ("port", "rs2"): "the rs2 operand value",
        ("port", "tag"): "the destination register number, returned with the result",
        ("port", "ready"): "the unit is idle: `valid` is accepted in this cycle",
        ("port", "result_valid"): "one-cycle pulse: the accepted instruction is complete",
        ("port", "result_tag"): "the tag it was issued with",
        ("port", "result"): "the value for rd",
        ("port", "result_write"): "rd is written (`nfu.tick`, `nfu.get.*`, `nfu.cfgr`)",
    },
    "core": {
        ("ibus", "addr"): "fetch address (the word is expected on `ibus__data` a cycle later)",
        ("ibus", "en"): "fetch this cycle (low while execute stalls)",
        ("ibus", "data"): "the instruction word fetched in the cycle before",
        ("dbus", "addr"): "data address (loads and stores the memory map allows)",
        ("dbus", "en"): "perform the access this cycle",
        ("dbus", "write"): "the access is a store",
        ("dbus", "wmask"): "byte lanes written of the word at `addr & ~3`",
        ("dbus", "wdata"): "store data, replicated into every lane",
        ("dbus", "rdata"): "load data of the access in the cycle before",
        ("nfu", "valid"): "an NFU instruction is offered (the NFU's `port__valid`)",
        ("nfu", "insn"): "its instruction word",
        ("nfu", "rs1"): "the rs1 operand value",
        ("nfu", "rs2"): "the rs2 operand value",
        ("nfu", "tag"): "the destination register number",
        ("nfu", "ready"): "the NFU takes `valid` this cycle",
        ("nfu", "result_valid"): "the NFU's result pulse",
        ("nfu", "result_tag"): "the tag of the result",
        ("nfu", "result"): "the value for rd",
        ("nfu", "result_write"): "rd is written",
        ("retire",): "the retirement record of the instruction in writeback "
                     "(`layouts.Retirement`, bit 0 valid; docs/core.md)",
        ("halted",): "the core has halted (exit, trap)",
    },
    "soc": {
        ("reset_pc",): "the first instruction's address (drive it; the RAM starts at "
                       "0x80000000)",
        ("retire",): "the retirement record (`layouts.Retirement`, bit 0 valid; docs/core.md)",
        ("cycles",): "clock cycles since reset",
        ("console_valid",): "the program stored a byte to the console (0x10000000)",
        ("console_data",): "that byte",
        ("trace_valid",): "the program stored a word to the host trace port (0x10000008)",
        ("trace_data",): "that word",
    },
}


@dataclass(frozen=True)
class Port:
    """One port of an exported top: Verilog name, direction, width, meaning."""

    name: str
    direction: str
    width: int
    meaning: str


def build(design: str, *, lanes: int = 1, ram_size: int | None = None, nfu: bool = True,
          program=None):
    """The Amaranth component of ``design`` (``nfu``, ``core`` or ``soc``). ``ram_size``:
    the memory map's RAM (core, soc); ``nfu`` False: a core or SoC without the unit;
    ``program``: ``(entry, segments)`` the SoC's RAM starts with."""
    from spikekal.machine.memory_map import DEFAULT_RAM_SIZE, RAM_BASE
    from spikekal.nfu.config import NFUConfig

    ram = ram_size or DEFAULT_RAM_SIZE
    config = NFUConfig(lanes=lanes)
    if design == "nfu":
        from spikekal.hw.nfu.unit import NFU
        return NFU(config)
    if design == "core":
        from spikekal.hw.core.core import Core
        from spikekal.hw.soc import memory_map
        return Core(memory_map(ram), reset_pc=RAM_BASE, nfu=nfu)
    if design == "soc":
        from spikekal.hw.soc import SoC
        entry, segments = program or (RAM_BASE, ())
        return SoC(entry, segments, ram_size=ram, nfu=config if nfu else None)
    raise UserError(f"no design {design!r}: choose one of {', '.join(DESIGNS)}")


def ports(design: str, component) -> list[Port]:
    """The Verilog ports of ``component`` exported as ``design``, clock and reset first."""
    from amaranth import Shape

    meanings = {**CLOCK_AND_RESET, **MEANINGS[design]}
    out = [Port(name[0], "input", 1, meanings[name]) for name in CLOCK_AND_RESET]
    for path, member in component.signature.members.flatten():
        if not member.is_port:
            continue
        out.append(Port("__".join(map(str, path)), "input" if member.flow.name == "In"
                        else "output", Shape.cast(member.shape).width, meanings[tuple(path)]))
    return out


def port_table(design: str, component) -> str:
    """The ports as the Markdown table of docs/hardware.md."""
    lines = ["| port | dir | bits | meaning |", "|---|---|---:|---|"]
    lines += [f"| `{p.name}` | {p.direction} | {p.width} | {p.meaning} |"
              for p in ports(design, component)]
    return "\n".join(lines)


def design_verilog(design: str, component) -> str:
    """The Verilog text of ``component``, top module ``TOP_NAMES[design]``. Amaranth names
    a submodule by its path, an escaped identifier (``\\spikekal_nfu.tick0``, with a
    ``$n`` suffix where two paths meet); each becomes a plain one
    (``spikekal_nfu__tick0``), which every tool reads and which still cannot clash with a
    user's modules."""
    import re

    from amaranth.back import verilog

    top = TOP_NAMES[design]
    text = verilog.convert(component, name=top, emit_src=False)
    return re.sub(rf"\\({re.escape(top)}(?:\.[\w$]+)+) ",
                  lambda found: re.sub(r"[.$]", "__", found[1]) + " ", text)


def export_verilog(design: str, *, lanes: int = 1, ram_size: int = DEFAULT_RAM_SIZE,
                   nfu: bool = True, program=None) -> tuple[str, list[Port]]:
    """(Verilog text, its ports) of ``design`` (``nfu``, ``core`` or ``soc``) at ``lanes``
    LANES, with ``ram_size`` bytes of RAM (core: its memory map; soc: its RAM, whose
    contents are written out: at most ``MAX_SOC_RAM``), with or without the NFU, the SoC's
    RAM starting with ``program`` (an ``(entry, segments)`` image)."""
    if design not in DESIGNS:
        raise UserError(f"unknown design {design!r}; choose one of {', '.join(DESIGNS)}")
    if design == "nfu" and (not nfu or program is not None):
        raise UserError("no NFU and a program apply to core and soc, not nfu")
    if program is not None and design != "soc":
        raise UserError("a program applies to soc only")
    if design == "soc" and ram_size > MAX_SOC_RAM:
        raise UserError(f"a RAM of {ram_size} bytes: at most {MAX_SOC_RAM // 1024}K for an "
                        "exported SoC (its RAM's contents are written into the Verilog)")
    component = build(design, lanes=lanes, ram_size=ram_size, nfu=nfu, program=program)
    return design_verilog(design, component), ports(design, component)
