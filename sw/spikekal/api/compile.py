"""Spike-Kal (or its teacher alone) compiled to firmware for the machine: the job of
``spikekal compile``."""
from __future__ import annotations

import dataclasses

from spikekal.compiler.build import Build, compile_program
from spikekal.errors import UserError
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE, MAX_RAM_SIZE
from spikekal.models.config import NetworkConfig
from spikekal.models.fixedpoint import ir
from spikekal.models.fixedpoint.golden import build_program
from spikekal.models.scenarios.base import Scenario
from spikekal.nfu.config import NFUConfig
from spikekal.toolchain.asm import AsmError


def compile_filter(scenario: Scenario, *, steps: int | None = None, no_nfu: bool = False,
                   variant: str = "spikekal", config: NetworkConfig | None = None,
                   nfu: NFUConfig = NFUConfig(), ram_size: int | None = None) -> Build:
    """The firmware of ``scenario``'s first ``steps`` observations: the fixed-point program
    (``build_program``, for an NFU of ``nfu``'s sizes and widths) lowered to RV32IM + Xnfu
    assembly (``no_nfu``: the network in plain RV32IM) and linked with the observations
    for a RAM of ``ram_size`` bytes. Without a ``ram_size``, the default 256 KiB, unless
    the firmware's code and variables alone need more: then the smallest power of two
    that holds them and the observations (``Build.ram_size`` says which). The build holds
    the program, which ``run_golden`` runs to check the machine against."""
    program = build_program(scenario, config, nfu=nfu, variant=variant, steps=steps)
    size = DEFAULT_RAM_SIZE if ram_size is None else ram_size
    try:
        return compile_program(program, no_nfu=no_nfu, ram_size=size)
    except ValueError as exc:                    # more variables than the code addresses
        raise UserError(f"the firmware does not build: {exc}") from None
    except AsmError as exc:
        if not any("RAM" in d.message for d in exc.diagnostics):
            first = str(exc.diagnostics[0]) if exc.diagnostics else str(exc)
            raise UserError(f"the firmware does not build: {first}") from None
    total, program_bytes = _needed(program, no_nfu)
    if ram_size is not None or program_bytes <= DEFAULT_RAM_SIZE:
        raise UserError(_too_big(program, no_nfu, size))
    size = DEFAULT_RAM_SIZE
    while size < total:
        size *= 2
    return compile_program(program, no_nfu=no_nfu, ram_size=min(size, MAX_RAM_SIZE))


def _needed(program: ir.IntProgram, no_nfu: bool) -> tuple[int, int]:
    """(bytes of the whole firmware, bytes without the observation table but one row):
    the program linked with one observation row and no RAM limit, plus the other rows
    (assembling them all would take as long again)."""
    one = dataclasses.replace(program, obs=program.obs[:1], steps=1)
    alone = sum(compile_program(one, no_nfu=no_nfu, ram_size=1 << 30).sizes().values())
    row = 4 * (len(next((r for r in program.obs if r is not None), [])) + 1)
    return alone + row * (len(program.obs) - 1), alone


def _too_big(program: ir.IntProgram, no_nfu: bool, ram: int) -> str:
    """What a firmware past the RAM needs."""
    total, alone = _needed(program, no_nfu)
    row = 4 * (len(next((r for r in program.obs if r is not None), [])) + 1)
    table = row * len(program.obs)
    return (f"the firmware does not fit the {ram}-byte RAM: it needs about {total} bytes "
            f"(code and variables {alone - row}, the observation table {table} for "
            f"{program.steps} steps); use fewer steps (--steps)")
