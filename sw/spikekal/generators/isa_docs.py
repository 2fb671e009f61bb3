"""Generate the instruction and register tables of docs/isa.md from the ISA table.

The tables sit between ``<!-- BEGIN GENERATED: name -->`` and
``<!-- END GENERATED: name -->`` markers; everything else in the file is prose.
``python -m spikekal.generators.isa_docs [PATH]`` rewrites the file in place (default
``docs/isa.md`` under the current directory: the docs belong to the repository,
not to the installed package); a test fails when the committed file differs
from what this module renders.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

from spikekal.isa.table import (NEURON_FIELDS, NFU, RV32I, RV32M, SYNAPSE_FIELDS, ZICSR, Instr,
                                insn_form)
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.registers import LAYER_BASE, LAYER_STRIDE, register_map

DOC_PATH = Path("docs") / "isa.md"
_SECTION = re.compile(r"(<!-- BEGIN GENERATED: (\S+) -->\n)(.*?)(<!-- END GENERATED: \2 -->)",
                      re.S)


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _bits(value: int | None, width: int) -> str:
    return "-" if value is None else f"`{value:0{width}b}`"


def _base_rows(rows: list[Instr]) -> list[list[str]]:
    out = []
    for r in rows:
        f7 = _bits(r.funct12, 12) if r.funct12 is not None else _bits(r.funct7, 7)
        out.append([f"`{r.name}`", r.fmt, f"`{r.opcode:07b}`", _bits(r.funct3, 3), f7,
                    ", ".join(r.operands) or "-", r.summary])
    return out


def base_table(rows: list[Instr]) -> str:
    """RV32 rows: mnemonic, format, opcode, funct3, funct7 (or funct12), operands, summary."""
    return _table(["mnemonic", "fmt", "opcode", "funct3", "funct7 / funct12", "operands",
                   "operation"], _base_rows(rows))


def nfu_table() -> str:
    """Xnfu rows with their fixed fields, GNU ``.insn`` form and latency formula."""
    rows = [[f"`{r.name}`", ", ".join(r.operands), r.fmt, f"{r.opcode:#04x}", str(r.funct3),
             "-" if r.funct7 is None else str(r.funct7), f"`{insn_form(r)}`",
             f"`{r.extra['latency']}`", r.summary] for r in NFU]
    return _table(["mnemonic", "operands", "fmt", "opcode", "funct3", "funct7", "GNU as",
                   "latency (cycles)", "operation"], rows)


def field_table(config: NFUConfig = NFUConfig()) -> str:
    """Neuron and synapse fields: id (funct7), width and range in the default configuration."""
    rows = []
    for kind, names, ranges in (("neuron", NEURON_FIELDS, config.neuron_field_ranges()),
                                ("synapse", SYNAPSE_FIELDS, config.synapse_field_ranges())):
        for fid, (name, (lo, hi)) in enumerate(zip(names, ranges, strict=True)):
            signed = lo < 0
            width = (hi - lo).bit_length()
            rows.append([kind, f"`{name}`", str(fid), f"{'s' if signed else 'u'}{width}",
                         f"{lo} .. {hi}"])
    return _table(["memory", "field", "id (funct7)", "width (default)", "range (default)"], rows)


def register_table(config: NFUConfig = NFUConfig()) -> str:
    """Configuration registers of the default configuration (layer 0 shown; others +8 each)."""
    rows = []
    for index, reg in sorted(register_map(config).items()):
        if index >= LAYER_BASE + LAYER_STRIDE:
            continue
        rng = "-" if reg.kind == "ro" else f"{reg.lo} .. {reg.hi}"
        rows.append([str(index), f"`{reg.name}`", reg.kind, rng,
                     str(reg.reset), reg.text])
    return _table(["index", "name", "access", "range (default config)", "reset", "meaning"],
                  rows)


def sections() -> dict[str, str]:
    """Every generated section of docs/isa.md by marker name."""
    return {
        "rv32i": base_table(RV32I),
        "zicsr": base_table(ZICSR),
        "rv32m": base_table(RV32M),
        "nfu-instructions": nfu_table(),
        "nfu-fields": field_table(),
        "nfu-registers": register_table(),
    }


def render(text: str) -> str:
    """``text`` with every generated section replaced by its current rendering."""
    generated = sections()
    missing = set(generated) - {m.group(2) for m in _SECTION.finditer(text)}
    if missing:
        raise ValueError(f"docs/isa.md lacks generated sections: {sorted(missing)}")
    return _SECTION.sub(lambda m: m.group(1) + generated[m.group(2)] + m.group(4), text)


def main(argv: list[str] | None = None) -> int:
    """Rewrite docs/isa.md (or the path given) with freshly generated tables."""
    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else DOC_PATH
    try:
        text = path.read_text()
    except OSError as exc:
        print(f"spikekal.generators.isa_docs: error: cannot read {path}: {exc.strerror} "
              "(run from the repository root or give the path)", file=sys.stderr)
        return 2
    new = render(text)
    if new != text:
        path.write_text(new)
        print(f"updated {path}")
    else:
        print(f"{path} is up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
