"""The Yosys scripts behind ``spikekal synth``: each family's ``synth_*`` (iCE40's with
``-dff``: ABC9 maps the logic with its flip-flops, 1-9 % fewer LUTs and up to 9 % more
fmax on the UP5K, docs/hardware.md), whole or without its ``share`` pass, and with
memories' read/write collisions left undefined where the design says so.

``share`` (SAT-based sharing of mutually exclusive multipliers, shifters and memory
ports) never terminated on the NFU at LANES 8 (over an hour on iCE40, over 30 min on
7-series) and found nothing to share at LANES 4 (8,885 LUTs with it, 8,751 without;
docs/decisions.md). The default flow therefore runs the family script in two halves
around its ``coarse`` step and that step's commands without ``share``. The command
lists are those that Yosys 0.70's ``help synth_ice40`` / ``help synth_xilinx`` print
(options resolved for ``-dsp`` and 7-series); a test compares them with the
installed Yosys. The ECP5 flow (place and route, ``spikekal.hw.pnr``) keeps its
``share`` pass: it finishes on every design here.

A memory with the attribute ``no_rw_check`` (Yosys' own name for "a read colliding with
a write returns an undefined value") gets that behaviour on every read port
(``COLLISION``, after the coarse step has collected the memory). Yosys reads the
attribute only when it makes a read port synchronous itself, and Amaranth's ports
arrive synchronous, so without this step each such port would keep Amaranth's
old-data-on-collision rule, which the block RAMs cannot give: Yosys emulates it with a
write delay and a bypass (on the NFU at LANES 1, 339 flip-flops and about 250 LUTs).
"""
from __future__ import annotations

STANDARD = {
    "ice40": "synth_ice40 -dsp -dff -top {top}",
    "xilinx": "synth_xilinx -flatten -noiopad -top {top}",
    "ecp5": "synth_ecp5 -top {top}",
}

# the coarse step after which the script resumes, per family
RESUME = {"ice40": "map_ram", "xilinx": "map_memory", "ecp5": "map_ram"}

# the read port of a memory marked no_rw_check: undefined data on a collision with the
# write port (one mask bit per pair of read and write ports: the marked memories have one
# of each, and Yosys' check refuses any other width)
COLLISION = "setparam -set RD_COLLISION_X_MASK 1'1 t:$mem_v2 a:no_rw_check %i"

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
    """The Yosys commands (``;``-separated) that synthesise module ``top`` for ``target``:
    the family script (without ``share`` unless ``share`` or ECP5), ``COLLISION`` after
    its coarse step."""
    standard = STANDARD[target].format(top=top)
    if share or target not in COARSE:
        head = [f"{standard} -run :{RESUME[target]}"]
    else:
        head = [f"{standard} -run :coarse",
                *(command for command in COARSE[target] if command != "share")]
    return "; ".join([*head, COLLISION, f"{standard} -run {RESUME[target]}:"])
