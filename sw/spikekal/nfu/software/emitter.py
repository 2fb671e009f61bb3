"""The software NFU's emitter: the library's assembly and the building blocks every
subroutine is made of (one rule each, as in ``spikekal.nfu.reference``): fields and
pointers, leaks, rounding shifts, saturation, and 64-bit register pairs for the
configurations whose intermediates exceed int32 (``fits`` decides which)."""
from __future__ import annotations

from spikekal.isa.table import NEURON_SCHEMA, SYNAPSE_SCHEMA
from spikekal.nfu.config import MASK_BITS, NFUConfig
from spikekal.nfu.registers import (LAYER_BASE, LAYER_FIELDS, LAYER_STRIDE,
                                    SCALAR_NAMES, STATUS_BITS, STATUS_CFG,
                                    STATUS_LAYER, STATUS_RANGE, index_of, register_map)

from spikekal.nfu.software.abi import cfg_words
from spikekal.nfu.software.abi import PREFIX, ROWS, symbol
from spikekal.toolchain.asm_writer import AsmWriter

def fits(lo: int, hi: int) -> bool:
    """Whether every value in [lo, hi] is an int32."""
    return -(1 << 31) <= lo and hi < 1 << 31


def imm12(value: int) -> bool:
    return -2048 <= value <= 2047



# configuration register kinds in the library's kind table (.Lnfu_soft_cfg_kind)
KIND_NONE, KIND_RO, KIND_W1C, KIND_RW, KIND_RW_SIGNED = range(5)


class Emitter(AsmWriter):
    """The library's assembly under construction, for one NFU configuration."""

    def __init__(self, c: NFUConfig):
        super().__init__(comment_column=38, separator=" ")
        self.c = c
        self.regs = register_map(c)
        self.range = {f.name: c.field_range(f) for f in NEURON_SCHEMA + SYNAPSE_SCHEMA}
        self.bits = {f.name: c.field_bits(f) for f in NEURON_SCHEMA + SYNAPSE_SCHEMA}
        self.signed = {f.name: f.signed for f in NEURON_SCHEMA + SYNAPSE_SCHEMA}
        # byte offset of each neuron field's array from nfu_soft_v (the arrays are contiguous)
        self.at = {f.name: 4 * c.neurons * k for k, f in enumerate(NEURON_SCHEMA)}
        self.fields_reachable = all(imm12(off) for off in self.at.values())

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
               ("CFG_WORDS", cfg_words(c), "words of nfu_soft_cfg (register indices)"),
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
        if imm12(offset):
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

