"""An authored, anatomically plausible human-hand kinematic model -> 21 keypoints.

Keypoints follow the MediaPipe / OpenPose order (0 wrist; 1-4 thumb CMC, MCP, IP, tip; 5-8 index
MCP, PIP, DIP, tip; 9-12 middle; 13-16 ring; 17-20 pinky) in the *wrist frame* (metres): origin at
the wrist keypoint, +z towards the middle-finger MCP, +y the palm normal (out of the palm), +x
towards the little-finger side for a right hand (a left hand is mirrored in x). This is the frame
of every robot hand's `base` body here, so the same vectors compare directly.

Sources of the numbers:
  * segment lengths as fractions of hand length (wrist crease to middle fingertip): Buchholz,
    Armstrong & Goldstein (1992), "Anthropometric data for describing the kinematics of the human
    hand", Ergonomics 35(12), table of segment-length coefficients;
  * hand length 0.17-0.205 m: the adult range of common anthropometric surveys (ANSUR II
    means about 0.19 m men / 0.18 m women);
  * joint ranges: the usual clinical active ranges of motion (AAOS): finger MCP -10..90 deg,
    PIP 0..100 deg, DIP 0..80 deg with DIP about 2/3 of PIP (the tendon coupling of the finger
    flexors); thumb CMC opposition, MCP 0..50 deg, IP 0..80 deg;
  * MCP positions, fan angles and the thumb base are chosen here to look like a real palm.
Each finger flexes in its own plane (planar chain: flexion angles add up along the finger).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

N_KEYPOINTS = 21
TIP_IDS = np.array([4, 8, 12, 16, 20])
"""Fingertip keypoints, thumb .. pinky."""
ROOT_IDS = np.array([1, 5, 9, 13, 17])
"""First keypoint of each finger chain (thumb CMC, finger MCPs)."""

# Segment lengths / hand length (Buchholz et al. 1992): (proximal, middle, distal); the thumb's
# are (metacarpal, proximal, distal).
SEGMENTS = {
    "thumb": (0.251, 0.196, 0.158),
    "index": (0.265, 0.143, 0.097),
    "middle": (0.277, 0.170, 0.108),
    "ring": (0.259, 0.165, 0.107),
    "pinky": (0.206, 0.117, 0.093),
}
# MCP position: distance from the wrist / hand length and fan angle (rad, + towards the pinky),
# then the direction of the straight finger (rad). Chosen here.
MCP_LAYOUT = {
    "index": (0.44, np.deg2rad(-13.0), np.deg2rad(-6.0)),
    "middle": (0.45, 0.0, 0.0),
    "ring": (0.42, np.deg2rad(8.0), np.deg2rad(5.0)),
    "pinky": (0.38, np.deg2rad(19.0), np.deg2rad(11.0)),
}
THUMB_CMC = np.array([-0.12, 0.03, 0.13])
"""Thumb CMC keypoint / hand length (wrist frame)."""
THUMB_SPLAY = np.deg2rad(55.0)
"""Angle of the resting thumb metacarpal from +z towards -x."""

T_WRIST_TCP = np.array(
    [[-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.012], [0.0, 1.0, 0.0, 0.05], [0.0, 0.0, 0.0, 1.0]]
)
"""Palm-centre TCP in the wrist frame (docs/design.md §7: +z palm normal, +y towards the
fingers), for a 0.19 m hand; the robot hands' `tcp` sites follow the same convention."""

HAND_LENGTH_M = (0.17, 0.205)
MCP_FLEX = (np.deg2rad(-10.0), np.deg2rad(90.0))
PIP_FLEX = (0.0, np.deg2rad(100.0))
DIP_PER_PIP = 2.0 / 3.0
ABDUCTION = np.deg2rad(8.0)
THUMB_OPPOSITION = (0.0, np.deg2rad(75.0))
THUMB_CMC_FLEX = (0.0, np.deg2rad(30.0))
THUMB_MCP_FLEX = (0.0, np.deg2rad(50.0))
THUMB_IP_FLEX = (0.0, np.deg2rad(80.0))


@dataclass(frozen=True)
class HandPoses:
    """N hand poses: joint angles (rad) and hand length (m).

    `fingers` (N, 4, 4): index..pinky x (MCP flex, PIP flex, DIP flex, abduction);
    `thumb` (N, 4): (opposition, CMC flex, MCP flex, IP flex); `hand_length_m` (N,).
    """

    fingers: np.ndarray
    thumb: np.ndarray
    hand_length_m: np.ndarray

    @property
    def closure(self) -> np.ndarray:
        """(N, 5) flexion of each finger normalised to its full range, thumb first."""
        f = (self.fingers[:, :, 0] - MCP_FLEX[0]) / (MCP_FLEX[1] - MCP_FLEX[0])
        f = 0.5 * f + 0.5 * self.fingers[:, :, 1] / PIP_FLEX[1]
        t = (
            0.5 * self.thumb[:, 0] / THUMB_OPPOSITION[1]
            + 0.5 * self.thumb[:, 2] / THUMB_MCP_FLEX[1]
        )
        return np.column_stack([t, f])


def poses_from_closure(
    closure: np.ndarray, hand_length_m: float | np.ndarray = 0.19, abduction: float = 0.0
) -> HandPoses:
    """Coupled poses from a closure in [0, 1] per finger ((N, 5), thumb first): 0 flat, 1 fist."""
    c = np.clip(np.atleast_2d(closure), 0.0, 1.0)
    n = c.shape[0]
    cf = c[:, 1:]
    fingers = np.zeros((n, 4, 4))
    fingers[:, :, 0] = cf * MCP_FLEX[1]
    fingers[:, :, 1] = cf * PIP_FLEX[1]
    fingers[:, :, 2] = DIP_PER_PIP * fingers[:, :, 1]
    fingers[:, :, 3] = abduction * (1.0 - cf) * np.array([-1.0, -0.3, 0.4, 1.0])
    ct = c[:, 0]
    thumb = np.column_stack(
        [
            ct * THUMB_OPPOSITION[1],
            ct * THUMB_CMC_FLEX[1],
            ct * THUMB_MCP_FLEX[1],
            ct * THUMB_IP_FLEX[1],
        ]
    )
    length = np.broadcast_to(np.asarray(hand_length_m, dtype=np.float64), (n,)).copy()
    return HandPoses(fingers, thumb, length)


def sample_poses(n: int, rng: np.random.Generator) -> HandPoses:
    """Random plausible poses: a shared grasp closure with per-finger deviations (the fingers
    of a real hand move together), a quarter of them independent per finger for coverage."""
    shared = rng.uniform(0.0, 1.0, size=(n, 1))
    c = np.clip(shared + rng.normal(0.0, 0.15, size=(n, 5)), 0.0, 1.0)
    independent = rng.uniform(size=n) < 0.25
    c[independent] = rng.uniform(0.0, 1.0, size=(int(independent.sum()), 5))
    poses = poses_from_closure(c, rng.uniform(*HAND_LENGTH_M, size=n))
    f = poses.fingers.copy()
    # MCP and PIP are not locked together: vary their ratio, and DIP around 2/3 PIP.
    f[:, :, 0] = np.clip(f[:, :, 0] + rng.normal(0.0, 0.15, (n, 4)), *MCP_FLEX)
    f[:, :, 1] = np.clip(f[:, :, 1] + rng.normal(0.0, 0.15, (n, 4)), *PIP_FLEX)
    f[:, :, 2] = np.clip(DIP_PER_PIP * f[:, :, 1] + rng.normal(0.0, 0.08, (n, 4)), 0.0, 1.4)
    f[:, :, 3] = rng.uniform(-ABDUCTION, ABDUCTION, (n, 4))
    t = poses.thumb + rng.normal(0.0, 0.1, (n, 4))
    lo = np.array([THUMB_OPPOSITION[0], THUMB_CMC_FLEX[0], THUMB_MCP_FLEX[0], THUMB_IP_FLEX[0]])
    hi = np.array([THUMB_OPPOSITION[1], THUMB_CMC_FLEX[1], THUMB_MCP_FLEX[1], THUMB_IP_FLEX[1]])
    return HandPoses(f, np.clip(t, lo, hi), poses.hand_length_m)


def _chain(
    root: np.ndarray, u: np.ndarray, n: np.ndarray, lengths: np.ndarray, flex: np.ndarray
) -> np.ndarray:
    """Planar chain from `root` (N, 3): segment k points along cos(th_k) u + sin(th_k) n with
    th_k the sum of the first k+1 flexion angles. Returns (N, len, 3) joint/tip positions."""
    theta = np.cumsum(flex, axis=1)
    dirs = np.cos(theta)[..., None] * u[:, None] + np.sin(theta)[..., None] * n[:, None]
    return root[:, None] + np.cumsum(lengths[..., None] * dirs, axis=1)


def keypoints(poses: HandPoses) -> np.ndarray:
    """(N, 21, 3) keypoints of a right hand in the wrist frame (m)."""
    n = poses.hand_length_m.shape[0]
    hl = poses.hand_length_m[:, None]
    out = np.zeros((n, N_KEYPOINTS, 3))
    palm_n = np.broadcast_to(np.array([0.0, 1.0, 0.0]), (n, 3))
    for i, finger in enumerate(("index", "middle", "ring", "pinky")):
        dist, fan, direction = MCP_LAYOUT[finger]
        mcp = hl * dist * np.array([np.sin(fan), 0.0, np.cos(fan)])
        ang = direction + poses.fingers[:, i, 3]
        u = np.column_stack([np.sin(ang), np.zeros(n), np.cos(ang)])
        lengths = hl * np.array(SEGMENTS[finger])
        base = 5 + 4 * i
        out[:, base] = mcp
        out[:, base + 1 : base + 4] = _chain(mcp, u, palm_n, lengths, poses.fingers[:, i, :3])
    # Thumb: opposition turns its flexion plane about the palm's long axis (-z), like the
    # robots' thumb rotation joints.
    phi = poses.thumb[:, 0]
    u0 = np.array([-np.sin(THUMB_SPLAY), 0.0, np.cos(THUMB_SPLAY)])
    c, s = np.cos(phi), np.sin(phi)
    u = np.column_stack([u0[0] * c, -u0[0] * s, np.full(n, u0[2])])
    nrm = np.column_stack([s, c, np.zeros(n)])
    cmc = hl * THUMB_CMC
    lengths = hl * np.array(SEGMENTS["thumb"])
    out[:, 1] = cmc
    out[:, 2:5] = _chain(cmc, u, nrm, lengths, poses.thumb[:, 1:])
    return out


def mirror(kp: np.ndarray) -> np.ndarray:
    """Left <-> right hand: mirror the wrist-frame keypoints in x."""
    out = np.array(kp, dtype=np.float64, copy=True)
    out[..., 0] *= -1.0
    return out


def chain_lengths(kp: np.ndarray) -> np.ndarray:
    """(..., 5) summed bone lengths root -> tip of each finger chain (m)."""
    kp = np.asarray(kp)
    out = []
    for root in ROOT_IDS:
        seg = kp[..., root + 1 : root + 4, :] - kp[..., root : root + 3, :]
        out.append(np.linalg.norm(seg, axis=-1).sum(axis=-1))
    return np.stack(out, axis=-1)


def wrist_frame(kp_world: np.ndarray, handedness: str = "right") -> np.ndarray:
    """4x4 pose of the wrist frame (module docstring) from 21 keypoints in any frame (m).

    z: wrist -> middle MCP; x: index MCP -> pinky MCP for a right hand (pinky -> index for a
    left hand, so that its mirror image is a right hand), made orthogonal to z; y = z x x.
    """
    kp = np.asarray(kp_world, dtype=np.float64)
    z = kp[9] - kp[0]
    z /= np.linalg.norm(z)
    x = kp[17] - kp[5] if handedness == "right" else kp[5] - kp[17]
    x = x - np.dot(x, z) * z
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = kp[0]
    return T
