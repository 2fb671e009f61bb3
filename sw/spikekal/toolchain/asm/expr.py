"""Constant expressions with GNU as semantics: operators, precedence, 64-bit arithmetic.

GNU's precedence differs from C: ``* / % << >>`` bind tightest, then
``| & ^ !``, then ``+ -``, then comparisons, ``&&``, ``||``. Values are 64-bit
(two's complement, wrapping), ``>>`` is a logical shift, ``/`` and ``%``
truncate towards zero, a true comparison is -1. A value is ``(number, section)``:
section None is absolute, otherwise the number is an offset in that section, so
pass 1 can tell label differences (constants) from addresses (not yet placed).
"""
from __future__ import annotations

from dataclasses import dataclass

from spikekal.toolchain.asm.diagnostics import SourceError
from spikekal.toolchain.asm.lexer import Token
from spikekal.isa.encoding import sext

MASK64 = (1 << 64) - 1
RELOC_FUNCS = ("%hi", "%lo", "%pcrel_hi", "%pcrel_lo")


def wrap64(v: int) -> int:
    """``v`` as a signed 64-bit value (GNU as offsetT on a 64-bit host)."""
    return sext(v & MASK64, 64)


@dataclass(frozen=True)
class Num:
    value: int
    col: int


@dataclass(frozen=True)
class Sym:
    name: str
    col: int


@dataclass(frozen=True)
class Dot:
    col: int


@dataclass(frozen=True)
class Unary:
    op: str
    arg: object
    col: int


@dataclass(frozen=True)
class Binary:
    op: str
    left: object
    right: object
    col: int


@dataclass(frozen=True)
class Reloc:
    """``%hi(x)`` and friends: the piece of an address an instruction field carries."""

    func: str
    arg: object
    col: int


class Unresolved(Exception):
    """A symbol is not defined (yet): pass 1 defers, pass 2 reports."""

    def __init__(self, name: str, col: int):
        super().__init__(name)
        self.name = name
        self.col = col


_LEVELS = [  # lowest first
    ("||",),
    ("&&",),
    ("==", "!=", "<>", "<", ">", "<=", ">="),
    ("+", "-"),
    ("|", "&", "^", "!"),
    ("*", "/", "%", "<<", ">>"),
]
_LEVEL = {op: level for level, ops in enumerate(_LEVELS) for op in ops}
_UNARY = ("-", "~", "!", "+")


class _Parser:
    """Operator precedence over one operand's tokens with explicit stacks (no recursion),
    so an expression is limited only by its line: 100,000 nested parentheses or terms
    parse as well as one (GNU as recurses and overflows its stack near there)."""

    def __init__(self, tokens: list[Token], end_col: int, names):
        self.tokens = tokens
        self.pos = 0
        self.end_col = end_col
        self.names = names
        self.operands: list = []
        self.operators: list[tuple] = []  # ("binary"|"unary"|"(", text, col) or ("reloc", ...)

    def peek(self) -> Token | None:
        return self.tokens[self.pos] if self.pos < len(self.tokens) else None

    def col(self) -> int:
        tok = self.peek()
        return tok.col if tok else self.end_col

    def take(self) -> Token:
        tok = self.peek()
        if tok is None:
            raise SourceError(self.end_col, "expression ends too early")
        self.pos += 1
        return tok

    def expression(self):
        """Parse from the current token to the first one that cannot continue it."""
        while True:
            self.operand()
            while True:
                tok = self.peek()
                if tok is not None and tok.kind == "op" and tok.text in _LEVEL:
                    self.reduce(_LEVEL[tok.text])
                    self.operators.append(("binary", tok.text, tok.col))
                    self.pos += 1
                    break
                if tok is not None and tok.text == ")" and self.close():
                    continue
                self.reduce(0)
                if any(kind != "binary" for kind, *_ in self.operators):
                    raise SourceError(self.col(), "expected ')'")
                return self.operands.pop()

    def operand(self) -> None:
        """Prefix operators and ``(`` up to one value, which is pushed."""
        while True:
            tok = self.take()
            if tok.kind == "op" and tok.text in _UNARY:
                self.operators.append(("unary", tok.text, tok.col))
            elif tok.kind == "op" and tok.text == "(":
                self.operators.append(("(", "(", tok.col))
            elif tok.kind == "reloc":
                if tok.text not in RELOC_FUNCS:
                    raise SourceError(tok.col, f"unknown relocation function {tok.text} "
                                               f"(expected one of {', '.join(RELOC_FUNCS)})")
                self.expect("(")
                self.operators.append(("reloc", tok.text[1:], tok.col))
            else:
                self.operands.append(self.leaf(tok))
                self.prefixes()
                return

    def leaf(self, tok: Token):
        if tok.kind == "num":
            return Num(tok.value, tok.col)
        if tok.kind == "local":
            number, direction = tok.value
            return Sym(self.names.local_ref(number, direction, tok.col), tok.col)
        if tok.kind == "ident":
            if tok.text == ".":
                return Dot(tok.col)
            value = self.names.constant(tok.text)
            return Sym(tok.text, tok.col) if value is None else Num(value, tok.col)
        raise SourceError(tok.col, f"expected a value, found {tok.text!r}")

    def prefixes(self) -> None:
        """Apply the unary operators written before the value just completed."""
        while self.operators and self.operators[-1][0] == "unary":
            _, op, col = self.operators.pop()
            self.operands.append(Unary(op, self.operands.pop(), col))

    def reduce(self, level: int) -> None:
        """Combine the pending binary operators that bind at least as tight as ``level``
        (all of them are left-associative)."""
        while (self.operators and self.operators[-1][0] == "binary"
               and _LEVEL[self.operators[-1][1]] >= level):
            _, op, col = self.operators.pop()
            right = self.operands.pop()
            self.operands.append(Binary(op, self.operands.pop(), right, col))

    def close(self) -> bool:
        """A ``)``: finish the parenthesis or relocation it closes; False if none is open."""
        self.reduce(0)
        if not self.operators:
            return False
        kind, func, col = self.operators.pop()
        self.pos += 1
        if kind == "reloc":
            self.operands.append(Reloc(func, self.operands.pop(), col))
        self.prefixes()
        return True

    def expect(self, text: str):
        tok = self.peek()
        if tok is None or tok.text != text:
            raise SourceError(self.col(), f"expected {text!r}")
        self.pos += 1


def start_col(node) -> int:
    """The column where the expression ``node`` begins (its leftmost token)."""
    while isinstance(node, Binary):
        node = node.left
    return node.col


def parse(tokens: list[Token], end_col: int, names) -> object:
    """The expression tree of ``tokens`` (all of them). ``names.local_ref(n, 'b'|'f', col)``
    names numeric local label references; ``names.constant(name)`` is the value of a
    symbol already set to a constant, folded in now as GNU does (so a later ``.set``
    does not change this use), or None."""
    if not tokens:
        raise SourceError(end_col, "missing expression")
    p = _Parser(tokens, end_col, names)
    node = p.expression()
    extra = p.peek()
    if extra is not None:
        raise SourceError(p.col(), f"unexpected {extra.text!r} in expression")
    return node


class Env:
    """How an expression sees the program: symbols, ``.``, the instruction's pc.

    ``symbol(name, col)`` returns a value or raises ``Unresolved``; ``pcrel_lo(addr)``
    gives the low part for a ``%pcrel_lo`` naming the auipc at ``addr``.
    """

    def __init__(self, symbol, dot, pc=None, pcrel_lo=None):
        self.symbol = symbol
        self.dot = dot
        self.pc = pc
        self.pcrel_lo = pcrel_lo


def _absolute(value, col, what="this operator"):
    number, section = value
    if section is not None:
        raise SourceError(col, f"{what} needs a constant, not an address that is placed "
                               "at link time")
    return number


def evaluate(node, env: Env):
    """The value ``(number, section)`` of ``node`` in ``env``: left operands first, with
    an explicit stack, so a tree of any depth is evaluated."""
    work, values = [(node, False)], []
    while work:
        node, ready = work.pop()
        if isinstance(node, Num):
            values.append((wrap64(node.value), None))
        elif isinstance(node, Sym):
            values.append(env.symbol(node.name, node.col))
        elif isinstance(node, Dot):
            values.append(env.dot())
        elif not ready:
            work.append((node, True))
            if isinstance(node, Binary):
                work.append((node.right, False))
                work.append((node.left, False))
            else:
                work.append((node.arg, False))
        elif isinstance(node, Binary):
            right = values.pop()
            values.append(_binary(node, values.pop(), right))
        elif isinstance(node, Unary):
            values.append(_unary(node, values.pop()))
        else:
            values.append((_reloc(node, values.pop(), env), None))
    return values.pop()


def _unary(node: Unary, value):
    v = _absolute(value, node.col, f"unary {node.op}")
    if node.op == "-":
        return wrap64(-v), None
    if node.op == "~":
        return wrap64(~v), None
    if node.op == "!":
        return int(v == 0), None
    return v, None


def _binary(node: Binary, left, right):
    op = node.op
    (a, asec), (b, bsec) = left, right
    if op == "+":
        if asec is not None and bsec is not None:
            raise SourceError(node.col, "cannot add two addresses")
        return wrap64(a + b), asec if asec is not None else bsec
    if op == "-":
        if bsec is None:
            return wrap64(a - b), asec
        if asec == bsec:
            return wrap64(a - b), None
        raise SourceError(node.col, "can only subtract addresses in the same section")
    a = _absolute(left, node.col, f"operator {op}")
    b = _absolute(right, node.col, f"operator {op}")
    if op in ("/", "%"):
        if b == 0:
            raise SourceError(node.col, "division by zero")
        q = abs(a) // abs(b) * (1 if (a < 0) == (b < 0) else -1)
        return wrap64(q if op == "/" else a - q * b), None
    if op in ("<<", ">>"):
        if not 0 <= b < 64:
            raise SourceError(node.col, f"shift count {b} out of range 0..63")
        return wrap64(a << b if op == "<<" else (a & MASK64) >> b), None
    results = {
        "*": lambda: a * b, "|": lambda: a | b, "&": lambda: a & b, "^": lambda: a ^ b,
        "!": lambda: a | ~b, "&&": lambda: int(bool(a and b)), "||": lambda: int(bool(a or b)),
        "==": lambda: -(a == b), "!=": lambda: -(a != b), "<>": lambda: -(a != b),
        "<": lambda: -(a < b), ">": lambda: -(a > b), "<=": lambda: -(a <= b),
        ">=": lambda: -(a >= b),
    }
    return wrap64(results[op]()), None


def hi20(value: int) -> int:
    """The U-type field that, with ``lo12(value)`` added, rebuilds ``value`` (mod 2^32)."""
    return ((value + 0x800) >> 12) & 0xFFFFF


def lo12(value: int) -> int:
    """The sign-extended low 12 bits of ``value``."""
    return sext(value, 12)


def _reloc(node: Reloc, value, env: Env) -> int:
    if node.func in ("hi", "lo"):
        v = _absolute(value, node.col, f"%{node.func}")
        return hi20(v) if node.func == "hi" else lo12(v)
    if env.pc is None:
        raise Unresolved(f"%{node.func}", node.col)
    target = _absolute(value, node.col, f"%{node.func}")
    if node.func == "pcrel_hi":
        return hi20(target - env.pc)
    return env.pcrel_lo(target, node.col)
