"""The designs ``spikekal synth`` measures, and measuring them: Yosys cell counts
(``cell_counts``) or place and route for fmax, the critical path and the part's
utilisation (``place_and_route``).

A design is ``nfu``, a core top of ``spikekal.hw.core.synth_tops.TOPS`` (``core``,
``core+nfu``, ...) or ``soc``; its NFU is one of ``NFU_KINDS``: the unit Spike-Kal runs
on (the registers its network never changes fixed at elaboration,
``network_nfu``), the same with only the shifts fixed, the general unit, or the unit
for one built-in scenario's network alone (its layer descriptors fixed too). This lives
above the gateware because the Spike-Kal unit's registers come from the network's
configuration.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, replace

from spikekal.errors import UserError
from spikekal.nfu.config import LANES, NFUConfig

# the units for one built-in scenario's network alone (its layer descriptors fixed too)
NETWORK_KINDS = ("linear", "lorenz", "uav")
NFU_KINDS = ("spikekal", "shifts", "general", *NETWORK_KINDS)
UNITS = ("nfu", "core", "soc")
SEEDS_MAX = 20
# the SoC's RAM when none is given: what fits the part's block RAM beside the NFU
SOC_RAM = {"ecp5": 64 * 1024, "ice40": 4 * 1024}


def nfu_config(lanes: int, kind: str = "spikekal") -> NFUConfig:
    """The NFU at ``lanes`` of ``kind`` (``NFU_KINDS``)."""
    if kind not in NFU_KINDS:
        raise UserError(f"the NFU kind must be one of {', '.join(NFU_KINDS)}, not {kind!r}")
    if kind == "general":
        return replace(NFUConfig(), lanes=lanes)
    from spikekal.models.config import NetworkConfig, config_for
    from spikekal.models.fixedpoint.kernels.network import network_nfu

    if kind in NETWORK_KINDS:
        from spikekal.models.scenarios import make

        return network_nfu(config_for(make(kind, 0)), lanes, fixed="network")
    # the registers are the same for every network (one NFU configuration)
    return network_nfu(NetworkConfig(n_state=1, n_obs=1), lanes,
                       fixed="shifts" if kind == "shifts" else "registers")


def component(design: str, lanes: int | None = 1, kind: str = "spikekal",
              ram_size: int | None = None):
    """The Amaranth component of a design: ``nfu``, a core top of
    ``spikekal.hw.core.synth_tops.TOPS`` or ``soc`` (core, NFU, ``ram_size`` bytes of RAM,
    host device: the FPGA build, without the engine's ports)."""
    if design == "nfu":
        from spikekal.hw.nfu import NFU

        return NFU(nfu_config(lanes or 1, kind))
    if design == "soc":
        from spikekal.hw.soc import SoC

        return SoC(ram_size=ram_size or SOC_RAM["ecp5"], nfu=nfu_config(lanes or 1, kind),
                   engine=False)
    from spikekal.hw.core.synth_tops import TOPS, CoreTop

    options = dict(TOPS[design])
    if "nfu" in options:
        options["nfu"] = nfu_config(lanes or 1, kind)
    return CoreTop(**options)


def cell_count_designs(unit: str, lanes: list[int] | None,
                       kind: str = "spikekal") -> Iterator[tuple[str, int | None]]:
    """The (design, lanes) rows the cell counts of ``unit`` report: the NFU at each LANES
    (all by default), or the core without and with its retirement port and with the NFU."""
    if unit == "nfu":
        for one in lanes or LANES:
            yield "nfu", one
        return
    if unit == "soc":
        raise UserError("cell counts (--target) are for nfu and core; place and route the "
                        "SoC with --device")
    yield "core", None
    yield "core+retire", None
    for one in lanes or [1]:
        yield "core+retire+nfu", one


def timed_designs(unit: str, lanes: list[int] | None) -> list[tuple[str, int | None]]:
    """The (design, lanes) pairs that place and route measures for ``unit``: the core alone
    and with the NFU at each LANES, or the NFU or the SoC at each LANES (default 1)."""
    lanes = lanes or [1]
    if unit == "core":
        return [("core", None)] + [("core+nfu", one) for one in lanes]
    return [(unit, one) for one in lanes]


@dataclass(frozen=True)
class CellCount:
    """One row of the cell counts: a design at a LANES (None: no NFU) for a target."""

    design: str
    lanes: int | None
    target: str
    resources: object          # spikekal.hw.synth.Resources
    seconds: float


def cell_counts(unit: str, *, lanes: list[int] | None = None,
                targets: Iterable[str] = ("ice40", "xilinx"), kind: str = "spikekal",
                share: bool = False,
                progress: Callable[[str], None] | None = None) -> Iterator[CellCount]:
    """Yosys cell counts of ``unit``'s designs for each target, one row at a time."""
    from spikekal.hw.synth import TARGETS, classify, rtlil_of, synthesize

    targets = list(targets)
    for target in targets:
        if target not in TARGETS:
            raise UserError(f"--target must be one of {', '.join(TARGETS)}, not {target!r}")
    say = progress or (lambda text: None)
    for design, one in cell_count_designs(unit, lanes, kind):
        rtlil = rtlil_of(component(design, one, kind))
        for target in targets:
            say(f"synthesising {design if one is None else f'{design} LANES {one}'} "
                f"for {target} ...")
            started = time.monotonic()
            resources = classify(synthesize(rtlil, target, share=share), target)
            yield CellCount(design, one, target, resources, time.monotonic() - started)


def place_and_route(unit: str, *, lanes: list[int] | None = None,
                    devices: Iterable[str] = ("ecp5-25k",), seeds: int = 3,
                    kind: str = "spikekal", ram_size: int | None = None,
                    progress: Callable[[str], None] | None = None) -> list:
    """Place and route ``unit``'s designs (``timed_designs``) on each device with seeds
    1..``seeds``; each result (a ``spikekal.hw.pnr.TimingReport``) is also kept in the
    user cache, where ``spikekal.api.clock`` finds it for ``run`` and ``bench run``."""
    from spikekal.api import clock
    from spikekal.hw import pnr
    from spikekal.hw.devices import DEVICES

    if not 1 <= seeds <= SEEDS_MAX:
        raise UserError(f"--seeds {seeds}: must be 1..{SEEDS_MAX}")
    say = progress or (lambda text: None)
    reports = []
    for device in devices:
        if device not in DEVICES:
            raise UserError(f"--device must be one of {', '.join(sorted(DEVICES))}, "
                            f"not {device!r}")
        family = DEVICES[device].family
        for design, one in timed_designs(unit, lanes):
            started = time.monotonic()
            report = pnr.place_and_route(
                component(design, one, kind, ram_size or SOC_RAM[family]), device,
                seeds=range(1, seeds + 1), name=design, lanes=one,
                nfu=None if design == "core" else kind, progress=say)
            say(f"{design} on {device}: {time.monotonic() - started:.0f} s")
            clock.record(report)
            reports.append(report)
    return reports
