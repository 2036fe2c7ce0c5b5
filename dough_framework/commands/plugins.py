"""``dough plugins``: every registered implementation with its provider."""

from __future__ import annotations

import argparse
import json
from typing import Any

from dough_framework.plugin_manager import build_plugin_manager
from dough_framework.registry import KINDS


def add_parser(sub: Any) -> None:
    parser = sub.add_parser("plugins", help="list plugins: name, kind, distribution, version")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    pm = build_plugin_manager()
    rows = [
        {
            "kind": KINDS[kind],
            "name": entry.name,
            "distribution": entry.distribution,
            "version": entry.version,
            "module": entry.provider,
            "description": entry.description,
        }
        for kind, registry in pm.registries.items()
        for entry in registry.entries()
    ]
    if args.json:
        print(json.dumps({"plugins": rows, "warnings": pm.load_warnings}, indent=2))
        return 0
    widths = (
        {
            k: max(len(k), *(len(str(r[k])) for r in rows))
            for k in ("kind", "name", "distribution", "version")
        }
        if rows
        else {}
    )
    header = "  ".join(
        k.upper().ljust(widths.get(k, len(k))) for k in ("kind", "name", "distribution", "version")
    )
    print(header + "  DESCRIPTION")
    for r in rows:
        print(
            "  ".join(
                str(r[k]).ljust(widths[k]) for k in ("kind", "name", "distribution", "version")
            )
            + "  "
            + r["description"]
        )
    return 0
