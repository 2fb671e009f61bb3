"""The public Python API: every command's job as a function of plain values with a typed
result, importable from here (``from spikekal.api import run_on_machine``).

A name is imported from its module the first time it is used, so a command that needs
the ISS does not load Amaranth, NumPy's filters or matplotlib; type checkers and editors
see the ordinary imports below.
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

# public name -> the module that defines it
EXPORTS = {
    # scenarios and observations
    "Scenario": "spikekal.models.scenarios.base",
    "make_scenario": "spikekal.api.scenario",
    "read_observations": "spikekal.api.scenario",
    "choose_scenario": "spikekal.api.scenario",
    # model files
    "ModelFile": "spikekal.models.modelfile.reader",
    "load_model": "spikekal.api.scenario",
    "simulate_model": "spikekal.api.scenario",
    # the methods and the paper's tables
    "reproduce": "spikekal.api.tables",
    "reproduce_each": "spikekal.api.tables",
    "Reproduction": "spikekal.api.tables",
    "filter_observations": "spikekal.api.filtering",
    "Filtered": "spikekal.api.filtering",
    # programs: assemble, disassemble, compile, run on an engine, compare traces
    "assemble": "spikekal.toolchain.asm",
    "LinkedProgram": "spikekal.toolchain.asm.link",
    "disassemble": "spikekal.toolchain.disasm",
    "compile_filter": "spikekal.api.compile",
    "Build": "spikekal.compiler.build",
    "simulate": "spikekal.engines.simulate",
    "Simulation": "spikekal.engines.simulate",
    "read_trace": "spikekal.machine.trace",
    "compare_traces": "spikekal.engines.compare",
    "compare_files": "spikekal.engines.compare",
    "Comparison": "spikekal.engines.compare",
    "TraceDivergence": "spikekal.engines.compare",
    # the equivalence chain and the machine's costs
    "build_program": "spikekal.models.fixedpoint.golden",
    "run_golden": "spikekal.models.fixedpoint.golden",
    "GoldenRun": "spikekal.models.fixedpoint.golden",
    "run_on_machine": "spikekal.api.machine",
    "MachineRun": "spikekal.api.machine",
    "step_cost": "spikekal.api.bench",
    "StepCost": "spikekal.api.bench",
    "bench_costs": "spikekal.api.bench",
    "BenchCosts": "spikekal.api.bench",
    "full_run_seconds": "spikekal.api.bench",
    "scaling_study": "spikekal.api.scaling",
    "Scaling": "spikekal.api.scaling",
    "bench_iss": "spikekal.engines.iss.bench",
    "bench_nfu": "spikekal.nfu.bench",
    "bench_pysim": "spikekal.hw.pysim_bench",
    "bench_verilator": "spikekal.hw.verilator.bench",
    # the gateware: Verilog, cell counts, place and route, measured clocks
    "export_verilog": "spikekal.hw.export",
    "cell_counts": "spikekal.api.designs",
    "CellCount": "spikekal.api.designs",
    "place_and_route": "spikekal.api.designs",
    "TimingReport": "spikekal.hw.pnr",
    "measured_clock": "spikekal.api.clock",
    "Clock": "spikekal.api.clock",
    # the energy model
    "energy_table": "spikekal.analysis.energy",
    # the co-design loop: design spaces, their points measured, the fronts
    "explore": "spikekal.api.exploration",
    "Exploration": "spikekal.api.exploration",
    "read_table": "spikekal.api.exploration",
    "read_space": "spikekal.api.space",
    "parse_space": "spikekal.api.space",
    "Space": "spikekal.api.space",
    "compare_fronts": "spikekal.api.search",
    "FrontComparison": "spikekal.api.search",
    "hardware_figures": "spikekal.analysis.hardware",
    "HardwareFigures": "spikekal.analysis.hardware",
}

__all__ = sorted(EXPORTS)


def __getattr__(name: str):
    module = EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'spikekal.api' has no attribute {name!r}")
    # looked up each time, not kept here: a name patched in its module (a test's stub) is
    # the one every caller sees, and none outlives the patch
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return __all__


if TYPE_CHECKING:  # the same names, for type checkers and editors
    from spikekal.api.bench import (BenchCosts as BenchCosts, StepCost as StepCost,
                                    bench_costs as bench_costs,
                                    full_run_seconds as full_run_seconds, step_cost as step_cost)
    from spikekal.api.compile import compile_filter as compile_filter
    from spikekal.api.scaling import Scaling as Scaling, scaling_study as scaling_study
    from spikekal.api.filtering import (Filtered as Filtered,
                                        filter_observations as filter_observations)
    from spikekal.api.machine import MachineRun as MachineRun, run_on_machine as run_on_machine
    from spikekal.api.scenario import (choose_scenario as choose_scenario,
                                       load_model as load_model,
                                       make_scenario as make_scenario,
                                       read_observations as read_observations,
                                       simulate_model as simulate_model)
    from spikekal.api.tables import (Reproduction as Reproduction, reproduce as reproduce,
                                     reproduce_each as reproduce_each)
    from spikekal.compiler.build import Build as Build
    from spikekal.engines.compare import (Comparison as Comparison,
                                          TraceDivergence as TraceDivergence,
                                          compare_files as compare_files,
                                          compare_traces as compare_traces)
    from spikekal.engines.iss.bench import bench_iss as bench_iss
    from spikekal.engines.simulate import Simulation as Simulation, simulate as simulate
    from spikekal.analysis.energy import energy_table as energy_table
    from spikekal.api.clock import Clock as Clock, measured_clock as measured_clock
    from spikekal.api.designs import (CellCount as CellCount, cell_counts as cell_counts,
                                      place_and_route as place_and_route)
    from spikekal.analysis.hardware import (HardwareFigures as HardwareFigures,
                                            hardware_figures as hardware_figures)
    from spikekal.api.exploration import (Exploration as Exploration, explore as explore,
                                      read_table as read_table)
    from spikekal.api.search import (FrontComparison as FrontComparison,
                                     compare_fronts as compare_fronts)
    from spikekal.api.space import (Space as Space, parse_space as parse_space,
                                    read_space as read_space)
    from spikekal.hw.export import export_verilog as export_verilog
    from spikekal.hw.pnr import TimingReport as TimingReport
    from spikekal.hw.pysim_bench import bench_pysim as bench_pysim
    from spikekal.hw.verilator.bench import bench_verilator as bench_verilator
    from spikekal.machine.trace import read_trace as read_trace
    from spikekal.models.modelfile.reader import ModelFile as ModelFile
    from spikekal.models.fixedpoint.golden import (GoldenRun as GoldenRun,
                                                   build_program as build_program,
                                                   run_golden as run_golden)
    from spikekal.models.scenarios.base import Scenario as Scenario
    from spikekal.nfu.bench import bench_nfu as bench_nfu
    from spikekal.toolchain.asm import assemble as assemble
    from spikekal.toolchain.asm.link import LinkedProgram as LinkedProgram
    from spikekal.toolchain.disasm import disassemble as disassemble
