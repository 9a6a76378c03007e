"""Safe parsing of user surface expressions ``r(theta)`` into CasADi (no ``eval``).

The expression is parsed with :mod:`ast` and only a whitelist of nodes is translated:
numbers, the variable ``theta`` (radians), named parameters, ``pi``, ``+ - * / **``, unary minus,
and a fixed set of functions. Anything else (attributes, subscripts, comprehensions, other
names or calls) is rejected with an :class:`~sail_nlp.inputs.errors.InputError`.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Mapping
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
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise InputError(source, key, f"cannot parse expression {text!r} ({exc.msg})") from None

    for name in parameters:
        if name == variable or name in _FUNCTIONS or name in _CONSTANTS:
            raise InputError(source, f"{key}", f"parameter name {name!r} is reserved")

    def check(node: ast.AST) -> None:
        if isinstance(node, ast.Expression):
            check(node.body)
        elif isinstance(node, ast.BinOp):
            if type(node.op) not in _BINOPS:
                raise InputError(source, key, f"operator {type(node.op).__name__} is not allowed")
            check(node.left)
            check(node.right)
        elif isinstance(node, ast.UnaryOp):
            if not isinstance(node.op, (ast.USub, ast.UAdd)):
                raise InputError(source, key, f"operator {type(node.op).__name__} is not allowed")
            check(node.operand)
        elif isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise InputError(source, key, f"constant {node.value!r} is not a number")
        elif isinstance(node, ast.Name):
            if node.id not in (variable, *parameters, *_CONSTANTS):
                raise InputError(
                    source,
                    key,
                    f"unknown name {node.id!r} (use {variable!r}, pi, or a parameter defined "
                    f"in the file: {sorted(parameters) or 'none'})",
                )
        elif isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in _FUNCTIONS:
                raise InputError(
                    source,
                    key,
                    f"function {ast.unparse(node.func)!r} is not allowed "
                    f"(allowed: {', '.join(sorted(_FUNCTIONS))})",
                )
            if len(node.args) != 1 or node.keywords:
                raise InputError(source, key, f"{node.func.id}() takes exactly one argument")
            check(node.args[0])
        else:
            raise InputError(source, key, f"{type(node).__name__} is not allowed in an expression")

    check(tree)
    if variable not in {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}:
        raise InputError(source, key, f"expression {text!r} does not depend on {variable!r}")

    def build(node: ast.AST, x: Any) -> Any:
        if isinstance(node, ast.Expression):
            return build(node.body, x)
        if isinstance(node, ast.BinOp):
            return _BINOPS[type(node.op)](build(node.left, x), build(node.right, x))
        if isinstance(node, ast.UnaryOp):
            v = build(node.operand, x)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.Constant):
            return float(node.value)
        if isinstance(node, ast.Name):
            if node.id == variable:
                return x
            if node.id in _CONSTANTS:
                return _CONSTANTS[node.id]
            return float(parameters[node.id])
        if isinstance(node, ast.Call):
            return _FUNCTIONS[node.func.id](build(node.args[0], x))  # type: ignore[union-attr]
        raise AssertionError("unreachable: node was checked")  # pragma: no cover

    return lambda x: build(tree, x)
