"""Seeded random RV32IM (+ NFU) programs that always terminate, for ISS/RTL equivalence.

A program is straight-line blocks of ALU, M, load/store, counter read and write,
console and host-trace instructions (and NFU operations), forward branches and
jumps over a few instructions, and counted loops whose bodies do not touch the
counter; loads and stores stay inside a data buffer, aligned to their size. It ends
by storing a checksum of the registers to the exit register.
"""
import random

ALU_R = ["add", "sub", "sll", "slt", "sltu", "xor", "srl", "sra", "or", "and"]
ALU_I = ["addi", "slti", "sltiu", "xori", "ori", "andi"]
SHIFT_I = ["slli", "srli", "srai"]
MULDIV = ["mul", "mulh", "mulhsu", "mulhu", "div", "divu", "rem", "remu"]
LOADS = {"lb": 1, "lbu": 1, "lh": 2, "lhu": 2, "lw": 4}
STORES = {"sb": 1, "sh": 2, "sw": 4}
BRANCHES = ["beq", "bne", "blt", "bge", "bltu", "bgeu"]
COUNTERS = ["rdcycle", "rdinstret", "rdcycleh", "rdinstreth"]
CSR_WRITES = ["csrrw", "csrrs", "csrrc"]
WRITABLE_COUNTERS = ["mcycle", "minstret", "mcycleh", "minstreth"]
NEURON_FIELDS = ["v", "i", "tr", "dec", "bias", "spk", "cnt"]
# configuration registers a random program may write: decays, thresholds, scaling,
# STDP constants, weight bounds, layer descriptors (docs/isa.md)
NFU_CONFIG = [8, 9, 10, 11, 12, 13, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27,
              *range(32, 37), *range(40, 45)]
BASE, COUNTER, SCRATCH, HOST = "x30", "x29", "x28", "x31"  # HOST: the host device
COUNT = "x26"  # a data register, also the count operand of NFU range operations
DATA_BYTES = 256
# x1..x27: data registers (x0 also appears as a source)
DATA = [f"x{i}" for i in range(1, 28)]
INTERESTING = [0, 1, -1, 2, 0x7FFFFFFF, -0x80000000, 0x1234, -7, 31, 32, 0xFF, 0x8000]


class Generator:
    """Builds one program from a seed; ``source(length)`` returns assembly text."""

    def __init__(self, seed: int, nfu: bool = False):
        self.rng = random.Random(seed)
        self.nfu = nfu
        self.lines: list[str] = []
        self.labels = 0

    def reg(self, source=False):
        if source and self.rng.random() < 0.05:
            return "x0"
        return self.rng.choice(DATA)

    def label(self):
        self.labels += 1
        return f"L{self.labels}"

    def imm(self, lo=-2048, hi=2047):
        return self.rng.randint(lo, hi)

    def simple(self):
        """One instruction without control flow."""
        r, kind = self.rng, self.rng.random()
        if kind < 0.3:
            return f"{r.choice(ALU_R)} {self.reg()}, {self.reg(True)}, {self.reg(True)}"
        if kind < 0.45:
            return f"{r.choice(ALU_I)} {self.reg()}, {self.reg(True)}, {self.imm()}"
        if kind < 0.5:
            return f"{r.choice(SHIFT_I)} {self.reg()}, {self.reg(True)}, {r.randint(0, 31)}"
        if kind < 0.55:
            return f"lui {self.reg()}, {r.randint(0, 0xFFFFF)}"
        if kind < 0.65:
            return f"{r.choice(MULDIV)} {self.reg()}, {self.reg(True)}, {self.reg(True)}"
        if kind < 0.8:
            name = r.choice(list(LOADS))
            size = LOADS[name]
            return f"{name} {self.reg()}, {r.randrange(0, DATA_BYTES, size)}({BASE})"
        if kind < 0.93:
            name = r.choice(list(STORES))
            size = STORES[name]
            return f"{name} {self.reg(True)}, {r.randrange(0, DATA_BYTES, size)}({BASE})"
        if kind < 0.96:
            return f"{r.choice(COUNTERS)} {self.reg()}"
        if kind < 0.97:
            csr = r.choice(WRITABLE_COUNTERS)
            if r.random() < 0.5:
                return f"{r.choice(CSR_WRITES)} {self.reg()}, {csr}, {self.reg(True)}"
            return f"{r.choice(CSR_WRITES)}i {self.reg()}, {csr}, {r.randint(0, 31)}"
        if kind < 0.98:
            return f"sb {self.reg(True)}, 0({HOST})"       # console
        if kind < 0.985:
            return f"sw {self.reg(True)}, 8({HOST})"       # host trace
        return f"auipc {self.reg()}, {r.randint(0, 0xFFFFF)}"

    def nfu_op(self) -> list[str]:
        """One NFU instruction with in-range indices (values are random, saturated by it)."""
        r, kind = self.rng, self.rng.random()
        index = f"li {SCRATCH}, "
        if kind < 0.2:
            field = r.choice(NEURON_FIELDS)
            op = r.choice(["get", "set"])
            operands = f"{self.reg()}, {SCRATCH}" if op == "get" else f"{SCRATCH}, {self.reg(True)}"
            return [index + str(r.randrange(64)), f"nfu.{op}.{field} {operands}"]
        if kind < 0.3:
            field, op = r.choice(["w", "e"]), r.choice(["get", "set"])
            operands = f"{self.reg()}, {SCRATCH}" if op == "get" else f"{SCRATCH}, {self.reg(True)}"
            return [index + str(r.randrange(512)), f"nfu.{op}.{field} {operands}"]
        if kind < 0.45:
            return [index + str(r.randrange(64)), f"nfu.inject {SCRATCH}, {self.reg(True)}"]
        if kind < 0.6:
            count = f"li {COUNT}, {r.randint(0, 16)}"
            if r.random() < 0.8:
                return [index + str(r.randrange(56)), count,
                        f"nfu.tick {self.reg()}, {SCRATCH}, {COUNT}"]
            return [index + str(r.randrange(56)), count, f"nfu.clear {SCRATCH}, {COUNT}"]
        if kind < 0.75:
            return [f"nfu.cfgw {self.reg(True)}, {r.choice(NFU_CONFIG)}"]
        if kind < 0.82:
            return [f"nfu.cfgr {self.reg()}, {r.randrange(48)}"]
        if kind < 0.9:
            return [index + str(r.randrange(4)), f"nfu.prop {SCRATCH}, {self.reg(True)}"]
        if kind < 0.95:
            return [index + str(r.randrange(2)), f"nfu.elig {SCRATCH}"]
        target = r.randrange(16) << 8 | r.randrange(2)
        return [index + str(target), f"nfu.reward {SCRATCH}, {self.reg(True)}"]

    def block(self, count):
        """``count`` simple instructions with forward branches and jumps among them."""
        r = self.rng
        emitted = 0
        while emitted < count:
            kind = r.random()
            if kind < 0.12:
                skip = self.label()
                branch = r.choice(BRANCHES)
                self.lines.append(f"{branch} {self.reg(True)}, {self.reg(True)}, {skip}")
                for _ in range(r.randint(0, 3)):
                    self.lines.append(self.simple())
                self.lines.append(f"{skip}:")
            elif kind < 0.16:
                skip = self.label()
                self.lines.append(f"jal {self.reg()}, {skip}")
                for _ in range(r.randint(0, 2)):
                    self.lines.append(self.simple())
                self.lines.append(f"{skip}:")
            elif kind < 0.18:
                skip = self.label()
                link = self.reg()
                self.lines += [f"la {SCRATCH}, {skip}", f"jalr {link}, 0({SCRATCH})"]
                for _ in range(r.randint(0, 2)):
                    self.lines.append(self.simple())
                self.lines.append(f"{skip}:")
            elif self.nfu and kind < 0.35:
                self.lines += self.nfu_op()
            else:
                self.lines.append(self.simple())
            emitted += 1

    def source(self, length: int) -> str:
        """Assembly text of a program of about ``length`` static instructions."""
        r = self.rng
        self.lines = [f"la {BASE}, data", f"li {HOST}, 0x10000000"]
        for reg in DATA:
            value = r.choice(INTERESTING) if r.random() < 0.4 else r.randint(-2**31, 2**31 - 1)
            self.lines.append(f"li {reg}, {value & 0xFFFFFFFF:#x}")
        while sum(1 for line in self.lines if not line.endswith(":")) < length:
            if r.random() < 0.2:
                top = self.label()
                self.lines += [f"li {COUNTER}, {r.randint(1, 4)}", f"{top}:"]
                self.block(r.randint(2, 8))
                self.lines += [f"addi {COUNTER}, {COUNTER}, -1", f"bnez {COUNTER}, {top}"]
            else:
                self.block(r.randint(5, 20))
        self.lines.append("li x27, 0")
        self.lines += [f"xor x27, x27, {reg}" for reg in DATA[:-1]]
        self.lines.append(f"sw x27, 4({HOST})")
        data = ", ".join(f"{r.randint(0, 2**32 - 1):#x}" for _ in range(DATA_BYTES // 4))
        return "\n".join(self.lines) + f"\n.data\ndata: .word {data}\n"


def random_program(seed: int, length: int = 150, nfu: bool = False) -> str:
    """The assembly text of random program ``seed`` (with NFU instructions if ``nfu``)."""
    return Generator(seed, nfu).source(length)
