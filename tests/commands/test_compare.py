"""``spikekal compare`` through the command line on ISS traces: agreement, the first
divergence (index, pc, field, both values, context rows), lengths, and text against
``.npz`` of the same run."""
import json

import numpy as np
import pytest

from spikekal.commands.cli import main
from spikekal.engines.iss.builder import Builder
from spikekal.machine.memory_map import RAM_BASE

DATA = RAM_BASE + 0x1000


def straight_line() -> Builder:
    """Twelve retired instructions, no jumps: instruction k is at RAM_BASE + 4k."""
    b = Builder().li("x5", DATA).li("x6", 0x1234_5678)            # 0-3
    b.op("sw", rs1="x5", rs2="x6").op("lw", "x7", "x5")           # 4, 5
    b.op("add", "x8", "x7", "x7").op("addi", "x9", "x8", imm=-1)  # 6, 7: x8 = 0x2468acf0
    b.op("xori", "x10", "x9", imm=0x7FF).op("sub", "x11", "x10", "x9")  # 8, 9
    return b.op("addi", "a0", imm=0).exit()                       # 10, then addi a7, ecall


@pytest.fixture(scope="module")
def traces(tmp_path_factory):
    """Two runs of the same program: (text, npz, second npz) trace paths."""
    tmp = tmp_path_factory.mktemp("compare")
    program = tmp / "prog.bin"
    program.write_bytes(straight_line().image())
    for name in ("a", "b"):
        assert main(["sim", "--raw", str(program), "--trace", str(tmp / f"{name}.trace")]) == 0
    return tmp / "a.trace", tmp / "a.trace.npz", tmp / "b.trace.npz"


def compare(capfd, a, b, *options):
    status = main(["compare", str(a), str(b), *map(str, options)])
    out, err = capfd.readouterr()
    return status, out, err


def test_identical_traces_agree(capfd, traces):
    text, npz, other = traces
    assert compare(capfd, npz, other) == (0, "traces agree: 12 instructions\n", "")
    assert compare(capfd, text, text)[0] == 0


def test_text_and_npz_of_the_same_run_agree(capfd, traces):
    text, npz, _ = traces
    assert compare(capfd, text, npz) == (0, "traces agree: 12 instructions\n", "")
    assert compare(capfd, npz, text)[0] == 0


def edited_npz(path, out, edit):
    """A copy of the ``.npz`` trace at ``path`` with ``edit(records)`` applied."""
    with np.load(path) as data:
        parts = {key: data[key].copy() for key in data.files}
    edit(parts["records"])
    np.savez_compressed(out, **parts)
    return out


def test_changed_rd_value_names_index_pc_field_values_and_context(capfd, traces, tmp_path):
    _, npz, _ = traces
    k = 6                                           # add x8, x7, x7: 0x2468acf0

    def change(records):
        records["rd_value"][k] = 0x2468ACF1
    changed = edited_npz(npz, tmp_path / "changed.npz", change)
    assert len(compare(capfd, npz, changed)[2].splitlines()) == 1 + 3 + 2   # default: 3 rows
    status, out, err = compare(capfd, npz, changed, "--context", 2)
    lines = err.splitlines()
    assert (status, out) == (1, "")
    assert lines[0] == (f"traces differ at instruction 6 (pc 0x{RAM_BASE + 4 * k:08x}), "
                        f"field rd_value: {npz} 0x2468acf0, {changed} 0x2468acf1")
    assert len(lines) == 1 + 2 + 2                  # two context rows, then rows A and B
    assert lines[1].split()[0] == "4" and "mem 0x80001000 0x12345678" in lines[1]
    assert lines[2].split()[0] == "5" and "x7  0x12345678 mem 0x80001000" in lines[2]
    assert lines[3].split()[:2] == ["6", "A"] and lines[3].endswith("x8  0x2468acf0")
    assert lines[4].split()[:2] == ["6", "B"] and lines[4].endswith("x8  0x2468acf1")


def test_changed_text_line_is_found_too(capfd, traces, tmp_path):
    text, npz, _ = traces
    lines = text.read_text().splitlines()
    # sub x11, x10, x9 = 0100000 01001 01010 000 01011 0110011 = 0x409505b3; rs2 -> x8
    assert "(0x409505b3)" in lines[9]
    lines[9] = lines[9].replace("(0x409505b3)", "(0x408505b3)")
    edited = tmp_path / "edited.trace"
    edited.write_text("\n".join(lines) + "\n")
    status, _, err = compare(capfd, npz, edited)
    assert status == 1
    assert err.splitlines()[0] == (f"traces differ at instruction 9 (pc 0x{RAM_BASE + 36:08x}), "
                                   f"field insn: {npz} 0x409505b3, {edited} 0x408505b3")


def test_different_lengths(capfd, traces, tmp_path):
    text, _npz, _ = traces
    short = tmp_path / "short.trace"
    short.write_text("".join(text.read_text().splitlines(keepends=True)[:-1]))
    status, _, err = compare(capfd, text, short)
    assert status == 1
    assert err.splitlines()[0] == (f"traces agree on 11 instructions, then differ in length: "
                                   f"{text} 12, {short} 11")


def test_cycles_are_compared_between_npz_traces_only(capfd, traces, tmp_path):
    text, npz, _ = traces

    def later(records):
        records["cycle"][3:] += 1
    shifted = edited_npz(npz, tmp_path / "shifted.npz", later)
    status, _, err = compare(capfd, npz, shifted)
    assert status == 1 and err.startswith(
        f"traces differ at instruction 3 (pc 0x{RAM_BASE + 12:08x}), field cycle: ")
    assert compare(capfd, text, shifted)[0] == 0     # text traces carry no cycles


# Every field of a commit row (docs/iss.md, "Commit trace"), listed here rather than taken
# from COMPARED_FIELDS, so that a field dropped from the comparison fails this test.
ROW_EDITS = [("pc", 4, 0x8000_0100), ("insn", 4, 0x00B2_A023), ("rd", 5, 8),
             ("rd_value", 5, 0x1234_5679), ("mem", 4, 1), ("mem_addr", 4, DATA + 4),
             ("mem_size", 4, 2), ("mem_data", 4, 0x1234_5600), ("nfu", 6, 1),
             ("nfu_latency", 6, 3)]


@pytest.mark.parametrize("field, index, value", ROW_EDITS, ids=[e[0] for e in ROW_EDITS])
def test_each_row_field_is_compared(capfd, traces, tmp_path, field, index, value):
    _, npz, _ = traces

    def change(records):
        assert records[field][index] != value
        records[field][index] = value
    changed = edited_npz(npz, tmp_path / "changed.npz", change)
    status, _, err = compare(capfd, npz, changed)
    assert status == 1
    assert err.splitlines()[0].startswith(
        f"traces differ at instruction {index} (pc 0x{RAM_BASE + 4 * index:08x}), field {field}: ")


def edited_part(path, out, key, value):
    """A copy of the ``.npz`` trace at ``path`` with part ``key`` replaced."""
    with np.load(path) as data:
        parts = {name: data[name].copy() for name in data.files}
    parts[key] = value
    np.savez_compressed(out, **parts)
    return out


def test_outcomes_are_compared_key_by_key(capfd, traces, tmp_path):
    _, npz, _ = traces
    with np.load(npz) as data:
        outcome = json.loads(str(data["outcome"]))
    assert (outcome["reason"], outcome["code"]) == ("exit", 0)
    other = edited_part(npz, tmp_path / "code.npz", "outcome",
                        np.array(json.dumps(dict(outcome, code=1))))
    status, _, err = compare(capfd, npz, other)
    assert (status, err.splitlines()[0]) == (1, f"traces agree on 12 instructions, then differ "
                                                f"in outcome.code: {npz} 0, {other} 1")
    # a key only one outcome has differs too (it is None in the other)
    extra = edited_part(npz, tmp_path / "extra.npz", "outcome",
                        np.array(json.dumps(dict(outcome, note="x"))))
    status, _, err = compare(capfd, npz, extra)
    assert (status, err.splitlines()[0]) == (1, f"traces agree on 12 instructions, then differ "
                                                f"in outcome.note: {npz} None, {extra} x")


def test_host_traces_are_compared(capfd, traces, tmp_path):
    _, npz, _ = traces
    other = edited_part(npz, tmp_path / "host.npz", "host_trace", np.array([7], dtype="<u4"))
    status, _, err = compare(capfd, npz, other)
    assert (status, err.splitlines()[0]) == (1, f"traces agree on 12 instructions, then differ "
                                                f"in host_trace: {npz} [], {other} [7]")


def test_context_rows_start_at_the_first_instruction(capfd, traces, tmp_path):
    _, npz, _ = traces

    def change(records):
        records["rd_value"][1] ^= 1
    changed = edited_npz(npz, tmp_path / "early.npz", change)
    status, _, err = compare(capfd, npz, changed, "--context", 5)
    lines = err.splitlines()
    assert status == 1 and len(lines) == 1 + 1 + 2       # only row 0 comes before row 1
    assert lines[1].split()[0] == "0" and lines[2].split()[:2] == ["1", "A"]
    status, _, err = compare(capfd, npz, changed, "--context", 0)
    assert status == 1 and len(err.splitlines()) == 3     # the message and rows A and B


def test_negative_context_is_a_usage_error(capfd, traces):
    _, npz, _ = traces
    assert compare(capfd, npz, npz, "--context", -1) == (
        2, "", "spikekal compare: error: --context -1: must be 0 or more\n")
