"""The software NFU: every Xnfu instruction as an RV32IM subroutine, bit for bit as the golden
model.

``library(config)`` is the assembly (GNU ``as`` syntax) of the NFU state in RAM and of
one subroutine ``nfu_soft_<key>`` per NFU instruction row; ``call(key, rd, rs1, rs2,
imm)`` is what a compiler emits in place of one NFU instruction (``--no-nfu`` firmware);
``read_state`` reads the state back as a golden ``NFUState``. Sizes, widths, ranges and
register indices come from ``NFUConfig``, the register map and the field schema, so the
code follows any configuration. Each subroutine mirrors one method of
``spikekal.nfu.reference``. Layout, calling convention and cycle costs:
docs/firmware.md, "Software NFU".

Arithmetic is 32-bit wherever the configuration's ranges guarantee that no intermediate
leaves int32 (the generator checks each one, ``_fits``); otherwise that operation is
generated with 64-bit register pairs, so wide configurations stay exact.
"""
from __future__ import annotations

from typing import Any

from spikekal.toolchain.asm_writer import AsmWriter
from spikekal.isa.table import NEURON_SCHEMA, NFU as NFU_ROWS, REGISTERS, SYNAPSE_SCHEMA, Instr
from spikekal.nfu.bench import BENCH_REGISTERS
from spikekal.nfu.config import MASK_BITS, NFUConfig
from spikekal.nfu.registers import (DECAY_SHIFT_MAX, LAYER_BASE, LAYER_FIELDS, LAYER_STRIDE,
                                    SCALAR_NAMES, SHIFT_MAX, STATUS_BITS, STATUS_CFG,
                                    STATUS_LAYER, STATUS_RANGE, index_of, register_map)

PREFIX = "nfu_soft_"
CLOBBERED = ("ra", "t0", "t1", "t2", "t3", "t4", "t5", "t6",
             "a0", "a1", "a2", "a3", "a4", "a5", "a6", "a7")
"""Registers a ``call`` sequence may change: ``ra`` (the call) and every caller-saved one."""

# configuration register kinds in the library's kind table (.Lnfu_soft_cfg_kind)
KIND_NONE, KIND_RO, KIND_W1C, KIND_RW, KIND_RW_SIGNED = range(5)


def key_of(row: Instr) -> str:
    """The subroutine key of an NFU row: its operation (``tick``, ``cfgw``) or, for field
    access, ``get_<field>`` / ``set_<field>``."""
    return row.name.removeprefix("nfu.").replace(".", "_")


ROWS: dict[str, Instr] = {key_of(row): row for row in NFU_ROWS}
"""Subroutine key -> the NFU instruction row it implements."""


def symbol(key: str) -> str:
    """The subroutine implementing NFU row ``key``: ``nfu_soft_<key>``."""
    return PREFIX + key


def call(key: str, rd: str | None, rs1: str, rs2: str, imm: int | None = None) -> list[str]:
    """The instruction lines replacing one NFU instruction ``key`` (e.g. ``"tick"``,
    ``"get_dec"``) with these registers: a0 = rs1 (cfgr/cfgw: a0 = rs1, a1 = imm), a1 =
    rs2, ``call nfu_soft_<key>``, rd = a0. Operands the row does not have are ignored
    (pass ``"zero"``). Clobbers ``CLOBBERED`` (ra and every caller-saved register),
    keeps the others (s0-s11, sp, gp, tp); the subroutines use no stack.
    """
    row = ROWS.get(key)
    if row is None:
        raise ValueError(f"no NFU operation {key!r}; known: {', '.join(ROWS)}")
    ops = row.operands
    if rd is not None and "rd" not in ops:
        raise ValueError(f"nfu.{key} writes no register (rd={rd!r})")
    if "imm" in ops and (imm is None or not -2048 <= imm <= 2047):
        raise ValueError(f"nfu.{key} needs a 12-bit register index, got {imm!r}")
    src0 = rs1 if "rs1" in ops else None
    src1 = rs2 if "rs2" in ops else None
    n0 = None if src0 is None else _register(src0)
    n1 = None if src1 is None else _register(src1)
    a0, a1 = REGISTERS["a0"], REGISTERS["a1"]
    lines = []
    if n0 == a1 and n1 == a0:
        lines += ["mv t0, a0", "mv a0, a1", "mv a1, t0"]
    elif n1 == a0:                       # a1 first, before a0 is overwritten
        lines.append("mv a1, a0")
        if src0 is not None:
            lines.append(_move("a0", src0))
    else:
        if src0 is not None and n0 != a0:
            lines.append(_move("a0", src0))
        if src1 is not None and n1 != a1:
            lines.append(_move("a1", src1))
    if "imm" in ops:
        lines.append(f"li a1, {imm}")
    lines.append(f"call {symbol(key)}")
    if rd is not None and _register(rd) not in (0, a0):
        lines.append(f"mv {rd}, a0")
    return lines


def _register(name: str) -> int:
    if name not in REGISTERS:
        raise ValueError(f"unknown register {name!r}")
    return REGISTERS[name]


def _move(dest: str, source: str) -> str:
    return f"li {dest}, 0" if _register(source) == 0 else f"mv {dest}, {source}"


# ---- reading the state back -----------------------------------------------------------
def read_state(config: NFUConfig, address_of, read_words):
    """The soft NFU's state as a golden ``NFUState``: ``address_of(symbol)`` gives a
    symbol's address, ``read_words(address, count)`` that many 32-bit words (unsigned)."""
    import numpy as np

    from spikekal.nfu.semantics import NFUState

    def values(name, count, signed):
        words = read_words(address_of(PREFIX + name), count)
        return [w - (1 << 32) if signed and w >> 31 else w for w in words]

    c = config
    neurons = np.array([values(f.name, c.neurons, f.signed) for f in NEURON_SCHEMA],
                       dtype=np.int64)
    synapses = np.array([values(f.name, c.synapses, f.signed) for f in SYNAPSE_SCHEMA],
                        dtype=np.int64).reshape(len(SYNAPSE_SCHEMA), c.syn_rows, c.syn_cols)
    regs = register_map(c)
    words = values("cfg", _cfg_words(c), False)
    cfg = [w - (1 << 32) if i in regs and regs[i].signed and w >> 31 else w
           for i, w in enumerate(words)]
    return NFUState(neurons, synapses, cfg)


def _cfg_words(c: NFUConfig) -> int:
    return LAYER_BASE + LAYER_STRIDE * c.layers


def _fits(lo: int, hi: int) -> bool:
    """Whether every value in [lo, hi] is an int32."""
    return -(1 << 31) <= lo and hi < 1 << 31


def _imm12(value: int) -> bool:
    return -2048 <= value <= 2047


# ---- the generator --------------------------------------------------------------------
def library(config: NFUConfig) -> str:
    """The software NFU for ``config``: state in RAM at its reset values and one subroutine
    per NFU row (``ROWS``), as assembly text. Results never depend on ``config.lanes``."""
    return _Library(config).text()


class _Library(AsmWriter):
    """Emits the library: constants, subroutines (one method per reference operation), data."""

    def __init__(self, c: NFUConfig):
        super().__init__(comment_column=38, separator=" ")
        self.c = c
        self.regs = register_map(c)
        self.range = {f.name: c.field_range(f) for f in NEURON_SCHEMA + SYNAPSE_SCHEMA}
        self.bits = {f.name: c.field_bits(f) for f in NEURON_SCHEMA + SYNAPSE_SCHEMA}
        self.signed = {f.name: f.signed for f in NEURON_SCHEMA + SYNAPSE_SCHEMA}
        # byte offset of each neuron field's array from nfu_soft_v (the arrays are contiguous)
        self.at = {f.name: 4 * c.neurons * k for k, f in enumerate(NEURON_SCHEMA)}
        self.fields_reachable = all(_imm12(off) for off in self.at.values())

    # ---- output ------------------------------------------------------------------------
    def text(self) -> str:
        c = self.c
        self.raw(f"# Software NFU for NFUConfig(neurons={c.neurons}, syn_rows={c.syn_rows}, "
                 f"syn_cols={c.syn_cols}, layers={c.layers}, widths {self._widths()}).")
        self.raw("# Generated by spikekal.nfu.software.library; docs/firmware.md, "
                 "\"Software NFU\".")
        self.raw("# Every subroutine: a0 = rs1, a1 = rs2 (cfgr/cfgw: a1 = the register "
                 "index), result in a0;")
        self.raw("# clobbers only ra (the call) and caller-saved registers; uses no stack.")
        self.constants()
        self.raw("    .text")
        for key in ROWS:
            self.blank()
            getattr(self, "op_" + key.split("_")[0])(key)
        self.blank()
        self.layer_routine()
        self.range_tails()
        self.data()
        return super().text()

    def _widths(self) -> str:
        return ", ".join(f"{f.name} {'s' if f.signed else 'u'}{self.bits[f.name]}"
                         for f in NEURON_SCHEMA + SYNAPSE_SCHEMA)

    def fresh(self, stem: str) -> str:
        return self.numbered(f".Lnfu_soft_{stem}_")

    def function(self, key: str, comment: str) -> None:
        name = symbol(key)
        row = ROWS[key]
        self.raw(f"# {row.name}: {row.summary}")
        for line in comment.strip().splitlines():
            self.raw(f"# {line.strip()}")
        self.raw(f"    .globl {name}")
        self.raw(f"    .type {name}, @function")
        self.label(name)

    # ---- constants -----------------------------------------------------------------------
    def constants(self) -> None:
        c = self.c
        row_shift = (4 * c.syn_cols).bit_length() - 1         # syn_cols is a power of two
        layer_shift = (4 * LAYER_STRIDE).bit_length() - 1
        assert 1 << row_shift == 4 * c.syn_cols and 1 << layer_shift == 4 * LAYER_STRIDE
        equ = [("NEURONS", c.neurons, "neurons in neuron memory"),
               ("SYN_ROWS", c.syn_rows, "synapse memory rows"),
               ("SYN_COLS", c.syn_cols, "synapse memory columns"),
               ("SYNAPSES", c.synapses, "synapses (rows x columns)"),
               ("LAYERS", c.layers, "layer descriptors"),
               ("MASK_BITS", MASK_BITS, "neurons per tick or layer side at most"),
               ("CFG_WORDS", _cfg_words(c), "words of nfu_soft_cfg (register indices)"),
               ("ROW_BYTES", 4 * c.syn_cols, "bytes per synapse row"),
               ("ROW_SHIFT", row_shift, "log2(ROW_BYTES)"),
               ("LAYER_SHIFT", layer_shift, "log2(bytes per layer descriptor)"),
               ("STATUS_RANGE", STATUS_RANGE, "STATUS flags"),
               ("STATUS_CFG", STATUS_CFG, ""), ("STATUS_LAYER", STATUS_LAYER, ""),
               ("STATUS_BITS", STATUS_BITS, "")]
        for f in NEURON_SCHEMA:
            equ.append((f"AT_{f.name.upper()}", self.at[f.name],
                        f"byte offset of nfu_soft_{f.name} from nfu_soft_v"))
        for f in NEURON_SCHEMA + SYNAPSE_SCHEMA:
            lo, hi = self.range[f.name]
            equ += [(f"{f.name.upper()}_MIN", lo, f"{f.text}: "
                     f"{'s' if f.signed else 'u'}{self.bits[f.name]}"),
                    (f"{f.name.upper()}_MAX", hi, "")]
        rlo, rhi = c.signed_range(c.reward_bits)
        equ += [("REWARD_MIN", rlo, f"nfu.reward operand: s{c.reward_bits}"),
                ("REWARD_MAX", rhi, "")]
        for name in SCALAR_NAMES:
            equ.append((f"R_{name}", index_of(name), "register index" if name == "STATUS"
                        else ""))
        for k, name in enumerate(LAYER_FIELDS):
            equ.append((f"L_{name}", 4 * LAYER_BASE + 4 * k,
                        "byte offset in nfu_soft_cfg of layer 0's descriptor field"
                        if k == 0 else ""))
        equ += [("KIND_NONE", KIND_NONE, "kinds of nfu_soft_cfg entries"),
                ("KIND_RO", KIND_RO, ""), ("KIND_W1C", KIND_W1C, ""),
                ("KIND_RW", KIND_RW, "read-write, unsigned"),
                ("KIND_RW_SIGNED", KIND_RW_SIGNED, "read-write, signed")]
        for name, value, comment in equ:
            self.ins(f".equ NFU_SOFT_{name}, {value}", comment)

    # ---- small building blocks (one rule each, as in reference.py) ---------------------------
    def reg(self, name: str) -> str:
        """Byte offset of configuration register ``name`` in nfu_soft_cfg."""
        return f"4*NFU_SOFT_R_{name}"

    def flag(self, bit: str, cfg: str, tmp: str) -> None:
        """STATUS |= bit (``cfg`` holds the address of nfu_soft_cfg)."""
        self.ins(f"lw {tmp}, 0({cfg})", f"STATUS |= {bit}")
        self.ins(f"ori {tmp}, {tmp}, NFU_SOFT_STATUS_{bit}")
        self.ins(f"sw {tmp}, 0({cfg})")

    def neuron(self, field: str, ptr: str, ptr_field: str, scratch: str | None = None) -> str:
        """The memory operand of ``field`` of the neuron whose ``ptr_field`` ``ptr`` points at."""
        offset = self.at[field] - self.at[ptr_field]
        if _imm12(offset):
            sym = f"NFU_SOFT_AT_{field.upper()}"
            if ptr_field != "v":
                sym += f"-NFU_SOFT_AT_{ptr_field.upper()}"
            return f"{sym}({ptr})" if offset else f"0({ptr})"
        assert scratch is not None, "a far neuron field needs a scratch register"
        self.ins(f"li {scratch}, NFU_SOFT_AT_{field.upper()}-NFU_SOFT_AT_{ptr_field.upper()}",
                f"address of {field}")
        self.ins(f"add {scratch}, {scratch}, {ptr}")
        return f"0({scratch})"

    def leak(self, x: str, k: str, tmp: str, signed: bool = True) -> None:
        """x = leak(x, k) = y - (y >> k) with y = x - (x > 0): x * (1 - 2^-k) truncated
        towards zero (x > 0: x - ceil(x / 2^k) = (x-1) - ((x-1) >> k)); k = 0 gives 0."""
        self.ins(f"{'sgtz' if signed else 'snez'} {tmp}, {x}", f"{x} = leak({x}, {k})")
        self.ins(f"sub {x}, {x}, {tmp}")
        self.ins(f"{'sra' if signed else 'srl'} {tmp}, {x}, {k}")
        self.ins(f"sub {x}, {x}, {tmp}")

    def rshr(self, x: str, k: str, tmp: str | None = None, half: str | None = None) -> None:
        """x = rshr(x, k): (x + half) >> k when ``half`` = 2^k >> 1 is in a register (the
        caller checked x + half cannot overflow), else (x >> k) + bit k-1 of x (any x)."""
        if half is not None:
            self.ins(f"add {x}, {x}, {half}", f"{x} = rshr({x}, {k})")
            self.ins(f"sra {x}, {x}, {k}")
            return
        self.ins(f"slli {tmp}, {x}, 1", f"{x} = rshr({x}, {k}): rounding bit k-1 of {x}")
        self.ins(f"srl {tmp}, {tmp}, {k}")
        self.ins(f"andi {tmp}, {tmp}, 1")
        self.ins(f"sra {x}, {x}, {k}")
        self.ins(f"add {x}, {x}, {tmp}")

    def half(self, dest: str, k: str) -> None:
        """dest = 2^k >> 1 (the rounding constant of rshr; 0 for k = 0)."""
        self.ins(f"li {dest}, 1", f"{dest} = 2^{k} >> 1")
        self.ins(f"sll {dest}, {dest}, {k}")
        self.ins(f"srli {dest}, {dest}, 1")

    def sat(self, x: str, what: str, tmp: str, bits: int | None = None) -> None:
        """x = clamp(x, MIN, MAX) of field or operand ``what``, a two's complement range of
        ``bits`` bits: x keeps its value when sign-extending its low bits gives it back."""
        bits = self.bits[what] if bits is None else bits
        if bits == 32:
            return
        done = self.fresh("sat")
        name = what.upper()
        self.ins(f"slli {tmp}, {x}, {32 - bits}", f"{x} = sat_{what}({x})")
        self.ins(f"srai {tmp}, {tmp}, {32 - bits}")
        self.ins(f"beq {tmp}, {x}, {done}")
        self.ins(f"srai {x}, {x}, 31", "-1 below, 0 above the range")
        self.ins(f"li {tmp}, NFU_SOFT_{name}_MAX")
        self.ins(f"xor {x}, {x}, {tmp}", "~MAX = MIN, or MAX")
        self.label(done)

    def sat_unsigned(self, x: str, what: str, tmp: str) -> None:
        """x = min(x, MAX) unsigned (x read as an unsigned word)."""
        if self.bits[what] == 32:
            return
        done = self.fresh("sat")
        self.ins(f"li {tmp}, NFU_SOFT_{what.upper()}_MAX", f"{x} = sat_{what}({x})")
        self.ins(f"bleu {x}, {tmp}, {done}")
        self.ins(f"mv {x}, {tmp}")
        self.label(done)

    def min_signed(self, x: str, y: str) -> None:
        done = self.fresh("min")
        self.ins(f"ble {x}, {y}, {done}", f"{x} = min({x}, {y})")
        self.ins(f"mv {x}, {y}")
        self.label(done)

    def array_span(self, start: str, end: str, count: str, array: str, what: str) -> None:
        """start = &nfu_soft_<array>[start], end = start + 4 * count (both overwritten)."""
        self.element_pointer(start, start, array, "t0")
        self.ins(f"slli {end}, {count}, 2")
        self.ins(f"add {end}, {end}, {start}", f"{end} = &{array}[{what}]")

    def row_pointer(self, reg: str, array: str, tmp: str) -> None:
        """reg = &nfu_soft_<array>[reg][0] (reg holds a synapse row)."""
        self.ins(f"slli {reg}, {reg}, NFU_SOFT_ROW_SHIFT")
        self.ins(f"la {tmp}, {PREFIX}{array}")
        self.ins(f"add {reg}, {reg}, {tmp}", f"{reg} = &{array}[row][0]")

    def element_pointer(self, dest: str, index: str, array: str, tmp: str) -> None:
        """dest = &nfu_soft_<array>[index] (``index`` is overwritten)."""
        self.ins(f"slli {index}, {index}, 2")
        self.ins(f"la {tmp}, {PREFIX}{array}")
        self.ins(f"add {dest}, {index}, {tmp}", f"{dest} = &{array}[...]")

    # ---- 64-bit pairs (lo, hi), for configurations whose intermediates exceed int32 -----------
    def pair_sum(self, lo: str, hi: str, a: str, b: str, tmp: str) -> None:
        """(lo, hi) = a + b, both int32 (lo must differ from a)."""
        self.ins(f"srai {hi}, {a}, 31", f"({lo}, {hi}) = {a} + {b} (64-bit)")
        self.ins(f"srai {tmp}, {b}, 31")
        self.ins(f"add {hi}, {hi}, {tmp}")
        self.ins(f"add {lo}, {a}, {b}")
        self.ins(f"sltu {tmp}, {lo}, {a}", "carry")
        self.ins(f"add {hi}, {hi}, {tmp}")

    def pair_difference(self, lo: str, hi: str, a: str, b: str, tmp: str) -> None:
        """(lo, hi) = a - b, both int32."""
        self.ins(f"srai {hi}, {a}, 31", f"({lo}, {hi}) = {a} - {b} (64-bit)")
        self.ins(f"srai {tmp}, {b}, 31")
        self.ins(f"sub {hi}, {hi}, {tmp}")
        self.ins(f"sltu {tmp}, {a}, {b}", "borrow")
        self.ins(f"sub {hi}, {hi}, {tmp}")
        self.ins(f"sub {lo}, {a}, {b}")

    def pair_add(self, lo: str, hi: str, b: str, tmp: str) -> None:
        """(lo, hi) += b, an int32 (b must differ from lo)."""
        self.ins(f"add {lo}, {lo}, {b}", f"({lo}, {hi}) += {b}")
        self.ins(f"sltu {tmp}, {lo}, {b}", "carry")
        self.ins(f"add {hi}, {hi}, {tmp}")
        self.ins(f"srai {tmp}, {b}, 31")
        self.ins(f"add {hi}, {hi}, {tmp}")

    def pair_add_pair(self, lo: str, hi: str, blo: str, bhi: str, tmp: str) -> None:
        self.ins(f"add {lo}, {lo}, {blo}", f"({lo}, {hi}) += ({blo}, {bhi})")
        self.ins(f"sltu {tmp}, {lo}, {blo}", "carry")
        self.ins(f"add {hi}, {hi}, {bhi}")
        self.ins(f"add {hi}, {hi}, {tmp}")

    def pair_sub_pair(self, lo: str, hi: str, blo: str, bhi: str, tmp: str) -> None:
        self.ins(f"sltu {tmp}, {lo}, {blo}", f"({lo}, {hi}) -= ({blo}, {bhi}): borrow")
        self.ins(f"sub {lo}, {lo}, {blo}")
        self.ins(f"sub {hi}, {hi}, {bhi}")
        self.ins(f"sub {hi}, {hi}, {tmp}")

    def pair_shift(self, lo: str, hi: str, k: str, tmp: str) -> None:
        """(lo, hi) >>= k, arithmetic, k in 1..31 (the caller branches around k = 0)."""
        self.ins(f"srl {lo}, {lo}, {k}", f"({lo}, {hi}) >>= {k}")
        self.ins(f"neg {tmp}, {k}", "32 - k (shift amounts are mod 32)")
        self.ins(f"sll {tmp}, {hi}, {tmp}")
        self.ins(f"or {lo}, {lo}, {tmp}")
        self.ins(f"sra {hi}, {hi}, {k}")

    def pair_rshr(self, lo: str, hi: str, k: str, ta: str, tb: str) -> None:
        """(lo, hi) = rshr((lo, hi), k), k in 0..31: shift, then add bit k-1 of the input."""
        done = self.fresh("rshr")
        self.ins(f"beqz {k}, {done}", f"({lo}, {hi}) = rshr(({lo}, {hi}), {k})")
        self.ins(f"addi {ta}, {k}, -1")
        self.ins(f"srl {ta}, {lo}, {ta}")
        self.ins(f"andi {ta}, {ta}, 1", "rounding bit k-1")
        self.pair_shift(lo, hi, k, tb)
        self.ins(f"add {lo}, {lo}, {ta}")
        self.ins(f"sltu {ta}, {lo}, {ta}", "carry")
        self.ins(f"add {hi}, {hi}, {ta}")
        self.label(done)

    def pair_leak(self, lo: str, hi: str, k: str, ta: str, tb: str, qa: str, qb: str) -> None:
        """(lo, hi) = leak((lo, hi), k) = y - (y >> k), y = x - (x > 0), k in 0..31."""
        self.ins(f"seqz {ta}, {hi}", f"({lo}, {hi}) = leak(({lo}, {hi}), {k}): x > 0?")
        self.ins(f"snez {tb}, {lo}")
        self.ins(f"and {ta}, {ta}, {tb}")
        self.ins(f"sgtz {tb}, {hi}")
        self.ins(f"or {ta}, {ta}, {tb}")
        self.ins(f"sltu {tb}, {lo}, {ta}", "y = x - (x > 0)")
        self.ins(f"sub {lo}, {lo}, {ta}")
        self.ins(f"sub {hi}, {hi}, {tb}")
        self.ins(f"mv {qa}, {lo}", f"q = y >> {k}")
        self.ins(f"mv {qb}, {hi}")
        done = self.fresh("leak")
        self.ins(f"beqz {k}, {done}")
        self.pair_shift(qa, qb, k, ta)
        self.label(done)
        self.pair_sub_pair(lo, hi, qa, qb, ta)

    def pair_sat(self, lo: str, hi: str, what: str, tmp: str) -> None:
        """lo = sat_<what>((lo, hi)): an int32 is saturated as usual, beyond int32 the sign
        of hi picks MIN or MAX."""
        wide, done = self.fresh("wide"), self.fresh("sat")
        name = what.upper()
        self.ins(f"srai {tmp}, {lo}, 31", f"{lo} = sat_{what}(({lo}, {hi}))")
        self.ins(f"bne {tmp}, {hi}, {wide}", "beyond int32")
        self.sat(lo, what, tmp)
        self.ins(f"j {done}")
        self.label(wide)
        self.ins(f"li {lo}, NFU_SOFT_{name}_MAX")
        self.ins(f"bgez {hi}, {done}")
        self.ins(f"li {lo}, NFU_SOFT_{name}_MIN")
        self.label(done)

    # ---- shared rules: span and layer (reference.span, reference.layer) ---------------------
    def span(self, limit: int | None) -> None:
        """a2 = n = min(a1, limit, neurons - a0), 0 if a0 >= neurons; RANGE if n < a1.
        a7 = &nfu_soft_cfg; clobbers t0, t1."""
        flagged, clipped = self.fresh("spanok"), self.fresh("clip")
        self.ins("la a7, nfu_soft_cfg")
        self.ins("li a2, 0", "n = 0 when the base is beyond memory")
        self.ins("li t0, NFU_SOFT_NEURONS")
        self.ins(f"bgeu a0, t0, {clipped}")
        self.ins("sub t0, t0, a0", "neurons - base")
        self.ins("mv a2, a1", "n = count")
        if limit is not None:
            self.ins(f"li t1, {limit}")
            skip = self.fresh("limit")
            self.ins(f"bleu a2, t1, {skip}", f"at most {limit}")
            self.ins("mv a2, t1")
            self.label(skip)
        self.ins(f"bleu a2, t0, {clipped}")
        self.ins("mv a2, t0")
        self.label(clipped)
        self.ins(f"beq a2, a1, {flagged}", "RANGE if n < count")
        self.flag("RANGE", "a7", "t0")
        self.label(flagged)

    def layer_routine(self) -> None:
        """The clipped descriptor of layer a0, shared by prop, elig and reward (link t6)."""
        self.raw("# Layer a0's clipped descriptor (reference.layer): a1 = PRE_BASE, "
                 "a2 = pre, a3 = POST_BASE,")
        self.raw("# a4 = post, a5 = W_BASE, a7 = &nfu_soft_cfg; no such layer: LAYER and "
                 "a2 = a4 = 0;")
        self.raw("# RANGE if a count was clipped. Called with jal t6; keeps a0, a6, t4, t5; "
                 "clobbers t0-t3.")
        valid, done, flag = (self.fresh(s) for s in ("valid", "layer", "clipped"))
        self.label(".Lnfu_soft_layer")
        self.ins("la a7, nfu_soft_cfg")
        self.ins("li t0, NFU_SOFT_LAYERS")
        self.ins(f"bltu a0, t0, {valid}")
        self.flag("LAYER", "a7", "t0")
        self.ins("li a2, 0", "an invalid layer processes nothing")
        self.ins("li a4, 0")
        self.ins("jr t6")
        self.label(valid)
        self.ins("slli t0, a0, NFU_SOFT_LAYER_SHIFT")
        self.ins("add t0, t0, a7")
        self.ins("lw a1, NFU_SOFT_L_PRE_BASE(t0)")
        self.ins("lw t1, NFU_SOFT_L_PRE_COUNT(t0)")
        self.ins("lw a3, NFU_SOFT_L_POST_BASE(t0)")
        self.ins("lw t2, NFU_SOFT_L_POST_COUNT(t0)")
        self.ins("lw a5, NFU_SOFT_L_W_BASE(t0)")
        self.ins("li a2, NFU_SOFT_MASK_BITS",
                "pre = max(0, min(PRE_COUNT, 32, neurons - PRE_BASE, syn_rows - W_BASE))")
        self.min_signed("a2", "t1")
        self.ins("li t3, NFU_SOFT_NEURONS")
        self.ins("sub t3, t3, a1")
        self.min_signed("a2", "t3")
        self.ins("li t3, NFU_SOFT_SYN_ROWS")
        self.ins("sub t3, t3, a5")
        self.min_signed("a2", "t3")
        self.max_zero("a2")
        self.ins("li a4, NFU_SOFT_SYN_COLS",
                "post = max(0, min(POST_COUNT, syn_cols, neurons - POST_BASE))")
        self.min_signed("a4", "t2")
        self.ins("li t3, NFU_SOFT_NEURONS")
        self.ins("sub t3, t3, a3")
        self.min_signed("a4", "t3")
        self.max_zero("a4")
        self.ins(f"bne a2, t1, {flag}", "RANGE if either was clipped")
        self.ins(f"beq a4, t2, {done}")
        self.label(flag)
        self.flag("RANGE", "a7", "t0")
        self.label(done)
        self.ins("jr t6")

    def max_zero(self, x: str) -> None:
        done = self.fresh("pos")
        self.ins(f"bgez {x}, {done}", f"{x} = max(0, {x})")
        self.ins(f"li {x}, 0")
        self.label(done)

    def range_tails(self) -> None:
        """Shared ends of the field accesses beyond memory: RANGE, and rd = 0 for a read."""
        self.blank()
        self.label(".Lnfu_soft_range_zero", "index beyond memory: RANGE, rd = 0")
        self.ins("li a0, 0")
        self.label(".Lnfu_soft_range", "index beyond memory: RANGE, nothing changes")
        self.ins("la t0, nfu_soft_cfg")
        self.flag("RANGE", "t0", "t1")
        self.ins("ret")

    # ---- nfu.tick (reference.tick) ------------------------------------------------------
    def tick_narrow(self) -> bool:
        """Whether every tick intermediate is an int32 (and the fields are in imm12 reach)."""
        (vlo, vhi), (ilo, ihi), (blo, bhi) = (self.range[f] for f in ("v", "i", "bias"))
        slo, shi = ilo + blo, ihi + bhi
        return (self.fields_reachable and _fits(vlo - vhi, vhi - vlo) and _fits(slo, shi)
                and _fits(vlo + slo, vhi + shi))

    def tick_half(self) -> bool:
        """Whether I' + bias + 2^(K_IV-1) stays an int32 (the cheap rshr)."""
        (_, ihi), (_, bhi) = self.range["i"], self.range["bias"]
        return _fits(0, ihi + bhi + (1 << (DECAY_SHIFT_MAX - 1)))

    def op_tick(self, key: str) -> None:
        narrow = self.tick_narrow()
        self.function(key, """
            a0 = first neuron, a1 = count -> a0 = spike mask (bit k: neuron a0 + k).
            n = min(count, 32, neurons - a0) neurons, RANGE if fewer than count. Each neuron:
            I' = leak(I, K_I); V' = sat_v(V_REST + leak(V - V_REST, K_V) + rshr(I' + bias, K_IV));
            V' >= V_TH spikes: V' = V_RESET (RESET_MODE 0) or sat_v(V' - (V_TH - V_RESET)) (1),
            tr = sat(leak(tr, K_TR) + A_TR), dec likewise, cnt = sat(cnt + 1); spk = spike.
            Neurons are independent: processed from the last to the first, mask = mask << 1 | s.
            """ + ("Arithmetic: 32-bit." if narrow else
                   "Arithmetic: V' in 64-bit pairs (this configuration's ranges need it)."))
        done = self.fresh("tick_done")
        self.span(MASK_BITS)
        self.ins("mv a5, a2", "a5 = neurons left")
        self.ins("add a6, a0, a2", "a6 = &v[first + n - 1]")
        self.ins("addi a6, a6, -1")
        self.element_pointer("a6", "a6", "v", "t0")
        self.ins("li a0, 0", "mask")
        self.ins(f"beqz a5, {done}")
        loop, fire, nxt = self.fresh("tick_loop"), self.fresh("tick_fire"), self.fresh("tick_next")
        half = None
        if narrow:
            self.ins(f"lw a1, {self.reg('K_I')}(a7)", "loop invariants")
            self.ins(f"lw a2, {self.reg('K_V')}(a7)")
            self.ins(f"lw a3, {self.reg('V_REST')}(a7)")
            self.ins(f"lw a4, {self.reg('K_IV')}(a7)")
            self.ins(f"lw t1, {self.reg('V_TH')}(a7)")
            self.ins(f"lw t2, {self.reg('K_TR')}(a7)")
            self.ins(f"lw t3, {self.reg('K_DEC')}(a7)")
            if self.tick_half():
                half = "t0"
                self.half("t0", "a4")
            self.label(loop)
            self.tick_membrane_narrow(half)
        else:
            self.label(loop)
            self.tick_membrane_wide()
        ad = None if narrow else "a4"
        self.ins("slli a0, a0, 1")
        self.ins(f"bge t4, t1, {fire}", "V' >= V_TH: spike")
        self.ins(f"sw t4, {self.neuron('v', 'a6', 'v', ad)}", "no spike: V = V'")
        self.ins(f"sw zero, {self.neuron('spk', 'a6', 'v', ad)}", "spk = 0")
        self.ins(f"lw t4, {self.neuron('tr', 'a6', 'v', ad)}", "tr = leak(tr, K_TR)")
        self.ins(f"lw t6, {self.neuron('dec', 'a6', 'v', ad)}", "dec = leak(dec, K_DEC)")
        self.leak("t4", "t2", "t5", signed=False)
        self.ins(f"sw t4, {self.neuron('tr', 'a6', 'v', ad)}")
        self.leak("t6", "t3", "t5", signed=False)
        self.ins(f"sw t6, {self.neuron('dec', 'a6', 'v', ad)}")
        self.label(nxt)
        self.ins("addi a6, a6, -4")
        self.ins("addi a5, a5, -1")
        self.ins(f"bnez a5, {loop}")
        self.label(done)
        self.ins("ret")
        self.tick_fire(fire, nxt, ad)

    def tick_membrane_narrow(self, half: str | None) -> None:
        """t4 = V' of the neuron a6 points at, I stored (32-bit; invariants in a1-a4, t0)."""
        self.ins(f"lw t4, {self.neuron('i', 'a6', 'v')}", "I' = leak(I, K_I)")
        self.ins(f"lw t6, {self.neuron('v', 'a6', 'v')}")
        self.leak("t4", "a1", "t5")
        self.ins(f"sw t4, {self.neuron('i', 'a6', 'v')}")
        self.ins(f"lw t5, {self.neuron('bias', 'a6', 'v')}", "r = rshr(I' + bias, K_IV)")
        self.ins("sub t6, t6, a3", "V - V_REST")
        self.ins("add t4, t4, t5")
        self.rshr("t4", "a4", "t5", half)
        self.leak("t6", "a2", "t5")
        self.ins("add t6, t6, a3", "V_REST + leak(V - V_REST, K_V)")
        self.ins("add t4, t4, t6", "V' = sat_v(...)")
        self.sat("t4", "v", "t5")

    def tick_membrane_wide(self) -> None:
        """t4 = V' of the neuron a6 points at, I stored, t1 = V_TH, t2 = K_TR, t3 = K_DEC
        (64-bit pairs; a4 is the far-field address scratch)."""
        ad = "a4"
        self.ins(f"lw t4, {self.neuron('i', 'a6', 'v', ad)}", "I' = leak(I, K_I)")
        self.ins(f"lw t0, {self.reg('K_I')}(a7)")
        self.leak("t4", "t0", "t5")
        self.ins(f"sw t4, {self.neuron('i', 'a6', 'v', ad)}")
        self.ins(f"lw t6, {self.neuron('bias', 'a6', 'v', ad)}", "s = I' + bias (t1, t5)")
        self.pair_sum("t1", "t5", "t4", "t6", "t2")
        self.ins(f"lw t0, {self.reg('K_IV')}(a7)", "r = rshr(s, K_IV)")
        self.pair_rshr("t1", "t5", "t0", "t2", "t3")
        self.ins(f"lw a1, {self.neuron('v', 'a6', 'v', ad)}", "d = V - V_REST (a2, a3)")
        self.ins(f"lw t6, {self.reg('V_REST')}(a7)")
        self.pair_difference("a2", "a3", "a1", "t6", "t2")
        self.ins(f"lw t0, {self.reg('K_V')}(a7)")
        self.pair_leak("a2", "a3", "t0", "t2", "t3", "t4", "a1")
        self.ins("add a2, a2, t6", "V_REST + leak(d, K_V): an int32")
        self.pair_add("t1", "t5", "a2", "t2")
        self.pair_sat("t1", "t5", "v", "t2")
        self.ins("mv t4, t1", "t4 = V'")
        self.ins(f"lw t1, {self.reg('V_TH')}(a7)")
        self.ins(f"lw t2, {self.reg('K_TR')}(a7)")
        self.ins(f"lw t3, {self.reg('K_DEC')}(a7)")

    def tick_fire(self, fire: str, nxt: str, ad: str | None) -> None:
        """The spiking neuron's reset, trace and count increments (t4 = V', t1 = V_TH)."""
        reset, keep = self.fresh("tick_reset"), self.fresh("tick_keep")
        self.label(fire, "spike")
        self.ins("ori a0, a0, 1")
        self.ins("li t5, 1")
        self.ins(f"sw t5, {self.neuron('spk', 'a6', 'v', ad)}", "spk = 1")
        self.ins(f"lw t5, {self.reg('RESET_MODE')}(a7)")
        self.ins(f"lw t6, {self.reg('V_RESET')}(a7)")
        self.ins(f"beqz t5, {reset}", "RESET_MODE 0: V = V_RESET")
        self.ins("sub t4, t4, t1", "1: V_RESET + (V' - V_TH), at most V_MAX:")
        self.ins("li t5, NFU_SOFT_V_MAX", "overshoot and room are unsigned, < 2^v_bits")
        self.ins("sub t5, t5, t6", "room = V_MAX - V_RESET")
        self.ins(f"bleu t4, t5, {keep}")
        self.ins("mv t4, t5")
        self.label(keep)
        self.ins("add t6, t6, t4")
        self.label(reset)
        self.ins(f"sw t6, {self.neuron('v', 'a6', 'v', ad)}")
        for field, k, amp in (("tr", "t2", "A_TR"), ("dec", "t3", "A_DEC")):
            self.ins(f"lw t4, {self.neuron(field, 'a6', 'v', ad)}",
                    f"{field} = sat_{field}(leak({field}) + {amp})")
            self.ins(f"lw t6, {self.reg(amp)}(a7)")
            self.leak("t4", k, "t5", signed=False)
            self.ins("add t4, t4, t6")
            if self.bits[field] == 32:
                ok = self.fresh("nocarry")
                self.ins(f"bgeu t4, t6, {ok}", "a carry saturates")
                self.ins("li t4, -1")
                self.label(ok)
            else:
                self.sat_unsigned("t4", field, "t5")
            self.ins(f"sw t4, {self.neuron(field, 'a6', 'v', ad)}")
        full = self.fresh("cnt_full")
        self.ins(f"lw t4, {self.neuron('cnt', 'a6', 'v', ad)}", "cnt = sat_cnt(cnt + 1)")
        self.ins("li t5, NFU_SOFT_CNT_MAX")
        self.ins(f"beq t4, t5, {full}")
        self.ins("addi t4, t4, 1")
        self.ins(f"sw t4, {self.neuron('cnt', 'a6', 'v', ad)}")
        self.label(full)
        self.ins(f"j {nxt}")

    # ---- nfu.prop (reference.prop) ------------------------------------------------------
    def prop_narrow(self) -> bool:
        """Whether I plus the weights of a whole layer side stays an int32."""
        c = self.c
        pre = min(MASK_BITS, c.neurons, c.syn_rows)
        (ilo, ihi), (wlo, whi) = self.range["i"], self.range["w"]
        return _fits(ilo + pre * wlo, ihi + pre * whi)

    def op_prop(self, key: str) -> None:
        narrow = self.prop_narrow()
        self.function(key, """
            a0 = layer, a1 = spike mask. m = mask & (2^pre - 1); each post neuron j:
            I[POST_BASE + j] = sat_i(I + sum of w[W_BASE + i, j] over the set bits i of m),
            summed exactly and saturated once.
            """ + ("The sums fit an int32: rows are added into I, then I is saturated."
                   if narrow else "Sums in 64-bit pairs, one post neuron at a time."))
        done = self.fresh("prop_done")
        self.ins("mv a6, a1", "a6 = mask")
        self.ins("jal t6, .Lnfu_soft_layer")
        self.ins(f"beqz a2, {done}")
        self.ins(f"beqz a4, {done}")
        self.ins("li t0, 32", "m = mask & (2^pre - 1), pre in 1..32")
        self.ins("sub t0, t0, a2")
        self.ins("li t1, -1")
        self.ins("srl t1, t1, t0")
        self.ins("and a6, a6, t1")
        self.ins(f"beqz a6, {done}", "no spike: nothing changes")
        self.array_span("a3", "a4", "a4", "i", "POST_BASE + post")
        self.row_pointer("a5", "w", "t0")
        if narrow:
            self.prop_rows(done)
        else:
            self.prop_columns()
        self.label(done)
        self.ins("ret")

    def prop_rows(self, done: str) -> None:
        bit, row, nxt, sat = (self.fresh(s) for s in ("prop_bit", "prop_row", "prop_next",
                                                      "prop_sat"))
        self.label(bit, "for each pre neuron i (mask bit 0 = row a5)")
        self.ins("andi t0, a6, 1")
        self.ins(f"beqz t0, {nxt}")
        self.ins("mv t1, a3")
        self.ins("mv t2, a5")
        self.label(row, "I[POST_BASE + j] += w[row, j] (exact: the sums fit)")
        self.ins("lw t4, 0(t2)")
        self.ins("lw t3, 0(t1)")
        self.ins("addi t2, t2, 4")
        self.ins("add t3, t3, t4")
        self.ins("sw t3, 0(t1)")
        self.ins("addi t1, t1, 4")
        self.ins(f"bne t1, a4, {row}")
        self.label(nxt)
        self.ins("srli a6, a6, 1")
        self.ins("addi a5, a5, NFU_SOFT_ROW_BYTES")
        self.ins(f"bnez a6, {bit}")
        self.label(sat, "then saturate each post current once")
        self.ins("lw t3, 0(a3)")
        self.sat("t3", "i", "t4")
        self.ins("sw t3, 0(a3)")
        self.ins("addi a3, a3, 4")
        self.ins(f"bne a3, a4, {sat}")

    def prop_columns(self) -> None:
        col, bit, skip = self.fresh("prop_col"), self.fresh("prop_bit"), self.fresh("prop_skip")
        self.label(col, "for each post neuron j: acc = I (t3, t4)")
        self.ins("lw t3, 0(a3)")
        self.ins("srai t4, t3, 31")
        self.ins("mv t5, a6", "mask bits left")
        self.ins("mv a0, a5", "&w[W_BASE][j]")
        self.label(bit)
        self.ins("andi a7, t5, 1")
        self.ins(f"beqz a7, {skip}")
        self.ins("lw a7, 0(a0)")
        self.pair_add("t3", "t4", "a7", "a1")
        self.label(skip)
        self.ins("srli t5, t5, 1")
        self.ins("addi a0, a0, NFU_SOFT_ROW_BYTES")
        self.ins(f"bnez t5, {bit}")
        self.pair_sat("t3", "t4", "i", "a1")
        self.ins("sw t3, 0(a3)")
        self.ins("addi a3, a3, 4")
        self.ins("addi a5, a5, 4")
        self.ins(f"bne a3, a4, {col}")

    # ---- nfu.elig (reference.elig) ------------------------------------------------------
    def elig_bounds(self) -> tuple[int, tuple[int, int]]:
        """The largest STDP term, and the range of e before its saturation."""
        (_, ahi), (_, thi) = self.c.unsigned_range(self.c.amp_bits), self.range["tr"]
        (elo, ehi) = self.range["e"]
        term = ahi * thi
        return term, (elo - term, ehi + term)

    def op_elig(self, key: str) -> None:
        term, (lo, hi) = self.elig_bounds()
        narrow = _fits(lo, hi)
        half = narrow and _fits(0, term + (1 << (SHIFT_MAX - 1)))
        self.function(key, """
            a0 = layer. For every pre i < pre, post j < post, with e = e[W_BASE + i, j]:
            e = sat_e(leak(e, K_E)
                 + spk[POST_BASE + j] * rshr(A_PLUS * tr[PRE_BASE + i], E_SHIFT)
                 - spk[PRE_BASE + i] * rshr(A_MINUS * tr[POST_BASE + j], E_SHIFT)).
            A row whose pre neuron did not spike takes the loop without the depression term.
            """ + ("Arithmetic: 32-bit." if narrow else
                   "Arithmetic: 64-bit pairs (this configuration's ranges need it)."))
        done = self.fresh("elig_done")
        self.ins("jal t6, .Lnfu_soft_layer")
        self.ins(f"beqz a2, {done}")
        self.ins(f"beqz a4, {done}")
        self.array_span("a1", "a2", "a2", "tr", "PRE_BASE + pre")
        self.array_span("a3", "a4", "a4", "tr", "POST_BASE + post")
        self.row_pointer("a5", "e", "t0")
        if narrow:
            self.elig_narrow(half)
        else:
            self.elig_wide()
        self.label(done)
        self.ins("ret")

    def elig_rows(self, pot, synapse) -> None:
        """The loops of nfu.elig: ``pot()`` computes a row's potentiation term, then one of
        two inner loops (without and with the depression term) runs ``synapse(with_dep)``
        on every synapse of the row (a5 = &e, t4 = &tr of the post neuron)."""
        row, plain, dep, end = (self.fresh(s) for s in ("elig_row", "elig_pot", "elig_dep",
                                                        "elig_row_end"))
        self.label(row, "for each pre neuron (a1 = &tr[PRE_BASE + i])")
        pot()
        self.ins(f"lw t5, {self.neuron('spk', 'a1', 'tr', 't5')}", "pre spiked?")
        self.ins("mv t4, a3", "t4 = &tr[POST_BASE + j]")
        self.ins(f"bnez t5, {dep}")
        for label, with_dep in ((plain, False), (dep, True)):
            self.label(label, "for each post neuron" + (" (pre spiked)" if with_dep else ""))
            synapse(with_dep)
            self.ins("addi t4, t4, 4")
            self.ins("addi a5, a5, 4")
            self.ins(f"bne t4, a4, {label}")
            if not with_dep:
                self.ins(f"j {end}")
        self.label(end)
        self.ins("sub t5, a4, a3", "a5 = next synapse row")
        self.ins("sub a5, a5, t5")
        self.ins("addi a5, a5, NFU_SOFT_ROW_BYTES")
        self.ins("addi a1, a1, 4")
        self.ins(f"bne a1, a2, {row}")

    def elig_narrow(self, half: bool) -> None:
        """32-bit: K_E in a6, A_PLUS in a0, A_MINUS in t0, E_SHIFT in a7 (its half in t1)."""
        self.ins(f"lw a6, {self.reg('K_E')}(a7)", "loop invariants")
        self.ins(f"lw a0, {self.reg('A_PLUS')}(a7)")
        self.ins(f"lw t0, {self.reg('A_MINUS')}(a7)")
        self.ins(f"lw a7, {self.reg('E_SHIFT')}(a7)")
        h = None
        if half:
            h = "t1"
            self.half("t1", "a7")

        def pot():
            self.ins("lw t2, 0(a1)", "pot = rshr(A_PLUS * tr_pre, E_SHIFT)")
            self.ins("mul t2, t2, a0")
            self.rshr("t2", "a7", "t5", h)

        def synapse(with_dep):
            skip = self.fresh("elig_nopot")
            self.ins("lw t3, 0(a5)", "e = leak(e, K_E)")
            self.ins(f"lw t6, {self.neuron('spk', 't4', 'tr', 't6')}")
            self.leak("t3", "a6", "t5")
            self.ins(f"beqz t6, {skip}", "post spiked: + pot")
            self.ins("add t3, t3, t2")
            self.label(skip)
            if with_dep:
                self.ins("lw t5, 0(t4)", "- rshr(A_MINUS * tr_post, E_SHIFT)")
                self.ins("mul t5, t5, t0")
                self.rshr("t5", "a7", "t6", h)
                self.ins("sub t3, t3, t5")
            self.sat("t3", "e", "t5")
            self.ins("sw t3, 0(a5)")

        self.elig_rows(pot, synapse)

    def elig_wide(self) -> None:
        """64-bit pairs: pot in (a0, a6), dep in (t0, t1), e in (t2, t3); registers reloaded."""
        def pot():
            self.ins("lw t5, 0(a1)", "pot = rshr(A_PLUS * tr_pre, E_SHIFT) (a0, a6)")
            self.ins(f"lw t6, {self.reg('A_PLUS')}(a7)")
            self.ins("mul a0, t5, t6")
            self.ins("mulhu a6, t5, t6")
            self.ins(f"lw t5, {self.reg('E_SHIFT')}(a7)")
            self.pair_rshr("a0", "a6", "t5", "t6", "t2")

        def synapse(with_dep):
            skip = self.fresh("elig_nopot")
            if with_dep:
                self.ins("lw t5, 0(t4)", "dep = rshr(A_MINUS * tr_post, E_SHIFT) (t0, t1)")
                self.ins(f"lw t6, {self.reg('A_MINUS')}(a7)")
                self.ins("mul t0, t5, t6")
                self.ins("mulhu t1, t5, t6")
                self.ins(f"lw t5, {self.reg('E_SHIFT')}(a7)")
                self.pair_rshr("t0", "t1", "t5", "t6", "t2")
            self.ins("lw t2, 0(a5)", "e = leak(e, K_E) (t2, t3)")
            self.ins(f"lw t5, {self.reg('K_E')}(a7)")
            self.leak("t2", "t5", "t6")
            self.ins("srai t3, t2, 31")
            self.ins(f"lw t5, {self.neuron('spk', 't4', 'tr', 't5')}")
            self.ins(f"beqz t5, {skip}", "post spiked: + pot")
            self.pair_add_pair("t2", "t3", "a0", "a6", "t5")
            self.label(skip)
            if with_dep:
                self.pair_sub_pair("t2", "t3", "t0", "t1", "t5")
            self.pair_sat("t2", "t3", "e", "t5")
            self.ins("sw t2, 0(a5)")

        self.elig_rows(pot, synapse)

    # ---- nfu.reward (reference.reward) ----------------------------------------------------
    def reward_bounds(self) -> tuple[tuple[int, int], tuple[int, int]]:
        """The range of R * e, and of w + rshr(R * e, LR_SHIFT) before the clamp."""
        rlo, rhi = self.c.signed_range(self.c.reward_bits)
        elo, ehi = self.range["e"]
        corners = [rlo * elo, rlo * ehi, rhi * elo, rhi * ehi]
        plo, phi = min(corners), max(corners)
        wlo, whi = self.range["w"]
        return (plo, phi), (wlo + plo, whi + phi)

    def op_reward(self, key: str) -> None:
        (plo, phi), (lo, hi) = self.reward_bounds()
        narrow = _fits(plo, phi) and _fits(lo, hi)
        self.function(key, """
            a0 = layer | j << 8, a1 = R. On post neuron j of layer a0 & 0xFF (RANGE if j >= post
            of a valid layer): R = clamp(sext(a1), REWARD_MIN, REWARD_MAX) and for every pre i,
            w[W_BASE + i, j] = min(max(w + rshr(R * e, LR_SHIFT), W_MIN), W_MAX).
            """ + ("Arithmetic: 32-bit." if narrow else
                   "Arithmetic: 64-bit pairs (this configuration's ranges need it)."))
        done, ok = self.fresh("reward_done"), self.fresh("reward_ok")
        self.ins("mv a6, a1", "a6 = R")
        self.ins("srli t4, a0, 8", "t4 = j")
        self.ins("andi a0, a0, 0xFF", "a0 = layer")
        self.ins("jal t6, .Lnfu_soft_layer")
        self.ins("li t0, NFU_SOFT_LAYERS")
        self.ins(f"bgeu a0, t0, {done}", "no such layer: LAYER only")
        self.ins(f"bltu t4, a4, {ok}")
        self.flag("RANGE", "a7", "t0")
        self.ins("ret")
        self.label(ok)
        self.ins(f"beqz a2, {done}")
        self.sat("a6", "reward", "t0", self.c.reward_bits)
        self.ins("slli a5, a5, NFU_SOFT_ROW_SHIFT", "a5 = &w[W_BASE][j], a3 = &e[W_BASE][j]")
        self.ins("slli t4, t4, 2")
        self.ins("add a5, a5, t4")
        self.ins(f"la t0, {PREFIX}e")
        self.ins("add a3, a5, t0")
        self.ins(f"la t0, {PREFIX}w")
        self.ins("add a5, a5, t0")
        self.ins("slli a2, a2, NFU_SOFT_ROW_SHIFT")
        self.ins("add a2, a2, a5", "a2 = &w[W_BASE + pre][j]")
        self.ins(f"lw t0, {self.reg('LR_SHIFT')}(a7)")
        self.ins(f"lw t2, {self.reg('W_MIN')}(a7)")
        self.ins(f"lw t3, {self.reg('W_MAX')}(a7)")
        loop = self.fresh("reward_row")
        if narrow:
            h = None
            if _fits(plo, phi + (1 << (SHIFT_MAX - 1))):
                h = "t1"
                self.half("t1", "t0")
            self.label(loop, "for each pre row")
            self.ins("lw t4, 0(a3)")
            self.ins("lw t5, 0(a5)")
            self.ins("mul t4, t4, a6", "R * e")
            self.rshr("t4", "t0", "t6", h)
            self.ins("add t5, t5, t4")
            self.clamp_runtime("t5", "t2", "t3")
            self.ins("sw t5, 0(a5)")
        else:
            self.label(loop, "for each pre row")
            self.ins("lw t4, 0(a3)")
            self.ins("mul a0, t4, a6", "R * e (a0, a1)")
            self.ins("mulh a1, t4, a6")
            self.pair_rshr("a0", "a1", "t0", "t4", "t5")
            self.ins("lw t5, 0(a5)")
            self.pair_add("a0", "a1", "t5", "t4")
            store, wide = self.fresh("reward_store"), self.fresh("reward_wide")
            self.ins("srai t4, a0, 31")
            self.ins(f"bne t4, a1, {wide}", "beyond int32")
            self.clamp_runtime("a0", "t2", "t3")
            self.ins(f"j {store}")
            self.label(wide)
            self.ins("mv a0, t3", "above: W_MAX")
            self.ins(f"bgez a1, {store}")
            self.ins("mv a0, t2", "below: min(W_MIN, W_MAX)")
            self.min_signed("a0", "t3")
            self.label(store)
            self.ins("sw a0, 0(a5)")
        self.ins("addi a3, a3, NFU_SOFT_ROW_BYTES")
        self.ins("addi a5, a5, NFU_SOFT_ROW_BYTES")
        self.ins(f"bne a5, a2, {loop}")
        self.label(done)
        self.ins("ret")

    def clamp_runtime(self, x: str, lo: str, hi: str) -> None:
        """x = min(max(x, lo), hi) (so hi wins when lo > hi)."""
        above = self.fresh("max")
        self.ins(f"bge {x}, {lo}, {above}", f"{x} = min(max({x}, W_MIN), W_MAX)")
        self.ins(f"mv {x}, {lo}")
        self.label(above)
        self.min_signed(x, hi)

    # ---- nfu.inject, nfu.clear (reference.inject, reference.clear) ---------------------------
    def op_inject(self, key: str) -> None:
        self.function(key, """
            a0 = neuron, a1 = value: bias = sat_bias(rshr(sext(value), IN_SHIFT));
            a neuron beyond memory: RANGE, nothing changes.
            """)
        self.ins("li t0, NFU_SOFT_NEURONS")
        self.ins("bgeu a0, t0, .Lnfu_soft_range")
        self.ins("la t1, nfu_soft_cfg")
        self.ins(f"lw t0, {self.reg('IN_SHIFT')}(t1)")
        self.rshr("a1", "t0", "t2")
        self.sat("a1", "bias", "t2")
        self.element_pointer("t1", "a0", "bias", "t1")
        self.ins("sw a1, 0(t1)")
        self.ins("ret")

    def op_clear(self, key: str) -> None:
        self.function(key, """
            a0 = first neuron, a1 = count: n = min(count, neurons - a0) neurons (RANGE if fewer)
            get V = V_REST and I = tr = dec = spk = cnt = 0; bias is kept.
            """)
        done, loop = self.fresh("clear_done"), self.fresh("clear_loop")
        self.span(None)
        self.ins(f"beqz a2, {done}")
        self.ins(f"lw t1, {self.reg('V_REST')}(a7)")
        self.element_pointer("a3", "a0", "v", "t0")
        self.ins("slli a2, a2, 2")
        self.ins("add a2, a2, a3", "a2 = &v[first + n]")
        self.label(loop)
        self.ins(f"sw t1, {self.neuron('v', 'a3', 'v', 't0')}", "V = V_REST")
        for f in NEURON_SCHEMA:
            if f.name not in ("v", "bias"):
                self.ins(f"sw zero, {self.neuron(f.name, 'a3', 'v', 't0')}", f"{f.name} = 0")
        self.ins("addi a3, a3, 4")
        self.ins(f"bne a3, a2, {loop}")
        self.label(done)
        self.ins("ret")

    # ---- field access (reference.field) ---------------------------------------------------
    def op_get(self, key: str) -> None:
        field = ROWS[key].extra["field"]
        limit = "NFU_SOFT_NEURONS" if ROWS[key].extra["group"] == "neuron" else \
            "NFU_SOFT_SYNAPSES"
        self.function(key, f"a0 = index -> a0 = {field}[a0]; beyond memory: RANGE, a0 = 0.")
        self.ins(f"li t0, {limit}")
        self.ins("bgeu a0, t0, .Lnfu_soft_range_zero")
        self.element_pointer("t0", "a0", field, "t0")
        self.ins("lw a0, 0(t0)")
        self.ins("ret")

    def op_set(self, key: str) -> None:
        field = ROWS[key].extra["field"]
        limit = "NFU_SOFT_NEURONS" if ROWS[key].extra["group"] == "neuron" else \
            "NFU_SOFT_SYNAPSES"
        kind = "sext(value)" if self.signed[field] else "value (unsigned)"
        self.function(key, f"a0 = index, a1 = value: {field}[a0] = sat_{field}({kind}); "
                           f"beyond memory: RANGE, nothing changes.")
        self.ins(f"li t0, {limit}")
        self.ins("bgeu a0, t0, .Lnfu_soft_range")
        if self.signed[field]:
            self.sat("a1", field, "t0")
        else:
            self.sat_unsigned("a1", field, "t0")
        self.element_pointer("t0", "a0", field, "t0")
        self.ins("sw a1, 0(t0)")
        self.ins("ret")

    # ---- configuration (reference.cfg_read, reference.cfg_write) ------------------------------
    def op_cfgr(self, key: str) -> None:
        self.function(key, """
            a1 = register index -> a0 = its value; no such register: CFG, a0 = 0.
            """)
        missing = self.fresh("cfgr_missing")
        self.ins("li t0, NFU_SOFT_CFG_WORDS")
        self.ins(f"bgeu a1, t0, {missing}")
        self.ins("la t0, .Lnfu_soft_cfg_kind")
        self.ins("add t0, t0, a1")
        self.ins("lbu t0, 0(t0)")
        self.ins(f"beqz t0, {missing}", "KIND_NONE")
        self.element_pointer("t0", "a1", "cfg", "t0")
        self.ins("lw a0, 0(t0)")
        self.ins("ret")
        self.label(missing)
        self.ins("li a0, 0")
        self.ins("la t0, nfu_soft_cfg")
        self.flag("CFG", "t0", "t1")
        self.ins("ret")

    def op_cfgw(self, key: str) -> None:
        self.function(key, """
            a0 = value, a1 = register index: register = value read with its signedness,
            clamped to its range (CFG if that changed it); STATUS &= ~value (w1c);
            a read-only or missing register: CFG, nothing else changes.
            """)
        refuse, rw, signed, store, done = (self.fresh(s) for s in (
            "cfgw_refuse", "cfgw_rw", "cfgw_signed", "cfgw_store", "cfgw_done"))
        self.ins("la t2, nfu_soft_cfg")
        self.ins("li t0, NFU_SOFT_CFG_WORDS")
        self.ins(f"bgeu a1, t0, {refuse}")
        self.ins("la t0, .Lnfu_soft_cfg_kind")
        self.ins("add t0, t0, a1")
        self.ins("lbu t1, 0(t0)", "t1 = kind")
        self.ins("slli a1, a1, 2")
        self.ins("add t3, t2, a1", "t3 = &cfg[index]")
        self.ins("li t0, NFU_SOFT_KIND_RW")
        self.ins(f"bgeu t1, t0, {rw}")
        self.ins("li t0, NFU_SOFT_KIND_W1C")
        self.ins(f"bne t1, t0, {refuse}", "none or read-only")
        self.ins("lw t0, 0(t2)", "STATUS &= ~value")
        self.ins("not a0, a0")
        self.ins("and t0, t0, a0")
        self.ins("andi t0, t0, NFU_SOFT_STATUS_BITS")
        self.ins("sw t0, 0(t2)")
        self.ins("ret")
        self.label(rw)
        self.ins("la t0, .Lnfu_soft_cfg_lo")
        self.ins("add t0, t0, a1")
        self.ins("lw t4, 0(t0)", "t4 = lo")
        self.ins("la t0, .Lnfu_soft_cfg_hi")
        self.ins("add t0, t0, a1")
        self.ins("lw t5, 0(t0)", "t5 = hi")
        self.ins("mv t6, a0")
        self.ins("li t0, NFU_SOFT_KIND_RW_SIGNED")
        self.ins(f"beq t1, t0, {signed}")
        # unsigned registers all start at 0 in the map: then only their upper bound can bind
        unsigned_lo = any(r.lo for r in self.regs.values() if r.kind == "rw" and not r.signed)
        for label, suffix in ((None, "u"), (signed, "")):
            if label:
                self.label(label)
            up, down = self.fresh("lo"), self.fresh("hi")
            if unsigned_lo or not suffix:
                self.ins(f"bge{suffix} t6, t4, {up}", "clamp" + (" (unsigned)" if suffix else ""))
                self.ins("mv t6, t4")
                self.label(up)
            self.ins(f"ble{suffix} t6, t5, {down}",
                    "clamp (unsigned; lo = 0)" if suffix and not unsigned_lo else "")
            self.ins("mv t6, t5")
            self.label(down)
            if suffix:
                self.ins(f"j {store}")
        self.label(store)
        self.ins("sw t6, 0(t3)")
        self.ins(f"beq t6, a0, {done}", "CFG if clamping changed the value")
        self.label(refuse)
        self.flag("CFG", "t2", "t0")
        self.label(done)
        self.ins("ret")

    # ---- data ---------------------------------------------------------------------------
    def data(self) -> None:
        c = self.c
        words = _cfg_words(c)
        kinds, lo, hi, reset = [KIND_NONE] * words, [0] * words, [0] * words, [0] * words
        for index, reg in self.regs.items():
            kinds[index] = {"ro": KIND_RO, "w1c": KIND_W1C}.get(
                reg.kind, KIND_RW_SIGNED if reg.signed else KIND_RW)
            lo[index], hi[index], reset[index] = reg.lo, reg.hi, reg.reset
        names = {i: r.name for i, r in self.regs.items()}
        self.blank()
        self.raw("    .section .rodata")
        self.raw("# per register index: kind, then lo and hi of its range (cfgw clamps to them)")
        self.label(".Lnfu_soft_cfg_kind")
        for start in range(0, words, 16):
            self.ins(".byte " + ", ".join(str(k) for k in kinds[start:start + 16]))
        self.raw("    .balign 4")
        for label, values in ((".Lnfu_soft_cfg_lo", lo), (".Lnfu_soft_cfg_hi", hi)):
            self.label(label)
            for start in range(0, words, 8):
                self.ins(".word " + ", ".join(str(v) for v in values[start:start + 8]))
        self.blank()
        self.raw("    .data")
        self.raw("# the configuration registers by index, at their reset values "
                 "(unmapped indices 0)")
        self.raw("    .balign 4")
        self.raw("    .globl nfu_soft_cfg")
        self.raw("    .type nfu_soft_cfg, @object")
        self.raw(f"    .size nfu_soft_cfg, {4 * words}")
        self.label("nfu_soft_cfg")
        for index in range(words):
            self.ins(f".word {reset[index]}", f"{index} {names.get(index, '-')}")
        self.blank()
        self.raw("    .bss")
        self.raw("# neuron memory: one array per field, in field order, contiguous; "
                 "synapse memory: w, e,")
        self.raw("# synapse index = row * syn_cols + col; all zero at reset")
        self.raw("    .balign 4")
        for f, count in ([(f, c.neurons) for f in NEURON_SCHEMA]
                         + [(f, c.synapses) for f in SYNAPSE_SCHEMA]):
            name = PREFIX + f.name
            self.raw(f"    .globl {name}")
            self.raw(f"    .type {name}, @object")
            self.raw(f"    .size {name}, {4 * count}")
            self.label(name, f.text)
            self.ins(f".zero {4 * count}")


# ---- cycle costs (docs/firmware.md, "Software NFU") -------------------------------------
# Spike-Kal-sized network on the 64-neuron unit: layer 0 = neurons 0-1 -> 2-5 (2 x 4),
# layer 1 = neurons 0-1 -> 6-8 (2 x 3), reset by subtraction as the Spike-Kal firmware uses.
_SETUP = [*BENCH_REGISTERS.items(), ("K_IV", 1), ("LR_SHIFT", 4), ("RESET_MODE", 1),
          ("L0_PRE_BASE", 0), ("L0_PRE_COUNT", 2), ("L0_POST_BASE", 2), ("L0_POST_COUNT", 4),
          ("L0_W_BASE", 0), ("L1_PRE_BASE", 0), ("L1_PRE_COUNT", 2), ("L1_POST_BASE", 6),
          ("L1_POST_COUNT", 3), ("L1_W_BASE", 2)]


def _quiet(n: int) -> list[tuple]:
    """Neurons 0 .. n-1 below threshold with traces and currents to decay."""
    return [step for k in range(n) for step in (
        ("set_v", k, 100 + 10 * k), ("set_i", k, 40 - 9 * k), ("set_bias", k, 20),
        ("set_tr", k, 300), ("set_dec", k, 500), ("set_spk", k, 0))]


def _firing(n: int) -> list[tuple]:
    """Neurons 0 .. n-1 about to fire."""
    return [step for k in range(n) for step in (("set_v", k, 990), ("set_bias", k, 900))]


# (operation, case, setup steps, measured step); a step is (key, rs1, rs2[, imm])
CYCLE_CASES: tuple[tuple[str, str, list[tuple], tuple[Any, ...]], ...] = (
    ("tick", "5 neurons, none spikes", _quiet(5), ("tick", 0, 5)),
    ("tick", "5 neurons, all spike", _firing(5), ("tick", 0, 5)),
    ("tick", "9 neurons, none spikes", _quiet(9), ("tick", 0, 9)),
    ("tick", "9 neurons, all spike", _firing(9), ("tick", 0, 9)),
    ("prop", "2 -> 3, 1 spike", [], ("prop", 1, 0b01)),
    ("prop", "2 -> 3, 2 spikes", [], ("prop", 1, 0b11)),
    ("prop", "2 -> 4, 2 spikes", [], ("prop", 0, 0b11)),
    ("prop", "2 -> 3, no spike", [], ("prop", 1, 0)),
    ("elig", "2 x 3, no pre spike", [("set_spk", 0, 0), ("set_spk", 1, 0), ("set_spk", 6, 1)],
     ("elig", 1, 0)),
    ("elig", "2 x 3, both pre spike", [("set_spk", 0, 1), ("set_spk", 1, 1)], ("elig", 1, 0)),
    ("reward", "2 pre rows", [("set_e", 2 * 8 + 1, -40), ("set_e", 3 * 8 + 1, 25)],
     ("reward", 1 | 1 << 8, 300)),
    ("inject", "", [], ("inject", 3, 5000)),
    ("clear", "9 neurons", [], ("clear", 0, 9)),
    ("get_dec", "", [], ("get_dec", 7, 0)),
    ("set_w", "", [], ("set_w", 17, -300)),
    ("cfgr", "", [], ("cfgr", 0, 0, index_of("V_TH"))),
    ("cfgw", "", [], ("cfgw", 1200, 0, index_of("V_TH"))),
)


def _scenario(soft: bool) -> str:
    """One program running every case: setup, then the measured step between two rdcycle;
    each measurement (cycles between them minus the first rdcycle's) goes to the trace port."""
    from spikekal.machine.memory_map import HOST_BASE

    lines = ["    .text", "    .globl _start", "_start:", f"    li s0, {HOST_BASE}"]

    def step(key, rs1, rs2, imm=0, *, measure=False):
        row = ROWS[key]
        lines.extend([f"    li a0, {rs1}", f"    li a1, {rs2}"])
        if measure:
            lines.append("    rdcycle s6")
        if soft:
            lines.extend("    " + x for x in call(key, "a0" if "rd" in row.operands else None,
                                                  "a0", "a1", imm if "imm" in row.operands
                                                  else None))
        else:
            names = {"rd": "a0", "rs1": "a0", "rs2": "a1", "imm": str(imm)}
            lines.append(f"    {row.name} " + ", ".join(names[o] for o in row.operands))
        if measure:
            lines.extend(["    rdcycle s7", "    sub s7, s7, s6", "    addi s7, s7, -1",
                          "    sw s7, 8(s0)"])

    for name, value in _SETUP:
        step("cfgw", value, 0, index_of(name))
    for k, w in enumerate((400, -120, 250, 90, 300, -60, 180, 220, 500, -30, 140, 75)):
        step("set_w", (k // 4) * 8 + k % 4, w)          # rows 0-2, columns 0-3
    for _, _, setup, measured in CYCLE_CASES:
        for s in setup:
            step(*s)
        step(*measured, measure=True)
    lines += ["    li a0, 0", "    li a7, 93", "    ecall"]
    return "\n".join(lines) + "\n"


def cycle_table(config: NFUConfig | None = None) -> list[tuple[str, str, int, int, int, str]]:
    """(operation, case, soft cycles, NFU cycles at LANES 1 and 8, latency formula) per case
    of ``CYCLE_CASES``, from the ISS timing model: each figure is the cycles between the
    rdcycle before and after the ``call`` (operands already in a0/a1, result in a0) or the
    NFU instruction."""
    from dataclasses import replace

    from spikekal.toolchain.asm import assemble
    from spikekal.engines.iss import Machine, run
    from spikekal.nfu.semantics import NFUModel

    config = config or NFUConfig()
    measured = {}
    for label, soft, lanes in (("soft", True, 1), ("nfu1", False, 1), ("nfu8", False, 8)):
        c = replace(config, lanes=lanes)
        sources = [("cycles.s", _scenario(soft))] + ([("nfu_soft.s", library(c))] if soft else [])
        program = assemble(sources)
        m = Machine(nfu=None if soft else NFUModel(c))
        m.load(program.entry, [program.image()])
        outcome = run(m)
        if outcome.reason != "exit":
            raise RuntimeError(f"cycle scenario ({label}): {outcome.message()}")
        measured[label] = m.host_trace
    return [(name, case, soft, nfu1, nfu8, ROWS[measured_step[0]].extra["latency"])
            for (name, case, _, measured_step), soft, nfu1, nfu8
            in zip(CYCLE_CASES, measured["soft"], measured["nfu1"], measured["nfu8"], strict=True)]


def format_cycle_table(rows) -> str:
    """The cycle table as docs/firmware.md shows it (markdown)."""
    out = ["| operation | case | soft (cycles) | NFU, LANES 1 | NFU, LANES 8 | NFU latency "
           "| soft / NFU (LANES 1) |", "|---|---|---|---|---|---|---|"]
    for name, case, soft, nfu1, nfu8, formula in rows:
        out.append(f"| `{ROWS[name].name}` | {case} | {soft} | {nfu1} | {nfu8} | "
                   f"`{formula}` | {soft / nfu1:.1f} |")
    return "\n".join(out)


def main(argv=None) -> int:
    """Print the cycle table of the software NFU against the NFU (docs/firmware.md)."""
    import argparse

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.parse_args(argv)
    print("Cycles per operation, ISS timing model (the RTL core's), default NFUConfig "
          "(64 neurons);")
    print("NFU: 1 issue cycle + the latency; soft: call .. ret, operands in a0/a1.")
    print(format_cycle_table(cycle_table()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
