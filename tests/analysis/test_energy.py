"""The energy model's prices (spikekal.analysis.energy) against Horowitz's published figures, a
hand-worked energy, the per-phase figures of a firmware run, and docs/energy.md's copy of
the price table."""
import math
from pathlib import Path

import pytest

from spikekal.analysis.energy import (HOROWITZ, add, energy, energy_table, markdown_table, multiply,
                             sram_access)
from spikekal.nfu.config import NFUConfig
from spikekal.api.machine import run_on_machine
from spikekal.models.scenarios import make

DOCS = Path(__file__).resolve().parents[2] / "docs" / "energy.md"


def test_the_sram_prices_pass_through_the_published_points():
    assert sram_access(8 * 1024, 64) == pytest.approx(10.0)
    assert sram_access(32 * 1024, 64) == pytest.approx(20.0)
    assert sram_access(1024 * 1024, 64) == pytest.approx(100.0)
    # half the width, half the energy; a bigger memory costs more per access
    assert sram_access(32 * 1024, 32) == pytest.approx(10.0)
    sizes = [128, 1024, 8192, 65536, 262144, 4 << 20]
    prices = [sram_access(s, 32) for s in sizes]
    assert prices == sorted(prices)
    # below 8 KB the 8-32 KB slope (energy ~ sqrt(size)): 2 KB is half of 8 KB
    assert sram_access(2 * 1024, 64) == pytest.approx(5.0)


def test_adds_and_multiplies():
    assert (add(8), add(12), add(16), add(24), add(32)) == (0.03, 0.05, 0.05, 0.1, 0.1)
    assert multiply(8, 8) == HOROWITZ["mul8"]
    assert multiply(32, 32) == pytest.approx(3.2)     # the table says 3.1
    assert multiply(16, 8) == pytest.approx(0.4)


def test_a_hand_worked_energy():
    table = energy_table(NFUConfig(), 256 * 1024)
    # 256 KiB lies between 32 KB (20 pJ) and 1 MB (100 pJ): 8 times the size of the first
    # along a slope of log 5 / log 32; a 32-bit word is half of a 64-bit read
    word = 20.0 * 8 ** (math.log(5) / math.log(32)) / 2
    spent = energy({"fetch": 10, "insn.mul": 2, "sop": 5, "cycles": 99}, table)
    assert spent.pj == pytest.approx(10 * word + 2 * 3.1 + 5 * add(27))
    assert spent.nfu_pj == pytest.approx(5 * add(27))
    assert spent.by_event["cycles"] == 0


def test_lanes_make_banks_smaller():
    one, eight = energy_table(NFUConfig(lanes=1)), energy_table(NFUConfig(lanes=8))
    assert eight.per_event["neuron_read"] < one.per_event["neuron_read"]
    assert eight.per_event["synapse_read"] < one.per_event["synapse_read"]
    assert eight.per_event["fetch"] == one.per_event["fetch"]


def test_a_run_reports_energy_per_step_for_both_phases():
    run = run_on_machine(make("linear", 0), steps=102)
    phases = run.costs.energy
    assert set(phases) == {"teacher phase", "after training"}
    assert phases["teacher phase"].steps == 100 and phases["after training"].steps == 1
    for phase in phases.values():
        assert 0 < phase.nfu_nj_per_step < phase.nj_per_step
        assert phase.events_per_step["fetch"] > phase.events_per_step["insn.alu"]


@pytest.mark.slow
def test_the_network_in_software_costs_more_and_nothing_on_the_nfu():
    on_nfu = run_on_machine(make("linear", 0), steps=110).costs.energy["after training"]
    soft = run_on_machine(make("linear", 0), steps=110, no_nfu=True)
    after = soft.costs.energy["after training"]
    assert after.nfu_nj_per_step == 0 and after.events_per_step.get("nfu_busy", 0) == 0
    assert after.nj_per_step > 2 * on_nfu.nj_per_step


def test_the_docs_carry_the_price_table():
    assert markdown_table(energy_table()) in DOCS.read_text(), \
        "docs/energy.md's price table differs from analysis.energy's: paste markdown_table()"
