"""House rules of the code under src/, checked on the source: history stays in git (no issue
numbers or dates of changes in comments and docstrings), a module's underscore names are its
own (no other module imports or reaches into them), modules and functions stay short, and the
type checker skips nothing."""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

from conftest import ROOT

SRC = ROOT / "src"
FIRST_PARTY = re.compile(r"^(serl_codesign|wow_orin_[a-z]+)(\.|$)")
HISTORY = re.compile(r"\bissues? #?\d+|#\d{1,4}\b|\b20\d\d-[01]\d-[0-3]\d\b"
                     r"|\b(until|since|before|as of|from) (19|20)\d\d\b", re.IGNORECASE)
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80
TYPE_IGNORE = re.compile(r"type:\s*ignore(\[[a-z-]+(, *[a-z-]+)*\])?")


def _sources(tests: bool) -> list[Path]:
    """Every .py under src/ (the packages' code, and with `tests` their test folders too)."""
    out = []
    for p in sorted(SRC.rglob("*.py")):
        rel = p.relative_to(SRC).parts
        if "build" in rel or "install" in rel or (not tests and "test" in rel):
            continue
        out.append(p)
    return out


def _module_name(path: Path) -> str:
    """`serl_codesign.tasks.base` for src/serl_codesign/serl_codesign/tasks/base.py."""
    parts = path.relative_to(SRC).parts[1:]
    name = ".".join(parts)[: -len(".py")]
    return name.removesuffix(".__init__")


def _is_private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _is_module(dotted: str) -> bool:
    """Whether `dotted` names a module or package of src/ (a .py, a folder or an extension)."""
    top = dotted.split(".")[0]
    base = SRC / top / Path(*dotted.split("."))
    return base.with_suffix(".py").exists() or base.is_dir() or any(base.parent.glob(base.name + ".*.so"))


def test_no_history_in_comments_or_docstrings() -> None:
    bad = []
    for path in _sources(tests=True):
        tokens = tokenize.generate_tokens(io.StringIO(path.read_text()).readline)
        for tok in tokens:
            if tok.type in (tokenize.COMMENT, tokenize.STRING) and HISTORY.search(tok.string):
                bad.append(f"{path.relative_to(ROOT)}:{tok.start[0]}: {HISTORY.search(tok.string).group(0)}")
    assert not bad, f"history belongs in git, not in the source: {bad[:20]}"


def _private_uses(source: str, own: str) -> list[str]:
    """Underscore names of other first-party modules that the module `own` (its `source`)
    imports or reaches into."""
    tree = ast.parse(source)
    modules: dict[str, str] = {}  # local name -> first-party module it is bound to
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and FIRST_PARTY.match(node.module):
            for a in node.names:
                target = f"{node.module}.{a.name}"
                if _is_module(target):
                    modules[a.asname or a.name] = target
                elif _is_private(a.name) and node.module != own:
                    bad.append(f"from {node.module} import {a.name}")
        elif isinstance(node, ast.Import):
            for a in node.names:
                if FIRST_PARTY.match(a.name):
                    modules[a.asname or a.name.split(".")[0]] = a.name if a.asname else a.name.split(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _is_private(node.attr):
            chain, value = [], node.value
            while isinstance(value, ast.Attribute):
                chain.insert(0, value.attr)
                value = value.value
            if isinstance(value, ast.Name) and value.id in modules:
                target = ".".join([modules[value.id], *chain])
                if _is_module(target) and not _is_module(f"{target}.{node.attr}") and target != own:
                    bad.append(f"{target}.{node.attr}")
    return bad


def test_no_module_uses_another_modules_private_names() -> None:
    bad = [f"{path.relative_to(ROOT)}: {b}" for path in _sources(tests=False)
           for b in _private_uses(path.read_text(), _module_name(path))]
    assert not bad, f"make these public in their module, or move them where they are used: {bad}"


def test_the_private_import_rule_catches_both_forms() -> None:
    """The checker itself: a `from m import _x` and an `m._x` are caught; a private module of a
    package, a module's own underscore names and its own module's are not."""
    source = ("from serl_codesign.tasks.base import _limits\nfrom serl_codesign.tasks import base\n"
              "import serl_codesign.tasks.terminations as t\nfrom wow_orin_hw import _a1_exchange\n"
              "x = base._track_lin\ny = t._tilted\n_own = 1\nz = _own\n")
    assert _private_uses(source, "serl_codesign.tasks.probe") == [
        "from serl_codesign.tasks.base import _limits", "serl_codesign.tasks.base._track_lin",
        "serl_codesign.tasks.terminations._tilted"]
    assert _private_uses("from serl_codesign.tasks.base import _limits\n", "serl_codesign.tasks.base") == []


def test_modules_and_functions_stay_short() -> None:
    long_modules, long_functions = [], []
    for path in _sources(tests=False):
        text = path.read_text()
        if text.count("\n") > MAX_MODULE_LINES:
            long_modules.append(f"{path.relative_to(ROOT)} ({text.count(chr(10))} lines)")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long_functions.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({n} lines)")
    assert not long_modules, f"split these modules (> {MAX_MODULE_LINES} lines): {long_modules}"
    assert not long_functions, f"split these functions (> {MAX_FUNCTION_LINES} lines): {long_functions}"


def test_the_type_checker_skips_no_module_and_no_error_kind() -> None:
    """mypy.ini checks every module (no ignore_errors section, untyped bodies too), and each
    `# type: ignore` in src/ names the one error it silences (mypy reports it once unused)."""
    ini = (ROOT / "mypy.ini").read_text()
    assert "ignore_errors" not in ini and "check_untyped_defs = True" in ini and "warn_unused_ignores = True" in ini
    bare = []
    for path in _sources(tests=False):
        for tok in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
            if tok.type == tokenize.COMMENT:
                bare += [f"{path.relative_to(ROOT)}:{tok.start[0]}" for m in TYPE_IGNORE.finditer(tok.string)
                         if not m.group(1)]
    assert not bare, f"name the error code, e.g. # type: ignore[arg-type]: {bare}"
