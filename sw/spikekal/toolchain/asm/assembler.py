"""The two-pass assembler driver: pass 1 lays out every section, then link and pass 2.

Instructions are not compressed, and the one relaxation is GNU's: a conditional branch
to a label of its own section too far for 12 bits is laid out again as the inverse
branch over a ``jal`` (``Assembler.pass1``), so after pass 1 each label's section
offset is final; the link step (``link.py``) places the sections, and pass 2
(``fixups.py``) evaluates the deferred fields and encodes.
Errors are collected per statement so all are reported.
"""
from __future__ import annotations

import difflib

from spikekal.toolchain.asm import conditionals, directives, expr, limits, macros
from spikekal.toolchain.asm.diagnostics import AsmError, Diagnostics, SourceError
from spikekal.toolchain.asm.fixups import Fixups
from spikekal.toolchain.asm.forms import Form, MachineOp, parse_operand, table_forms
from spikekal.toolchain.asm.lexer import Statement, Token, tokenize
from spikekal.toolchain.asm.link import LinkedProgram, link, linker_symbols
from spikekal.toolchain.asm.operands import Operand, split_operands
from spikekal.toolchain.asm.pseudo import PSEUDO_FORMS, long_branch
from spikekal.toolchain.asm.sections import Chunk, SectionBuffer, code_padding, default_align
from spikekal.toolchain.asm.symbols import FileScope, SymbolDef, SymbolTable, display_name
from spikekal.isa.encoding import IMM_RANGES
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE, RAM_BASE


def _all_forms() -> dict[str, list[Form]]:
    forms: dict[str, list[Form]] = {}
    for form in table_forms() + PSEUDO_FORMS:
        forms.setdefault(form.mnemonic, []).append(form)
    return forms


FORMS = _all_forms()

SHAPE_WORDS = {"reg": "a register", "mem": "an address 'offset(register)'",
               "expr": "an immediate or symbol"}


def assemble(sources: list[tuple[str, str]], *, text_base: int = RAM_BASE,
             ram_size: int | None = DEFAULT_RAM_SIZE) -> LinkedProgram:
    """Assemble and link ``(filename, text)`` sources into a LinkedProgram; raise AsmError.

    The sections may take the RAM from ``text_base`` on (``ram_size`` None: the rest of
    the 32-bit address space); the assembly stops as soon as they pass it, or another
    bound of ``spikekal.toolchain.asm.limits``."""
    asm = Assembler(_budget(text_base, ram_size))
    try:
        for index, (filename, text) in enumerate(sources):
            asm.pass1(index, filename, text)
        program = asm.finish(text_base, ram_size)
    except limits.LimitReached as exc:
        if exc.where is not None:
            file, line = exc.where
            asm.diags.error(file, line, exc.col, exc.message)
        else:
            asm.diags.error_at(asm.stmt, exc.col, exc.message)
    order: dict[str | None, int] = {name: i for i, (name, _) in enumerate(sources)}
    asm.diags.items.sort(key=lambda d: (order.get(d.file, len(order)), d.line, d.col))
    if asm.diags.errors:
        raise AsmError(asm.diags.items)
    return program


def _budget(text_base: int, ram_size: int | None) -> limits.Budget:
    end = RAM_BASE + ram_size if ram_size is not None else 1 << 32
    if ram_size is None or not RAM_BASE <= text_base < end:  # the link step reports it
        return limits.Budget((1 << 32) - text_base, f"of the address space from {text_base:#x}")
    return limits.Budget(end - text_base, f"from {text_base:#x} to the end of the "
                                          f"{ram_size}-byte RAM")


class Assembler:
    """State of one assembly run: symbol tables, section buffers, diagnostics."""

    def __init__(self, budget: limits.Budget):
        self.budget = budget
        self.total = 0  # bytes in every section so far
        self.stmt: Statement  # the statement being assembled (every limit is met in one)
        self.cur: SectionBuffer  # the current section and the one before (.previous)
        self.previous: SectionBuffer
        self.diags = Diagnostics()
        self.symtab = SymbolTable()
        self.buffers: list[SectionBuffer] = []
        self.rows: list[tuple] = []  # (file, line, source, buffer, start, end): the listing
        self.bases: dict[tuple, int] = {}

    # ---- pass 1 -------------------------------------------------------------------
    def pass1(self, index: int, filename: str, text: str) -> None:
        """Lay out one source file; while some conditional branch to a label of its own
        section is out of range, lay it out again with that branch in its long form
        (GNU's branch relaxation: sizes only grow, so this ends)."""
        statements = tokenize(filename, text, self.diags)
        marks = len(self.diags.items), len(self.buffers), len(self.rows)
        long_branches: set[int] = set()
        while True:
            self.layout_file(index, filename, statements, long_branches)
            far = self.far_branches() - long_branches
            if not far:
                return
            long_branches |= far
            del self.diags.items[marks[0]:], self.buffers[marks[1]:], self.rows[marks[2]:]
            self.symtab.scopes.pop()
            self.total = sum(buf.size for buf in self.buffers)

    def layout_file(self, index: int, filename: str, statements: list[Statement],
                    long_branches: set[int]) -> None:
        """One layout of a file; branches numbered in ``long_branches`` get the long form."""
        self.long_branches = long_branches
        self.branch_count = 0
        self.scope = FileScope(index, filename)
        self.symtab.scopes.append(self.scope)
        self.file_sections: dict[str, SectionBuffer] = {}
        self.option_depth = 0
        for name, kind in ((".text", "text"), (".data", "data"), (".bss", "bss")):
            self.section(name, kind)  # GNU's object order: .text, .data, .bss, then others
        self.cur = self.previous = self.file_sections[".text"]
        self.section_stack: list[SectionBuffer] = []
        self.conditions = conditionals.Conditions()
        self.depth = 0  # blocks and expansions being assembled, one inside another
        self.run_statements(statements)
        self.conditions.finish(self.diags)
        for buf in self.file_sections.values():
            if buf.kind == "text" and buf.size % buf.align:
                self.emit_bytes(code_padding(-buf.size % buf.align), buf)

    def run_statements(self, statements: list[Statement]) -> None:
        """Process statements in order (conditionals, ``.rept`` and ``.macro`` blocks,
        macro expansions), recording each one's bytes for the listing and its errors."""
        blocks = {".rept": self.repeat, ".irp": self.iterate, ".irpc": self.iterate,
                  ".macro": self.define_macro}
        i = 0
        while i < len(statements):
            stmt = self.stmt = statements[i]
            word = stmt.tokens[0].text
            if self.depth:
                self.budget.statement(stmt.tokens[0].col, len(stmt.tokens))
            start_buffer, start = self.cur, self.cur.size
            self.expanded = False
            i += 1
            try:
                if word in conditionals.WORDS:
                    self.conditions.handle(self, stmt)
                    continue
                if not self.conditions.active:
                    continue
                if word in blocks:
                    first, end = i - 1, macros.block_end(statements, i - 1)
                    i = end + 1  # an error in the block's first line skips the block
                    blocks[word](statements, first, end)
                    continue
                if word in (".endr", ".endm"):
                    opener = ".rept" if word == ".endr" else ".macro"
                    raise SourceError(stmt.tokens[0].col, f"{word} without a matching {opener}")
                self.statement(stmt)
            except SourceError as exc:
                self.diags.error_at(stmt, exc.col, exc.message)
            if not self.expanded:
                end = self.cur.size if self.cur is start_buffer else start
                self.rows.append((stmt.file, stmt.line, stmt.source, start_buffer, start, end))

    def define_macro(self, statements: list[Statement], i: int, end: int) -> None:
        """``.macro NAME [params]`` ... ``.endm`` (the block from ``i`` to ``end``)."""
        stmt = statements[i]
        if len(stmt.tokens) < 2 or stmt.tokens[1].kind != "ident":
            raise SourceError(stmt.tokens[0].col, ".macro needs a name")
        name_tok = stmt.tokens[1]
        params_start = name_tok.col - 1 + len(name_tok.text)
        params = macros.parse_params(stmt.source[params_start:], name_tok.col)
        lines = macros.source_lines(statements[i + 1:end])
        self.scope.macros[name_tok.text] = macros.Macro(name_tok.text, params, lines)

    def expand_macro(self, macro: macros.Macro, head: Token, rest: list[Token]) -> None:
        """Assemble the body of ``macro`` with this statement's arguments."""
        lines = macro.expand(macros.argument_texts(self.stmt, rest), self.scope.macro_count,
                             head.col)
        self.scope.macro_count += 1
        self.run_lines(lines, f"macro {macro.name}", head.col)
        self.expanded = True

    def run_lines(self, lines: list[tuple[int, str]], what: str, col: int) -> None:
        """Lex and assemble substituted body lines, errors naming ``what`` and its use."""
        stmt = self.stmt
        self.check_depth(col, what)
        self.budget.expanded(col, sum(len(text) for _, text in lines))
        where = macros.nested_context(f"in {what} used at {stmt.file}:{stmt.line}",
                                      stmt.context)
        expanded = []
        for line, text in lines:
            for part in tokenize(stmt.file, text, self.diags, first_line=line):
                part.context = where
                expanded.append(part)
        self.run_nested(expanded)
        for part in expanded:  # done with: chunks and symbols keep only where it came from
            part.tokens = []

    def check_depth(self, col: int, what: str) -> None:
        if self.depth >= limits.MAX_NESTING:
            raise SourceError(col, f"{what} nested more than {limits.MAX_NESTING} deep")

    def run_nested(self, statements: list[Statement]) -> None:
        """Assemble the statements of a block or an expansion, one level deeper; then the
        statement that opened it is the current one again."""
        opener = self.stmt
        self.depth += 1
        try:
            self.run_statements(statements)
        finally:
            self.depth -= 1
        self.stmt = opener  # not on a LimitReached: that is reported where it happened

    def iterate(self, statements: list[Statement], i: int, end: int) -> None:
        """``.irp NAME, values...`` / ``.irpc NAME, chars`` ... ``.endr``: the body once per
        value with ``\\NAME`` replaced."""
        stmt = statements[i]
        head = stmt.tokens[0]
        args = macros.argument_texts(stmt, stmt.tokens[1:])
        if not args or not macros.NAME.fullmatch(args[0][0]):
            raise SourceError(head.col, f"{head.text} needs a parameter name")
        values = args[1:]
        if head.text == ".irpc":
            values = [(c, col) for text, col in values for c in text]
        body = macros.Macro(head.text, [macros.Param(args[0][0])],
                            macros.source_lines(statements[i + 1:end]))
        for value in values or [("", head.col)]:
            self.run_lines(body.expand([value], self.scope.macro_count, head.col), head.text,
                           head.col)

    def repeat(self, statements: list[Statement], i: int, end: int) -> None:
        """``.rept COUNT`` ... ``.endr``: the body COUNT times."""
        head = statements[i].tokens[0]
        ops = split_operands(statements[i].tokens[1:], self.end_col)
        if len(ops) != 1:
            raise SourceError(head.col, f".rept takes 1 operand, got {len(ops)}")
        count = self.const(expr.parse(ops[0].tokens, ops[0].end_col, self.scope))
        if not 0 <= count <= 1 << 16:
            raise SourceError(ops[0].col, f".rept count {count} out of range 0..65536")
        self.check_depth(head.col, ".rept")
        for _ in range(count):
            self.run_nested(statements[i + 1:end])

    def statement(self, stmt: Statement) -> None:
        toks = stmt.tokens
        i = 0
        while (i + 1 < len(toks) and toks[i + 1].text == ":" and toks[i].kind in ("ident", "num")):
            self.define_label(toks[i])
            i += 2
        rest = toks[i:]
        if not rest:
            return
        head = rest[0]
        if head.kind != "ident":
            raise SourceError(head.col, f"expected an instruction or directive, found "
                                        f"{head.text!r}")
        if len(rest) > 1 and rest[1].kind == "op" and rest[1].text == "=":
            self.assign(head, rest[2:])
            return
        macro = self.scope.macros.get(head.text)
        if macro is not None:
            self.expand_macro(macro, head, rest[1:])
            return
        is_directive = head.text.startswith(".")
        ops = split_operands(rest[1:], self.end_col, allow_empty=is_directive)
        if is_directive:
            directives.run(self, head, ops)
        else:
            self.instruction(head, ops)

    @property
    def end_col(self) -> int:
        """The column just after the current statement's last token."""
        last = self.stmt.tokens[-1]
        return last.col + len(last.text)

    def define_label(self, tok: Token) -> None:
        name = self.scope.new_local(tok.value) if tok.kind == "num" else tok.text
        self.define(SymbolDef(name, self.scope, self.stmt, tok.col,
                              value=(self.cur.size, self.cur.key), is_label=True))

    def define(self, sym: SymbolDef, redefinable: bool = False) -> None:
        """Record a symbol; a label or ``.equiv`` may not be defined twice."""
        old = self.scope.symbols.get(sym.name)
        if old is not None and (old.is_label or sym.is_label or not redefinable):
            what = "label" if old.is_label else "symbol"
            raise SourceError(sym.col, f"duplicate {what} '{display_name(sym.name)}' "
                                       f"(first defined at {old.where})")
        self.scope.symbols[sym.name] = sym

    def assign(self, name_tok: Token, tokens: list[Token], redefinable: bool = True) -> None:
        """``name = expr`` / ``.set`` / ``.equ``: evaluate now if possible, else when used."""
        node = expr.parse(tokens, self.end_col, self.scope)
        here = (self.cur.size, self.cur.key)
        sym = SymbolDef(name_tok.text, self.scope, self.stmt, name_tok.col, dot=here)
        try:
            sym.value = expr.evaluate(node, self.env1(self.scope, here))
        except expr.Unresolved:
            sym.node = node
        self.define(sym, redefinable)

    def instruction(self, head: Token, ops: list[Operand]) -> None:
        forms = FORMS.get(head.text)
        if forms is None:
            close = difflib.get_close_matches(head.text, FORMS, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            self.reserve_word()
            raise SourceError(head.col, f"unknown instruction '{head.text}'{hint}")
        if self.cur.kind == "bss":
            raise SourceError(head.col, f"instructions cannot go in bss section {self.cur.name}")
        try:
            form = match_form(head, forms, ops)
            values = {kind: parse_operand(kind, op, self.scope)
                      for kind, op in zip(form.kinds, ops, strict=True)}
            mops = form.expand(values, self.const)
        except SourceError:
            self.reserve_word()
            raise
        branch = None
        if len(mops) == 1 and mops[0].instr.unit == "branch":
            branch, self.branch_count = self.branch_count, self.branch_count + 1
            if branch in self.long_branches:
                mops = long_branch(mops[0])
        self.emit_ops(mops, head.col, branch)

    def emit_ops(self, mops: list[MachineOp], col: int, branch: int | None = None) -> None:
        """Add instructions; ``branch`` numbers a conditional branch GNU could relax."""
        if self.cur.size % 4:
            self.diags.warning_at(self.stmt, col, f"instruction at offset {self.cur.size:#x} "
                                                  f"of {self.cur.name} is not 4-byte aligned")
        self.add_chunk(Chunk(self.cur.size, 4 * len(mops), self.stmt, self.scope, ops=mops,
                             branch=branch))

    def far_branches(self) -> set[int]:
        """Short branches of this file whose target, a label of the same section, is out
        of B-type reach (a misaligned target stays short and is reported as such)."""
        far = set()
        low, high, _ = IMM_RANGES["btarget"]
        for buf in self.file_sections.values():
            for chunk in buf.chunks:
                if chunk.branch is None or chunk.branch in self.long_branches:
                    continue
                try:
                    target, section = expr.evaluate(chunk.ops[0].imm.node,
                                                    self.env1(chunk.scope, (chunk.offset, buf.key)))
                except (expr.Unresolved, SourceError):
                    continue
                offset = target - chunk.offset
                if section == buf.key and not low <= offset <= high:
                    far.add(chunk.branch)
        return far

    def reserve_word(self) -> None:
        """Keep later addresses stable after a bad instruction (its word stays zero)."""
        if self.cur.kind != "bss":
            self.emit_bytes(bytes(4))

    def const(self, node, message: str | None = None) -> int:
        """The value of a constant expression from what is defined so far (pass 1)."""
        try:
            number, section = expr.evaluate(node, self.env1(self.scope, (self.cur.size,
                                                                          self.cur.key)))
        except expr.Unresolved as exc:
            raise SourceError(exc.col, message or f"'{display_name(exc.name)}' must be "
                                                  "defined before this line (a constant is "
                                                  "needed here)") from None
        if section is not None:
            raise SourceError(node.col, message or "expected a constant, not an address")
        return number

    def env1(self, scope: FileScope, dot: tuple) -> expr.Env:
        """Pass-1 view: labels are section offsets."""
        return expr.Env(lambda name, col: self.symtab.value(scope, name, col, self.deferred_env),
                        lambda: dot)

    def deferred_env(self, sym: SymbolDef) -> expr.Env:
        """A deferred ``.equ`` is evaluated in pass-1 terms even after placement, so a
        symbol defined from a label stays in that label's section."""
        assert sym.scope is not None and sym.dot is not None, "a deferred .equ has both"
        return self.env1(sym.scope, sym.dot)

    # ---- sections -----------------------------------------------------------------
    def section(self, name: str, kind: str) -> SectionBuffer:
        """This file's buffer of section ``name``, made at its first use."""
        buf = self.file_sections.get(name)
        if buf is None:
            buf = SectionBuffer(name, kind, self.scope.index, default_align(name))
            self.file_sections[name] = buf
            self.buffers.append(buf)
        return buf

    def switch(self, name: str, kind: str) -> None:
        self.select(self.section(name, kind))

    def select(self, buf: SectionBuffer) -> None:
        """Make ``buf`` current, remembering the one before for ``.previous``."""
        if buf is not self.cur:
            self.previous = self.cur
        self.cur = buf

    def add_chunk(self, chunk: Chunk, buf: SectionBuffer | None = None) -> None:
        buf = buf or self.cur
        self.grow(buf, chunk.size)
        buf.chunks.append(chunk)

    def grow(self, buf: SectionBuffer, size: int) -> None:
        """Add ``size`` bytes to ``buf``, stopping the assembly if the program no longer
        fits the RAM (checked before anything is allocated: see ``room_for``)."""
        self.room_for(size, buf)
        buf.size += size
        self.total += size

    def room_for(self, size: int, buf: SectionBuffer | None = None) -> None:
        """Stop the assembly unless ``size`` more bytes of ``buf`` still fit the RAM."""
        self.budget.fits(self.stmt.tokens[0].col, self.total + size, (buf or self.cur).name)

    def emit_bytes(self, data: bytes, buf: SectionBuffer | None = None) -> None:
        buf = buf or self.cur
        if buf.kind == "bss":
            if any(data):
                raise SourceError(self.stmt.tokens[0].col,
                                  f"bss section {buf.name} can hold only zeros")
            self.grow(buf, len(data))
            return
        self.add_chunk(Chunk(buf.size, len(data), self.stmt, self.scope, data=data), buf)

    def emit_values(self, width: int, nodes: list) -> None:
        if self.cur.kind == "bss":  # only zeros, so the values must be known now
            for node in nodes:
                if self.const(node) != 0:
                    raise SourceError(expr.start_col(node),
                                      f"bss section {self.cur.name} can hold only zeros")
            self.grow(self.cur, width * len(nodes))
            return
        self.add_chunk(Chunk(self.cur.size, width * len(nodes), self.stmt, self.scope,
                             values=nodes, width=width))

    def align(self, boundary: int, fill: int | None, max_skip: int | None) -> None:
        """GNU alignment: code is padded with nops unless a fill byte is given, and a
        code alignment of 4 bytes or less is only recorded (riscv_frag_align_code)."""
        buf = self.cur
        buf.align = max(buf.align, boundary)
        pad = -buf.size % boundary
        if pad == 0 or (max_skip is not None and pad > max_skip):
            return
        if buf.kind == "text" and fill is None:
            if boundary <= 4:
                return
            self.emit_bytes(code_padding(pad))
        else:
            self.emit_bytes(bytes([fill or 0]) * pad)

    # ---- link and pass 2 ---------------------------------------------------------
    def finish(self, text_base: int, ram_size: int | None) -> LinkedProgram:
        """Link, run pass 2 and collect the LinkedProgram (errors are left in ``diags``)."""
        self.export_globals()
        self.bases, outputs = link(self.buffers, text_base, ram_size, self.diags)
        for name, value in linker_symbols(outputs, ram_size).items():
            self.symtab.linker[name] = SymbolDef(name, None, None, 0, value=(value, None))
        fixups = Fixups(self.symtab, self.bases, self.diags, self.deferred_env, self.buffers)
        contents = {buf.key: fixups.section_bytes(buf) for buf in self.buffers}
        return LinkedProgram.build(fixups, outputs, contents, self.rows, text_base)

    def export_globals(self) -> None:
        """Globals visible to every file; a strong definition replaces a weak one."""
        for scope in self.symtab.scopes:
            for name, stmt in scope.declared_global.items():
                sym = scope.symbols.get(name)
                if sym is None:
                    continue
                first = self.symtab.exported.get(name)
                if first is not None:
                    if name in scope.declared_weak:
                        continue  # the earlier definition stays
                    if first.scope is None or name not in first.scope.declared_weak:
                        self.diags.error_at(stmt, sym.col,
                                            f"global symbol '{name}' is also defined in "
                                            f"{first.where}")
                        continue
                self.symtab.exported[name] = sym  # a strong definition beats a weak one


def match_form(head: Token, forms: list[Form], ops: list[Operand]) -> Form:
    """The first form whose operand count and shapes fit, or a precise error."""
    same_count = [f for f in forms if len(f.kinds) == len(ops)]
    for form in same_count:
        if all(form.shape(k) == op.shape for k, op in zip(form.kinds, ops, strict=True)):
            return form
    if not same_count:
        usages = "; ".join(sorted({f.usage for f in forms}))
        raise SourceError(head.col, f"wrong number of operands for '{head.text}': got "
                                    f"{len(ops)}, expected {usages}")
    form = same_count[0]
    n, kind, op = next((n, kind, op)
                       for n, (kind, op) in enumerate(zip(form.kinds, ops, strict=True), 1)
                       if form.shape(kind) != op.shape)
    raise SourceError(op.col, f"operand {n} of '{head.text}' should be "
                              f"{SHAPE_WORDS[form.shape(kind)]} ({kind}), found '{op.text}'")
