"""The fixed-point program as RV32IM + Xnfu assembly.

Every variable is a word of ``fx_vars``, addressed from s0..s3 (512 words each); an
operation loads its operands, computes in temporaries and stores its result, so the
code follows the program one operation at a time, each under a comment that names
it. A ``Dot`` accumulates in a1:a0 (64 bits: ``mul``/``mulh`` and a carry per term,
a shift for a constant power of two, an add for +-1), rounds and shifts (a subroutine
for a shift known only at run time) and saturates to 32 bits. Registers: s4 the
observation row, s5 the steps left, s6 the host trace port; the subroutines use
a0-a3, t0-t6 and ra only.
"""
from __future__ import annotations

from spikekal.fixedpoint import ir
from spikekal.fixedpoint.python import SHIFT_RANGE
from spikekal.isa.table import NFU as NFU_ROWS
from spikekal.memory_map import HOST_EXIT, HOST_TRACE
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.registers import register_map

BANK_WORDS = 512
BANKS = ("s0", "s1", "s2", "s3")
_ROWS = {row.name: row for row in NFU_ROWS}
_CONFIG_NAMES = {i: r.name for i, r in register_map(NFUConfig()).items()}
"""Configuration register index -> name, for the comments (the indices do not depend on LANES)."""
PROFILE_TAGS = ("start", "teacher", "end")


def _is_pow2(c: int) -> int | None:
    """k if |c| = 2^k (k >= 1), else None."""
    a = abs(c)
    return a.bit_length() - 1 if a > 1 and a & (a - 1) == 0 else None


class Codegen:
    """Emits the assembly of one program; ``soft_nfu`` replaces NFU instructions by calls
    to the software library (``spikekal.compiler.nfu_soft``)."""

    def __init__(self, program: ir.Program, soft_nfu=None):
        if len(program.variables) > BANK_WORDS * len(BANKS):
            raise ValueError(f"{len(program.variables)} variables: more than the "
                             f"{BANK_WORDS * len(BANKS)} the code generator addresses")
        self.p = program
        self.soft = soft_nfu
        self.lines: list[str] = []
        self._label = 0

    # ---- small emitters ----------------------------------------------------------------
    def ins(self, text: str, comment: str = "") -> None:
        self.lines.append(f"    {text:<30s}# {comment}" if comment else f"    {text}")

    def label(self, name: str) -> None:
        self.lines.append(f"{name}:")

    def new_label(self, stem: str) -> str:
        self._label += 1
        return f".L{stem}{self._label}"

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
        started = False
        if op.base is not None:
            self.load("t0", op.base)
            self._widen_shifted("t0", op.shift)
            self.ins("mv a0, t0")
            self.ins("mv a1, t1")
            started = True
        constant = 0
        for t in op.terms:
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
            self.ins(f"li t4, {_lo32(constant)}")
            self.ins(f"li t5, {_hi32(constant)}")
            self._accumulate(started, negative=False)
            started = True
        if not started:
            self.ins("li a0, 0")
            self.ins("li a1, 0")
        self._round_shift(op)
        self._saturate()
        self.store("a0", op.dst)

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

    def _round_shift(self, op: ir.Dot) -> None:
        """a1:a0 = rshr(a1:a0, s), s static or by the run-time subroutine."""
        if op.shift_var is not None:
            self.load("a2", op.shift_var)
            if op.shift:
                self.ins(f"addi a2, a2, {op.shift}")
            self.ins("call fx_shift64")
            return
        s = op.shift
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
                self.ins(f"srai a1, a1, {s}")
            else:
                self.ins(f"srai a0, a1, {s - 32}")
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
        self.ins(f"bnez t0, {other}_then")
        self.ins(f"j {other}")
        self.label(f"{other}_then")
        self.block(op.then)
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
            from spikekal.compiler import nfu_soft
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


def _name(a) -> str:
    return a.name if isinstance(a, ir.Var) else str(a)


def _lo32(v: int) -> int:
    v &= (1 << 32) - 1
    return v - (1 << 32) if v >> 31 else v


def _hi32(v: int) -> int:
    return _lo32(v >> 32)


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
