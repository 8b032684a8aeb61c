"""Inspire RH56 (DFX) dexterous hand plugin (entry point `inspire_rh56`): on the Panda or floating.

Commands are Inspire's 0-1000 per actuator (1000 = open) in the order pinky, ring, middle, index,
thumb bend, thumb rotation; `HAND.native_units` maps them to the MJCF position targets (rad).
"""

from __future__ import annotations

from collections.abc import Callable

from tcidm_core.hands.robot_hand import RobotHandSpec
from tcidm_core.hookspecs import hookimpl
from tcidm_core.registry import EmbodimentEntry
from tcidm_core.resources import package_file, package_path
from tcidm_plugins.dexhand import hand_entry

CONFIG_PATH = package_file(__name__, "inspire_rh56.toml")
WEIGHTS_PATH = package_path(__name__, "retargeter.safetensors")
HAND = RobotHandSpec(
    name="inspire_rh56",
    mjcf_path=package_file(__name__, "inspire_rh56.xml"),
    actuators=("pinky", "ring", "middle", "index", "thumb_bend", "thumb_rotation"),
    tip_sites=("thumb_tip", "index_tip", "middle_tip", "ring_tip", "pinky_tip"),
    root_bodies=(
        "thumb_base",
        "index_proximal",
        "middle_proximal",
        "ring_proximal",
        "pinky_proximal",
    ),
    native_units="permille_open_high",
)


@hookimpl
def tcidm_register_embodiments(register: Callable[[EmbodimentEntry], None]) -> None:
    description = "Inspire RH56 dexterous hand on the Panda (or floating), hand retargeting"
    register(hand_entry(HAND, WEIGHTS_PATH, CONFIG_PATH, description))
