"""The code's shape, checked: imports point only down the layers, modules and functions stay
small enough to read whole, and every module says in its opening docstring what lives there."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "mptjax"

# Bottom to top; a module may import its own layer and the ones below it (lazy imports too).
LAYERS = (
    ("core", "io", "rows", "schema", "errors"),
    ("assign",),
    ("tracker", "eval"),
    ("detect", "appearance"),
    ("config",),
    ("outputs",),
    ("runs",),
    ("training", "supervision"),
    ("view",),
    ("runtime", "cli"),
)
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 80


def _modules():
    return sorted(p for p in PACKAGE.rglob("*.py"))


def _top(path):
    """mptjax/<top>/... or mptjax/<top>.py -> top (the package __init__ itself: None)."""
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    return None if parts == ("__init__",) else parts[0]


def _imported(tree):
    """(line, top-level mptjax module) of every import, lazy ones included; imports for type
    checking only (under ``if TYPE_CHECKING:``) create no dependency and are left out."""
    typing_only = {id(n) for block in ast.walk(tree) if isinstance(block, ast.If)
                   and getattr(block.test, "id", None) == "TYPE_CHECKING" for n in ast.walk(block)}
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("mptjax"):
            parts = node.module.split(".")
            if len(parts) > 1:
                yield node.lineno, parts[1]
            else:   # from mptjax import x, y
                yield from ((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "mptjax" and len(parts) > 1:
                    yield node.lineno, parts[1]


def test_every_module_has_a_layer():
    tops = {_top(p) for p in _modules()} - {None}
    assert tops <= set(RANK), f"place these in LAYERS: {sorted(tops - set(RANK))}"


def test_imports_point_only_downward():
    upward = []
    for path in _modules():
        top = _top(path)
        if top is None:
            continue
        for line, target in _imported(ast.parse(path.read_text())):
            if target in RANK and RANK[target] > RANK[top]:
                upward.append(f"{path.relative_to(PACKAGE.parent)}:{line} imports mptjax.{target}")
    assert not upward, "\n".join(upward)


def test_modules_and_functions_stay_small_and_say_what_they_hold():
    problems = []
    for path in _modules():
        text = path.read_text()
        tree = ast.parse(text)
        name = path.relative_to(PACKAGE.parent)
        if len(text.splitlines()) > MAX_MODULE_LINES:
            problems.append(f"{name}: {len(text.splitlines())} lines")
        if path.name != "__main__.py" and not ast.get_docstring(tree):
            problems.append(f"{name}: no opening docstring")
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    problems.append(f"{name}:{node.lineno} {node.name}: {length} lines")
    assert not problems, "\n".join(problems)


def _imported_modules(tree):
    """Every mptjax module an import names (``from mptjax.a import b`` -> mptjax.a and mptjax.a.b)."""
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("mptjax"):
            yield node.module
            yield from (f"{node.module}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names if alias.name.startswith("mptjax"))


def test_the_networks_import_no_importer_and_the_root_holds_the_vocabulary_only():
    models = sorted((PACKAGE / "detect" / "models").glob("*.py"))
    assert models
    upward = [f"{p.relative_to(PACKAGE.parent)} imports {m}" for p in models
              for m in _imported_modules(ast.parse(p.read_text())) if m.startswith("mptjax.detect.importers")]
    assert not upward, "\n".join(upward)
    root = sorted(p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__")
    assert len(root) <= 5, f"the package root should hold the vocabulary only: {root}"
