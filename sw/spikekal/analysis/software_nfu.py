"""The software NFU's cycles per operation beside the NFU's, from the ISS timing model
(docs/firmware.md, "Software NFU"): ``python -m spikekal.analysis.software_nfu``."""
from __future__ import annotations

from typing import Any

from spikekal.nfu.bench import BENCH_REGISTERS
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.registers import index_of
from spikekal.nfu.software.abi import ROWS, call
from spikekal.nfu.software.library import library

# Spike-Kal-sized network on the 64-neuron unit: layer 0 = neurons 0-1 -> 2-5 (2 x 4),
# layer 1 = neurons 0-1 -> 6-8 (2 x 3), reset by subtraction as the Spike-Kal firmware uses.
_SETUP = [*BENCH_REGISTERS.items(), ("K_IV", 1), ("LR_SHIFT", 4), ("RESET_MODE", 1),
          ("L0_PRE_BASE", 0), ("L0_PRE_COUNT", 2), ("L0_POST_BASE", 2), ("L0_POST_COUNT", 4),
          ("L0_W_BASE", 0), ("L1_PRE_BASE", 0), ("L1_PRE_COUNT", 2), ("L1_POST_BASE", 6),
          ("L1_POST_COUNT", 3), ("L1_W_BASE", 2)]


def _quiet(n: int) -> list[tuple]:
    """Neurons 0 .. n-1 below threshold with traces and currents to decay."""
    return [step for k in range(n) for step in (
        ("set_v", k, 100 + 10 * k), ("set_i", k, 40 - 9 * k), ("set_bias", k, 20),
        ("set_tr", k, 300), ("set_dec", k, 500), ("set_spk", k, 0))]


def _firing(n: int) -> list[tuple]:
    """Neurons 0 .. n-1 about to fire."""
    return [step for k in range(n) for step in (("set_v", k, 990), ("set_bias", k, 900))]


# (operation, case, setup steps, measured step); a step is (key, rs1, rs2[, imm])
CYCLE_CASES: tuple[tuple[str, str, list[tuple], tuple[Any, ...]], ...] = (
    ("tick", "5 neurons, none spikes", _quiet(5), ("tick", 0, 5)),
    ("tick", "5 neurons, all spike", _firing(5), ("tick", 0, 5)),
    ("tick", "9 neurons, none spikes", _quiet(9), ("tick", 0, 9)),
    ("tick", "9 neurons, all spike", _firing(9), ("tick", 0, 9)),
    ("prop", "2 -> 3, 1 spike", [], ("prop", 1, 0b01)),
    ("prop", "2 -> 3, 2 spikes", [], ("prop", 1, 0b11)),
    ("prop", "2 -> 4, 2 spikes", [], ("prop", 0, 0b11)),
    ("prop", "2 -> 3, no spike", [], ("prop", 1, 0)),
    ("elig", "2 x 3, no pre spike", [("set_spk", 0, 0), ("set_spk", 1, 0), ("set_spk", 6, 1)],
     ("elig", 1, 0)),
    ("elig", "2 x 3, both pre spike", [("set_spk", 0, 1), ("set_spk", 1, 1)], ("elig", 1, 0)),
    ("reward", "2 pre rows", [("set_e", 2 * 8 + 1, -40), ("set_e", 3 * 8 + 1, 25)],
     ("reward", 1 | 1 << 8, 300)),
    ("inject", "", [], ("inject", 3, 5000)),
    ("clear", "9 neurons", [], ("clear", 0, 9)),
    ("get_dec", "", [], ("get_dec", 7, 0)),
    ("set_w", "", [], ("set_w", 17, -300)),
    ("cfgr", "", [], ("cfgr", 0, 0, index_of("V_TH"))),
    ("cfgw", "", [], ("cfgw", 1200, 0, index_of("V_TH"))),
)


def _scenario(soft: bool) -> str:
    """One program running every case: setup, then the measured step between two rdcycle;
    each measurement (cycles between them minus the first rdcycle's) goes to the trace port."""
    from spikekal.machine.memory_map import HOST_BASE

    lines = ["    .text", "    .globl _start", "_start:", f"    li s0, {HOST_BASE}"]

    def step(key, rs1, rs2, imm=0, *, measure=False):
        row = ROWS[key]
        lines.extend([f"    li a0, {rs1}", f"    li a1, {rs2}"])
        if measure:
            lines.append("    rdcycle s6")
        if soft:
            lines.extend("    " + x for x in call(key, "a0" if "rd" in row.operands else None,
                                                  "a0", "a1", imm if "imm" in row.operands
                                                  else None))
        else:
            names = {"rd": "a0", "rs1": "a0", "rs2": "a1", "imm": str(imm)}
            lines.append(f"    {row.name} " + ", ".join(names[o] for o in row.operands))
        if measure:
            lines.extend(["    rdcycle s7", "    sub s7, s7, s6", "    addi s7, s7, -1",
                          "    sw s7, 8(s0)"])

    for name, value in _SETUP:
        step("cfgw", value, 0, index_of(name))
    for k, w in enumerate((400, -120, 250, 90, 300, -60, 180, 220, 500, -30, 140, 75)):
        step("set_w", (k // 4) * 8 + k % 4, w)          # rows 0-2, columns 0-3
    for _, _, setup, measured in CYCLE_CASES:
        for s in setup:
            step(*s)
        step(*measured, measure=True)
    lines += ["    li a0, 0", "    li a7, 93", "    ecall"]
    return "\n".join(lines) + "\n"


def cycle_table(config: NFUConfig | None = None) -> list[tuple[str, str, int, int, int, str]]:
    """(operation, case, soft cycles, NFU cycles at LANES 1 and 8, latency formula) per case
    of ``CYCLE_CASES``, from the ISS timing model: each figure is the cycles between the
    rdcycle before and after the ``call`` (operands already in a0/a1, result in a0) or the
    NFU instruction."""
    from dataclasses import replace

    from spikekal.toolchain.asm import assemble
    from spikekal.engines.iss import Machine, run
    from spikekal.nfu.semantics import NFUModel

    config = config or NFUConfig()
    measured = {}
    for label, soft, lanes in (("soft", True, 1), ("nfu1", False, 1), ("nfu8", False, 8)):
        c = replace(config, lanes=lanes)
        sources = [("cycles.s", _scenario(soft))] + ([("nfu_soft.s", library(c))] if soft else [])
        program = assemble(sources)
        m = Machine(nfu=None if soft else NFUModel(c))
        m.load(program.entry, [program.image()])
        outcome = run(m)
        if outcome.reason != "exit":
            raise RuntimeError(f"cycle scenario ({label}): {outcome.message()}")
        measured[label] = m.host_trace
    return [(name, case, soft, nfu1, nfu8, ROWS[measured_step[0]].extra["latency"])
            for (name, case, _, measured_step), soft, nfu1, nfu8
            in zip(CYCLE_CASES, measured["soft"], measured["nfu1"], measured["nfu8"], strict=True)]


def format_cycle_table(rows) -> str:
    """The cycle table as docs/firmware.md shows it (markdown)."""
    out = ["| operation | case | soft (cycles) | NFU, LANES 1 | NFU, LANES 8 | NFU latency "
           "| soft / NFU (LANES 1) |", "|---|---|---|---|---|---|---|"]
    for name, case, soft, nfu1, nfu8, formula in rows:
        out.append(f"| `{ROWS[name].name}` | {case} | {soft} | {nfu1} | {nfu8} | "
                   f"`{formula}` | {soft / nfu1:.1f} |")
    return "\n".join(out)


def main(argv=None) -> int:
    """Print the cycle table of the software NFU against the NFU (docs/firmware.md)."""
    import argparse

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.parse_args(argv)
    print("Cycles per operation, ISS timing model (the RTL core's), default NFUConfig "
          "(64 neurons);")
    print("NFU: 1 issue cycle + the latency; soft: call .. ret, operands in a0/a1.")
    print(format_cycle_table(cycle_table()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
