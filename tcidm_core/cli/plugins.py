"""`tcidm plugins`: the installed plugins and what each registers."""

from __future__ import annotations

import argparse
import json
from typing import Any

from tcidm_core.cli.common import registry_of


def cmd_plugins(args: argparse.Namespace) -> int:
    registry = registry_of(args)
    records = [r.to_json() for r in registry.plugins]
    if args.json:
        print(json.dumps({"plugins": records}, indent=2))
        return 0
    if not records:
        print("no tcidm plugins installed")
        return 0
    rows = [
        (
            r["name"],
            r["distribution"] or "?",
            r["version"] or "?",
            "ERROR " + r["error"] if r["error"] else ", ".join(r["registered"]) or "-",
        )
        for r in records
    ]
    header = ("plugin", "distribution", "version", "registered")
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(3)]
    for row in [header, *rows]:
        print("  ".join(cell.ljust(w) for cell, w in zip(row[:3], widths)) + "  " + row[3])
    return 0


def add_parsers(sub: Any) -> None:
    p = sub.add_parser("plugins", help="list installed plugins and what they register")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_plugins)
