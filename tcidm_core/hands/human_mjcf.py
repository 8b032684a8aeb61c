"""A simple human-like hand in MJCF (skin tone) built from the human-hand model (`human.py`).

Same bone lengths, MCP layout and joint axes as `human.keypoints`, so its keypoint sites
`kp0` .. `kp20` at joint values from a `HandPoses` are exactly that model's keypoints: the
ground truth of the rendered hand videos. Root body `wrist` (a mocap body: the script moves it)
carries the wrist frame; a forearm capsule extends below it. No actuators: a script sets the
joints (`set_pose`) and the mocap pose; its geoms touch world objects, so a rendered plan can
push a ball or drag a cloth.
"""

from __future__ import annotations

import mujoco
import numpy as np

from tcidm_core.hands import human

SKIN_RGBA = (0.86, 0.64, 0.52, 1.0)
FINGERS = ("index", "middle", "ring", "pinky")
RADII = {"thumb": 0.0105, "index": 0.0095, "middle": 0.0098, "ring": 0.0092, "pinky": 0.0082}


def _frame(u: np.ndarray, n: np.ndarray) -> list[float]:
    """`xyaxes` of a body whose z is the bone direction `u` and y the flexion direction `n`."""
    x = np.cross(n, u)
    return [*x.tolist(), *n.tolist()]


def human_hand_spec(hand_length_m: float = 0.19, prefix: str = "") -> mujoco.MjSpec:
    """A right hand; joints per finger `{f}_abd`, `{f}_mcp`, `{f}_pip`, `{f}_dip`; thumb
    `thumb_opp`, `thumb_cmc`, `thumb_mcp`, `thumb_ip`. Keypoint sites `kp0` .. `kp20`."""
    hl = hand_length_m
    spec = mujoco.MjSpec()
    spec.modelname = "human_hand"
    tex = spec.add_texture(
        name="skin", type=mujoco.mjtTexture.mjTEXTURE_CUBE, builtin=mujoco.mjtBuiltin.mjBUILTIN_FLAT,
        width=48, height=48, rgb1=SKIN_RGBA[:3], rgb2=SKIN_RGBA[:3],
        mark=mujoco.mjtMark.mjMARK_RANDOM, markrgb=[0.5, 0.32, 0.24], random=0.3,
    )  # fmt: skip
    mat = spec.add_material(name="skin", rgba=[1, 1, 1, 1], specular=0.1, shininess=0.1)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    wrist = spec.worldbody.add_body(name=prefix + "wrist", mocap=True)

    def geom(body, **kw):  # type: ignore[no-untyped-def]
        # Touches the world (pushes a ball, drags a cloth) but not itself.
        return body.add_geom(material="skin", contype=2, conaffinity=1, **kw)

    geom(
        wrist,
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[0.028, 0, 0],
        fromto=[0, 0, -0.16, 0, 0, -0.01],
    )
    mcps = []
    for f in FINGERS:
        dist, fan, _ = human.MCP_LAYOUT[f]
        mcps.append(hl * dist * np.array([np.sin(fan), 0.0, np.cos(fan)]))
    cmc = hl * human.THUMB_CMC
    # Palm: capsules from the wrist to each MCP and across the knuckles, plus a slab.
    geom(wrist, type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.032, 0.011, 0.036], pos=[0.002, 0, 0.045])
    for p in mcps:
        geom(
            wrist, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.011, 0, 0], fromto=[*(0.25 * p), *p]
        )
    geom(
        wrist, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.012, 0, 0], fromto=[*mcps[0], *mcps[-1]]
    )
    wrist.add_site(name=prefix + "kp0", pos=[0, 0, 0], size=[0.003, 0, 0])
    n0 = np.array([0.0, 1.0, 0.0])
    for i, f in enumerate(FINGERS):
        _, _, direction = human.MCP_LAYOUT[f]
        u = np.array([np.sin(direction), 0.0, np.cos(direction)])
        body = wrist.add_body(name=prefix + f"{f}_proximal", pos=mcps[i], xyaxes=_frame(u, n0))
        body.add_joint(name=prefix + f"{f}_abd", axis=[0, 1, 0], range=[-0.3, 0.3])
        body.add_joint(name=prefix + f"{f}_mcp", axis=[-1, 0, 0], range=[-0.3, 1.7])
        body.add_site(name=prefix + f"kp{5 + 4 * i}", size=[0.003, 0, 0])
        lengths = hl * np.array(human.SEGMENTS[f])
        for k, (seg, joint) in enumerate(
            zip(("proximal", "middle", "distal"), ("mcp", "pip", "dip"))
        ):
            if k > 0:
                body = body.add_body(name=prefix + f"{f}_{seg}", pos=[0, 0, lengths[k - 1]])
                body.add_joint(name=prefix + f"{f}_{joint}", axis=[-1, 0, 0], range=[-0.1, 1.9])
                body.add_site(name=prefix + f"kp{5 + 4 * i + k}", size=[0.003, 0, 0])
            r = RADII[f] * (1.0 - 0.08 * k)
            geom(
                body,
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                size=[r, 0, 0],
                fromto=[0, 0, 0, 0, 0, lengths[k]],
            )
        body.add_site(name=prefix + f"kp{8 + 4 * i}", pos=[0, 0, lengths[2]], size=[0.003, 0, 0])
    # Thumb: opposition about -z at the CMC, then a planar flexion chain.
    base = wrist.add_body(name=prefix + "thumb_base", pos=cmc)
    base.add_joint(name=prefix + "thumb_opp", axis=[0, 0, -1], range=[-0.2, 1.6])
    base.add_site(name=prefix + "kp1", size=[0.003, 0, 0])
    geom(base, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.013, 0, 0])
    u0 = np.array([-np.sin(human.THUMB_SPLAY), 0.0, np.cos(human.THUMB_SPLAY)])
    lengths = hl * np.array(human.SEGMENTS["thumb"])
    body = base.add_body(name=prefix + "thumb_metacarpal", xyaxes=_frame(u0, n0))
    body.add_joint(name=prefix + "thumb_cmc", axis=[-1, 0, 0], range=[-0.2, 1.0])
    for k, joint in enumerate(("mcp", "ip")):
        geom(
            body,
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[RADII["thumb"] * (1.15 - 0.1 * k), 0, 0],
            fromto=[0, 0, 0, 0, 0, lengths[k]],
        )
        body = body.add_body(name=prefix + f"thumb_{joint}_link", pos=[0, 0, lengths[k]])
        body.add_joint(name=prefix + f"thumb_{joint}", axis=[-1, 0, 0], range=[-0.2, 1.6])
        body.add_site(name=prefix + f"kp{2 + k}", size=[0.003, 0, 0])
    geom(
        body,
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[RADII["thumb"] * 0.92, 0, 0],
        fromto=[0, 0, 0, 0, 0, lengths[2]],
    )
    body.add_site(name=prefix + "kp4", pos=[0, 0, lengths[2]], size=[0.003, 0, 0])
    return spec


def set_pose(
    model: mujoco.MjModel, data: mujoco.MjData, poses: human.HandPoses, k: int, prefix: str = ""
) -> None:
    """Write pose `k` of `poses` into the hand's joints (qpos)."""

    def put(name: str, value: float) -> None:
        data.qpos[model.joint(prefix + name).qposadr[0]] = value

    for i, f in enumerate(FINGERS):
        mcp, pip, dip, abd = poses.fingers[k, i]
        put(f"{f}_abd", abd)
        put(f"{f}_mcp", mcp)
        put(f"{f}_pip", pip)
        put(f"{f}_dip", dip)
    opp, cmc, mcp, ip = poses.thumb[k]
    put("thumb_opp", opp)
    put("thumb_cmc", cmc)
    put("thumb_mcp", mcp)
    put("thumb_ip", ip)


def keypoint_sites(model: mujoco.MjModel, prefix: str = "") -> np.ndarray:
    return np.array([model.site(prefix + f"kp{i}").id for i in range(human.N_KEYPOINTS)])
