"""The self-checking ISA suite (``tests/support/isa_suite.py``, kept as
``firmware/spikekal/firmware/tests/isa_suite.s``): the file is the generator's output, the
suite covers every table row but ebreak, and through the command line it passes on the ISS
and the RTL with equal commit traces."""
from spikekal.commands.cli import main
from spikekal.isa.table import INSTRUCTIONS
from tests.support.isa_suite import SUITE_FILE, covered, suite_file_text


def test_committed_suite_is_the_generators_output():
    assert SUITE_FILE.read_text() == suite_file_text(), \
        ("firmware/spikekal/firmware/tests/isa_suite.s is stale: "
         "run python -m tests.support.isa_suite")


def test_suite_covers_every_instruction_but_ebreak():
    assert {row.name for row in INSTRUCTIONS} - covered() == {"ebreak"}


def test_suite_file_passes_with_the_same_commit_trace_on_iss_and_rtl(tmp_path, capfd):
    program = tmp_path / "isa_suite.elf"
    assert main(["asm", str(SUITE_FILE), "-o", str(program)]) == 0
    summaries = {}
    for engine in ("iss", "pysim"):
        status = main(["sim", str(program), "--engine", engine, "--trace",
                       str(tmp_path / f"{engine}.npz"), "--trace-format", "npz"])
        out, err = capfd.readouterr()
        assert (status, out) == (0, ""), f"{engine}: {err}"   # exit code = failing check
        summaries[engine] = err.replace(f"[{engine}]", "")
    assert summaries["iss"] == summaries["pysim"]
    status = main(["compare", str(tmp_path / "iss.npz"), str(tmp_path / "pysim.npz")])
    assert status == 0, capfd.readouterr().err
