"""BrainCo Revo2 dexterous hand plugin (entry point `brainco_revo2`): on the Panda or floating.

Commands are the joint targets (rad) in the Stark SDK motor order: thumb flex, thumb rotation,
index, middle, ring, pinky.
"""

from __future__ import annotations

from collections.abc import Callable

from tcidm_core.hands.robot_hand import RobotHandSpec
from tcidm_core.hookspecs import hookimpl
from tcidm_core.registry import EmbodimentEntry
from tcidm_core.resources import package_file, package_path
from tcidm_plugins.dexhand import hand_entry

CONFIG_PATH = package_file(__name__, "brainco_revo2.toml")
WEIGHTS_PATH = package_path(__name__, "retargeter.safetensors")
HAND = RobotHandSpec(
    name="brainco_revo2",
    mjcf_path=package_file(__name__, "brainco_revo2.xml"),
    actuators=("thumb_flex", "thumb_rotation", "index", "middle", "ring", "pinky"),
    tip_sites=("thumb_tip", "index_tip", "middle_tip", "ring_tip", "pinky_tip"),
    root_bodies=(
        "thumb_metacarpal",
        "index_proximal",
        "middle_proximal",
        "ring_proximal",
        "pinky_proximal",
    ),
    native_units="radians",
)


@hookimpl
def tcidm_register_embodiments(register: Callable[[EmbodimentEntry], None]) -> None:
    description = "BrainCo Revo2 dexterous hand on the Panda (or floating), hand retargeting"
    register(hand_entry(HAND, WEIGHTS_PATH, CONFIG_PATH, description))
