"""The FPGA parts ``spikekal synth --device`` places and routes on: family, nextpnr options,
the clock the flow aims at (data only, so the command line can list them without
loading Amaranth)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Device:
    """One FPGA part: its family, nextpnr's device options and the clock nextpnr aims at."""

    name: str
    family: str                      # "ecp5" or "ice40"
    part: str                        # the part as the vendor names it
    options: tuple[str, ...]         # nextpnr's device and package options
    target_mhz: float                # the clock constraint the placer and router work towards


DEVICES = {d.name: d for d in (
    Device("ecp5-12k", "ecp5", "LFE5U-12F, CABGA381, speed 6",
           ("--12k", "--package", "CABGA381", "--speed", "6"), 100.0),
    Device("ecp5-25k", "ecp5", "LFE5U-25F, CABGA381, speed 6",
           ("--25k", "--package", "CABGA381", "--speed", "6"), 100.0),
    Device("ecp5-45k", "ecp5", "LFE5U-45F, CABGA381, speed 6",
           ("--45k", "--package", "CABGA381", "--speed", "6"), 100.0),
    Device("ecp5-85k", "ecp5", "LFE5U-85F, CABGA381, speed 6",
           ("--85k", "--package", "CABGA381", "--speed", "6"), 100.0),
    Device("up5k", "ice40", "iCE40UP5K, SG48", ("--up5k", "--package", "sg48"), 50.0),
    Device("hx8k", "ice40", "iCE40HX8K, CT256", ("--hx8k", "--package", "ct256"), 80.0),
)}

# nextpnr's bel types: the logic cells, flip-flops, block RAMs, DSPs and single-port RAMs
# of each family, in that order (utilisation rows of the report)
BELS = {
    "ecp5": {"logic": "TRELLIS_COMB", "ff": "TRELLIS_FF", "bram": "DP16KD",
             "dsp": "MULT18X18D"},
    "ice40": {"logic": "ICESTORM_LC", "bram": "ICESTORM_RAM", "dsp": "ICESTORM_DSP",
              "spram": "ICESTORM_SPRAM"},
}
