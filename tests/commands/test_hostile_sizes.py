"""Hostile sizes: programs with very many labels or branches, addresses past 32 bits,
decompression bombs and huge text traces, errors that would repeat thousands of times,
and a long filter run.

One test per row of the "Sizes" table of docs/robustness.md. Time and memory are held
by the fuzzing bound (``tests.support.fuzzing.bounded``: 30 s, 256 MiB of resident
size) on inputs that took minutes or gigabytes before, called without arguments so
that none of them is the one in eight it traces (seven times slower); the figures
themselves are measured by commands (docs/robustness.md gives them), not here.
"""
import io
import os
import struct
import zipfile

import numpy as np
import pytest

from spikekal.toolchain.asm import assemble
from spikekal.commands.cli import main
from spikekal.toolchain.disasm import disassemble_file, source_text
from spikekal.toolchain.elf import elf_bytes
from spikekal.machine.memory_map import RAM_BASE
from spikekal.machine.trace import TRACE_DTYPE, TraceWriter
from tests.support.fuzzing import bounded


def run(capfd, *argv):
    status = main([str(a) for a in argv])
    out, err = capfd.readouterr()
    return status, out, err


def one_error(status, err, prog, expected):
    assert (status, err) == (2, f"spikekal {prog}: error: {expected}\n")


def labels_elf(path, labels: int):
    """``labels`` labels on nops, with data words (mapping symbols) among them."""
    body = "".join(f"l{i}: nop\n" + (".word 0x1234\n" if i % 500 == 7 else "")
                   for i in range(labels))
    program = assemble([("l.s", ".globl _start\n_start:\n" + body + "j _start\n")],
                       ram_size=4 << 20)
    path.write_bytes(elf_bytes(program.entry, program.sections, program.symbols))
    return path


def branches_elf(path, branches: int):
    """``branches`` branches, each to a new synthetic label (``L_<address>``)."""
    body = "beq a0, a1, . + 8\n" * branches
    program = assemble([("b.s", ".globl _start\n_start:\n" + body + "j _start\n")],
                       ram_size=4 << 20)
    path.write_bytes(elf_bytes(program.entry, program.sections, program.symbols))
    return path, program


# ---- disassembly of many labels and branches ----------------------------------------------

def test_disasm_of_many_labels_and_data_matches_objdump(binutils, tmp_path):
    from tests.support.gnu import assert_matches_objdump

    body = "".join(f"l{i}: nop\n" + (".word 0x1234\n" if i % 50 == 7 else "")
                   for i in range(2000))
    elf = binutils.link([("l.s", ".globl _start\n_start:\n" + body + "j _start\n")], tmp_path,
                        "l.elf")
    assert_matches_objdump(binutils, elf, aliases=True)


def test_disasm_asm_of_many_branches_assembles_to_the_same_bytes(tmp_path):
    path, program = branches_elf(tmp_path / "b.elf", 2000)
    text = source_text(path)
    assert text.count(":\n") == 2000          # _start and 1,999 targets (the last is past the end)
    again = assemble([("again.s", text)], ram_size=4 << 20)
    assert again.image() == program.image()


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["labels", "branches"])
def test_disasm_of_60000_labels_or_branches_is_bounded(tmp_path, kind):
    """60,000 of either took minutes (quadratic); the bound is the fuzzers' 30 s."""
    if kind == "labels":
        path = labels_elf(tmp_path / "l.elf", 60_000)
        text = bounded(lambda: disassemble_file(path))
        assert text.count(">:\n") == 60_000      # _start and l0 share an address: one label
    else:
        path, _ = branches_elf(tmp_path / "b.elf", 60_000)
        text = bounded(lambda: source_text(path))
        assert text.count(":\n") == 60_000


@pytest.mark.parametrize("argv_tail, message", [
    (["--raw", "--base", "0xfffffffe"], "--base 0xfffffffe: the 8-byte image would run past "
                                        "the 32-bit address space"),
    (["--raw", "--base", "0xfffffff8"], None),
])
def test_disasm_addresses_stay_within_32_bits(tmp_path, capfd, argv_tail, message):
    raw = tmp_path / "x.bin"
    raw.write_bytes(bytes.fromhex("13000000") * 2)
    status, out, err = run(capfd, "disasm", raw, *argv_tail)
    if message is None:
        assert status == 0 and "fffffffc:\t00000013" in out and "100000000" not in out
    else:
        one_error(status, err, "disasm", message)


def test_a_section_past_the_address_space_is_refused(tmp_path, capfd):
    program = assemble([("p.s", "nop\nnop\n")])
    data = bytearray(elf_bytes(program.entry, program.sections, program.symbols))
    shoff, shnum = struct.unpack_from("<I", data, 32)[0], struct.unpack_from("<H", data, 48)[0]
    for k in range(shnum):                      # move the text section to 0xfffffffc
        header = shoff + 40 * k
        if struct.unpack_from("<I", data, header + 12)[0] == RAM_BASE:
            struct.pack_into("<I", data, header + 12, 0xFFFF_FFFC)
    path = tmp_path / "high.elf"
    path.write_bytes(bytes(data))
    for argv in (["disasm", path], ["disasm", "--asm", path]):
        one_error(*run(capfd, *argv)[::2], "disasm", f"{path}: section .text at 0xfffffffc: 8 "
                                                     "bytes run past the 32-bit address space")


# ---- traces: bombs, huge files, streaming ---------------------------------------------------

def npz_claiming(path, **claims):
    """An .npz trace whose parts' headers claim the given shapes (the data cut short)."""
    good = io.BytesIO()
    np.savez(good, records=np.zeros(2, dtype=TRACE_DTYPE), outcome=np.array(""),
             host_trace=np.zeros(0, dtype="<u4"))
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(path, "w") as out:
        for name in src.namelist():
            data = src.read(name)
            key = name.removesuffix(".npy")
            if key in claims:
                dtype, shape = claims[key]
                header = io.BytesIO()
                np.lib.format.write_array_header_1_0(header, {
                    "descr": np.lib.format.dtype_to_descr(np.dtype(dtype)),
                    "fortran_order": False, "shape": shape})
                data = header.getvalue() + bytes(64)
            out.writestr(name, data, compress_type=zipfile.ZIP_DEFLATED)
    return path


@pytest.mark.parametrize("claims, message", [
    (dict(host_trace=("<u4", (1 << 30,))), "host_trace would take 4294967296 bytes; at most "
                                           "67108864 are read"),
    (dict(outcome=("<U1048576", ())), "outcome would take 4194304 bytes; at most 1048576 are "
                                      "read"),
    (dict(records=(TRACE_DTYPE, (1 << 30,))), "records ends after 64 of 2359296 bytes"),
])
def test_an_npz_claiming_huge_parts_is_refused_unread(tmp_path, capfd, claims, message):
    reference = tmp_path / "ref.npz"
    writer = TraceWriter(npz=reference)
    writer.close(None, [])
    bomb = npz_claiming(tmp_path / "bomb.npz", **claims)
    one_error(*run(capfd, "compare", bomb, bomb)[::2], "compare",
              f"{bomb}: not a commit-trace .npz ({message})")


@pytest.mark.slow
def test_a_decompression_bomb_is_compared_in_bounded_memory(tmp_path, capfd):
    """A 1 MB archive of 20 million zero records (720 MB expanded; the issue's 2.1 MB one
    expanded to 2.1 GB) compared with itself, to its end: memory stays that of a few
    chunks."""
    bomb = tmp_path / "bomb.npz"
    count = 20_000_000
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, array in (("outcome", np.array("")), ("host_trace", np.zeros(0, "<u4"))):
            with archive.open(f"{name}.npy", "w") as member:
                np.lib.format.write_array(member, array)
        with archive.open("records.npy", "w", force_zip64=True) as member:
            np.lib.format.write_array_header_1_0(member, {
                "descr": np.lib.format.dtype_to_descr(TRACE_DTYPE), "fortran_order": False,
                "shape": (count,)})
            block = bytes(TRACE_DTYPE.itemsize * 100_000)
            for _ in range(count // 100_000):
                member.write(block)
    assert bomb.stat().st_size < 4 << 20
    status, out, _ = bounded(lambda: run(capfd, "compare", bomb, bomb))
    assert (status, out) == (0, f"traces agree: {count} instructions\n")


def test_a_huge_text_file_is_refused_at_its_first_line(tmp_path, capfd):
    sparse = tmp_path / "sparse.trace"
    with open(sparse, "wb") as f:
        f.truncate(3 << 30)                        # 3 GiB of zeros, no line break
    good = tmp_path / "good.trace"
    good.write_text("core   0: 3 0x80000000 (0x00000013)\n")
    status, _, err = bounded(lambda: run(capfd, "compare", good, sparse))
    one_error(status, err, "compare", f"{sparse}:1: a line of more than 1024 bytes: not a "
                                      "commit trace")


def test_compare_streams_across_chunks(tmp_path, capfd, monkeypatch):
    """Chunks of 4 records: a divergence in the third chunk names its index and shows the
    context rows from the chunks before it; lengths are counted to the end."""
    import spikekal.machine.trace

    monkeypatch.setattr(spikekal.machine.trace, "CHUNK_ROWS", 4)
    rows = [(RAM_BASE + 4 * k, 0x13, 0, 0, 0, 0, 0, 0, 0, 0, k) for k in range(11)]
    for name, edit in (("a", None), ("b", 9), ("c", "long")):
        writer = TraceWriter(tmp_path / f"{name}.trace")
        for k, row in enumerate(rows + ([rows[-1]] * 3 if edit == "long" else [])):
            writer.append(row if k != edit else (row[0], 0x93, *row[2:]))
        writer.close()
    status, _, err = run(capfd, "compare", tmp_path / "a.trace", tmp_path / "b.trace",
                         "--context", "6")
    assert status == 1
    lines = err.splitlines()
    assert lines[0].startswith("traces differ at instruction 9 (pc 0x80000024), field insn")
    assert [int(line.split()[0]) for line in lines[1:]] == [3, 4, 5, 6, 7, 8, 9, 9]
    status, _, err = run(capfd, "compare", tmp_path / "a.trace", tmp_path / "c.trace")
    assert status == 1 and err.startswith("traces agree on 11 instructions, then differ in "
                                          f"length: {tmp_path / 'a.trace'} 11, "
                                          f"{tmp_path / 'c.trace'} 14")


@pytest.mark.slow
def test_comparing_long_text_traces_takes_memory_of_a_few_chunks(tmp_path, capfd):
    """Two traces of 200,000 rows (about 250 bytes a row when read whole: 100 MB): the
    traced peak stays under 64 MiB, whatever the length."""
    import tracemalloc

    line = "core   0: 3 0x80000000 (0x00000293) x5  0x00000000\n"
    for name in ("a", "b"):
        (tmp_path / f"{name}.trace").write_text(line * 200_000)
    tracemalloc.start()
    try:
        status, out, _ = run(capfd, "compare", tmp_path / "a.trace", tmp_path / "b.trace")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert (status, out) == (0, "traces agree: 200000 instructions\n")
    assert peak < 64 << 20, peak >> 20


# ---- errors that would repeat -------------------------------------------------------------

def asm_lines(tmp_path, capfd, text):
    src = tmp_path / "t.s"
    src.write_text(text)
    status, _, err = run(capfd, "asm", src, "-o", tmp_path / "t.elf")
    return status, err.replace(str(src), "t.s").splitlines()


def test_a_recursive_macro_names_its_repeated_use_once(tmp_path, capfd):
    status, lines = asm_lines(tmp_path, capfd, ".macro r\nr\n.endm\nr\n")
    assert (status, lines) == (1, ["t.s:2:1: error: macro r nested more than 100 deep (in "
                                   "macro r used at t.s:2, 99 levels) (in macro r used at t.s:4)"])


def test_a_long_equ_chain_is_one_error(tmp_path, capfd):
    chain = "".join(f".equ s{i}, s{i - 1} + 1\n" for i in range(1000, 0, -1))   # ten chains' worth
    status, lines = asm_lines(tmp_path, capfd, ".word s1000\n" + chain + ".data\ns0:\n")
    assert (status, lines) == (1, ["t.s:1:12: error: symbol s900 is defined through more than "
                                   "100 symbols that are set later in the file; set them before "
                                   "they are used"])


def test_an_assembly_stops_after_100_errors(tmp_path, capfd):
    text = "".join(f"bogus{i} x\n" for i in range(2_000))
    status, lines = bounded(lambda: asm_lines(tmp_path, capfd, text))
    assert status == 1 and len(lines) == 101
    assert lines[-1] == "t.s:100:1: error: 100 errors; assembly stopped (the ones above first)"
    assert lines[0].startswith("t.s:1:1: error: unknown instruction 'bogus0'")


# ---- a long filter run ------------------------------------------------------------------

def test_a_long_filter_run_says_how_far_it_got(tmp_path, capfd, monkeypatch):
    import spikekal.commands.filter
    import spikekal.models.filters.base

    monkeypatch.setattr(spikekal.commands.filter, "PROGRESS_SECONDS", 0.0)
    monkeypatch.setattr(spikekal.models.filters.base, "PROGRESS_EVERY", 20)
    rng = np.random.default_rng(2)
    path = tmp_path / "long.csv"
    path.write_text("t,x\n" + "".join(f"{0.1 * i:.1f},{0.1 * i + rng.standard_normal()!r}\n"
                                      for i in range(50)))
    status, _, err = run(capfd, "filter", path)
    assert status == 0
    lines = err.splitlines()
    assert lines[:2] == ["spikekal filter: KF (1 of 6 methods), step 20 of 50 (0 s)",
                         "spikekal filter: KF (1 of 6 methods), step 40 of 50 (0 s)"]
    assert len(lines) == 12 and lines[-1].startswith("spikekal filter: Spike-Kal (one-multiply) "
                                                     "(6 of 6 methods), step 40 of 50")
    assert os.listdir(tmp_path) == ["long.csv"]
