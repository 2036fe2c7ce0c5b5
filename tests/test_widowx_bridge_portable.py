"""The bridge runs on the ROS side: Python 3.8 syntax, and a protocol part that needs
nothing beyond the standard library (the backends may add numpy / ROS / dough_framework)."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

BRIDGE = Path(__file__).resolve().parents[1] / "servers" / "widowx_bridge"
STDLIB_ONLY = ("protocol.py", "motion.py", "server.py", "__main__.py", "__init__.py")


@pytest.mark.parametrize("path", sorted(BRIDGE.glob("*.py")), ids=lambda p: p.name)
def test_parses_as_python_3_8(path: Path) -> None:
    ast.parse(path.read_text(), filename=str(path), feature_version=(3, 8))


@pytest.mark.parametrize("name", STDLIB_ONLY)
def test_the_protocol_part_imports_only_the_standard_library(name: str) -> None:
    tree = ast.parse((BRIDGE / name).read_text())
    top_level = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            top_level += [alias.name.split(".")[0] for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            top_level.append(node.module.split(".")[0])
    foreign = [m for m in top_level if m not in sys.stdlib_module_names and m != "__future__"]
    assert not foreign, f"{name} imports {foreign}"
