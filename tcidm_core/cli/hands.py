"""`tcidm hand-demo`: a human-hand video retargeted to a robot hand (`tcidm_core.hands`)."""

from __future__ import annotations

import argparse
from typing import Any

from tcidm_core.cli.common import add_collision_flag, registry_of


def cmd_hand_demo(args: argparse.Namespace) -> int:
    from tcidm_core.hands.commands import cmd_hand_demo as hand_demo

    return hand_demo(args, registry_of(args))


def add_parsers(sub: Any) -> None:
    from tcidm_core.hands.commands import add_hand_demo_parser

    add_hand_demo_parser(sub)
    add_collision_flag(sub.choices["hand-demo"])
    sub.choices["hand-demo"].set_defaults(func=cmd_hand_demo)
