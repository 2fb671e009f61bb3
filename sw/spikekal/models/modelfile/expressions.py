"""The expressions of a model file: Python's arithmetic syntax on numbers, the state
names, the constants and ``dt``, with a few functions.

An expression is checked once (``parse``: only arithmetic, known names and known
functions), then has two meanings: ``compile_functions`` makes a Python function that
evaluates it in Python's own float arithmetic, operation for operation as written (the
simulation and every constant matrix: a file that writes a formula as the code did
gives the same floats), and ``to_sympy`` the SymPy expression its Jacobians are derived
from.
"""
from __future__ import annotations

import ast
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

# name -> the Python function a compiled expression calls
FUNCTIONS: dict[str, Callable] = {
    "sin": math.sin, "cos": math.cos, "tan": math.tan, "exp": math.exp, "log": math.log,
    "sqrt": math.sqrt, "atan": math.atan, "atan2": math.atan2, "tanh": math.tanh,
    "abs": abs, "min": min, "max": max,
}
ARITY = {"atan2": (2, 2), "min": (2, 99), "max": (2, 99)}
PI = "pi"                       # the one named number
_OPERATORS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}


class ExpressionError(ValueError):
    """An expression that is not allowed, with the reason (the reader adds key and line)."""


@dataclass(frozen=True)
class Expression:
    """A checked expression: its text and the names it uses."""

    text: str
    names: frozenset[str]

    @property
    def tree(self) -> ast.expr:
        return _parse_tree(self.text)


def parse(value, known: Iterable[str], what: str = "the expression") -> Expression:
    """A number or a string as a checked expression over the names ``known``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ExpressionError(f"{what} must be a number or an expression in quotes, got "
                              f"{type(value).__name__} {value!r}")
    text = repr(value) if not isinstance(value, str) else value.strip()
    if isinstance(value, float) and not math.isfinite(value):
        raise ExpressionError(f"{what} must be finite, got {value!r}")
    if not text:
        raise ExpressionError(f"{what} is empty")
    tree = _parse_tree(text)
    known = set(known)
    names = set()
    for node in ast.walk(tree):
        _check_node(node)
        if isinstance(node, ast.Name) and not _is_function(tree, node):
            if node.id != PI and node.id not in known:
                raise ExpressionError(f"unknown symbol {node.id!r} (known: "
                                      f"{', '.join(sorted(known)) or 'none'})")
            names.add(node.id)
    return Expression(text, frozenset(names))


def _parse_tree(text: str) -> ast.expr:
    try:
        return ast.parse(text, mode="eval").body
    except SyntaxError as exc:
        raise ExpressionError(f"not an expression: {text!r} ({exc.msg})") from None


def _is_function(tree: ast.expr, name: ast.Name) -> bool:
    return any(isinstance(n, ast.Call) and n.func is name for n in ast.walk(tree))


def _check_node(node: ast.AST) -> None:
    """Only arithmetic on numbers, names and calls of FUNCTIONS."""
    if isinstance(node, ast.BinOp):
        if type(node.op) not in _OPERATORS:
            hint = " (use ** for a power)" if isinstance(node.op, ast.BitXor) else ""
            raise ExpressionError(f"operator {type(node.op).__name__} is not allowed{hint}")
    elif isinstance(node, ast.UnaryOp):
        if not isinstance(node.op, (ast.USub, ast.UAdd)):
            raise ExpressionError(f"operator {type(node.op).__name__} is not allowed")
    elif isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise ExpressionError(f"{node.value!r} is not a number")
    elif isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            name = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
            raise ExpressionError(f"unknown function {name!r} (known: "
                                  f"{', '.join(sorted(FUNCTIONS))})")
        if node.keywords:
            raise ExpressionError(f"{node.func.id}() takes no keyword arguments")
        lo, hi = ARITY.get(node.func.id, (1, 1))
        if not lo <= len(node.args) <= hi:
            raise ExpressionError(f"{node.func.id}() takes {lo if lo == hi else f'{lo} or more'}"
                                  f" argument(s), got {len(node.args)}")
    elif not isinstance(node, (ast.Name, ast.Load, ast.operator, ast.unaryop)):
        raise ExpressionError(f"{type(node).__name__} is not allowed in an expression")


def compile_functions(expressions: Sequence[Expression], args: Sequence[str]) -> Callable:
    """A function of ``args`` (floats, in that order) returning the tuple of the
    expressions' values, computed in Python floats exactly as written."""
    for a in args:
        if not a.isidentifier():
            raise ExpressionError(f"{a!r} is not a name")
    body = ", ".join(f"({ast.unparse(e.tree)})" for e in expressions)   # no comments
    source = f"lambda {', '.join(args)}: ({body},)"
    namespace = dict(FUNCTIONS, pi=math.pi, __builtins__={})
    return eval(compile(source, "<model file>", "eval"), namespace)


def evaluate(expression: Expression, values: dict[str, float]) -> float:
    """The value of an expression without states (constants, dt), in Python floats."""
    names = sorted(expression.names - {PI})
    try:
        value = compile_functions([expression], names)(*(values[n] for n in names))[0]
    except (ArithmeticError, ValueError) as exc:
        raise ExpressionError(f"{expression.text!r} cannot be evaluated: {exc}") from None
    value = float(value)
    if not math.isfinite(value):
        raise ExpressionError(f"{expression.text!r} is not finite ({value})")
    return value


def to_sympy(expression: Expression, symbols: dict):
    """The SymPy expression: names from ``symbols`` (a SymPy symbol or a number each),
    float literals as exact binary floats."""
    import sympy

    functions = {"sin": sympy.sin, "cos": sympy.cos, "tan": sympy.tan, "exp": sympy.exp,
                 "log": sympy.log, "sqrt": sympy.sqrt, "atan": sympy.atan,
                 "atan2": sympy.atan2, "tanh": sympy.tanh, "abs": sympy.Abs,
                 "min": sympy.Min, "max": sympy.Max}

    def convert(node):
        if isinstance(node, ast.Constant):
            return (sympy.Integer(node.value) if isinstance(node.value, int)
                    else sympy.Float(node.value, 53))
        if isinstance(node, ast.Name):
            return sympy.pi if node.id == PI else _sympy_value(symbols[node.id])
        if isinstance(node, ast.UnaryOp):
            inner = convert(node.operand)
            return -inner if isinstance(node.op, ast.USub) else inner
        if isinstance(node, ast.BinOp):
            a, b = convert(node.left), convert(node.right)
            op = type(node.op)
            if op is ast.Add:
                return a + b
            if op is ast.Sub:
                return a - b
            if op is ast.Mult:
                return a * b
            if op is ast.Div:
                return a / b
            return a ** b
        assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
        return functions[node.func.id](*(convert(a) for a in node.args))

    return convert(expression.tree)


def _sympy_value(value):
    import sympy

    if isinstance(value, float):
        return sympy.Float(value, 53)
    return value
