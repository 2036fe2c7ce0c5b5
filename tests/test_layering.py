"""Imports only go down the layers docs/ARCHITECTURE.md names (no upward stairs)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Modules above the kernel: only these may import it or each other.
TOP = ("dough_framework.app", "dough_framework.cli", "dough_framework.commands")
ABOVE_KERNEL = (*TOP, "dough_framework.workflows", "dough_framework.testing")
#: Libraries the kernel and plugins build on: none of them imports the loop machinery.
LIBRARIES = (
    "dough_framework.perception",
    "dough_framework.sim",
    "dough_framework.robot",
    "dough_framework.recording",
    "dough_framework.lookahead",
    "dough_framework.hardware",
    "dough_framework.geometry",
    "dough_framework.experiments",
)
LOOP = ("dough_framework.kernel", "dough_framework.plugin_manager", *ABOVE_KERNEL)


def _modules() -> dict[str, set[str]]:
    """Every module of the package and the plugins, with what it imports (also inside
    functions and TYPE_CHECKING blocks)."""
    found: dict[str, set[str]] = {}
    for folder, package in (
        (ROOT / "dough_framework", "dough_framework"),
        (ROOT / "plugins", "dough_framework.plugins"),
    ):
        for path in folder.rglob("*.py"):
            rel = path.relative_to(folder).with_suffix("")
            name = ".".join((package, *rel.parts)).removesuffix(".__init__")
            imports: set[str] = set()
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom) and node.module:
                    imports.add(node.module)
                elif isinstance(node, ast.Import):
                    imports.update(alias.name for alias in node.names)
            found[name] = {i for i in imports if i.startswith("dough_framework")}
    return found


def _under(name: str, prefixes: tuple[str, ...]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def test_nothing_below_the_top_imports_upward() -> None:
    bad = []
    for module, imports in _modules().items():
        for imported in imports:
            if _under(imported, ABOVE_KERNEL) and not _under(module, ABOVE_KERNEL):
                bad.append(f"{module} -> {imported}")
            if _under(module, LIBRARIES) and _under(imported, LOOP):
                bad.append(f"{module} -> {imported}")
            if _under(module, ("dough_framework.plugins",)) and _under(imported, LOOP):
                bad.append(f"{module} -> {imported}")
            if _under(module, ("dough_framework.experiments",)) and _under(
                imported, ("dough_framework.report",)
            ):
                bad.append(f"{module} -> {imported}")
    assert not bad, "upward imports:\n" + "\n".join(sorted(bad))
