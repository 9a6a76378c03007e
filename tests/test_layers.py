"""The layer contract of sail_nlp (issue 10), checked on the source of every module.

    constants, interrupt, inputs  <-  surface, exact, verify  <-  app

A module imports only from its own layer or below; verify imports neither surface nor exact (it
checks their results independently, NumPy/SciPy only), and surface and exact do not import each
other. Only :mod:`sail_nlp.app.plots` imports matplotlib and only :mod:`sail_nlp.app.io` writes
to the file system. Every ``.py`` file under ``sail_nlp/`` is parsed (nothing is imported), and
imports and calls anywhere in it count, inside functions too; modules are found by walking the
package directory, so new modules and subpackages are checked as soon as they exist.
"""

from __future__ import annotations

import ast
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

PACKAGE_DIR = Path(__file__).resolve().parents[1] / "sail_nlp"

#: The hard ceiling on module length: above the ~600-line goal of issue 10, so that a module
#: has to be split by job before it gets there.
MAX_MODULE_LINES = 700


@dataclass(frozen=True)
class Module:
    name: str  # dotted, e.g. "sail_nlp.surface.solve" ("sail_nlp.verify" for its __init__.py)
    path: Path
    is_package: bool
    tree: ast.Module

    def where(self, node: ast.AST) -> str:
        return f"{self.name} ({self.path.relative_to(PACKAGE_DIR.parent)}:{node.lineno})"


def _parse(path: Path, name: str, is_package: bool) -> Module:
    return Module(name, path, is_package, ast.parse(path.read_text(encoding="utf-8"), str(path)))


@cache
def modules() -> tuple[Module, ...]:
    """Every module of the package, found by walking its directory."""
    out = []
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
        is_package = parts[-1] == "__init__"
        name = ".".join(parts[:-1] if is_package else parts)
        out.append(_parse(path, name, is_package))
    return tuple(out)


def within(name: str, prefix: str) -> bool:
    """Whether the dotted ``name`` is ``prefix`` or inside it."""
    return name == prefix or name.startswith(prefix + ".")


# --- imports --------------------------------------------------------------------------------


def _resolve_relative(module: Module, level: int, target: str | None) -> str:
    package = module.name if module.is_package else module.name.rpartition(".")[0]
    parts = package.split(".")
    base = parts[: len(parts) - (level - 1)]
    return ".".join(base + ([target] if target else []))


def imported_names(module: Module) -> Iterator[tuple[ast.AST, str]]:
    """(node, dotted name) of every import in the module, anywhere in it.

    ``from a.b import c`` gives both ``a.b`` and ``a.b.c`` (``c`` may be a submodule); relative
    imports are resolved; ``importlib.import_module("x")`` and ``__import__("x")`` with a literal
    name count as imports of ``x``.
    """
    aliases = _aliases(module)
    for node in ast.walk(module.tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node, alias.name
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = _resolve_relative(module, node.level, node.module)
            if base == "__future__":
                continue
            yield node, base
            for alias in node.names:
                if alias.name != "*":
                    yield node, f"{base}.{alias.name}"
        elif (
            isinstance(node, ast.Call)
            and _qualified(aliases, node.func) in ("importlib.import_module", "__import__")
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            yield node, node.args[0].value


@dataclass(frozen=True)
class ImportRule:
    """Modules that ``applies_to`` selects must import nothing within ``forbidden``."""

    rule: str
    applies_to: Callable[[str], bool]
    forbidden: tuple[str, ...]


def _in_any(*prefixes: str) -> Callable[[str], bool]:
    return lambda name: any(within(name, p) for p in prefixes)


LOWER_THAN_APP = ("sail_nlp.constants", "sail_nlp.interrupt", "sail_nlp.inputs", "sail_nlp.surface")
LOWER_THAN_APP += ("sail_nlp.exact", "sail_nlp.verify")

IMPORT_RULES = [
    ImportRule(
        "verify checks surface and exact independently, so imports neither",
        _in_any("sail_nlp.verify"),
        ("sail_nlp.surface", "sail_nlp.exact"),
    ),
    ImportRule(
        "verify is NumPy/SciPy only (never the models' CasADi code)",
        _in_any("sail_nlp.verify"),
        ("casadi",),
    ),
    ImportRule(
        "only sail_nlp.app.plots imports matplotlib",
        lambda name: not within(name, "sail_nlp.app.plots"),
        ("matplotlib", "mpl_toolkits", "pylab"),
    ),
    ImportRule(
        "nothing below app (constants, inputs, surface, exact, verify) imports sail_nlp.app",
        _in_any(*LOWER_THAN_APP),
        ("sail_nlp.app",),
    ),
    ImportRule(
        "surface (the paper's model) does not import exact (Eq 1 optimal control)",
        _in_any("sail_nlp.surface"),
        ("sail_nlp.exact",),
    ),
    ImportRule(
        "exact (Eq 1 optimal control) does not import surface (the paper's model)",
        _in_any("sail_nlp.exact"),
        ("sail_nlp.surface",),
    ),
    ImportRule(
        "inputs, constants and interrupt are the lowest layer: they import no higher one",
        _in_any("sail_nlp.inputs", "sail_nlp.constants", "sail_nlp.interrupt"),
        ("sail_nlp.surface", "sail_nlp.exact", "sail_nlp.verify", "sail_nlp.app"),
    ),
]


def _source(node: ast.AST) -> str:
    return ast.unparse(node).partition("\n")[0]


def import_violations(rule: ImportRule, mods: tuple[Module, ...]) -> list[str]:
    out = []
    for module in mods:
        if not rule.applies_to(module.name):
            continue
        bad = {}
        for node, name in imported_names(module):
            hit = next((f for f in rule.forbidden if within(name, f)), None)
            if hit is not None:
                # "from sail_nlp.surface import solve" yields two names: report the import once
                bad.setdefault((node.lineno, hit), f"{module.where(node)}: {_source(node)}")
        out.extend(bad.values())
    return out


@pytest.mark.parametrize("rule", IMPORT_RULES, ids=[r.rule for r in IMPORT_RULES])
def test_import_rule(rule: ImportRule) -> None:
    bad = import_violations(rule, modules())
    assert not bad, f"layer rule broken: {rule.rule}\n  " + "\n  ".join(bad)


# --- file writes ----------------------------------------------------------------------------

IO_MODULE = "sail_nlp.app.io"

#: Calls (by qualified name, import aliases resolved) that write to the file system.
WRITE_CALLS = frozenset(
    {
        *(f"os.{f}" for f in ("replace", "rename", "renames", "remove", "unlink", "rmdir")),
        *(f"os.{f}" for f in ("removedirs", "mkdir", "makedirs", "symlink", "link", "truncate")),
        "os.open",  # flags decide read or write; no reader here needs it
        *(f"shutil.{f}" for f in ("rmtree", "move", "copy", "copy2", "copyfile", "copytree")),
        *(f"shutil.{f}" for f in ("copymode", "copystat", "make_archive", "unpack_archive")),
        *(f"tempfile.{f}" for f in ("mkstemp", "mkdtemp", "NamedTemporaryFile")),
        *(f"tempfile.{f}" for f in ("TemporaryFile", "SpooledTemporaryFile", "TemporaryDirectory")),
        "json.dump",  # not json.dumps, which only makes a string
        "pickle.dump",
        *(f"numpy.{f}" for f in ("save", "savez", "savez_compressed", "savetxt")),
    }
)
#: Methods that write whatever their receiver (Path, Figure, ndarray). ``replace`` is not here:
#: ``str.replace`` and ``dataclasses.replace`` cannot be told from ``Path.replace`` by name.
WRITE_METHODS = frozenset(
    {"write_text", "write_bytes", "savefig", "touch", "mkdir", "unlink", "rmdir", "rename"}
    | {"symlink_to", "hardlink_to", "tofile"}
)
#: Functions that open a file with the mode as second argument, and ``Path.open`` (first).
OPEN_FUNCTIONS = frozenset({"open", "io.open", "codecs.open", "os.fdopen", "gzip.open"})
OPEN_FUNCTIONS |= {"bz2.open", "lzma.open"}

#: (module prefix, the call's source, why): file-system writes outside sail_nlp.app.io that are
#: known and accepted. Read-only opens need no entry (they are not flagged).
WRITE_ALLOWED = [
    (
        "sail_nlp.app.run",
        "ipopt_log.parent.mkdir",
        "creates the directory that IPOPT writes its log into (the solver option "
        "ipopt.output_file); known, belongs in app.io: remove this entry when it moves there",
    ),
]


def _aliases(module: Module) -> dict[str, str]:
    """Local name -> qualified name for every import of the module (anywhere in it)."""
    out: dict[str, str] = {}
    for node in ast.walk(module.tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.asname:
                    out[alias.asname] = alias.name
                else:
                    top = alias.name.partition(".")[0]
                    out[top] = top
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = _resolve_relative(module, node.level, node.module)
            for alias in node.names:
                out[alias.asname or alias.name] = f"{base}.{alias.name}"
    return out


def _qualified(aliases: dict[str, str], func: ast.expr) -> str | None:
    """``np.save`` -> ``numpy.save``, ``replace`` (from os) -> ``os.replace``; else None."""
    if isinstance(func, ast.Name):
        return aliases.get(func.id, func.id)
    if isinstance(func, ast.Attribute):
        base = _qualified(aliases, func.value)
        return None if base is None else f"{base}.{func.attr}"
    return None


def _is_io_function(aliases: dict[str, str], func: ast.expr) -> bool:
    """``io.write_text``, or ``write_text`` imported from app.io (not ``io.X.write_text``)."""
    if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name):
        return within(aliases.get(func.value.id, ""), IO_MODULE)
    if isinstance(func, ast.Name):
        return within(aliases.get(func.id, "").rpartition(".")[0], IO_MODULE)
    return False


def _mode_writes(mode: ast.expr | None) -> bool:
    """Whether an open mode may write (a mode that is not a literal is assumed to)."""
    if mode is None:
        return False
    if not (isinstance(mode, ast.Constant) and isinstance(mode.value, str)):
        return True
    return any(c in mode.value for c in "wax+")


def _open_mode(call: ast.Call, position: int) -> ast.expr | None:
    for kw in call.keywords:
        if kw.arg == "mode":
            return kw.value
    return call.args[position] if len(call.args) > position else None


def write_calls(module: Module) -> Iterator[tuple[ast.Call, str]]:
    """(call, description) of every call in the module that may write to the file system."""
    aliases = _aliases(module)
    for node in ast.walk(module.tree):
        if not isinstance(node, ast.Call):
            continue
        name = _qualified(aliases, node.func)
        text = ast.unparse(node.func)
        if _is_io_function(aliases, node.func):
            continue  # the sanctioned way: a writer of app.io
        if name in OPEN_FUNCTIONS:
            if _mode_writes(_open_mode(node, 1)):
                yield node, f"{ast.unparse(node)} (opens for writing)"
        elif name in WRITE_CALLS:
            yield node, f"{text}(...) ({name})"
        elif isinstance(node.func, ast.Attribute):
            if node.func.attr == "open" and _mode_writes(_open_mode(node, 0)):
                yield node, f"{ast.unparse(node)} (opens for writing)"
            elif node.func.attr in WRITE_METHODS:
                yield node, f"{text}(...)"


def _allowed(module: Module, call: ast.Call) -> bool:
    text = ast.unparse(call.func)
    return any(within(module.name, m) and text == c for m, c, _ in WRITE_ALLOWED)


def write_violations(mods: tuple[Module, ...]) -> list[str]:
    return [
        f"{m.where(call)} writes files: {what}"
        for m in mods
        if not within(m.name, IO_MODULE)
        for call, what in write_calls(m)
        if not _allowed(m, call)
    ]


def test_only_app_io_writes_files() -> None:
    bad = write_violations(modules())
    assert not bad, (
        "layer rule broken: only sail_nlp.app.io writes to the file system "
        "(add a writer there and call it)\n  " + "\n  ".join(bad)
    )


def test_write_allow_list_has_no_stale_entries() -> None:
    used = {
        (prefix, call)
        for m in modules()
        for node, _ in write_calls(m)
        for prefix, call, _ in WRITE_ALLOWED
        if within(m.name, prefix) and ast.unparse(node.func) == call
    }
    stale = [f"{p}: {c}" for p, c, _ in WRITE_ALLOWED if (p, c) not in used]
    assert not stale, "WRITE_ALLOWED entries that match no call any more (remove them): " + (
        ", ".join(stale)
    )


# --- every module has a place -----------------------------------------------------------------

LAYERS = ("sail_nlp.constants", "sail_nlp.interrupt", "sail_nlp.inputs", "sail_nlp.surface")
LAYERS += ("sail_nlp.exact",)
LAYERS += ("sail_nlp.verify", "sail_nlp.app")
#: the package root (empty) and ``python -m sail_nlp`` (the command, above app)
OUTSIDE_LAYERS = ("sail_nlp", "sail_nlp.__main__")


def test_every_module_belongs_to_a_layer() -> None:
    names = [m.name for m in modules()]
    # the walk found the package (an empty walk would pass every rule above)
    assert {"sail_nlp.app.io", "sail_nlp.constants", "sail_nlp.verify"} <= set(names)
    lost = [n for n in names if n not in OUTSIDE_LAYERS and not any(within(n, p) for p in LAYERS)]
    assert not lost, (
        "modules outside every layer of tests/test_layers.py: place them in a layer (and its "
        "rules) there: " + ", ".join(lost)
    )


# --- module size ----------------------------------------------------------------------------


def test_no_module_exceeds_the_size_ceiling() -> None:
    sizes = {m.path: len(m.path.read_text(encoding="utf-8").splitlines()) for m in modules()}
    big = [
        f"{p.relative_to(PACKAGE_DIR.parent)}: {n} lines"
        for p, n in sizes.items()
        if n > MAX_MODULE_LINES
    ]
    assert not big, (
        f"modules over the {MAX_MODULE_LINES}-line ceiling (the goal is ~600, issue 10): split "
        "them by job:\n  " + "\n  ".join(big)
    )


# --- the checks themselves can fail -------------------------------------------------------------


def _module(source: str, name: str, is_package: bool = False) -> Module:
    return Module(name, PACKAGE_DIR / "x.py", is_package, ast.parse(source))


@pytest.mark.parametrize(
    ("source", "name", "is_package", "rule_index"),
    [
        ("from sail_nlp.surface.solve import solve\n", "sail_nlp.verify.checks", False, 0),
        ("def f():\n    from ..exact import dynamics\n", "sail_nlp.verify.checks", False, 0),
        ("from .. import surface\n", "sail_nlp.verify", True, 0),
        ("import casadi as ca\n", "sail_nlp.verify", True, 1),
        ("def f():\n    import matplotlib.pyplot as plt\n", "sail_nlp.app.report", False, 2),
        ("from mpl_toolkits.mplot3d import Axes3D\n", "sail_nlp.surface.x", False, 2),
        (
            "import importlib\nimportlib.import_module('sail_nlp.app.io')\n",
            "sail_nlp.exact",
            True,
            3,
        ),
        ("from sail_nlp import app\n", "sail_nlp.surface.spec", False, 3),
        ("from sail_nlp.exact import solve\n", "sail_nlp.surface.solve", False, 4),
        ("import sail_nlp.surface.model\n", "sail_nlp.exact.dynamics", False, 5),
        ("from . import locate\nfrom ..verify import x\n", "sail_nlp.inputs.files", False, 6),
    ],
)
def test_import_rules_catch_a_bad_import(
    source: str, name: str, is_package: bool, rule_index: int
) -> None:
    bad = import_violations(IMPORT_RULES[rule_index], (_module(source, name, is_package),))
    assert len(bad) == 1 and bad[0].startswith(name)


@pytest.mark.parametrize(
    ("source", "name"),
    [
        ("from sail_nlp.inputs.files import read_toml\n", "sail_nlp.verify.schema"),
        ("from .schema import parse\n", "sail_nlp.verify.checks"),
        ("from matplotlib.figure import Figure\n", "sail_nlp.app.plots.axes"),
        ("from sail_nlp.surface import solve\n", "sail_nlp.app.run"),
    ],
)
def test_import_rules_pass_a_good_import(source: str, name: str) -> None:
    mod = _module(source, name)
    assert not [v for rule in IMPORT_RULES for v in import_violations(rule, (mod,))]


@pytest.mark.parametrize(
    "source",
    [
        "open(p, 'w')",
        "open(p, mode='ab')",
        "open(p, m)",  # a mode that is not a literal may write
        "def f(p):\n    with p.open('x') as fh:\n        pass",
        "p.write_text('x')",
        "import json\njson.dump(d, fh)",
        "from os import replace\nreplace(a, b)",
        "import shutil as sh\nsh.copytree(a, b)",
        "import tempfile\ntempfile.mkdtemp()",
        "import numpy as np\nnp.savetxt(p, a)",
        "fig.savefig(p)",
        "from sail_nlp.app import io\nio.staged.write_text('x')",
    ],
)
def test_write_check_catches_a_write(source: str) -> None:
    assert len(write_violations((_module(source, "sail_nlp.surface.x"),))) == 1


@pytest.mark.parametrize(
    "source",
    [
        "open(p)",
        "open(p, 'rb')",
        "p.open('r', encoding='utf-8')",
        "import json\njson.dumps(d)",
        "'a'.replace('a', 'b')",
        "from dataclasses import replace\nreplace(r, x=1)",
        "from sail_nlp.app import io\nio.write_text(p, 'x')",
        "from .. import io\nio.save_figure(fig, p)",
        "from sail_nlp.app.io import write_json\nwrite_json(p, d)",
    ],
)
def test_write_check_passes_a_read(source: str) -> None:
    assert not write_violations((_module(source, "sail_nlp.surface.x"),))
