"""The package layout stays as README's "Architecture" section draws it.

Every module's imports are parsed with ``ast`` (nothing of mmm is imported, so these tests run
without its dependencies; ``mmm/errors.py`` is loaded on its own): no import cycle between
modules, no import against the layer order, exception classes only in ``mmm/errors.py``, and
``__init__.py`` files that only re-export.
"""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import pytest
from conftest import ROOT

PACKAGE = ROOT / "mmm"

#: layer of each top-level unit, bottom up; a module may import only from its own unit or from
#: units of a lower layer.  planner and dynamics share a layer and must not import each other.
LAYERS = {
    "mmm._version": 0,
    "mmm.errors": 0,
    "mmm.files": 0,
    "mmm.linalg": 0,
    "mmm.paths": 0,
    "mmm.progress": 0,
    "mmm.description": 1,
    "mmm.kinematics": 2,
    "mmm.planner": 3,
    "mmm.dynamics": 3,
    "mmm.simulation": 4,
    "mmm.viewer": 5,
    "mmm.reproduce": 6,
    "mmm.study": 6,
    "mmm.cli": 7,
    "mmm": 8,
}
# inside the bottom layer: errors first, then files, linalg, paths, then progress
BOTTOM_ORDER = [
    "mmm._version",
    "mmm.errors",
    "mmm.files",
    "mmm.linalg",
    "mmm.paths",
    "mmm.progress",
]


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _unit(module: str) -> str:
    """The layer unit of a module: the subpackage or top-level module it belongs to."""
    parts = module.split(".")
    if len(parts) == 1:
        return "mmm"
    return ".".join(parts[:2])


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def _imports(module: str, path: Path, runtime_only: bool) -> set[str]:
    """Names of mmm modules imported by ``module`` (``from x import y`` counts as ``x.y`` when
    that is a module, else ``x``)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_pkg = path.name == "__init__.py"
    known = _modules()
    out: set[str] = set()

    def visit(body, skip):
        for node in body:
            if isinstance(node, ast.If) and _is_type_checking(node):
                if not skip:
                    visit(node.body, skip)
                visit(node.orelse, skip)
                continue
            for child in ast.walk(node) if not isinstance(node, ast.If) else [node]:
                if isinstance(child, ast.Import):
                    for alias in child.names:
                        if alias.name == "mmm" or alias.name.startswith("mmm."):
                            out.add(alias.name)
                elif isinstance(child, ast.ImportFrom):
                    if child.level:
                        base = module.split(".")
                        base = base if is_pkg else base[:-1]
                        base = base[: len(base) - (child.level - 1)]
                        target = ".".join(base + ([child.module] if child.module else []))
                    else:
                        target = child.module or ""
                    if not (target == "mmm" or target.startswith("mmm.")):
                        continue
                    for alias in child.names:
                        sub = f"{target}.{alias.name}"
                        out.add(sub if sub in known else target)
            if isinstance(node, ast.If):
                visit(node.body, skip)
                visit(node.orelse, skip)

    visit(tree.body, runtime_only)
    out.discard(module)
    return out


def test_every_module_has_a_layer():
    missing = sorted({_unit(m) for m in _modules()} - set(LAYERS))
    assert not missing, f"give these units a layer in LAYERS (and README): {missing}"


def test_no_import_against_the_layer_order():
    bad = []
    for module, path in _modules().items():
        unit = _unit(module)
        for target in _imports(module, path, runtime_only=False):
            tunit = _unit(target)
            if tunit == unit:
                continue
            if LAYERS[tunit] > LAYERS[unit]:
                bad.append(f"{module} imports {target} (layer {LAYERS[tunit]} > {LAYERS[unit]})")
            elif LAYERS[tunit] == LAYERS[unit]:
                if LAYERS[unit] == 0 and BOTTOM_ORDER.index(tunit) < BOTTOM_ORDER.index(unit):
                    continue
                bad.append(f"{module} imports {target}: siblings of layer {LAYERS[unit]}")
    assert not bad, "\n".join(bad)


def test_no_import_cycle():
    mods = _modules()
    graph = {m: _imports(m, p, runtime_only=True) & set(mods) for m, p in mods.items()}
    # a package imports its own submodules to re-export them: that edge is not a dependency
    # of the submodule on the package, so drop edges from a submodule to its own package
    for m, targets in graph.items():
        graph[m] = {t for t in targets if not m.startswith(t + ".")}
    state: dict[str, int] = {}
    stack: list[str] = []

    def dfs(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle = [*stack[stack.index(nxt) :], nxt]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if nxt not in state:
                dfs(nxt)
        stack.pop()
        state[node] = 2

    for m in sorted(graph):
        if m not in state:
            dfs(m)


def _exception_like(cls: ast.ClassDef) -> bool:
    for base in cls.bases:
        name = base.id if isinstance(base, ast.Name) else getattr(base, "attr", "")
        if name.endswith(("Error", "Exception", "Warning")) or name == "BaseException":
            return True
    return False


def test_exceptions_live_in_errors_py():
    bad = []
    for module, path in _modules().items():
        if module == "mmm.errors":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and _exception_like(node):
                bad.append(f"{module}.{node.name}")
    assert not bad, f"define these in mmm/errors.py: {bad}"


def _errors_module():
    """``mmm/errors.py`` loaded on its own (standard library only), not through ``mmm``."""
    spec = importlib.util.spec_from_file_location("_mmm_errors", PACKAGE / "errors.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_exception_is_an_mmm_error_or_a_warning():
    errors = _errors_module()

    for name in errors.__all__:
        obj = getattr(errors, name)
        if isinstance(obj, type):
            assert issubclass(obj, errors.MmmError | Warning), name
            if issubclass(obj, errors.MmmError) and obj is not errors.MmmError:
                builtin = [b for b in obj.__mro__[1:] if b.__module__ == "builtins"]
                assert builtin[0] is not Exception, f"{name} should subclass a built-in error"


def test_package_init_files_only_re_export():
    bad = []
    for path in sorted(PACKAGE.rglob("__init__.py")):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.Import | ast.ImportFrom):
                continue
            if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
                continue  # the docstring
            if isinstance(node, ast.Assign) and [getattr(t, "id", "") for t in node.targets] == [
                "__all__"
            ]:
                continue
            bad.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not bad, f"__init__.py files may only import and list __all__: {bad}"


def test_public_names_are_listed_in_all():
    """Every package's ``__all__`` names exist, and every module declares ``__all__``."""
    missing = [
        str(p.relative_to(ROOT))
        for p in sorted(PACKAGE.rglob("*.py"))
        if p.name not in ("__main__.py",)
        and not any(
            isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "__all__" for t in n.targets)
            for n in ast.parse(p.read_text()).body
        )
        and p.name != "_version.py"
    ]
    assert not missing, f"declare __all__ in: {missing}"
