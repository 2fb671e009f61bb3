"""Instruction factories generated from one-line bodies and a shared prologue.

As Spike's ``insn_template.cc`` wraps each body of ``insns/*.h``, ``generate`` wraps
each row of a module's table (the instruction's one-line body or fields) in its
family's template: a factory ``(machine, instr, word, pc)`` whose prologue computes,
once per translation, what the closure captures (register slots, immediate, next pc),
and the closure itself, which runs the body and returns the next pc. The generated
code is what one would write by hand, so it runs as fast; its source is registered
with ``linecache``, so tracebacks and ``inspect.getsource`` show it.
"""
from __future__ import annotations

import keyword
import linecache
from collections.abc import Callable, Mapping
from string import Template

# Operand fields as every template's prologue extracts them; writes to x0 go to SINK.
SHARED = {
    "RD": "(word >> 7 & 0x1F) or SINK",
    "RS1": "word >> 15 & 0x1F",
    "RS2": "word >> 20 & 0x1F",
}


def closure_name(mnemonic: str) -> str:
    """The Python name of an instruction's closure: ``or`` -> ``or_``."""
    name = mnemonic.replace(".", "_")
    return name + "_" if keyword.iskeyword(name) else name


def generate(template: str, rows: Mapping[str, Mapping[str, str]], names: dict,
             origin: str) -> dict[str, Callable]:
    """mnemonic -> factory: ``template`` filled with each row's fields (and ``$factory``,
    ``$closure``, ``$RD``, ``$RS1``, ``$RS2``), compiled with ``names`` (every name the
    templates use) as its globals; ``origin`` names the module in tracebacks."""
    factories = {}
    for mnemonic, fields in rows.items():
        closure = closure_name(mnemonic)
        source = Template(template).substitute(SHARED, **fields, factory=f"_{closure}",
                                               closure=closure)
        filename = f"<{origin}: {mnemonic}>"
        linecache.cache[filename] = (len(source), None, source.splitlines(True), filename)
        scope: dict[str, Callable] = {}
        exec(compile(source, filename, "exec"), names, scope)
        factories[mnemonic] = scope[f"_{closure}"]
    return factories
