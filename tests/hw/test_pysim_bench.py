"""The pysim benchmark (``spikekal bench pysim``): it runs the real loop to its exit and
reports the cycle model's CPI; its speed figures are printed, never asserted."""
import pytest

from spikekal.commands.cli import main
from spikekal.hw.pysim_bench import measure


def loop_cycles(iterations: int) -> int:
    """The loop's cycles by docs/core.md's cycle model: li s0 and la s1 (3); per
    iteration 8 instructions, + 1 for the load-use pair (lw t1; add t2, t1, ...), + 1
    for the multiply and + 1 for the taken bnez, except the last; li t5 (2) and the exit
    store (1)."""
    return 3 + 11 * iterations - 1 + 3


@pytest.mark.parametrize("traced", [False, True])
def test_loop_runs_to_its_exit_with_the_model_cpi(traced):
    figures = measure(40, traced=traced)
    assert figures["instructions"] == 8 * 40 + 6
    assert figures["cpi"] == loop_cycles(40) / (8 * 40 + 6)
    assert figures["cycles_per_s"] > 0 and figures["startup_s"] > 0


def test_sleeping_and_sampling_every_cycle_count_the_same_cycles():
    assert measure(40)["cycles"] == measure(40, traced=True)["cycles"]


@pytest.mark.slow
def test_bench_pysim_prints_speed_and_cpi(capsys):
    assert main(["bench", "pysim", "--repeat", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("spikekal bench pysim: 1 repetitions; ")
    names = [line.split("  min ")[0].strip() for line in lines[1:]]
    assert names == ["SoC loop", "SoC loop, CPU time", "SoC loop CPI", "SoC + NFU loop",
                     "SoC + NFU loop, CPU time", "SoC + NFU loop CPI",
                     "SoC + NFU, traced", "SoC + NFU, traced, CPU time",
                     "SoC + NFU, traced CPI"]
    cpi = f"{loop_cycles(2000) / 16006:.2f}"
    assert lines[3].split()[-2] == cpi and lines[3].endswith("cycles/instruction")
    assert lines[1].endswith("cycles/s") and lines[2].endswith("cycles/CPU-s")
