"""``spikekal compare`` on commit traces of the SoC and the ISS: agreement, and the first
divergence (instruction, pc, field, both values, context) when they differ."""
from argparse import Namespace

import pytest

from spikekal.commands import compare
from spikekal.errors import UserError
from spikekal.hw.core.retirement import trace_row
from spikekal.hw.pysim_engine import outcome
from spikekal.machine.trace import TraceWriter
from tests.support.core_asm import EXIT, run_asm
from tests.support.soc_cases import iss_trace

PROGRAM = """
    li a0, 5
    la t0, data
    sw a0, 0(t0)
    lw a1, 0(t0)
    add a2, a1, a0
    rdcycle a3
""" + EXIT + ".data\ndata: .word 0\n"


@pytest.fixture(scope="module")
def runs():
    rows, iss_outcome, _host = iss_trace(PROGRAM)
    result = run_asm(PROGRAM)
    rtl = [trace_row(r) for r in result.retired if not r.trap]
    return [tuple(r) for r in rows], iss_outcome, rtl, outcome(result)


def write(path, rows, result_outcome=None, text=False):
    writer = TraceWriter(text=path) if text else TraceWriter(npz=path)
    for row in rows:
        writer.append(row)
    writer.close(result_outcome, [])
    return str(path)


def compare_files(a, b, capsys, context=3):
    status = compare.run_command(Namespace(trace_a=a, trace_b=b, context=context))
    captured = capsys.readouterr()
    return status, captured.out + captured.err


def test_iss_and_rtl_traces_agree(tmp_path, runs, capsys):
    iss_rows, iss_outcome, rtl_rows, rtl_outcome = runs
    a = write(tmp_path / "iss.npz", iss_rows, iss_outcome)
    b = write(tmp_path / "rtl.npz", rtl_rows, rtl_outcome)
    status, text = compare_files(a, b, capsys)
    assert (status, text) == (0, f"traces agree: {len(iss_rows)} instructions\n")
    c = write(tmp_path / "rtl.txt", rtl_rows, text=True)   # text: no cycles compared
    assert compare_files(a, c, capsys)[0] == 0


def test_first_divergence_names_instruction_pc_field_and_values(tmp_path, runs, capsys):
    iss_rows, _, rtl_rows, _ = runs
    changed = list(rtl_rows)
    index = next(i for i, r in enumerate(changed) if r[2] == 12)   # add a2
    changed[index] = changed[index][:3] + (99,) + changed[index][4:]
    a = write(tmp_path / "a.npz", iss_rows)
    b = write(tmp_path / "b.npz", changed)
    status, text = compare_files(a, b, capsys, context=2)
    lines = text.splitlines()
    assert status == 1
    assert lines[0] == (f"traces differ at instruction {index} (pc 0x{iss_rows[index][0]:08x}), "
                        f"field rd_value: {a} 0x{iss_rows[index][3]:08x}, {b} 0x00000063")
    assert len(lines) == 1 + 2 + 2                      # two context rows, then A and B
    assert lines[3].split()[1] == "A" and lines[4].split()[1] == "B"


def test_length_and_outcome_differences(tmp_path, runs, capsys):
    iss_rows, iss_outcome, rtl_rows, rtl_outcome = runs
    a = write(tmp_path / "a.npz", iss_rows, iss_outcome)
    short = write(tmp_path / "short.npz", rtl_rows[:-1], rtl_outcome)
    status, text = compare_files(a, short, capsys)
    assert status == 1 and f"agree on {len(rtl_rows) - 1} instructions" in text
    assert "differ in length" in text
    other = write(tmp_path / "other.npz", rtl_rows, type(rtl_outcome)(
        **{**rtl_outcome.__dict__, "code": 7}))
    status, text = compare_files(a, other, capsys)
    assert status == 1 and "outcome.code" in text


def test_unreadable_trace_is_a_user_error(tmp_path, runs):
    bad = tmp_path / "bad.txt"
    bad.write_text("not a trace\n")
    with pytest.raises(UserError, match="not a commit line"):
        compare.run_command(Namespace(trace_a=str(bad), trace_b=str(bad), context=3))
