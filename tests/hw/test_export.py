"""``spikekal export``: docs/hardware.md's port tables against the designs' signatures, the
Verilog's module headers against those ports, usage errors, outputs whole or absent; slow:
every design's Verilog through Verilator's lint, and a SoC that carries a program."""
import gc
import re
import subprocess
import warnings
from pathlib import Path

import pytest
from amaranth.hdl import UnusedElaboratable

from spikekal.commands.cli import main
from spikekal.hw.export import DESIGNS, TOP_NAMES, build, design_verilog, port_table, ports

DOCS = Path(__file__).resolve().parents[2] / "docs" / "hardware.md"
SMALL_RAM = 4096


def signature_ports(design: str) -> dict[str, tuple[str, int]]:
    """name -> (direction, width) of ``ports``, from a design built for its signature only
    (never elaborated, so its unused-elaboratable warnings are silenced here)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnusedElaboratable)
        component = build(design, ram_size=SMALL_RAM)
        found = {p.name: (p.direction, p.width) for p in ports(design, component)}
        del component
        gc.collect()
    return found


def header_ports(text: str, top: str) -> dict[str, tuple[str, int]]:
    """name -> (direction, width) of the top module's port declarations in Verilog text."""
    body = re.search(rf"^module {top}\(.*?\);(.*?)^endmodule", text, re.S | re.M)
    assert body, f"no module {top}"
    return {name: (direction, int(msb) + 1 if msb else 1) for direction, msb, name in
            re.findall(r"^\s*(input|output)\s*(?:\[(\d+):0\])?\s*(\w+);", body[1], re.M)}


@pytest.mark.parametrize("design", DESIGNS)
def test_the_docs_list_every_port_of_every_design(design):
    with warnings.catch_warnings():     # built for its signature only, never elaborated
        warnings.simplefilter("ignore", UnusedElaboratable)
        component = build(design, ram_size=SMALL_RAM)
        table = port_table(design, component)
        del component
        gc.collect()
    assert table in DOCS.read_text(), (
        f"docs/hardware.md's port table of {design} differs from its signature: paste "
        f"spikekal.hw.export.port_table({design!r}, build({design!r}))")


@pytest.mark.slow
def test_the_nfu_verilog_has_the_documented_ports_and_plain_module_names(tmp_path):
    out = tmp_path / "nfu.v"
    assert main(["export", "nfu", "-o", str(out)]) == 0
    text = out.read_text()
    assert header_ports(text, "spikekal_nfu") == signature_ports("nfu")
    modules = re.findall(r"^module (\S+?)\s*\(", text, re.M)
    assert modules[0] == "spikekal_nfu" and len(modules) > 5
    assert all(re.fullmatch(r"spikekal_nfu(__\w+)?", name) for name in modules), modules


@pytest.mark.parametrize(("argv", "says"), [
    (["nfu", "--no-nfu"], "apply to core and soc"),
    (["core", "--program", "x.elf"], "soc only"),
    (["soc", "--ram-size", "2M"], "at most 1024K"),
    (["core", "--ram-size", "12x"], "--ram-size"),
])
def test_usage_errors_say_what_is_wrong(argv, says, tmp_path, capsys):
    out = tmp_path / "x.v"
    assert main(["export", *argv, "-o", str(out)]) == 2
    assert says in capsys.readouterr().err
    assert not out.exists()


def test_an_output_in_a_missing_folder_is_refused_before_any_work(tmp_path, capsys):
    assert main(["export", "core", "-o", str(tmp_path / "missing" / "core.v")]) == 2
    assert "-o" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("design", ("core", "soc"))
def test_verilator_lints_each_export(design, verilator, tmp_path):
    from spikekal.hw.verilator.tools import verilator as tool

    component = build(design, ram_size=SMALL_RAM)
    text = design_verilog(design, component)
    assert header_ports(text, TOP_NAMES[design]) == {
        p.name: (p.direction, p.width) for p in ports(design, component)}
    source = tmp_path / f"{design}.v"
    source.write_text(text)
    found = tool()
    done = subprocess.run([found.executable, "--lint-only", "-Wno-fatal", "-Wno-lint",
                           "--top-module", TOP_NAMES[design], str(source)],
                          capture_output=True, text=True, env=found.env(), timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]


@pytest.mark.slow
def test_a_soc_carries_its_program(tmp_path):
    from spikekal.toolchain.asm import assemble
    from spikekal.toolchain.elf import elf_bytes

    program = assemble([("p.s", "_start: li a0, 0x5a5a1234\nli a7, 93\necall\n")])
    elf = tmp_path / "p.elf"
    elf.write_bytes(elf_bytes(program.entry, program.sections, program.symbols))
    out = tmp_path / "soc.v"
    assert main(["export", "soc", "--program", str(elf), "--ram-size", "8K",
                 "-o", str(out)]) == 0
    first = int.from_bytes(program.sections[0].data[:4], "little")
    assert f"ram[0] = 32'd{first};" in out.read_text()
    assert main(["export", "soc", "--program", str(elf), "-o", str(elf)]) == 2   # its input
    assert elf.read_bytes()[:4] == b"\x7fELF"
