"""The fixed-point program as RV32IM + Xnfu assembly.

Every variable is a word of ``fx_vars``, addressed from the bank registers s0..s3 and
s7..s11 (512 words each, as many as the program needs); an
operation loads its operands, computes in temporaries and stores its result, so the
code follows the program one operation at a time, each under a comment that names
it. A ``Dot`` accumulates in a1:a0 (64 bits: ``mul``/``mulh`` and a carry per term,
a shift for a constant power of two, an add for +-1), rounds and shifts (a subroutine
for a shift known only at run time) and saturates to 32 bits. A Dot that cannot wrap
in 64 bits is cheaper: terms with a coefficient that is a multiple of 2^shift are added
after the shift, and a copy, -a, a + k or a +- b is computed in 32 bits with an
overflow test (``_split``; tests/compiler/test_codegen.py checks every shape against the
golden executor on edge values). Registers: s4 the
observation row, s5 the steps left, s6 the host trace port; the subroutines use
a0-a3, t0-t6 and ra only.
"""
from __future__ import annotations

from spikekal.toolchain.asm_writer import AsmWriter
from spikekal.models.fixedpoint import ir
from spikekal.models.fixedpoint.executor import SHIFT_RANGE
from spikekal.isa.table import NFU as NFU_ROWS
from spikekal.machine.memory_map import HOST_EXIT, HOST_TRACE
from spikekal.machine.words import signed32
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.registers import register_map

BANK_WORDS = 512
BANKS = ("s0", "s1", "s2", "s3", "s7", "s8", "s9", "s10", "s11")
_ROWS = {row.name: row for row in NFU_ROWS}
_CONFIG_NAMES = {i: r.name for i, r in register_map(NFUConfig()).items()}
"""Configuration register index -> name, for the comments (the indices do not depend on LANES)."""
PROFILE_TAGS = ("start", "teacher", "end")


def _is_pow2(c: int) -> int | None:
    """k if |c| = 2^k (k >= 1), else None."""
    a = abs(c)
    return a.bit_length() - 1 if a > 1 and a & (a - 1) == 0 else None


class Codegen(AsmWriter):
    """Emits the assembly of one program; ``soft_nfu`` replaces NFU instructions by calls
    to the software library (``spikekal.nfu.software``)."""

    def __init__(self, program: ir.IntProgram, soft_nfu=None):
        if len(program.variables) > BANK_WORDS * len(BANKS):
            raise ValueError(f"{len(program.variables)} variables: more than the "
                             f"{BANK_WORDS * len(BANKS)} the code generator addresses")
        super().__init__(comment_column=34)
        self.p = program
        self.soft = soft_nfu

    # ---- small emitters ----------------------------------------------------------------
    def new_label(self, stem: str) -> str:
        return self.numbered(f".L{stem}")

    def addr(self, v: ir.Var) -> str:
        bank, slot = divmod(v.index, BANK_WORDS)
        return f"{slot * 4}({BANKS[bank]})"

    def load(self, reg: str, a) -> None:
        if isinstance(a, ir.Var):
            self.ins(f"lw {reg}, {self.addr(a)}", a.name)
        else:
            self.ins(f"li {reg}, {int(a)}")

    def store(self, reg: str, v: ir.Var) -> None:
        self.ins(f"sw {reg}, {self.addr(v)}", v.name)

    # ---- the program -------------------------------------------------------------------
    def emit(self) -> str:
        p = self.p
        m = len(next((op.dst for op in ir.walk(p.step) if isinstance(op, ir.LoadObs)), ()))
        self.lines += [f"# Spike-Kal firmware: {len(p.variables)} words, {p.steps} steps, "
                       f"m = {m}", "    .text", "    .globl _start", "_start:"]
        self.ins("la sp, __stack_top")
        self.ins("la s0, fx_vars", "variables, 512 words per bank register")
        for k in range(1, len(BANKS)):
            if len(p.variables) > k * BANK_WORDS:
                self.ins(f"addi {BANKS[k]}, {BANKS[k - 1]}, 1024")
                self.ins(f"addi {BANKS[k]}, {BANKS[k]}, 1024")
        self.ins("la s4, fx_obs", "observation rows: m words and a missed flag")
        self.ins(f"li s6, {HOST_TRACE:#x}", "host trace port")
        self.lines.append("# ---- init")
        self.block(p.init)
        self.ins(f"li s5, {p.steps}", "steps")
        done = self.new_label("done")
        loop = self.new_label("step")
        self.ins(f"beqz s5, {done}")
        self.label(loop)
        self.lines.append("# ---- one step")
        self.block(p.step)
        self.ins("addi s5, s5, -1")
        self.ins(f"beqz s5, {done}")
        self.ins(f"j {loop}")
        self.label(done)
        self.lines.append("# ---- final")
        self.block(p.final)
        self.lines.append("# ---- the profile counters, after the program's words")
        for tag in PROFILE_TAGS:
            for what in ("cycle", "instret"):
                self.ins(f"lw t0, fx_prof_{tag}_{what}", f"{what} at {tag}")
                self.ins("sw t0, 0(s6)")
        self.ins(f"li t0, {HOST_EXIT:#x}")
        self.ins("sw zero, 0(t0)", "exit 0")
        self.label(".Lhang")
        self.ins("j .Lhang")
        self.lines += RUNTIME.splitlines()
        if self.soft is not None:
            self.lines += self.soft.splitlines()
        self.data(m)
        return "\n".join(self.lines) + "\n"

    def data(self, m: int) -> None:
        p = self.p
        self.lines += ["", "    .data", "    .balign 4", "fx_vars:"]
        for v, value in zip(p.variables, p.values, strict=True):
            self.ins(f".word {value}", v.name)
        for tag in PROFILE_TAGS:
            for what in ("cycle", "instret"):
                self.lines.append(f"fx_prof_{tag}_{what}: .word 0")
        self.lines += ["", "    .section .rodata", "    .balign 4", "fx_obs:"]
        for t, row in enumerate(p.obs):
            words = [0] * m + [1] if row is None else list(row) + [0]
            self.ins(".word " + ", ".join(str(w) for w in words), f"step {t}")

    def block(self, ops) -> None:
        for op in ops:
            self.op(op)

    # ---- operations --------------------------------------------------------------------
    def op(self, op) -> None:
        method = getattr(self, "op_" + type(op).__name__.lower())
        method(op)

    def op_dot(self, op: ir.Dot) -> None:
        shift = op.shift if op.shift_var is None else f"{op.shift} + {op.shift_var.name}"
        terms = " + ".join(("-" if len(t) == 3 else "") + f"{_name(t[0])}*{_name(t[1])}"
                           for t in op.terms)
        base = f"{op.base.name}<<{op.shift} + " if op.base is not None else ""
        self.lines.append(f"# {op.dst.name} = sat(rshr({base}{terms or '0'}, {shift}))")
        split = _split(op)
        if split is None:
            self._accumulate_terms(op.terms, op.base, op.shift)
            self._round_shift(op.shift, op.shift_var)
            self._saturate()
        else:
            exact, k, rest = split
            self._dot_split(exact, k, rest, op.shift)
        self.store("a0", op.dst)

    def _dot_split(self, exact, k: int, rest, shift: int) -> None:
        """a0 = sat32(sum c a + k + rshr(rest, shift)) for a Dot that cannot wrap: the
        terms whose coefficient is a multiple of 2^shift are added after the shift (exact),
        and sums of one or two words in 32 bits when nothing else is left."""
        if not rest:
            if self._small_sum(exact, k):
                return
            self._accumulate_terms(tuple(exact) + (((k, 1),) if k else ()), None, 0)
            self._saturate()
            return
        self._accumulate_terms(rest, None, 0)
        if len(exact) == 1 and not k and exact[0][1] in (1, -1) and _fits_after(rest, shift):
            self._round_shift(shift, None, low_only=True)
            a, c = exact[0]
            if c > 0:                        # a + r
                self.ins("mv t1, a0")
                self.load("t0", a)
            else:                            # r - a
                self.ins("mv t0, a0")
                self.load("t1", a)
            self._add32(c > 0)
            return
        self._round_shift(shift, None)
        for a, c in exact:
            self._term(a, c, False, True)
        if k:
            self.ins(f"li t4, {signed32(k)}")
            self.ins(f"li t5, {_hi32(k)}")
            self._accumulate(True, negative=False)
        self._saturate()

    def _small_sum(self, exact, k: int) -> bool:
        """a0 = a constant, a copy, -a, a + k, a + b or a - b (saturating, 32 bits), if the
        sum is one of these; else False and nothing emitted."""
        signs = [c for _, c in exact]
        if not exact:
            self.ins(f"li a0, {max(min(k, ir.INT32_MAX), ir.INT32_MIN)}")
            return True
        if any(c not in (1, -1) for c in signs) or not ir.INT32_MIN <= k <= ir.INT32_MAX:
            return False
        if len(exact) == 1 and signs[0] == 1:
            self.load("a0" if not k else "t0", exact[0][0])
            if k:
                self.ins(f"addi a0, t0, {k}" if -2048 <= k < 2048 else f"li t1, {k}")
                if not -2048 <= k < 2048:
                    self.ins("add a0, t0, t1")
                ok = self.new_label("fits")
                self.ins(f"bge a0, t0, {ok}" if k > 0 else f"bge t0, a0, {ok}")
                self.ins(f"li a0, {ir.INT32_MAX if k > 0 else ir.INT32_MIN}", "saturated")
                self.label(ok)
            return True
        if len(exact) == 1 and not k:                    # -a: only -INT32_MIN saturates
            ok = self.new_label("fits")
            self.load("t0", exact[0][0])
            self.ins("neg a0, t0")
            self.ins("and t1, a0, t0")
            self.ins(f"bgez t1, {ok}")
            self.ins(f"li a0, {ir.INT32_MAX}", "saturated")
            self.label(ok)
            return True
        if len(exact) == 2 and not k and 1 in signs:
            (a, _), (b, cb) = exact if signs[0] == 1 else exact[::-1]
            self.load("t0", a)
            self.load("t1", b)
            self._add32(cb > 0)
            return True
        return False

    def _add32(self, plus: bool) -> None:
        """a0 = sat32(t0 + t1) (or t0 - t1), saturating on a signed overflow (the result
        then takes t0's side: t0 and +-t1 had the same sign)."""
        ok = self.new_label("fits")
        self.ins("add a0, t0, t1" if plus else "sub a0, t0, t1")
        if plus:
            self.ins("xor t2, t0, a0")
            self.ins("xor t3, t1, a0")
        else:
            self.ins("xor t2, t0, t1")
            self.ins("xor t3, t0, a0")
        self.ins("and t2, t2, t3")
        self.ins(f"bgez t2, {ok}")
        self.ins("srai t2, t0, 31")
        self.ins(f"li a0, {ir.INT32_MAX}")
        self.ins("xor a0, a0, t2", "saturated")
        self.label(ok)

    def _accumulate_terms(self, terms, base, shift: int) -> None:
        """a1:a0 = base 2^shift + sum +-a b, 64 bits (products of two constants folded)."""
        started = False
        if base is not None:
            self.load("t0", base)
            self._widen_shifted("t0", shift)
            self.ins("mv a0, t0")
            self.ins("mv a1, t1")
            started = True
        constant = 0
        for t in terms:
            a, b = t[0], t[1]
            negative = len(t) == 3
            if not isinstance(a, ir.Var) and not isinstance(b, ir.Var):
                constant += (-1 if negative else 1) * int(a) * int(b)
                continue
            if not isinstance(a, ir.Var):
                a, b = b, a
            self._term(a, b, negative, started)
            started = True
        if constant:
            self.ins(f"li t4, {signed32(constant)}")
            self.ins(f"li t5, {_hi32(constant)}")
            self._accumulate(started, negative=False)
            started = True
        if not started:
            self.ins("li a0, 0")
            self.ins("li a1, 0")

    def _widen_shifted(self, reg: str, shift: int) -> None:
        """t1:t0 = sext(reg) << shift (0 <= shift < 64), reg = t0."""
        if shift == 0:
            self.ins(f"srai t1, {reg}, 31")
        elif shift < 32:
            self.ins(f"srai t1, {reg}, {32 - shift}")
            self.ins(f"slli t0, {reg}, {shift}")
        else:
            self.ins(f"slli t1, {reg}, {shift - 32}" if shift > 32 else f"mv t1, {reg}")
            self.ins("li t0, 0")

    def _term(self, a: ir.Var, b, negative: bool, started: bool) -> None:
        """t5:t4 = a * b (b a variable or a constant), then accumulate."""
        self.load("t2", a)
        if isinstance(b, ir.Var):
            self.load("t3", b)
            self.ins("mul t4, t2, t3")
            self.ins("mulh t5, t2, t3")
        else:
            c = int(b)
            k = _is_pow2(c)
            if c in (1, -1):
                self.ins("mv t4, t2")
                self.ins("srai t5, t2, 31")
                negative ^= c < 0
            elif k is not None and k < 32:
                self.ins(f"slli t4, t2, {k}")
                self.ins(f"srai t5, t2, {32 - k}")
                negative ^= c < 0
            else:
                self.ins(f"li t3, {c}")
                self.ins("mul t4, t2, t3")
                self.ins("mulh t5, t2, t3")
        self._accumulate(started, negative)

    def _accumulate(self, started: bool, negative: bool) -> None:
        """a1:a0 (+/-)= t5:t4 (or = for the first term)."""
        if not started:
            if negative:
                self.ins("snez t6, t4")
                self.ins("sub a0, zero, t4")
                self.ins("sub a1, zero, t5")
                self.ins("sub a1, a1, t6")
            else:
                self.ins("mv a0, t4")
                self.ins("mv a1, t5")
            return
        if negative:
            self.ins("sltu t6, a0, t4")
            self.ins("sub a0, a0, t4")
            self.ins("sub a1, a1, t5")
            self.ins("sub a1, a1, t6")
        else:
            self.ins("add a0, a0, t4")
            self.ins("sltu t6, a0, t4")
            self.ins("add a1, a1, t5")
            self.ins("add a1, a1, t6")

    def _round_shift(self, s: int, shift_var: ir.Var | None, low_only: bool = False) -> None:
        """a1:a0 = rshr(a1:a0, s + shift_var), s static or by the run-time subroutine
        (``low_only``: a0 alone, for a result known to fit 32 bits)."""
        if shift_var is not None:
            self.load("a2", shift_var)
            if s:
                self.ins(f"addi a2, a2, {s}")
            self.ins("call fx_shift64")
            return
        if s > 0:
            if s <= 31:                      # add 2^(s-1) to the low word, with its carry
                self.ins(f"li t4, {1 << (s - 1)}")
                self.ins("add a0, a0, t4")
                self.ins("sltu t6, a0, t4")
                self.ins("add a1, a1, t6")
            elif s == 32:
                self.ins("li t4, -2147483648")
                self.ins("add a0, a0, t4")
                self.ins("sltu t6, a0, t4")
                self.ins("add a1, a1, t6")
            else:                            # 2^(s-1) is in the high word
                self.ins(f"li t4, {1 << (s - 33)}")
                self.ins("add a1, a1, t4")
            if s < 32:
                self.ins(f"srli a0, a0, {s}")
                self.ins(f"slli t4, a1, {32 - s}")
                self.ins("or a0, a0, t4")
                if not low_only:
                    self.ins(f"srai a1, a1, {s}")
            else:
                self.ins(f"srai a0, a1, {s - 32}")
                if not low_only:
                    self.ins("srai a1, a1, 31")
        elif s < 0:
            k = -s
            if k < 32:
                self.ins(f"slli a1, a1, {k}")
                self.ins(f"srli t4, a0, {32 - k}")
                self.ins("or a1, a1, t4")
                self.ins(f"slli a0, a0, {k}")
            else:
                self.ins(f"slli a1, a0, {k - 32}" if k > 32 else "mv a1, a0")
                self.ins("li a0, 0")

    def _saturate(self) -> None:
        """a0 = a1:a0 saturated to 32 bits."""
        ok = self.new_label("fits")
        self.ins("srai t4, a0, 31")
        self.ins(f"beq t4, a1, {ok}")
        self.ins("srai t5, a1, 31")
        self.ins("li a0, 2147483647")
        self.ins("xor a0, a0, t5", "saturated")
        self.label(ok)

    def op_clamp(self, op: ir.Clamp) -> None:
        self.lines.append(f"# {op.dst.name} = clamp({_name(op.a)}, {_name(op.lo)}, {_name(op.hi)})")
        self.load("a0", op.a)
        self.load("t0", op.lo)
        self.load("t1", op.hi)
        up, down = self.new_label("lo"), self.new_label("hi")
        self.ins(f"bge a0, t0, {up}")
        self.ins("mv a0, t0")
        self.label(up)
        self.ins(f"bge t1, a0, {down}")
        self.ins("mv a0, t1")
        self.label(down)
        self.store("a0", op.dst)

    def op_select(self, op: ir.Select) -> None:
        self.lines.append(f"# {op.dst.name} = {_name(op.a)} if {op.cond.name} else {_name(op.b)}")
        other, done = self.new_label("else"), self.new_label("sel")
        self.load("t0", op.cond)
        self.ins(f"beqz t0, {other}")
        self.load("a0", op.a)
        self.ins(f"j {done}")
        self.label(other)
        self.load("a0", op.b)
        self.label(done)
        self.store("a0", op.dst)

    def op_compare(self, op: ir.Compare) -> None:
        self.lines.append(f"# {op.dst.name} = {_name(op.a)} {op.relation} {_name(op.b)}")
        self.load("t0", op.a)
        self.load("t1", op.b)
        r = op.relation
        if r == "lt":
            self.ins("slt a0, t0, t1")
        elif r == "gt":
            self.ins("slt a0, t1, t0")
        elif r == "le":
            self.ins("slt a0, t1, t0")
            self.ins("xori a0, a0, 1")
        elif r == "ge":
            self.ins("slt a0, t0, t1")
            self.ins("xori a0, a0, 1")
        elif r == "eq":
            self.ins("sub a0, t0, t1")
            self.ins("seqz a0, a0")
        else:
            self.ins("sub a0, t0, t1")
            self.ins("snez a0, a0")
        self.store("a0", op.dst)

    def op_abs(self, op: ir.Abs) -> None:
        self.lines.append(f"# {op.dst.name} = |{op.a.name}| (saturated)")
        done = self.new_label("abs")
        self.load("t0", op.a)
        self.ins("srai t1, t0, 31")
        self.ins("xor a0, t0, t1")
        self.ins("sub a0, a0, t1")
        self.ins(f"bgez a0, {done}")
        self.ins("li a0, 2147483647")
        self.label(done)
        self.store("a0", op.dst)

    def op_bitlen(self, op: ir.Bitlen) -> None:
        self.lines.append(f"# {op.dst.name} = bitlen({op.a.name})")
        self.load("a0", op.a)
        self.ins("call fx_bitlen")
        self.store("a0", op.dst)

    def op_pow2exp(self, op: ir.Pow2Exp) -> None:
        self.lines.append(f"# {op.dst.name} = nearest power-of-two exponent of {op.a.name}")
        self.load("a0", op.a)
        self.ins("call fx_pow2exp")
        self.store("a0", op.dst)

    def op_recip(self, op: ir.Recip) -> None:
        self.lines.append(f"# {op.dst.name}, {op.exponent.name} = 2^30 / top 15 bits of "
                          f"{op.a.name}")
        self.load("a0", op.a)
        self.ins("call fx_recip")
        self.store("a0", op.dst)
        self.store("a1", op.exponent)

    def op_if(self, op: ir.If) -> None:
        other, done = self.new_label("else"), self.new_label("endif")
        self.lines.append(f"# if {op.cond.name}:")
        self.load("t0", op.cond)
        outer, self.lines = self.lines, []
        self.block(op.then)
        then, self.lines = self.lines, outer
        if _code_bytes(then) < BRANCH_REACH:      # a branch reaches past the block
            self.ins(f"beqz t0, {other}")
        else:
            self.ins(f"bnez t0, {other}_then")
            self.ins(f"j {other}")
            self.label(f"{other}_then")
        self.lines += then
        if op.orelse:
            self.ins(f"j {done}")
        self.label(other)
        if op.orelse:
            self.lines.append(f"# else (not {op.cond.name}):")
            self.block(op.orelse)
            self.label(done)

    def op_nfu(self, op: ir.Nfu) -> None:
        row = _ROWS[op.name]
        operands = ", ".join(_name(a) for a in (op.rd, op.rs1, op.rs2) if a is not None)
        where = f" [{op.imm}] {_CONFIG_NAMES.get(op.imm, '?')}" if row.fmt == "I" else ""
        self.lines.append(f"# {op.name} {operands}{where}")
        self.load("a0", op.rs1)
        if "rs2" in row.operands:
            self.load("a1", op.rs2)
        if self.soft is not None:
            from spikekal.nfu import software as nfu_soft
            for line in nfu_soft.call(nfu_soft.key_of(row), "a0" if op.rd is not None else None,
                                      "a0", "a1", op.imm if row.fmt == "I" else None):
                self.ins(line.strip())
        else:
            self.ins(_nfu_text(row, op))
        if op.rd is not None:
            self.store("a0", op.rd)

    def op_emit(self, op: ir.Emit) -> None:
        self.load("t0", op.a)
        self.ins("sw t0, 0(s6)", f"host trace <- {_name(op.a)}")

    def op_profile(self, op: ir.Profile) -> None:
        self.ins("rdcycle t0", f"profile: {op.tag}")
        self.ins("rdinstret t1")
        self.ins(f"la t2, fx_prof_{op.tag}_cycle")
        self.ins("sw t0, 0(t2)")
        self.ins("sw t1, 4(t2)")

    def op_mark(self, op: ir.Mark) -> None:
        self.lines.append(f".globl fx_{op.name}")
        self.label(f"fx_{op.name}")

    def op_loadobs(self, op: ir.LoadObs) -> None:
        self.lines.append("# this step's observation row")
        for j, v in enumerate(op.dst):
            self.ins(f"lw t0, {4 * j}(s4)")
            self.store("t0", v)
        self.ins(f"lw t0, {4 * len(op.dst)}(s4)")
        self.store("t0", op.missing)
        self.ins(f"addi s4, s4, {4 * (len(op.dst) + 1)}")


def _nfu_text(row, op) -> str:
    """The instruction line of an NFU row with a0 = rs1, a1 = rs2, rd = a0."""
    ops = []
    for name in row.operands:
        ops.append({"rd": "a0", "rs1": "a0", "rs2": "a1", "imm": str(op.imm)}[name])
    return f"{row.name} {', '.join(ops)}"


BRANCH_REACH = 3600
"""Bytes of code a conditional branch is trusted to skip (its reach is 4 KiB; the count
below is an upper bound, so the margin covers the instructions around the block)."""


def _code_bytes(lines: list[str]) -> int:
    """An upper bound of the bytes the lines assemble to: 8 per instruction line (a
    pseudo-instruction is at most two instructions)."""
    return 8 * sum(1 for line in lines
                   if line.startswith("    ") and not line.lstrip().startswith((".", "#")))


def _split(op: ir.Dot):
    """(exact terms (a, c), constant k, rest terms) with ``op`` = sat32(sum c a + k +
    rshr(rest, shift)), when that is exactly the Dot: a fixed shift >= 0 and a sum that
    cannot wrap in 64 bits (its bound below 2^63, so the golden model's wrap never
    happens). A term whose coefficient is a multiple of 2^shift goes past the shift
    exactly; None when the Dot has to be computed as written."""
    s = op.shift
    if op.shift_var is not None or s < 0:
        return None
    bound = (1 << (s - 1)) if s else 0
    exact, rest, k = [], [], 0
    if op.base is not None:
        exact.append((op.base, 1))
        bound += 1 << (31 + s)
    for t in op.terms:
        a, b = t[0], t[1]
        sign = -1 if len(t) == 3 else 1
        if isinstance(a, ir.Var) and isinstance(b, ir.Var):
            rest.append(t)
            bound += 1 << 62
            continue
        if not isinstance(a, ir.Var) and not isinstance(b, ir.Var):
            c = sign * int(a) * int(b)
            bound += abs(c)
            if c % (1 << s):
                rest.append((c, 1))
            else:
                k += c >> s
            continue
        v, c = (a, int(b)) if isinstance(a, ir.Var) else (b, int(a))
        c *= sign
        bound += abs(c) << 31
        if c % (1 << s):
            rest.append((v, c))
        else:
            exact.append((v, c >> s))
    if bound >= 1 << 63:
        return None
    return exact, k, tuple(rest)


def _fits_after(rest, s: int) -> bool:
    """Whether rshr(sum of ``rest``, s) is a 32-bit word for every value of the words:
    products with constants only, their bound below 2^(31 + s) - 2^(s - 1)."""
    if s == 0 or s > 31 or any(isinstance(t[0], ir.Var) and isinstance(t[1], ir.Var)
                               for t in rest):
        return False
    bound = sum(abs(int(t[1])) << 31 if isinstance(t[0], ir.Var) else abs(int(t[0])) for t in rest)
    return bound + (1 << (s - 1)) < (1 << (31 + s)) - (1 << s)


def _name(a) -> str:
    return a.name if isinstance(a, ir.Var) else str(a)


def _hi32(v: int) -> int:
    return signed32(v >> 32)


# The subroutines every program links (a0-a3, t0-t6 only; ra returns).
RUNTIME = f"""
# ---- runtime: a1:a0 = rshr(a1:a0, a2), a2 clamped to [{SHIFT_RANGE[0]}, {SHIFT_RANGE[1]}]
fx_shift64:
    li t0, {SHIFT_RANGE[0]}
    bge a2, t0, 1f
    mv a2, t0
1:  li t0, {SHIFT_RANGE[1]}
    ble a2, t0, 1f
    mv a2, t0
1:  bgtz a2, .Lright
    beqz a2, .Lshift_done
    neg a2, a2                       # left shift by k = -a2 (1..32)
    li t0, 32
    bge a2, t0, .Lleft_wide
    sll a1, a1, a2
    sub t1, t0, a2
    srl t2, a0, t1
    or a1, a1, t2
    sll a0, a0, a2
    ret
.Lleft_wide:
    mv a1, a0
    li a0, 0
    ret
.Lright:                             # add 2^(s-1), then an arithmetic shift by s (1..63)
    addi t1, a2, -1
    li t0, 32
    bge t1, t0, .Lhalf_high
    li t2, 1
    sll t2, t2, t1
    add a0, a0, t2
    sltu t3, a0, t2
    add a1, a1, t3
    j .Lhalf_done
.Lhalf_high:
    addi t1, t1, -32
    li t2, 1
    sll t2, t2, t1
    add a1, a1, t2
.Lhalf_done:
    bge a2, t0, .Lright_wide
    srl a0, a0, a2
    sub t1, t0, a2
    sll t2, a1, t1
    or a0, a0, t2
    sra a1, a1, a2
    ret
.Lright_wide:
    addi t1, a2, -32
    sra a0, a1, t1
    srai a1, a1, 31
.Lshift_done:
    ret

# ---- runtime: a0 = bit length of a0 (0 for a0 <= 0)
fx_bitlen:
    blez a0, .Lbits_zero
    li t0, 0
    srli t1, a0, 16
    beqz t1, 1f
    mv a0, t1
    addi t0, t0, 16
1:  srli t1, a0, 8
    beqz t1, 1f
    mv a0, t1
    addi t0, t0, 8
1:  srli t1, a0, 4
    beqz t1, 1f
    mv a0, t1
    addi t0, t0, 4
1:  srli t1, a0, 2
    beqz t1, 1f
    mv a0, t1
    addi t0, t0, 2
1:  srli t1, a0, 1
    beqz t1, 1f
    mv a0, t1
    addi t0, t0, 1
1:  addi a0, t0, 1
    ret
.Lbits_zero:
    li a0, 0
    ret

# ---- runtime: a0 = the nearest power-of-two exponent of a0 ({ir.POW2_NONE} for a0 <= 0)
fx_pow2exp:
    blez a0, .Lpow2_none
    mv a3, ra
    mv t5, a0
    call fx_bitlen
    mv ra, a3
    addi a0, a0, -1                  # b = bitlen - 1
    beqz a0, .Lpow2_done
    addi t0, a0, -1
    srl t1, t5, t0
    andi t1, t1, 1
    add a0, a0, t1
.Lpow2_done:
    ret
.Lpow2_none:
    li a0, {ir.POW2_NONE}
    ret

# ---- runtime: a0 = floor(2^30 / m), a1 = e, with a0 = m 2^e and m its top 15 bits
fx_recip:
    blez a0, .Lrecip_none
    mv a3, ra
    mv t5, a0
    call fx_bitlen
    mv ra, a3
    addi a1, a0, -15                 # e
    bltz a1, .Lrecip_up
    srl t5, t5, a1
    j .Lrecip_div
.Lrecip_up:
    neg t0, a1
    sll t5, t5, t0
.Lrecip_div:
    li t0, 1073741824
    divu a0, t0, t5
    ret
.Lrecip_none:
    li a0, 0
    li a1, 0
    ret
"""
