"""Symbol tables: one scope per source file, globals shared between files.

A symbol is a label (section + offset), an absolute value, or a ``.equ``
expression evaluated when first needed. Numeric local labels get internal
names ``.L<n>^<k>`` (the k-th definition of ``n:``) as in GNU as.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from spikekal.toolchain.asm import expr
from spikekal.toolchain.asm.diagnostics import SourceError
from spikekal.toolchain.asm.limits import MAX_SYMBOL_CHAIN

if TYPE_CHECKING:
    from spikekal.toolchain.asm.lexer import Statement
    from spikekal.toolchain.asm.macros import Macro


@dataclass
class SymbolDef:
    """Where a symbol was defined and its value ``(number, section key or None)``."""

    name: str
    scope: FileScope | None  # None (and stmt None): a symbol the link step provides
    stmt: Statement | None
    col: int
    value: tuple | None = None
    node: object = None  # a .equ expression not evaluated yet
    dot: tuple | None = None  # the location counter where that .equ was written
    is_label: bool = False

    @property
    def where(self) -> str:
        """``file:line`` of the definition (``the link step`` for a symbol it provides)."""
        return f"{self.stmt.file}:{self.stmt.line}" if self.stmt else "the link step"


def local_name(number: int, index: int) -> str:
    return f".L{number}^{index}"


def display_name(name: str) -> str:
    """How a user wrote a symbol (``1f`` for an internal numeric-label name)."""
    if name.startswith(".L") and "^" in name:
        return name[2:].split("^")[0] + "f"
    return name


@dataclass
class FileScope:
    """The symbols of one source file and what its directives said about them."""

    index: int
    filename: str
    symbols: dict[str, SymbolDef] = field(default_factory=dict)
    declared_global: dict[str, Statement] = field(default_factory=dict)
    declared_local: set[str] = field(default_factory=set)
    declared_weak: set[str] = field(default_factory=set)
    types: dict[str, str] = field(default_factory=dict)
    sizes: dict[str, tuple] = field(default_factory=dict)  # name -> (node, dot, statement)
    local_counts: dict[int, int] = field(default_factory=dict)
    macros: dict[str, Macro] = field(default_factory=dict)
    macro_count: int = 0  # expansions so far: GNU's \@

    def local_ref(self, number: int, direction: str, col: int) -> str:
        """The internal name ``Nb`` / ``Nf`` refers to at this point of the file."""
        count = self.local_counts.get(number, 0)
        if direction == "b":
            if count == 0:
                raise SourceError(col, f"undefined local label {number}b "
                                       f"(no '{number}:' before this line)")
            return local_name(number, count - 1)
        return local_name(number, count)

    def constant(self, name: str) -> int | None:
        """The value of ``name`` if this file has set it to a constant so far."""
        sym = self.symbols.get(name)
        if sym is None or sym.is_label or sym.value is None or sym.value[1] is not None:
            return None
        return sym.value[0]

    def new_local(self, number: int) -> str:
        """Name the next definition of ``number:``."""
        count = self.local_counts.get(number, 0)
        self.local_counts[number] = count + 1
        return local_name(number, count)


class SymbolTable:
    """All files' scopes; resolves a name as a file sees it (own symbols, then globals)."""

    def __init__(self):
        self.scopes: list[FileScope] = []
        self.exported: dict[str, SymbolDef] = {}
        self.linker: dict[str, SymbolDef] = {}  # defined by the link step (link.ld's names)
        self._evaluating: dict[int, SymbolDef] = {}
        self._chain_said = False      # a chain past MAX_SYMBOL_CHAIN was reported

    def lookup(self, scope: FileScope, name: str, col: int) -> SymbolDef:
        found = scope.symbols.get(name)
        if name in scope.declared_weak:  # every use binds to the winning definition
            found = self.exported.get(name, found)
        if found is None and name not in scope.declared_local:
            found = self.exported.get(name) or self.linker.get(name)
        if found is None and name in scope.declared_weak:
            found = SymbolDef(name, scope, None, col, value=(0, None))  # undefined weak
        if found is None:
            raise expr.Unresolved(name, col)
        return found

    def value(self, scope: FileScope, name: str, col: int, env_for) -> tuple:
        """The ``(number, section)`` of ``name`` in ``scope``; ``env_for(sym)`` evaluates
        a deferred ``.equ`` expression in its defining file and location."""
        sym = self.lookup(scope, name, col)
        if sym.value is not None:
            return sym.value
        if id(sym) in self._evaluating:
            raise SourceError(col, f"symbol {name} is defined in terms of itself")
        if len(self._evaluating) >= MAX_SYMBOL_CHAIN:
            # said once: the assembly fails on this error, so the symbols of this chain
            # (and of any other too long) take a placeholder instead of more errors
            for chained in self._evaluating.values():
                chained.value = (0, None)
            if self._chain_said:
                return (0, None)
            self._chain_said = True
            raise SourceError(col, f"symbol {name} is defined through more than "
                                   f"{MAX_SYMBOL_CHAIN} symbols that are set later in the "
                                   "file; set them before they are used")
        self._evaluating[id(sym)] = sym
        try:
            value = expr.evaluate(sym.node, env_for(sym))
        finally:
            self._evaluating.pop(id(sym), None)
        if sym.value is None:
            sym.value = value
        return value
