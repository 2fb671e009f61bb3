"""The benchmark workloads are real programs with checked results (speed itself is
measured by ``spikekal bench iss``, not here), and every table row has an executor."""

from spikekal.engines.iss.bench import (alu_checksum, alu_loop, bench_iss, nfu_expected, nfu_loop,
                                 time_program)
from spikekal.engines.iss.translate import missing_factories
from spikekal.nfu.semantics import NFUModel


def test_every_non_nfu_table_row_has_a_closure_factory():
    assert missing_factories() == []


def test_alu_loop_exits_with_the_checksum_computed_in_python():
    for iterations in (1, 2, 37, 500):
        _, outcome = time_program(alu_loop(iterations))
        assert (outcome.reason, outcome.code) == ("exit", alu_checksum(iterations))


def test_nfu_loop_exits_with_the_spike_mask_sum_of_the_golden_model():
    _, outcome = time_program(nfu_loop(200), NFUModel())
    assert (outcome.reason, outcome.code) == ("exit", nfu_expected(200))
    assert outcome.code > 0   # the injected currents make the output neurons fire


def test_bench_iss_reports_three_figures():
    results = bench_iss(repeat=2, insns=5000)
    assert [unit for _, unit, _ in results] == ["insns/s", "insns/s", "NFU ops/s"]
    assert all(len(samples) == 2 and min(samples) > 0 for _, _, samples in results)


def test_bench_command_prints_min_median_max(capsys):
    from spikekal.commands.cli import main

    assert main(["bench", "iss", "--repeat", "1", "--insns", "2000"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("spikekal bench iss: 1 repetitions; ")
    assert len(out) == 4
    assert all("min" in line and "median" in line and "max" in line for line in out[1:])


def test_bench_rejects_bad_repetitions(capsys):
    from spikekal.commands.cli import main

    assert main(["bench", "iss", "--repeat", "0"]) == 2
    assert "--repeat 0" in capsys.readouterr().err


def test_bench_nfu_target_lists_every_case(capsys):
    from spikekal.commands.cli import main
    from spikekal.nfu.bench import CASES

    assert main(["bench", "nfu", "--repeat", "1"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name, *_ in CASES) and "us/op" in out
