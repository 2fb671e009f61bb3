"""Spike-Kal firmware on the RTL: pysim and Verilator against the golden model, and their
commit traces against the ISS's, cycles included (the ISS's timing model is exact).

Default: two steps of linear on pysim. Slow: 100 steps of each scenario on pysim with
both commit traces compared, 30 steps at the narrow weight width the exploration sweeps
(docs/exploration.md); every full-length run on Verilator (the ``verilator``
fixture of tests/conftest.py skips without Verilator 5 and a C++ compiler).
"""
import pytest

from spikekal.api.machine import run_on_machine
from spikekal.models.config import config_for
from spikekal.nfu.config import NFUConfig
from spikekal.models.scenarios import make
from spikekal.machine.trace import ROW_FIELDS


def assert_same_rows(iss_rows, rtl_rows, what):
    assert len(iss_rows) == len(rtl_rows), \
        f"{what}: {len(iss_rows)} rows on the ISS, {len(rtl_rows)}"
    for i, (a, b) in enumerate(zip(iss_rows, rtl_rows, strict=True)):
        if tuple(a) != tuple(b):
            fields = [f for f, x, y in zip(ROW_FIELDS, a, b, strict=True) if x != y]
            pytest.fail(f"{what}: row {i} differs in {fields}: ISS {a}, RTL {b}")


def on_both(scenario, engine, steps, **options):
    rtl = run_on_machine(scenario, engine=engine, steps=steps, trace=True, **options)
    assert rtl.equal, f"{engine}: first divergence {rtl.divergence}"
    iss = run_on_machine(scenario, steps=steps, trace=True, **options)
    assert_same_rows(iss.rows, rtl.rows, f"{scenario.name} on {engine}")
    assert (iss.outcome.cycles, iss.outcome.instret) == (rtl.outcome.cycles, rtl.outcome.instret)
    return rtl


def test_two_steps_of_linear_on_pysim():
    run = on_both(make("linear", 0), "pysim", 2)
    assert run.golden.layout.steps == 2


@pytest.mark.slow
@pytest.mark.parametrize("name", ("linear", "lorenz", "uav"))
def test_a_hundred_steps_on_pysim(name):
    on_both(make(name, 0), "pysim", 100)


@pytest.mark.slow
def test_the_narrow_weight_width_the_exploration_sweeps_on_pysim():
    # 12-bit weights (the 16-bit default is the runs above); a short teacher phase, so 30
    # steps cover settling, R-STDP within the width's bounds and the adaptation after it
    scenario = make("lorenz", 2)
    config = config_for(scenario, n_train=16, n_settle=4)
    run = on_both(scenario, "pysim", 30, config=config, nfu=NFUConfig(w_bits=12))
    weights = [v for name, v in run.golden.final.items() if name.startswith("w[")]
    assert -2048 <= min(weights) and max(weights) <= 2047


@pytest.mark.slow
@pytest.mark.parametrize("name", ("linear", "lorenz", "uav"))
def test_every_full_run_on_verilator(name, verilator):
    scenario = make(name, 0)
    rtl = run_on_machine(scenario, engine="verilator")
    assert rtl.equal, f"first divergence {rtl.divergence}"
    assert rtl.golden.layout.steps == scenario.T
    iss = run_on_machine(scenario)
    assert (rtl.outcome.cycles, rtl.outcome.instret) == (iss.outcome.cycles, iss.outcome.instret)
    assert rtl.profile == iss.profile          # rdcycle/rdinstret at the same places


@pytest.mark.slow
def test_lanes_eight_on_verilator(verilator):
    scenario = make("lorenz", 1)
    rtl = run_on_machine(scenario, engine="verilator", lanes=8, steps=300)
    iss = run_on_machine(scenario, lanes=8, steps=300)
    assert rtl.equal and rtl.outcome.cycles == iss.outcome.cycles
