"""The NFU's issue/result handshake (docs/hardware.md, "Interface"), the one signature the
core has and the NFU has flipped; ``wiring.connect`` joins them."""
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out


class NFUPort(wiring.Signature):
    """The NFU issue/result handshake, seen from the core (the initiator; the NFU has it
    flipped).

    Issue: the core holds ``valid`` with the instruction word, operand values and
    destination tag until ``ready``. Result: the NFU raises ``result_valid`` for one
    cycle, ``latency`` cycles after acceptance (at the earliest in the next cycle),
    with ``result_tag``, ``result`` and ``result_write`` (rd is written). The core
    stalls in between.
    """

    def __init__(self):
        super().__init__({
            "valid": Out(1),
            "insn": Out(32),
            "rs1": Out(32),
            "rs2": Out(32),
            "tag": Out(5),
            "ready": In(1),
            "result_valid": In(1),
            "result_tag": In(5),
            "result": In(32),
            "result_write": In(1),
        })
