"""What every `tcidm` command shares: the registry and embodiment from the flags, JSON output."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.registry import Registry, load_registry

DEFAULT_EMBODIMENT = "franka_2f85"


def registry_of(args: argparse.Namespace) -> Registry:
    """The plugin registry, strict with `--strict` (else as TCIDM_STRICT_PLUGINS says)."""
    return load_registry(strict=True if args.strict else None)


def embodiment_of(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    """The embodiment of `--embodiment`, `--config` and the `--set` overrides."""
    return registry_of(args).create(
        args.embodiment, Path(args.config) if args.config else None, list(args.set or [])
    )


def write_json(path: Path, obj: Any) -> None:
    """`obj` as indented JSON; NumPy arrays and scalars and paths become plain JSON values."""
    path.write_text(json.dumps(obj, indent=2, default=_json_default) + "\n")


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def add_embodiment_args(p: argparse.ArgumentParser, default: str | None = None) -> None:
    """`--embodiment` (required without a `default`), `--config`, `--set KEY=VALUE`."""
    p.add_argument("--embodiment", required=default is None, default=default, help="robot name")
    p.add_argument("--config", help="embodiment TOML (default: the plugin's own)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config key")


def add_collision_flag(p: argparse.ArgumentParser) -> None:
    """`--fail-on-collision`; `main` turns it into `--set collision.fail=true`."""
    p.add_argument(
        "--fail-on-collision",
        action="store_true",
        help="a colliding waypoint is an error, exit code 2 (= --set collision.fail=true)",
    )
