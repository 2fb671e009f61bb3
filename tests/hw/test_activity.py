"""The energy model's counts on the ISS (spikekal.engines.iss.activity) against the RTL's own
(spikekal.hw.activity: the gateware's ports in pysim), every event equal.

Over a whole run the RTL counts a few cycles the ISS's model has no instruction for:
the PIPELINE_FILL cycles before the first instruction reaches execute, the last
instruction's writeback cycle and, when the halting instruction does not retire (an
ecall, a trap), its execute cycle; the core fetches and reads both register ports in
each of them. ``expected_rtl`` adds exactly those. Default: the NFU program at LANES 1.
Slow: every SoC program, the NFU program at LANES 2, 4 and 8, random programs with
NFU operations, and two steps of Spike-Kal on linear.
"""
import pytest

from spikekal.hw.activity import rtl_events
from spikekal.hw.core.layouts import PIPELINE_FILL
from spikekal.isa.table import decode
from spikekal.engines.iss import Machine, run
from spikekal.engines.iss.activity import Counters
from spikekal.machine.activity import EVENTS
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel
from tests.support.core_asm import TEST_RAM, image
from tests.support.random_programs import Generator
from tests.support.soc_cases import NFU_PROGRAM, PROGRAMS


def expected_rtl(events, outcome):
    # only the exit store retires among the instructions that end a run
    retired = outcome.reason.value == "exit" and decode(outcome.word).unit == "store"
    edges = PIPELINE_FILL + 1 + (not retired)
    out = dict(events)
    out["cycles"] += edges
    out["fetch"] += edges
    out["rf_read"] += 2 * edges
    return out


def iss_events(entry, segments, ram_size, nfu):
    counters = Counters()
    machine = Machine(ram_size, nfu=NFUModel(nfu) if nfu else None, activity=counters)
    machine.load(entry, segments)
    outcome = run(machine, 10**9)
    return counters.events(), outcome


def assert_same_counts(entry, segments, what, *, ram_size=TEST_RAM, nfu=None):
    iss, outcome = iss_events(entry, segments, ram_size, nfu)
    rtl, result = rtl_events(entry, segments, ram_size=ram_size, nfu=nfu, max_cycles=10**7)
    assert result.halt is not None, f"{what}: the RTL run did not end"
    expected = expected_rtl(iss, outcome)
    differ = {e: (expected[e], rtl[e]) for e in EVENTS if expected[e] != rtl[e]}
    assert not differ, f"{what}: (ISS, RTL) differ in {differ}"
    return rtl


def test_the_nfu_program_counts_the_same():
    entry, segments = image(NFU_PROGRAM)
    counts = assert_same_counts(entry, segments, "NFU program", nfu=NFUConfig())
    for event in ("neuron_update", "spike", "sop", "elig_update", "synapse_write"):
        assert counts[event], f"the program exercises {event}"


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(PROGRAMS))
def test_every_soc_program_counts_the_same(name):
    entry, segments = image(PROGRAMS[name])
    assert_same_counts(entry, segments, name)


@pytest.mark.slow
@pytest.mark.parametrize("lanes", (2, 4, 8))
def test_the_nfu_program_at_more_lanes(lanes):
    entry, segments = image(NFU_PROGRAM)
    assert_same_counts(entry, segments, f"NFU program, LANES {lanes}",
                       nfu=NFUConfig(lanes=lanes))


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "lanes"), [(11, 1), (12, 1), (13, 2), (14, 4)])
def test_random_programs_with_nfu_operations(seed, lanes):
    entry, segments = image(Generator(seed, nfu=True).source(300))
    assert_same_counts(entry, segments, f"random program seed {seed}, LANES {lanes}",
                       nfu=NFUConfig(lanes=lanes))


@pytest.mark.slow
def test_two_steps_of_spikekal():
    from spikekal.api import compile_filter
    from spikekal.machine.memory_map import DEFAULT_RAM_SIZE
    from spikekal.models.scenarios import make

    firmware = compile_filter(make("linear", 0), steps=2)
    counts = assert_same_counts(firmware.entry, firmware.segments, "Spike-Kal, linear, 2 steps",
                                ram_size=DEFAULT_RAM_SIZE, nfu=NFUConfig())
    assert counts["neuron_update"] and counts["sop"] and counts["elig_update"]
