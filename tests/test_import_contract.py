"""The import contract of lasertherm's layers, checked on the source (AST; no data, nothing simulated).

Every ``import`` / ``from ... import`` statement of ``src/lasertherm`` counts, wherever it stands (module
level, inside a function, under ``TYPE_CHECKING``), and so do ``importlib.import_module("lasertherm....")``
calls with a literal name:

- the algorithms (``geometry``, ``calibration``, ``fusion``, ``evaluation``) and the shared leaves
  (``errors``, ``sensors``) import nothing from ``io``, ``report``, ``ros``, ``cli``, ``sim``, ``api``,
  ``demo``;
- ``sim`` and ``io`` import nothing from ``report``, ``ros``, ``cli``, ``api``, ``demo``; ``sim`` writes no
  files, so it imports no ``io`` either;
- ``report`` imports nothing from ``ros``, ``cli``, ``api``, ``demo``; ``api`` and ``demo`` nothing from
  ``cli`` (the library never calls the command line); nothing but ``cli`` imports ``cli``;
- the modules import one another without cycles (module-level imports; imports inside functions are
  deferred and may close a loop only through a function).

The tests below also check that the checker sees each kind of statement (a contract test that cannot fail
proves nothing).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "lasertherm"

#: layer -> layers it must not import.
FORBIDDEN: dict[str, set[str]] = {
    "geometry": {"io", "report", "ros", "cli", "sim", "api", "demo"},
    "calibration": {"io", "report", "ros", "cli", "sim", "api", "demo"},
    "fusion": {"io", "report", "ros", "cli", "sim", "api", "demo"},
    "evaluation": {"io", "report", "ros", "cli", "sim", "api", "demo"},
    "errors": {"io", "report", "ros", "cli", "sim", "api", "demo"},
    "sensors": {"io", "report", "ros", "cli", "sim", "api", "demo"},
    "sim": {"io", "report", "ros", "cli", "api", "demo"},
    "io": {"report", "ros", "cli", "api", "demo"},
    "report": {"ros", "cli", "api", "demo"},
    "api": {"cli", "ros", "demo"},
    "demo": {"cli", "ros"},
    "ros": {"cli", "demo"},
}

#: Imports the contract allows by name, each with its reason.
ALLOWED: dict[tuple[str, str], str] = {
    # deprecated aliases lasertherm.sim.write_session / SessionFiles, resolved on first use (PEP 562)
    ("lasertherm.sim", "lasertherm.io.sessions"): "deprecated alias of a name that moved to io",
    # the package's lazy front door: lasertherm.<name> imports the defining module on first use
    ("lasertherm", "*"): "lazy re-exports (PEP 562)",
}


def module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def imports_of(tree: ast.AST, module: str, is_package: bool) -> list[tuple[str, int, bool]]:
    """``(imported lasertherm module, line, at module level)`` of every import in ``tree``."""
    out: list[tuple[str, int, bool]] = []
    top_level = {id(n) for n in getattr(tree, "body", [])}

    def add(name: str, node: ast.AST) -> None:
        if name == "lasertherm" or name.startswith("lasertherm."):
            out.append((name, getattr(node, "lineno", 0), id(node) in top_level))

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                add(a.name, node)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base[: len(base) - node.level + (1 if is_package else 0)]
                name = ".".join([*base, *(node.module.split(".") if node.module else [])])
            else:
                name = node.module or ""
            add(name, node)
            for a in node.names:  # from lasertherm.io import bags: the submodule counts
                add(f"{name}.{a.name}", node)
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            add(node.args[0].value, node)
    return out


def all_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(SRC.rglob("*.py"))}


def module_violations(mod: str, tree: ast.AST, is_package: bool, known: set[str]) -> list[str]:
    """The contract's violations in one module's source (``line: module (layer) imports target``)."""
    src_layer = layer(mod)
    forbidden = FORBIDDEN.get(src_layer, set())
    bad = []
    for target, line, _top in imports_of(tree, mod, is_package):
        if target not in known and target.rsplit(".", 1)[0] in known:
            target = target.rsplit(".", 1)[0]  # from module import name
        if (mod, target) in ALLOWED or (mod, "*") in ALLOWED:
            continue
        tgt_layer = layer(target)
        if tgt_layer in forbidden or (tgt_layer == "cli" and src_layer != "cli"):
            bad.append(f"{line}: {mod} ({src_layer}) imports {target}")
    return list(dict.fromkeys(bad))


def violations(modules: dict[str, Path]) -> list[str]:
    known = set(modules)
    bad = []
    for mod, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        rel = path.relative_to(SRC.parent)
        bad += [f"{rel}:{v}" for v in module_violations(mod, tree, path.name == "__init__.py", known)]
    return bad


def module_graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Module-level imports between lasertherm modules (importing a package's submodule counts as
    importing the package too, since its ``__init__`` runs first; a module's own ancestor packages are
    being imported already and do not count)."""
    known = set(modules)
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for mod, path in modules.items():
        if (mod, "*") in ALLOWED:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for target, _line, top in imports_of(tree, mod, path.name == "__init__.py"):
            if not top:
                continue
            if target not in known:
                target = target.rsplit(".", 1)[0]
            if target in known and target != mod and not mod.startswith(target + "."):  # not an ancestor
                graph[mod].add(target)
                parent = target.rsplit(".", 1)[0]
                if parent in known and parent != mod and not mod.startswith(parent + "."):
                    graph[mod].add(parent)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return [*stack[stack.index(m) :], m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def test_layers_import_only_what_they_may() -> None:
    bad = violations(all_modules())
    assert not bad, "layering violations:\n" + "\n".join(bad)


def test_no_import_cycles() -> None:
    cycle = find_cycle(module_graph(all_modules()))
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_every_subpackage_declares_all() -> None:
    missing = [
        str(p.relative_to(SRC.parent))
        for p in sorted(SRC.rglob("__init__.py"))
        if "__all__" not in {t.id for n in ast.parse(p.read_text()).body if isinstance(n, ast.Assign)
                             for t in n.targets if isinstance(t, ast.Name)}
    ]  # fmt: skip
    assert not missing, f"no __all__ in {missing}"


@pytest.mark.parametrize(
    "source",
    [
        "from lasertherm.io.bags import open_bag\n",
        "def f():\n    from lasertherm.report import figures\n",
        "import lasertherm.cli.main\n",
        "from ..io import files\n",
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from lasertherm.sim import Session\n",
        "import importlib\nimportlib.import_module('lasertherm.ros.node')\n",
    ],
)
def test_the_checker_sees_each_kind_of_import(source: str) -> None:
    """A forbidden import written each way in a module of fusion/ is reported; a permitted one is not."""
    known = set(all_modules())
    assert module_violations("lasertherm.fusion.fake", ast.parse(source), False, known)
    allowed = "from lasertherm.geometry.camera import CameraModel\nfrom . import projection\n"
    assert module_violations("lasertherm.fusion.fake", ast.parse(allowed), False, known) == []


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None
