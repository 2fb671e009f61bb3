"""Xnfu rows of the ISA table: unique, decodable, disjoint from RV32IM, and what GNU as emits."""
import random
import re
import subprocess

import pytest

from spikekal.isa.encoding import encode, fields
from spikekal.isa.table import (
    INSTRUCTIONS,
    NEURON_FIELDS,
    NFU,
    OP_CUSTOM0,
    OP_CUSTOM1,
    SYNAPSE_FIELDS,
    decode,
    insn_form,
)

BASE = [r for r in INSTRUCTIONS if r.unit != "nfu"]


def _overlap(a, b):
    """True if some instruction word matches both rows."""
    common = a.mask & b.mask
    return (a.match ^ b.match) & common == 0


def test_rows_are_custom_r_or_i_with_prefixed_names():
    assert len(NFU) == 6 + 2 * (len(NEURON_FIELDS) + len(SYNAPSE_FIELDS)) + 2
    for r in NFU:
        assert r.opcode in (OP_CUSTOM0, OP_CUSTOM1) and r.fmt in ("R", "I")
        assert re.fullmatch(r"nfu(\.[a-z]+)+", r.name)
        assert r.unit == "nfu" and r.extension == "Xnfu" and r.extra["latency"]
        assert set(r.operands) <= {"rd", "rs1", "rs2", "imm"}
        assert (r.funct7 is not None) == (r.fmt == "R")


def test_no_two_rows_share_a_word():
    for i, a in enumerate(INSTRUCTIONS):
        for b in INSTRUCTIONS[i + 1:]:
            if a.unit == "nfu" or b.unit == "nfu":
                assert not _overlap(a, b), (a.name, b.name)


def test_nfu_words_never_decode_as_base_rows():
    rng = random.Random(3)
    for r in NFU:
        for _ in range(50):
            word = r.match | (rng.getrandbits(32) & ~r.mask & 0xFFFF_FFFF)
            assert decode(word) is r, (r.name, hex(word))
            assert not any(word & b.mask == b.match for b in BASE)


@pytest.mark.parametrize("row", NFU, ids=lambda r: r.name)
def test_encode_decode_round_trip(row):
    rng = random.Random(row.name)
    for _ in range(20):
        rd, rs1, rs2 = rng.randrange(32), rng.randrange(32), rng.randrange(32)
        imm = rng.randrange(-2048, 2048)
        word = encode(row, rd, rs1, rs2, imm)
        assert decode(word) is row
        f = fields(word)
        assert (f["opcode"], f["funct3"]) == (row.opcode, row.funct3)
        assert (f["rd"], f["rs1"]) == (rd, rs1)
        if row.fmt == "R":
            assert (f["rs2"], f["funct7"]) == (rs2, row.funct7)
        else:
            assert f["imm_i"] == imm


def test_field_ids_are_funct7():
    for r in NFU:
        if "field" in r.extra:
            names = NEURON_FIELDS if r.extra["group"] == "neuron" else SYNAPSE_FIELDS
            assert r.funct7 == names.index(r.extra["field"])
            assert r.funct3 in ((0, 1) if r.extra["group"] == "neuron" else (2, 3))


def _concrete(row, imm):
    """The .insn line with a0/a1/a2 for listed operands, x0 otherwise, and the expected word."""
    line = insn_form(row).replace("rd", "a0").replace("rs1", "a1").replace("rs2", "a2")
    line = line.replace("imm", str(imm))
    ops = row.operands
    word = encode(row, 10 if "rd" in ops else 0, 11 if "rs1" in ops else 0,
                  12 if "rs2" in ops else 0, imm)
    return line, word


def test_gnu_insn_forms_assemble_to_our_words(binutils, tmp_path):
    asm = binutils.gas
    objdump = binutils.objdump
    cases = [_concrete(r, imm) for r in NFU for imm in ((37, -5, 2047) if r.fmt == "I" else (0,))]
    src = tmp_path / "nfu.s"
    src.write_text(".text\n" + "".join(line + "\n" for line, _ in cases))
    obj = tmp_path / "nfu.o"
    subprocess.run([asm, "-march=rv32im", "-mabi=ilp32", "-o", str(obj), str(src)], check=True)
    dump = subprocess.run([objdump, "-d", str(obj)], check=True, capture_output=True,
                          text=True).stdout
    words = [int(m.group(1), 16) for m in re.finditer(r"^\s*[0-9a-f]+:\s+([0-9a-f]{8})\s", dump,
                                                      re.M)]
    assert words == [w for _, w in cases]


@pytest.mark.parametrize("word", [
    0x0000_100B,            # custom-0, funct3 = 1
    0x0C00_000B,            # custom-0, funct7 = 6
    0x0000_602B,            # custom-1, funct3 = 6
    0x0000_702B,            # custom-1, funct3 = 7
    0x0E00_002B,            # neuron get, field id 7
    0x0400_202B,            # synapse get, field id 2
    0x0400_302B,            # synapse set, field id 2
])
def test_reserved_encodings_are_illegal(word):
    assert decode(word) is None
