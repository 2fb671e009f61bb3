"""Assembler directives (``.text``, ``.word``, ``.align``, ``.insn``, ...) with GNU semantics.

Each handler takes the assembler, the directive token and its operands. Data
values are expressions evaluated in pass 2 (labels allowed); sizes, alignments
and ``.insn`` opcode fields must be constants known when the line is read.
"""
from __future__ import annotations

import difflib

from spikekal.toolchain.asm import conditionals, expr, operands
from spikekal.toolchain.asm.diagnostics import SourceError
from spikekal.toolchain.asm.forms import SHAPES, parse_operand, row_op
from spikekal.toolchain.asm.sections import section_kind
from spikekal.isa.table import Instr

# GNU's names for the major opcodes usable in .insn (tc-riscv.c opcode_name_list).
INSN_OPCODES = {
    "LOAD": 0x03, "LOAD_FP": 0x07, "CUSTOM_0": 0x0B, "MISC_MEM": 0x0F, "OP_IMM": 0x13,
    "AUIPC": 0x17, "OP_IMM_32": 0x1B, "STORE": 0x23, "STORE_FP": 0x27, "CUSTOM_1": 0x2B,
    "AMO": 0x2F, "OP": 0x33, "LUI": 0x37, "OP_32": 0x3B, "MADD": 0x43, "MSUB": 0x47,
    "NMSUB": 0x4B, "NMADD": 0x4F, "OP_FP": 0x53, "CUSTOM_2": 0x5B, "BRANCH": 0x63,
    "JALR": 0x67, "JAL": 0x6F, "SYSTEM": 0x73, "CUSTOM_3": 0x7B,
}

# .insn TYPE: (format, has funct3, has funct7, operand kinds) per accepted operand count.
INSN_TYPES: dict[str, tuple[str, bool, bool, dict[int, tuple[str, ...]]]] = {
    "r": ("R", True, True, {3: ("rd", "rs1", "rs2")}),
    "i": ("I", True, False, {3: ("rd", "rs1", "imm"), 2: ("rd", "mem")}),
    "s": ("S", True, False, {2: ("rs2", "mem")}),
    "b": ("B", True, False, {3: ("rs1", "rs2", "btarget")}),
    "sb": ("B", True, False, {3: ("rs1", "rs2", "btarget")}),
    "u": ("U", False, False, {2: ("rd", "uimm")}),
    "j": ("J", False, False, {2: ("rd", "jtarget")}),
    "uj": ("J", False, False, {2: ("rd", "jtarget")}),
}

DATA_WIDTHS = {".byte": 1, ".half": 2, ".short": 2, ".2byte": 2, ".word": 4, ".long": 4,
               ".int": 4, ".4byte": 4, ".dword": 8, ".quad": 8, ".8byte": 8}
SYMBOL_TYPES = {"function": "func", "object": "object", "notype": "notype",
                "stt_func": "func", "stt_object": "object", "stt_notype": "notype"}
MANY = float("inf")
OPTIONS = ("rvc", "norvc", "relax", "norelax", "push", "pop", "pic", "nopic", "arch",
           "csr-check", "no-csr-check")


def _no_operands(asm, head, ops):
    if ops:
        raise SourceError(ops[0].col, f"{head.text} takes no operands (subsections are not "
                                      "supported)")


def _count(head, ops, low, high=None):
    high = low if high is None else high
    if not low <= len(ops) <= high:
        want = (str(low) if low == high else f"at least {low}" if high == MANY
                else f"{low} to {high}")
        raise SourceError(head.col, f"{head.text} takes {want} operand(s), got {len(ops)}")


def _name(op) -> str:
    if len(op.tokens) != 1 or op.tokens[0].kind not in ("ident", "str"):
        raise SourceError(op.col, f"expected a name, found {op.text!r}")
    tok = op.tokens[0]
    return tok.value.decode() if tok.kind == "str" else tok.text


def _expr(asm, op):
    return operands.expression(op, asm.scope)


def _const(asm, op):
    return asm.const(_expr(asm, op))


def _section_directive(name, kind):
    def handler(asm, head, ops):
        _no_operands(asm, head, ops)
        asm.switch(name, kind)
    return handler


def _section(asm, head, ops):
    """``.section name[, "flags"[, @type[, entsize]]]`` (entsize of merge sections ignored)."""
    _count(head, ops, 1, 4)
    name = _name(ops[0])
    flags = ""
    if len(ops) > 1:
        if len(ops[1].tokens) != 1 or ops[1].tokens[0].kind != "str":
            raise SourceError(ops[1].col, f"section flags must be a string such as \"ax\", "
                                          f"found {ops[1].text!r}")
        flags = ops[1].tokens[0].value.decode()
    sh_type = ops[2].text.replace(" ", "") if len(ops) > 2 else ""
    kind = section_kind(name, flags, sh_type)
    if kind is None:
        raise SourceError(ops[0].col, f"section {name} would not be loaded: give it the 'a' "
                                      f"flag (e.g. .section {name}, \"aw\") or use .text, .data, "
                                      ".bss, .rodata or their .NAME.* forms")
    asm.switch(name, kind)


def _pushsection(asm, head, ops):
    asm.section_stack.append(asm.cur)
    _section(asm, head, ops)


def _popsection(asm, head, ops):
    _no_operands(asm, head, ops)
    if not asm.section_stack:
        raise SourceError(head.col, ".popsection without a matching .pushsection")
    asm.select(asm.section_stack.pop())


def _previous(asm, head, ops):
    _no_operands(asm, head, ops)
    asm.select(asm.previous)


def _org(asm, head, ops):
    """``.org NEW[, fill]``: advance to an offset (a constant, or a label of this section)."""
    _count(head, ops, 1, 2)
    node = _expr(asm, ops[0])
    try:
        value, section = expr.evaluate(node, asm.env1(asm.scope, (asm.cur.size, asm.cur.key)))
    except expr.Unresolved as exc:
        raise SourceError(exc.col, f"'{exc.name}' must be defined before this .org") from None
    if section not in (None, asm.cur.key):
        raise SourceError(ops[0].col, ".org target must be in the current section")
    if value < asm.cur.size:
        raise SourceError(ops[0].col, f".org {value:#x} would move backwards (the section "
                                      f"is already {asm.cur.size:#x} bytes)")
    fill = _const(asm, ops[1]) & 0xFF if len(ops) > 1 else 0
    asm.room_for(value - asm.cur.size)
    asm.emit_bytes(bytes([fill]) * (value - asm.cur.size))


def _own_line(asm, head, ops):
    raise SourceError(head.col, f"{head.text} must start its line (no label before it)")


def _globl(asm, head, ops):
    _count(head, ops, 1, MANY)
    for op in ops:
        asm.scope.declared_global.setdefault(_name(op), asm.stmt)


def _weak(asm, head, ops):
    """A weak symbol: a global definition elsewhere wins; undefined, it is 0 (as ld)."""
    _count(head, ops, 1, MANY)
    for op in ops:
        name = _name(op)
        asm.scope.declared_global.setdefault(name, asm.stmt)
        asm.scope.declared_weak.add(name)


def _local(asm, head, ops):
    _count(head, ops, 1, MANY)
    for op in ops:
        asm.scope.declared_local.add(_name(op))


def _type(asm, head, ops):
    _count(head, ops, 2)
    text = ops[1].text.replace(" ", "").lstrip("@%#")
    kind = SYMBOL_TYPES.get(text.lower())
    if kind is None:
        raise SourceError(ops[1].col, f"unknown symbol type {ops[1].text!r} (expected "
                                      "@function, @object or @notype)")
    asm.scope.types[_name(ops[0])] = kind


def _size(asm, head, ops):
    _count(head, ops, 2)
    asm.scope.sizes[_name(ops[0])] = (_expr(asm, ops[1]), (asm.cur.size, asm.cur.key), asm.stmt)


def _power_of_two_align(asm, head, ops, boundary):
    fill = max_skip = None
    if len(ops) > 1 and ops[1].tokens:
        fill = _const(asm, ops[1]) & 0xFF
    if len(ops) > 2:
        max_skip = _const(asm, ops[2])
    asm.align(boundary, fill, max_skip)


def _p2align(asm, head, ops):
    _count(head, ops, 1, 3)
    power = _const(asm, ops[0])
    if not 0 <= power <= 16:
        raise SourceError(ops[0].col, f"alignment power {power} out of range 0..16")
    _power_of_two_align(asm, head, ops, 1 << power)


def _balign(asm, head, ops):
    _count(head, ops, 1, 3)
    boundary = _const(asm, ops[0])
    if boundary < 1 or boundary & (boundary - 1) or boundary > 1 << 16:
        raise SourceError(ops[0].col, f"alignment {boundary} is not a power of two in "
                                      "1..65536")
    _power_of_two_align(asm, head, ops, boundary)


def _data(asm, head, ops):
    _count(head, ops, 1, MANY)
    asm.emit_values(DATA_WIDTHS[head.text], [_expr(asm, op) for op in ops])


def _space(asm, head, ops):
    _count(head, ops, 1, 2)
    count = _const(asm, ops[0])
    if not 0 <= count <= 1 << 24:
        raise SourceError(ops[0].col, f"size {count} out of range 0..{1 << 24}")
    fill = _const(asm, ops[1]) & 0xFF if len(ops) > 1 else 0
    asm.room_for(count)
    asm.emit_bytes(bytes([fill]) * count)


def _fill(asm, head, ops):
    _count(head, ops, 1, 3)
    repeat = _const(asm, ops[0])
    size = _const(asm, ops[1]) if len(ops) > 1 else 1
    value = _const(asm, ops[2]) if len(ops) > 2 else 0
    if not 0 <= repeat <= 1 << 24:
        raise SourceError(ops[0].col, f"repeat count {repeat} out of range 0..{1 << 24}")
    if not 0 <= size <= 8:
        raise SourceError(ops[1].col, f".fill size {size} out of range 0..8")
    # GNU stores the value as at most 4 bytes, the rest of each item zero.
    item = (value & 0xFFFFFFFF).to_bytes(8, "little")[:min(size, 4)].ljust(size, b"\0")
    asm.room_for(len(item) * repeat)
    asm.emit_bytes(item * repeat)


def _strings(terminate):
    def handler(asm, head, ops):
        _count(head, ops, 1, MANY)
        for op in ops:
            if len(op.tokens) != 1 or op.tokens[0].kind != "str":
                raise SourceError(op.col, f"{head.text} expects strings, found {op.text!r}")
            asm.emit_bytes(op.tokens[0].value + (b"\0" if terminate else b""))
    return handler


def _set(redefinable):
    def handler(asm, head, ops):
        _count(head, ops, 2)
        name = ops[0]
        if len(name.tokens) != 1 or name.tokens[0].kind != "ident":
            raise SourceError(name.col, f"expected a symbol name, found {name.text!r}")
        asm.assign(name.tokens[0], ops[1].tokens, redefinable)
    return handler


def _option(asm, head, ops):
    _count(head, ops, 1, 2)
    word = ops[0].text.replace(" ", "")
    if word not in OPTIONS:
        close = difflib.get_close_matches(word, OPTIONS, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise SourceError(ops[0].col, f"unknown .option '{word}'{hint}")
    if word == "pic":
        raise SourceError(ops[0].col, ".option pic is not supported: code is always "
                                      "position-dependent (la is auipc+addi)")
    if word == "push":
        asm.option_depth += 1
    elif word == "pop":
        if asm.option_depth == 0:
            raise SourceError(ops[0].col, ".option pop without a matching .option push")
        asm.option_depth -= 1
    elif word in ("rvc", "arch"):
        asm.diags.warning_at(asm.stmt, ops[0].col,
                             f".option {word} has no effect: only RV32IM is assembled, "
                             "compressed instructions are never emitted")


def _insn_opcode(asm, op) -> int:
    if len(op.tokens) == 1 and op.tokens[0].text in INSN_OPCODES:
        return INSN_OPCODES[op.tokens[0].text]
    value = _const(asm, op)
    if not 0 <= value <= 0x7F or value & 3 != 3:
        raise SourceError(op.col, f"opcode {value:#x} must be in 0..0x7f with the low two bits "
                                  "11 (a 32-bit instruction)")
    return value


def _field(asm, op, bits, what) -> int:
    value = _const(asm, op)
    if not 0 <= value < 1 << bits:
        raise SourceError(op.col, f"{what} {value} out of range 0..{(1 << bits) - 1}")
    return value


def _insn(asm, head, ops):
    """``.insn TYPE opcode, [funct3, [funct7,]] operands`` or ``.insn [4,] VALUE``."""
    if not ops:
        raise SourceError(head.col, ".insn needs a type (r, i, s, b, u, j) or a value")
    first = ops[0]
    if first.tokens and first.tokens[0].kind == "ident" and first.tokens[0].text in INSN_TYPES:
        _insn_typed(asm, head, first, ops)
        return
    if len(ops) == 2 and _const(asm, ops[0]) != 4:
        raise SourceError(ops[0].col, "only 4-byte instructions can be written with .insn")
    _count(head, ops, 1, 2)
    word = _field(asm, ops[-1], 32, "instruction word")
    if word & 3 != 3:
        raise SourceError(ops[-1].col, f"{word:#x} is not a 32-bit instruction (low bits 11)")
    asm.emit_bytes(word.to_bytes(4, "little"))


def _insn_typed(asm, head, first, ops):
    type_tok = first.tokens[0]
    fmt, has_f3, has_f7, layouts = INSN_TYPES[type_tok.text]
    # The type is written before the opcode without a comma: split it off the first operand.
    opcode_op = operands.Operand(first.tokens[1:], first.tokens[1].col if len(first.tokens) > 1
                                 else first.end_col, first.end_col)
    if not opcode_op.tokens:
        raise SourceError(first.end_col, f".insn {type_tok.text} needs an opcode")
    rest = [opcode_op] + ops[1:]
    n_fixed = 1 + has_f3 + has_f7
    kinds = layouts.get(len(rest) - n_fixed)
    if kinds is None:
        counts = " or ".join(str(n + n_fixed) for n in layouts)
        raise SourceError(head.col, f".insn {type_tok.text} takes {counts} operands after the "
                                    f"type, got {len(rest)}")
    opcode = _insn_opcode(asm, rest[0])
    funct3 = _field(asm, rest[1], 3, "funct3") if has_f3 else None
    funct7 = _field(asm, rest[2], 7, "funct7") if has_f7 else None
    instr = Instr(f".insn {type_tok.text}", fmt, opcode, funct3, funct7, operands=kinds,
                  unit="insn")
    values = {}
    for kind, op in zip(kinds, rest[n_fixed:], strict=True):
        if SHAPES.get(kind, "expr") != op.shape:
            raise SourceError(op.col, f"operand '{op.text}' of .insn {type_tok.text} should be "
                                      f"{kind}")
        values[kind] = parse_operand(kind, op, asm.scope)
    if asm.cur.kind == "bss":
        raise SourceError(head.col, f"instructions cannot go in bss section {asm.cur.name}")
    asm.emit_ops([row_op(instr, values)], head.col)


def _ignored(asm, head, ops):
    """Directives GCC emits that do not change the program's bytes."""


HANDLERS = {
    ".text": _section_directive(".text", "text"),
    ".data": _section_directive(".data", "data"),
    ".bss": _section_directive(".bss", "bss"),
    ".section": _section,
    ".pushsection": _pushsection, ".popsection": _popsection, ".previous": _previous,
    ".org": _org, ".rept": _own_line, ".endr": _own_line, ".macro": _own_line,
    ".irp": _own_line, ".irpc": _own_line,
    ".endm": _own_line, **dict.fromkeys(conditionals.WORDS, _own_line),
    ".globl": _globl, ".global": _globl, ".local": _local, ".weak": _weak,
    ".type": _type, ".size": _size,
    ".align": _p2align, ".p2align": _p2align, ".balign": _balign,
    **dict.fromkeys(DATA_WIDTHS, _data),
    ".zero": _space, ".space": _space, ".skip": _space, ".fill": _fill,
    ".ascii": _strings(False), ".asciz": _strings(True), ".string": _strings(True),
    ".equ": _set(True), ".set": _set(True), ".equiv": _set(False),
    ".option": _option,
    ".insn": _insn,
    ".file": _ignored, ".ident": _ignored, ".attribute": _ignored,
}


def run(asm, head, ops) -> None:
    """Execute directive ``head`` or report it as unknown with a suggestion."""
    handler = HANDLERS.get(head.text)
    if handler is None:
        close = difflib.get_close_matches(head.text, HANDLERS, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise SourceError(head.col, f"unknown directive '{head.text}'{hint}")
    handler(asm, head, ops)
