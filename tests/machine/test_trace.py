"""Commit traces: Spike's --log-commits line format exactly, the NFU field, and the
text and npz forms reading back to the same records."""
import numpy as np
import pytest

from spikekal.errors import UserError
from spikekal.engines.iss.builder import Builder, execute
from spikekal.machine.memory_map import HOST_BASE, RAM_BASE
from spikekal.nfu.semantics import NFUModel
from spikekal.machine.trace import (COMPARED_FIELDS, TRACE_DTYPE, TraceWriter, format_row,
                                    parse_line, read_trace)


def traced(builder, **options):
    rows = []

    class Sink:
        append = rows.append
    m, outcome = execute(builder, trace=Sink, **options)
    return rows, m, outcome


def test_lines_follow_spikes_format():
    # instruction words checked against riscv64-unknown-elf-as -march=rv32im
    b = Builder().op("auipc", "x5", imm=0).li("a0", 0x1234_5678)
    b.li("x6", HOST_BASE).op("sb", rs1="x6", rs2="a0").op("sh", rs1="x6", rs2="a0")
    b.op("sw", rs1="x5", rs2="a0", imm=0x100).op("lw", "x7", "x5", imm=0x100)
    b.op("beq", rs1="zero", rs2="x5", imm=8).op("lbu", "zero", "x5", imm=0x101).exit("zero")
    rows, _, _ = traced(b)
    lines = [format_row(r) for r in rows]
    assert lines[0] == "core   0: 3 0x80000000 (0x00000297) x5  0x80000000"
    assert lines[2] == "core   0: 3 0x80000008 (0x67850513) x10 0x12345678"
    assert lines[5] == "core   0: 3 0x80000014 (0x00a30023) mem 0x10000000 0x78"
    assert lines[6] == "core   0: 3 0x80000018 (0x00a31023) mem 0x10000000 0x5678"
    assert lines[7] == "core   0: 3 0x8000001c (0x10a2a023) mem 0x80000100 0x12345678"
    assert lines[8] == "core   0: 3 0x80000020 (0x1002a383) x7  0x12345678 mem 0x80000100"
    assert lines[9] == "core   0: 3 0x80000024 (0x00500463)"            # branch: no write
    assert lines[10] == "core   0: 3 0x80000028 (0x1012c003) mem 0x80000101"  # load to x0
    # the exit ecall raises an exception and does not retire, so it is not in the trace
    assert len(lines) == 13 and lines[-1].startswith("core   0: 3 0x80000030 ")


def test_nfu_instructions_carry_their_latency():
    b = Builder().li("s1", 8).op("nfu.tick", "s2", "zero", "s1").op("nfu.get.v", "t0", "zero")
    b.op("nfu.inject", rs1="zero", rs2="s1").exit("zero")
    rows, _, _ = traced(b, nfu=NFUModel())
    lines = [format_row(r) for r in rows]
    assert lines[2] == "core   0: 3 0x80000008 (0x0090090b) x18 0x00000000 nfu 14"
    assert lines[3] == "core   0: 3 0x8000000c (0x000002ab) x5  0x00000000 nfu 3"
    assert lines[4] == "core   0: 3 0x80000010 (0x0890000b) nfu 1"


def _sample_program():
    b = Builder().li("x5", RAM_BASE + 0x800).li("x6", 0xFFFF_FF85).li("s1", 4)
    b.op("sb", rs1="x5", rs2="x6", imm=3).op("lb", "x7", "x5", imm=3).op("lh", "x8", "x5", imm=2)
    b.op("nfu.tick", "s2", "zero", "s1").op("csrrs", "x9", imm=0xC00)
    b.label("loop").op("addi", "s1", "s1", imm=-1).op("bne", rs1="s1", rs2="zero", target="loop")
    return b.li("x6", HOST_BASE).op("sw", rs1="x6", rs2="x7", imm=4)  # exit through the device


def test_text_and_npz_read_back_to_the_same_records(tmp_path):
    rows, m, outcome = traced(_sample_program(), nfu=NFUModel())
    writer = TraceWriter(tmp_path / "t.log", tmp_path / "t.npz")
    for row in rows:
        writer.append(row)
    writer.close(outcome, m.host_trace)
    text, npz = read_trace(tmp_path / "t.log"), read_trace(tmp_path / "t.npz")
    fields = list(COMPARED_FIELDS)
    assert np.array_equal(text.records[fields], npz.records[fields])
    assert np.array_equal(npz.records, np.array(rows, dtype=TRACE_DTYPE))
    assert npz.has_cycles and not text.has_cycles
    assert npz.outcome["reason"] == "exit" and npz.outcome["code"] == 0xFFFF_FF85
    assert text.records["mem_size"][7:9].tolist() == [1, 2]  # load sizes come from the insn
    # the exit store retired: it is the last record
    assert npz.records[-1]["mem_addr"] == HOST_BASE + 4 and len(rows) == outcome.instret


def test_trace_records_the_timing_models_cycles():
    rows, _, _outcome = traced(_sample_program(), nfu=NFUModel())
    cycles = [r[-1] for r in rows]
    assert cycles[0] == 0 and cycles == sorted(cycles)
    csr_row = next(r for r in rows if r[1] & 0x7F == 0x73)
    assert csr_row[3] == csr_row[-1]  # rdcycle reads the cycles before itself


def test_traced_and_fast_runs_agree():
    _, traced_m, traced_out = traced(_sample_program(), nfu=NFUModel())
    fast_m, fast_out = execute(_sample_program(), nfu=NFUModel())
    assert traced_out == fast_out
    assert traced_m.regs == fast_m.regs and traced_m.ram[:] == fast_m.ram[:]
    assert traced_m.nfu.state == fast_m.nfu.state


def test_halting_instruction_is_not_traced():
    rows, _, outcome = traced(Builder().op("addi", "x5", imm=1).word(0))
    assert outcome.reason == "illegal" and len(rows) == 1


@pytest.mark.parametrize("line", [
    "garbage",
    "core   0: 3 0x80000000 0x00000297",
    "core   0: 3 0x80000000 (0x00000297) x5  zz",
    "core   0: 3 0x80000000 (0x00000297) q7 0x1",
])
def test_malformed_lines_are_user_errors(line):
    with pytest.raises(UserError, match=r"t\.log:3"):
        parse_line(line, "t.log", 3)


def test_unreadable_trace_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match=r"cannot read .*missing\.log: no such file"):
        read_trace(tmp_path / "missing.log")
