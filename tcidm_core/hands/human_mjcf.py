"""A human hand in MJCF (adult proportions, skin tones) from the human-hand model (`human.py`).

Same bone lengths, MCP layout and joint axes as `human.keypoints`, so its keypoint sites
`kp0` .. `kp20` at joint values from a `HandPoses` are exactly that model's keypoints: the
ground truth of the rendered hand videos. Root body `wrist` (a mocap body: the script moves it)
carries the wrist frame; a tapered forearm extends below it. No actuators: a script sets the
joints (`set_pose`) and the mocap pose; its geoms touch world objects, so a rendered plan can
push a ball or drag a cloth.
"""

from __future__ import annotations

import cv2
import mujoco
import numpy as np

from tcidm_core.hands import human

SKIN_TONES = (
    (0.92, 0.74, 0.62),
    (0.84, 0.62, 0.49),
    (0.72, 0.51, 0.38),
    (0.58, 0.39, 0.28),
    (0.45, 0.30, 0.21),
)
"""Linear RGB skin tones, light to dark (about Fitzpatrick types II-V); all inside the skin
tracker's HSV band (`perception.tracking.hand_track.SKIN_HSV_LO/HI`)."""
SKIN_RGBA = (*SKIN_TONES[1], 1.0)
FINGERS = ("index", "middle", "ring", "pinky")
RADII = {"thumb": 0.0108, "index": 0.0098, "middle": 0.0100, "ring": 0.0094, "pinky": 0.0084}
"""Proximal-segment radius (m): half the adult finger breadth at the PIP joint (about 20, 20, 19
and 17 mm, thumb IP 21.5 mm; ANSUR II / Garrett 1971 means of men and women); the middle
and distal segments taper to 0.92 and 0.85 of it."""
SKIN_MOTTLE = 0.1
"""Relative luminance std of the hand skin's smooth blotches: texture for the wrist tracker's
optical flow (a plain hand leaves it 50-80 features and a 40-75 mm cloth track, mottled 130-150
and 11-12 mm)."""
PALM_HALF_THICKNESS_M = 0.014
"""Half the palm's thickness at the metacarpals (adult 26-33 mm)."""
FOREARM = ((0.004, 0.028, 0.017), (-0.24, 0.034, 0.026))
"""Forearm cross-sections (z in the wrist frame, half-breadth, half-thickness; m): the wrist
(adult breadth about 58 mm) and 22 cm up the forearm."""


def _frame(u: np.ndarray, n: np.ndarray) -> list[float]:
    """`xyaxes` of a body whose z is the bone direction `u` and y the flexion direction `n`."""
    x = np.cross(n, u)
    return [*x.tolist(), *n.tolist()]


def _sphere_points(centre: np.ndarray, radii: np.ndarray, n: int = 48) -> np.ndarray:
    """`n` points on an axis-aligned ellipsoid (Fibonacci lattice), (n, 3) m."""
    k = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * k / n)
    theta = np.pi * (1.0 + 5**0.5) * k
    unit = np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], 1)
    return centre + unit * radii


def _palm_points(mcps: list[np.ndarray], cmc: np.ndarray) -> np.ndarray:
    """The palm as the convex hull of rounded blobs: the metacarpal heads, the carpus at the
    wrist, the thenar and hypothenar eminences (wrist frame, m)."""
    t = PALM_HALF_THICKNESS_M
    blobs = [(p, np.array([0.0115, t * 0.85, 0.0115])) for p in mcps]
    blobs += [
        (np.array([-0.015, 0.0, 0.01]), np.array([0.013, t, 0.016])),  # carpus, radial side
        (np.array([0.017, 0.0, 0.01]), np.array([0.013, t, 0.016])),  # carpus, ulnar side
        (np.array([0.022, 0.002, 0.045]), np.array([0.013, t, 0.02])),  # hypothenar
        (cmc + [0.006, 0.0, 0.006], np.array([0.013, t * 0.95, 0.017])),  # thenar
    ]
    return np.concatenate([_sphere_points(c, r) for c, r in blobs])


def _mottled_skin(
    spec: mujoco.MjSpec, name: str, rgb: np.ndarray, amplitude: float, n: int = 64
) -> None:
    """Add cube texture `name` (6 faces of n x n texels): the tone `rgb` with smooth blotches
    (blurred noise of relative luminance std `amplitude`), as skin's mottling."""
    white = np.random.default_rng(7).normal(0.0, 1.0, (6 * n, n)).astype(np.float32)
    noise = np.asarray(cv2.GaussianBlur(white, (0, 0), 1.5), dtype=np.float64)
    img = np.clip(rgb * (1.0 + amplitude * noise[..., None] / noise.std()), 0.0, 1.0)
    tex = spec.add_texture(
        name=name, type=mujoco.mjtTexture.mjTEXTURE_CUBE, width=n, height=6 * n, nchannel=3
    )
    tex.data = np.round(img * 255).astype(np.uint8).tobytes()


def _forearm_points() -> np.ndarray:
    """The forearm: the hull of its two elliptic `FOREARM` cross-sections (wrist frame, m)."""
    a = np.linspace(0.0, 2.0 * np.pi, 32, endpoint=False)
    rings = []
    for z, bx, by in FOREARM:
        rings.append(np.stack([bx * np.cos(a), by * np.sin(a), np.full_like(a, z)], 1))
    return np.concatenate(rings)


def human_hand_spec(
    hand_length_m: float = 0.19,
    prefix: str = "",
    skin_rgb: tuple[float, float, float] | None = None,
) -> mujoco.MjSpec:
    """A right hand; joints per finger `{f}_abd`, `{f}_mcp`, `{f}_pip`, `{f}_dip`; thumb
    `thumb_opp`, `thumb_cmc`, `thumb_mcp`, `thumb_ip`. Keypoint sites `kp0` .. `kp20`.

    Mottled skin of colour `skin_rgb` (default `SKIN_RGBA`); a palm mesh (the convex hull of
    rounded blobs, smoother to a detector than a union of capsules and ellipsoids),
    rounded knuckles, nails, a forearm. Finger geoms are sized for a 0.19 m hand and scale with
    `hand_length_m`."""
    hl = hand_length_m
    s = hl / 0.19
    rgb = np.array(skin_rgb if skin_rgb is not None else SKIN_RGBA[:3])
    spec = mujoco.MjSpec()
    spec.modelname = "human_hand"
    _mottled_skin(spec, prefix + "skin", rgb, SKIN_MOTTLE)
    mat = spec.add_material(name="skin", rgba=[1, 1, 1, 1], specular=0.1, shininess=0.1)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = prefix + "skin"
    # The forearm is plain: marks on it cost MediaPipe most of its detections (ball: 5-29 of 33
    # frames instead of 32-33), as hard-edged marks anywhere do.
    spec.add_material(name="forearm_skin", rgba=[*rgb, 1.0], specular=0.1, shininess=0.1)
    nail = 0.55 * rgb + 0.45 * np.array([0.95, 0.8, 0.78])
    spec.add_material(name="nail", rgba=[*nail, 1.0], specular=0.6, shininess=0.7)
    wrist = spec.worldbody.add_body(name=prefix + "wrist", mocap=True)

    def geom(body, touch: bool = True, **kw):  # type: ignore[no-untyped-def]
        # Touches the world (pushes a ball, drags a cloth) but not itself.
        kw.setdefault("material", "skin")
        return body.add_geom(contype=2 if touch else 0, conaffinity=1 if touch else 0, **kw)

    mcps = []
    for f in FINGERS:
        dist, fan, _ = human.MCP_LAYOUT[f]
        mcps.append(hl * dist * np.array([np.sin(fan), 0.0, np.cos(fan)]))
    cmc = hl * human.THUMB_CMC
    # The palm's blobs are sized for a 0.19 m hand: scale the whole palm, not its MCPs twice.
    palm = s * _palm_points([p / s for p in mcps], cmc / s)
    for name, pts in (("palm", palm), ("forearm", s * _forearm_points())):
        mesh = spec.add_mesh(name=prefix + name, uservert=pts.ravel().tolist())
        mesh.smoothnormal = True
    geom(wrist, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=prefix + "palm")
    geom(wrist, touch=False, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=prefix + "forearm",
         material="forearm_skin")  # fmt: skip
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
        taper = s * RADII[f] * np.array([1.0, 0.92, 0.85])
        for k, (seg, joint) in enumerate(
            zip(("proximal", "middle", "distal"), ("mcp", "pip", "dip"))
        ):
            r = taper[k]
            if k > 0:
                body = body.add_body(name=prefix + f"{f}_{seg}", pos=[0, 0, lengths[k - 1]])
                body.add_joint(name=prefix + f"{f}_{joint}", axis=[-1, 0, 0], range=[-0.1, 1.9])
                body.add_site(name=prefix + f"kp{5 + 4 * i + k}", size=[0.003, 0, 0])
            # A rounded knuckle at each joint, a little wider than the bone before it.
            geom(body, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1.05 * taper[max(k - 1, 0)], 0, 0])
            geom(body, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[r, 0, 0],
                 fromto=[0, 0, 0, 0, 0, lengths[k] - (0.7 * r if k == 2 else 0.0)])  # fmt: skip
        _nail(body, r, lengths[2])
        body.add_site(name=prefix + f"kp{8 + 4 * i}", pos=[0, 0, lengths[2]], size=[0.003, 0, 0])
    # Thumb: opposition about -z at the CMC, then a planar flexion chain.
    base = wrist.add_body(name=prefix + "thumb_base", pos=cmc)
    base.add_joint(name=prefix + "thumb_opp", axis=[0, 0, -1], range=[-0.2, 1.6])
    base.add_site(name=prefix + "kp1", size=[0.003, 0, 0])
    geom(base, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[s * 0.013, 0, 0])
    u0 = np.array([-np.sin(human.THUMB_SPLAY), 0.0, np.cos(human.THUMB_SPLAY)])
    lengths = hl * np.array(human.SEGMENTS["thumb"])
    body = base.add_body(name=prefix + "thumb_metacarpal", xyaxes=_frame(u0, n0))
    body.add_joint(name=prefix + "thumb_cmc", axis=[-1, 0, 0], range=[-0.2, 1.0])
    r_thumb = s * RADII["thumb"] * np.array([1.25, 1.0, 0.9])  # metacarpal inside the thenar
    for k, joint in enumerate(("mcp", "ip")):
        geom(body, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[r_thumb[k], 0, 0],
             fromto=[0, 0, 0, 0, 0, lengths[k]])  # fmt: skip
        body = body.add_body(name=prefix + f"thumb_{joint}_link", pos=[0, 0, lengths[k]])
        body.add_joint(name=prefix + f"thumb_{joint}", axis=[-1, 0, 0], range=[-0.2, 1.6])
        body.add_site(name=prefix + f"kp{2 + k}", size=[0.003, 0, 0])
        geom(body, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1.05 * r_thumb[k + 1], 0, 0])
    geom(body, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[r_thumb[2], 0, 0],
         fromto=[0, 0, 0, 0, 0, lengths[2] - 0.7 * r_thumb[2]])  # fmt: skip
    _nail(body, r_thumb[2], lengths[2])
    body.add_site(name=prefix + "kp4", pos=[0, 0, lengths[2]], size=[0.003, 0, 0])
    return spec


def _nail(distal: mujoco.MjsBody, r: float, length: float) -> None:
    """A nail on the back (-y) of a distal segment of radius `r` and length `length` (m)."""
    distal.add_geom(
        type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, material="nail", contype=0, conaffinity=0,
        size=[0.72 * r, 0.3 * r, 0.42 * length], pos=[0, -0.78 * r, 0.58 * length],
    )  # fmt: skip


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
