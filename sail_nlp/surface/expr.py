"""Safe parsing of user surface expressions ``r(theta)`` into CasADi (no ``eval``).

The expression is parsed with :mod:`ast` and only a whitelist of nodes is translated:
numbers, the variable ``theta`` (radians), named parameters, ``pi``, ``+ - * / **``, unary minus,
and a fixed set of functions. Anything else (attributes, subscripts, comprehensions, other
names or calls) is rejected with an :class:`~sail_nlp.inputs.errors.InputError`, and so is an
expression too long, too large or too deeply nested (:data:`MAX_CHARS`, :data:`MAX_NODES`,
:data:`MAX_DEPTH`) or a constant sub-expression that is not a finite real number (``9**9**9``,
``1/0``, ``(-8)**(1/3)``).
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca

from sail_nlp.inputs.errors import InputError

_FUNCTIONS: dict[str, Callable[[Any], Any]] = {
    "sin": ca.sin,
    "cos": ca.cos,
    "tan": ca.tan,
    "asin": ca.asin,
    "acos": ca.acos,
    "atan": ca.atan,
    "arcsin": ca.asin,
    "arccos": ca.acos,
    "arctan": ca.atan,
    "sinh": ca.sinh,
    "cosh": ca.cosh,
    "tanh": ca.tanh,
    "exp": ca.exp,
    "log": ca.log,
    "sqrt": ca.sqrt,
    "abs": ca.fabs,
}
_CONSTANTS = {"pi": math.pi}
#: Limits on a surface expression, checked before it is built (a real surface such as the
#: displaced sphere of Eq 17 is ~50 characters, ~30 nodes, nesting depth ~8).
MAX_CHARS = 2000
MAX_NODES = 500
MAX_DEPTH = 50
_BINOPS: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}


def parse_expression(
    text: str,
    variable: str,
    parameters: Mapping[str, float],
    *,
    source: str,
    key: str,
) -> Callable[[Any], Any]:
    """Parse ``text`` into a function of one CasADi symbol.

    Parameters
    ----------
    text
        The expression, e.g. ``"a*cos(theta) + sqrt(R**2 - a**2*sin(theta)**2)"``.
    variable
        Name of the independent variable (``"theta"``).
    parameters
        Named numeric constants that may appear in the expression.
    source, key
        Where the expression came from, for error messages.

    Returns
    -------
    callable
        ``f(theta)`` building the CasADi expression (works for SX, MX and DM arguments).
    """
    tree = _parse_bounded(text, source, key)

    for name in parameters:
        if name == variable or name in _FUNCTIONS or name in _CONSTANTS:
            raise InputError(source, f"{key}", f"parameter name {name!r} is reserved")
    where = _Where(variable, parameters, source, key)
    _check(tree, where)
    if variable not in {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}:
        raise InputError(source, key, f"expression {text!r} does not depend on {variable!r}")
    _build(tree, ca.SX.sym(variable), where)  # fold the constants once, so their errors come now
    return lambda x: _build(tree, x, where)


@dataclass(frozen=True)
class _Where:
    """What an expression may name, and where it came from (for the error messages)."""

    variable: str
    parameters: Mapping[str, float]
    source: str
    key: str

    def error(self, message: str) -> InputError:
        return InputError(self.source, self.key, message)


def _check(node: ast.AST, where: _Where) -> None:
    """Refuse anything but numbers, the variable, parameters, + - * / **, and _FUNCTIONS."""
    if isinstance(node, ast.Expression):
        _check(node.body, where)
    elif isinstance(node, ast.BinOp):
        if type(node.op) not in _BINOPS:
            hint = " (use ** for powers)" if isinstance(node.op, ast.BitXor) else ""
            raise where.error(f"operator {type(node.op).__name__} is not allowed{hint}")
        _check(node.left, where)
        _check(node.right, where)
    elif isinstance(node, ast.UnaryOp):
        if not isinstance(node.op, (ast.USub, ast.UAdd)):
            raise where.error(f"operator {type(node.op).__name__} is not allowed")
        _check(node.operand, where)
    elif isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise where.error(f"constant {node.value!r} is not a number")
        if not math.isfinite(_as_float(node.value)):
            raise where.error(f"constant {_snippet(node)} is too large")
    elif isinstance(node, ast.Name):
        if node.id not in (where.variable, *where.parameters, *_CONSTANTS):
            raise where.error(
                f"unknown name {node.id!r} (use {where.variable!r}, pi, or a parameter defined "
                f"in the file: {sorted(where.parameters) or 'none'})"
            )
    elif isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in _FUNCTIONS:
            raise where.error(
                f"function {ast.unparse(node.func)!r} is not allowed "
                f"(allowed: {', '.join(sorted(_FUNCTIONS))})"
            )
        if len(node.args) != 1 or node.keywords:
            raise where.error(f"{node.func.id}() takes exactly one argument")
        _check(node.args[0], where)
    else:
        raise where.error(f"{type(node).__name__} is not allowed in an expression")


def _build(node: ast.AST, x: Any, where: _Where) -> Any:
    """The expression of a checked tree at ``x``; constant parts are folded safely."""
    source, key = where.source, where.key
    if isinstance(node, ast.Expression):
        return _build(node.body, x, where)
    if isinstance(node, ast.BinOp):
        left, right = _build(node.left, x, where), _build(node.right, x, where)
        if isinstance(left, float) and isinstance(right, float):
            return _fold(node, lambda: _BINOPS[type(node.op)](left, right), source, key)
        return _BINOPS[type(node.op)](left, right)
    if isinstance(node, ast.UnaryOp):
        v = _build(node.operand, x, where)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.Constant):
        return _as_float(node.value)
    if isinstance(node, ast.Name):
        if node.id == where.variable:
            return x
        if node.id in _CONSTANTS:
            return _CONSTANTS[node.id]
        return float(where.parameters[node.id])
    if isinstance(node, ast.Call):
        fun = _FUNCTIONS[node.func.id]  # type: ignore[union-attr]
        arg = _build(node.args[0], x, where)
        if isinstance(arg, float):
            return _fold(node, lambda: float(fun(arg)), source, key)
        return fun(arg)
    raise AssertionError("unreachable: node was checked")  # pragma: no cover


def _parse_bounded(text: str, source: str, key: str) -> ast.Expression:
    """Parse ``text``, refusing it up front if it is too long, too large or nested too deep."""
    if len(text) > MAX_CHARS:
        raise InputError(
            source, key, f"expression too long ({len(text)} characters; the limit is {MAX_CHARS})"
        )
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise InputError(
            source, key, f"cannot parse expression {_short(text)!r} ({exc.msg})"
        ) from None
    except (ValueError, RecursionError, MemoryError) as exc:  # null bytes, parser limits
        raise InputError(source, key, f"cannot parse expression ({type(exc).__name__})") from None
    # counted without recursion, before anything recurses over the tree
    nodes, deepest, stack = 0, 0, [(tree.body, 1)]
    while stack:
        node, depth = stack.pop()
        nodes += 1
        deepest = max(deepest, depth)
        children = ast.iter_child_nodes(node)
        stack.extend((c, depth + 1) for c in children if isinstance(c, ast.expr))
    if nodes > MAX_NODES:
        raise InputError(
            source, key, f"expression too large ({nodes} nodes; the limit is {MAX_NODES})"
        )
    if deepest > MAX_DEPTH:
        raise InputError(
            source,
            key,
            f"expression nested too deeply ({deepest} levels; the limit is {MAX_DEPTH})",
        )
    return tree


def _as_float(value: int | float) -> float:
    try:
        return float(value)
    except OverflowError:  # an integer literal of more than ~309 digits
        return math.inf


def _short(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _snippet(node: ast.AST) -> str:
    return _short(ast.unparse(node))


def _fold(node: ast.AST, compute: Callable[[], Any], source: str, key: str) -> float:
    """A constant sub-expression, computed safely: it must be a finite real number."""
    try:
        value = compute()
    except OverflowError:
        raise InputError(source, key, f"constant {_snippet(node)} overflows") from None
    except ZeroDivisionError:
        raise InputError(source, key, f"constant {_snippet(node)} divides by zero") from None
    if isinstance(value, complex):
        raise InputError(source, key, f"constant {_snippet(node)} is not a real number")
    if not math.isfinite(value):
        raise InputError(source, key, f"constant {_snippet(node)} is not finite ({value})")
    return float(value)
