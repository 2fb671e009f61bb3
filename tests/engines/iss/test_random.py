"""Seeded random ALU and M operations on the ISS against a reference written here
directly from the specification's definitions (signed values as Python ints)."""
import random

from spikekal.engines.iss.builder import Builder, execute
from tests.support.bits import signed32

W = 1 << 32


def trunc_div(x, y):
    """Signed division rounding towards zero, as C and RISC-V define it."""
    q = abs(x) // abs(y)
    return q if (x < 0) == (y < 0) else -q


REFERENCE = {
    "add": lambda a, b: a + b,
    "sub": lambda a, b: a - b,
    "sll": lambda a, b: a << (b % 32),
    "slt": lambda a, b: int(signed32(a) < signed32(b)),
    "sltu": lambda a, b: int(a < b),
    "xor": lambda a, b: a ^ b,
    "srl": lambda a, b: a >> (b % 32),
    "sra": lambda a, b: signed32(a) >> (b % 32),
    "or": lambda a, b: a | b,
    "and": lambda a, b: a & b,
    "mul": lambda a, b: a * b,
    "mulh": lambda a, b: (signed32(a) * signed32(b)) >> 32,
    "mulhsu": lambda a, b: (signed32(a) * b) >> 32,
    "mulhu": lambda a, b: (a * b) >> 32,
    "div": lambda a, b: -1 if b == 0 else trunc_div(signed32(a), signed32(b)),
    "divu": lambda a, b: W - 1 if b == 0 else a // b,
    "rem": lambda a, b: (a if b == 0 else
                         signed32(a) - trunc_div(signed32(a), signed32(b)) * signed32(b)),
    "remu": lambda a, b: a if b == 0 else a % b,
}

INTERESTING = [0, 1, 2, 31, 32, 0x7FFF_FFFF, 0x8000_0000, 0x8000_0001, W - 1, W - 2]


def test_random_register_operations_match_the_reference():
    seed = 31337
    rng = random.Random(seed)
    cases = []
    for _ in range(600):
        op = rng.choice(sorted(REFERENCE))
        a = rng.choice(INTERESTING) if rng.random() < 0.3 else rng.getrandbits(32)
        b = (rng.choice(INTERESTING) if rng.random() < 0.3
             else rng.getrandbits(rng.choice((5, 16, 32))))
        cases.append((op, a, b))
    # one program computing every case into x7 and storing it to consecutive words
    prog = Builder().li("x28", 0x8001_0000)
    for op, a, b in cases:
        prog.li("x5", a).li("x6", b).op(op, "x7", "x5", "x6").op("sw", rs1="x28", rs2="x7")
        prog.op("addi", "x28", "x28", imm=4)
    m, outcome = execute(prog.exit("zero"))
    assert outcome.reason == "exit"
    for k, (op, a, b) in enumerate(cases):
        got = m.u32[0x10000 // 4 + k]
        assert got == REFERENCE[op](a, b) % W, f"seed {seed}: {op} {a:#x}, {b:#x}"


IMMEDIATE = {  # imm is the sign-extended 12-bit value (shift amounts 0..31)
    "addi": lambda a, k: a + k,
    "slti": lambda a, k: int(signed32(a) < k),
    "sltiu": lambda a, k: int(a < k % W),
    "xori": lambda a, k: a ^ (k % W),
    "ori": lambda a, k: a | (k % W),
    "andi": lambda a, k: a & (k % W),
    "slli": lambda a, k: a << k,
    "srli": lambda a, k: a >> k,
    "srai": lambda a, k: signed32(a) >> k,
}


def test_random_immediate_operations_match_the_reference():
    seed = 4242
    rng = random.Random(seed)
    cases = []
    for _ in range(400):
        op = rng.choice(sorted(IMMEDIATE))
        a = rng.choice(INTERESTING) if rng.random() < 0.3 else rng.getrandbits(32)
        k = rng.randrange(32) if op in ("slli", "srli", "srai") else rng.randrange(-2048, 2048)
        cases.append((op, a, k))
    prog = Builder().li("x28", 0x8001_0000)
    for op, a, k in cases:
        prog.li("x5", a).op(op, "x7", "x5", imm=k).op("sw", rs1="x28", rs2="x7")
        prog.op("addi", "x28", "x28", imm=4)
    m, outcome = execute(prog.exit("zero"))
    assert outcome.reason == "exit"
    for n, (op, a, k) in enumerate(cases):
        assert m.u32[0x10000 // 4 + n] == IMMEDIATE[op](a, k) % W, f"seed {seed}: {op} {a:#x}, {k}"
