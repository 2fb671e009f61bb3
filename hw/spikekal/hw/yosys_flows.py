"""The Yosys scripts behind ``spikekal synth``: each family's ``synth_*`` as is, or without
its ``share`` pass.

``share`` (SAT-based sharing of mutually exclusive multipliers, shifters and memory
ports) never terminated on the NFU at LANES 8 (over an hour on iCE40, over 30 min on
7-series) and found nothing to share at LANES 4 (8,885 LUTs with it, 8,751 without;
docs/decisions.md). The default flow therefore runs the family script in two halves
around its ``coarse`` step and that step's commands without ``share``. The command
lists are those that Yosys 0.70's ``help synth_ice40`` / ``help synth_xilinx`` print
(options resolved for ``-dsp`` and 7-series); a test compares them with the
installed Yosys.
"""
from __future__ import annotations

STANDARD = {
    "ice40": "synth_ice40 -dsp -top {top}",
    "xilinx": "synth_xilinx -flatten -noiopad -top {top}",
}

# the coarse step after which the script resumes, per family
RESUME = {"ice40": "map_ram", "xilinx": "map_memory"}

COARSE = {
    "ice40": [
        "opt_expr", "check", "opt_clean", "opt -nodffe -nosdff", "fsm", "opt", "wreduce",
        "peepopt", "opt_clean", "share", "techmap -map +/cmp2lut.v -D LUT_WIDTH=4",
        "opt_expr", "opt_clean", "memory_dff", "alumacc -macc-only", "maccmap -unmap",
        "opt_clean", "wreduce t:$mul",
        "techmap -map +/mul2dsp.v -map +/ice40/dsp_map.v -D DSP_A_MAXWIDTH=16 "
        "-D DSP_B_MAXWIDTH=16 -D DSP_A_MINWIDTH=2 -D DSP_B_MINWIDTH=2 -D DSP_Y_MINWIDTH=11 "
        "-D DSP_NAME=$__MUL16X16",
        "select a:mul2dsp", "setattr -unset mul2dsp", "opt_expr -fine", "wreduce",
        "select -clear", "ice40_dsp", "chtype -set $mul t:$__soft_mul", "alumacc", "opt",
        "memory -nomap", "opt_clean",
    ],
    "xilinx": [
        "techmap -map +/cmp2lut.v -map +/cmp2lcu.v -D LUT_WIDTH=6", "alumacc", "share", "opt",
        "memory -nomap", "opt_clean",
    ],
}


def script(target: str, top: str = "top", share: bool = False) -> str:
    """The Yosys commands (``;``-separated) that synthesise module ``top`` for ``target``."""
    standard = STANDARD[target].format(top=top)
    if share:
        return standard
    coarse = [command for command in COARSE[target] if command != "share"]
    return "; ".join([f"{standard} -run :coarse", *coarse,
                      f"{standard} -run {RESUME[target]}:"])
