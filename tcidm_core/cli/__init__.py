"""`tcidm` command line. Every error exits with code 2 and a one-line message."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from tcidm_core import __version__
from tcidm_core.cli import bench, demo, execute, hands, plugins, render, run, train
from tcidm_core.errors import TcidmError


def build_parser() -> argparse.ArgumentParser:
    """The `tcidm` parser: each subcommand's `func` runs it from the parsed arguments."""
    parser = argparse.ArgumentParser(prog="tcidm", description=__doc__)
    parser.add_argument("--version", action="version", version=f"tcidm {__version__}")
    parser.add_argument(
        "--strict",
        action="store_true",
        help="fail if any plugin fails to load (or set TCIDM_STRICT_PLUGINS=1)",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    plugins.add_parsers(sub)
    run.add_parsers(sub, run_command)
    execute.add_parsers(sub)
    demo.add_parsers(sub)
    render.add_parsers(sub)
    train.add_parsers(sub)
    bench.add_parsers(sub)
    hands.add_parsers(sub)
    return parser


def run_command(argv: list[str]) -> Any:
    """A `tcidm` command from its argv, errors raised (not printed): a batch job's runner."""
    args = build_parser().parse_args(argv)
    return args.func(args)


def main(argv: Sequence[str] | None = None) -> int:
    """Run `tcidm` with `argv` (default: sys.argv) and return its exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "fail_on_collision", False):
        args.set = [*(args.set or []), "collision.fail=true"]
    try:
        return int(args.func(args))
    except TcidmError as exc:
        print(f"tcidm: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(
            f"tcidm: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(), file=sys.stderr
        )
        return 2
    except KeyboardInterrupt:
        print("tcidm: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # MuJoCo's engine errors anywhere (compiles map to ModelError)
        mujoco = sys.modules.get("mujoco")
        if mujoco is None or not isinstance(exc, mujoco.FatalError):
            raise
        from tcidm_core.mujoco_errors import one_line

        print(f"tcidm: error: MuJoCo: {one_line(exc)}", file=sys.stderr)
        return 2
