"""The tool in the rendered model: its subtree (what segmentation calls the tool) and its look.

The tool's subtree starts at the body below the last arm joint (`tool_root_body`); its visible
geoms (groups 0-2) can be painted one colour or given a texture (`paint_tool`, `texture_tool`).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import TcidmError
from tcidm_core.mujoco_errors import compile_spec
from tcidm_core.render.textures import add_texture_material

VISIBLE_GROUPS = 3
"""MuJoCo renders geom groups 0-2 by default; higher groups (collision geoms) stay hidden."""


def tool_root_body(model: mujoco.MjModel, embodiment: Embodiment, tool: str) -> int:
    """The body below the last arm joint that carries `tool`: the tool's subtree starts there.

    Found from the TCP site by walking up to the child of the last body with one of the arm's
    joints (for the Panda: `panda_link8`, which holds the gripper mount, the TCP and the 2F-85).
    """
    arm = embodiment.arm_for(tool)
    arm_bodies = {int(model.joint(j).bodyid[0]) for j in arm.joint_names}
    body = int(model.site(arm.tcp_site).bodyid[0])
    while body != 0 and int(model.body_parentid[body]) not in arm_bodies:
        body = int(model.body_parentid[body])
    if body == 0:
        raise TcidmError(f"{embodiment.name}: the TCP site of tool {tool!r} is not on the arm")
    return body


def tool_geom_ids(model: mujoco.MjModel, embodiment: Embodiment, tool: str) -> np.ndarray:
    """Ids of the geoms in the tool's subtree (what segmentation calls the tool)."""
    root = tool_root_body(model, embodiment, tool)
    in_tool = np.zeros(model.nbody, dtype=bool)
    for b in range(model.nbody):
        a = b
        while a != 0 and a != root:
            a = int(model.body_parentid[a])
        in_tool[b] = a == root
    return np.flatnonzero(in_tool[model.geom_bodyid])


def tool_geoms(spec: mujoco.MjSpec, embodiment: Embodiment, tool: str) -> list[Any]:
    """The visible geoms (groups 0-2) of the tool's subtree in `spec`."""
    model = compile_spec(spec, f"{embodiment.name}: the rendered scene")
    root = model.body(tool_root_body(model, embodiment, tool)).name
    geoms = spec.body(root).find_all(mujoco.mjtObj.mjOBJ_GEOM)
    return [g for g in geoms if g.group < VISIBLE_GROUPS]


def paint_tool(
    spec: mujoco.MjSpec,
    embodiment: Embodiment,
    tool: str,
    rgb: tuple[float, float, float],
    specular: float,
) -> None:
    """One untextured material of colour `rgb` on all the tool's visible geoms."""
    spec.add_material(
        name="render_tool_paint", rgba=[*rgb, 1.0], specular=specular, shininess=specular
    )
    for geom in tool_geoms(spec, embodiment, tool):
        geom.material = "render_tool_paint"
        geom.rgba = [0.5, 0.5, 0.5, 1.0]  # MuJoCo's default: the material's colour applies


def texture_tool(spec: mujoco.MjSpec, embodiment: Embodiment, tool: str, image: np.ndarray) -> None:
    """Give the tool's visible geoms a random high-contrast texture.

    A cube texture: every face of every part shows the whole pattern (about four blobs across),
    so each part has both colours; a world-scaled 2D texture would show the same corner of the
    pattern on all the small parts near their origins."""
    geoms = tool_geoms(spec, embodiment, tool)
    material = add_texture_material(
        spec, "render_tool_mat", image, kind=mujoco.mjtTexture.mjTEXTURE_CUBE, specular=0.2
    )
    for geom in geoms:
        geom.material = material
        geom.rgba = [0.5, 0.5, 0.5, 1.0]  # MuJoCo's default: the material's colour applies
